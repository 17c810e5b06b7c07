"""The Minari export of BabyAI levels: bot and dp collections read back by the real minari package, with
Minari's minigrid layout (``image``, ``direction``, ``mission``) and ``recover_environment()`` making the
level."""

import minari
import numpy as np
import pytest

from collect.collector import CollectRequest, collect
from collect.minari_export import export_minari, minari_dataset_id
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_reader import read_episodes

LEVEL = "babyai-keycorridor-s3-r1"


@pytest.mark.parametrize("expert", ["bot", "dp"])
def test_a_babyai_version_loads_in_minari_with_its_mission_and_makes_its_level(tmp_path, monkeypatch, expert):
    store = LocalStore(tmp_path / "store")
    manifest = collect(CollectRequest(env=LEVEL, expert=expert, episodes=4, seed=5), store, progress=False)
    export_minari(manifest, store.path(manifest.ref), tmp_path / "minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    dataset = minari.load_dataset(minari_dataset_id(manifest))
    stored = read_episodes(store.path(manifest.ref), manifest.episode_seeds)
    assert set(dataset.observation_space.spaces) == {"image", "direction", "mission"}
    assert dataset.total_episodes == 4
    for episode, ours in zip(dataset.iterate_episodes(), stored, strict=True):
        assert np.array_equal(episode.observations["image"][: len(ours)], ours.grid)
        assert np.array_equal(episode.observations["direction"][: len(ours)], ours.direction)
        assert set(episode.observations["mission"]) == {ours.task}
        assert np.array_equal(episode.actions, ours.action) and episode.rewards[-1] > 0
    env = dataset.recover_environment()
    assert env.spec.id == "BabyAI-KeyCorridorS3R1-v0"
    obs, _ = env.reset(seed=stored[0].seed)
    assert np.array_equal(obs["image"], stored[0].grid[0]) and obs["mission"] == stored[0].task
