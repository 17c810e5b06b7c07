"""The Minari export of a non-square grid whose full state has hidden entries (a key in a box)."""

from types import SimpleNamespace

import gymnasium
import minari
import numpy as np

from collect import minari_export
from collect.envs import get_task
from collect.minari_export import export_minari, minari_dataset_id
from pomdp_datasets import schema
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_reader import read_episodes
from tests.fixtures.minigrid_ids import layout_of, random_batch
from tests.fixtures.publish import publish_episodes

ENV_ID = "MiniGrid-ObstructedMaze-1Dlh-v0"  # 11x6, a key in a box


def serve_by_id(monkeypatch) -> None:
    """Where the task registry does not serve MiniGrid's own ids yet, the export makes the env by its id."""
    try:
        get_task(ENV_ID)
    except BadInputError:
        task = SimpleNamespace(gym_id=lambda start: ENV_ID)
        monkeypatch.setattr(minari_export, "get_task", lambda name: task)
        monkeypatch.setattr(minari_export, "make_env", lambda name, start: gymnasium.make(name))


def test_minari_exports_a_non_square_grid_with_hidden_state(tmp_path, monkeypatch):
    serve_by_id(monkeypatch)
    layout = layout_of(ENV_ID)
    store = LocalStore(tmp_path / "store")
    batch = random_batch(ENV_ID, seeds=range(3), steps=20)
    features = schema.episode_features(layout.width, layout.height, layout.hidden)
    manifest = publish_episodes(store, batch.episodes(), "maze", features=features, env=ENV_ID, env_id=ENV_ID)
    export_minari(manifest, store.path(manifest.ref), tmp_path / "minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    dataset = minari.load_dataset(minari_dataset_id(manifest))
    stored = read_episodes(store.path(manifest.ref), manifest.episode_seeds)
    assert dataset.total_episodes == 3 and dataset.total_steps == len(batch.env_state)
    for episode, ours in zip(dataset.iterate_episodes(), stored, strict=True):
        assert np.array_equal(episode.observations["image"][: len(ours)], ours.grid)
        assert np.array_equal(episode.actions, ours.action)
        assert ours.env_state.shape[1] == layout.size  # the hidden entries stay in our own dataset
