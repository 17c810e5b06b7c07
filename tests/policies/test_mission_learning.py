"""A learning test that can fail: on real GoToDoor episodes whose right action is set by the mission alone
(one action per door color), ``pomdp train``'s mission-reading policy learns it and a mission-blind one
cannot beat guessing which of the four doors the mission names."""

import json

import pytest
import torch

from policies.common.mission import token_table
from policies.loading import load_policy
from policies.train import train
from policies.train.config import TrainConfig
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.sampling import WindowSampler
from pomdp_datasets.store import LocalStore
from tests.fixtures.missions import color_action, publish_missions, record
from tests.fixtures.policies import TINY


@pytest.fixture(scope="module")
def color_store(tmp_path_factory) -> tuple[LocalStore, EpisodeTensors]:
    """A training version (300 episodes) and held-out episodes (other seeds) in memory."""
    root = tmp_path_factory.mktemp("mission-learning")
    store = LocalStore(root / "store")
    publish_missions(store, record(color_action, 300, seed=0), "colors")
    held_out = publish_missions(store, record(color_action, 100, seed=10_000), "colors-held-out")
    return store, EpisodeTensors.from_folder(store.path(held_out))


def held_out_accuracy(policy, data: EpisodeTensors) -> float:
    """Greedy accuracy on every frame of ``data``, the mission given as text (``task``)."""
    window = WindowSampler(data, k=1, shuffle=False).batch(torch.arange(data.num_frames))
    window["task"] = [data.tasks[int(i)] for i in data.task_index]
    with torch.no_grad():
        actions = policy.eval().predict_action_chunk(window).view(-1)
    return float((actions == window["action"].view(-1)).float().mean())


@pytest.mark.parametrize("enabled", [None, False], ids=["mission-reading", "mission-blind"])
def test_only_the_mission_reading_policy_learns_a_mission_set_action(color_store, enabled, tmp_path):
    store, held_out = color_store
    config = TrainConfig(
        policy="single",
        dataset="colors",
        epochs=8,
        batch_size=32,
        eval_every=0,
        save_every=0,
        belief_weight=0.0,
        policy_overrides={**TINY, "mission": {"enabled": enabled, "hidden_dim": 32, "word_dim": 16}},
        out=str(tmp_path / "run"),
    )
    result = train(config, store, progress=False)
    accuracy = held_out_accuracy(result.policy, held_out)
    if enabled is None:
        assert result.policy.config.mission.vocabulary is not None
        assert token_table(result.policy.config.mission, held_out.tasks).shape[0] == len(held_out.tasks)
        assert accuracy >= 0.95, accuracy
        assert held_out_accuracy(load_policy(result.final), held_out) == accuracy
        config = json.loads((result.final / "config.json").read_text())
        config["mission"]["vocabulary"][-1] += "s"  # the same size and order, one word edited
        (result.final / "config.json").write_text(json.dumps(config))
        with pytest.raises(BadInputError, match="the mission vocabulary in .* is not the one the policy"):
            load_policy(result.final)
    else:
        assert result.policy.mission_encoder is None
        assert accuracy <= 0.5, accuracy
