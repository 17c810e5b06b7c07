"""Eval fixtures: one torch thread, tiny seeded policies, and an agent wrapper that records actions."""

import numpy as np
import pytest
import torch
from lerobot.policies.factory import get_policy_class, make_policy_config
from lerobot.utils.feature_utils import dataset_to_policy_features

import policies  # noqa: F401  (registers the four configs)
from pomdp_datasets.schema import ACTION, episode_features

# The same tiny sizes as tests/policies.
TINY = {
    "tile_embed_dim": 4,
    "cnn_channels": 8,
    "feature_dim": 32,
    "direction_embed_dim": 4,
    "head_hidden_dim": 32,
}
TINY_EXTRA = {
    "pomdp_lstm": {"lstm_hidden_dim": 32},
    "pomdp_transformer": {"d_model": 32, "n_heads": 2, "n_layers": 2, "dim_feedforward": 64},
}


@pytest.fixture(autouse=True)
def one_torch_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def make_policy():
    """Factory: a tiny untrained policy of a registered type, with a fixed torch seed (7x7 task features)."""

    def factory(policy_type: str, seed: int = 0, **overrides):
        features = dataset_to_policy_features(episode_features(7, 7))
        inputs = {k: v for k, v in features.items() if k != ACTION}
        kwargs = {**TINY, **TINY_EXTRA.get(policy_type, {}), "device": "cpu", **overrides}
        config = make_policy_config(
            policy_type, input_features=inputs, output_features={ACTION: features[ACTION]}, **kwargs
        )
        torch.manual_seed(seed)
        return get_policy_class(policy_type)(config)

    return factory


class RecordingAgent:
    """Wraps an agent; keeps each episode's actions (by seed), for the envs still running."""

    def __init__(self, agent):
        self.agent, self.name = agent, agent.name
        self.actions: dict[int, list[int]] = {}
        self._seeds: list[int] = []

    def prepare(self, *args, **kwargs):
        self.agent.prepare(*args, **kwargs)

    def reset(self, seeds):
        self._seeds = list(seeds)
        self.agent.reset(seeds)

    def act(self, obs, envs, active):
        actions = self.agent.act(obs, envs, active)
        for seed, action, running in zip(self._seeds, actions, active, strict=True):
            if running:
                self.actions.setdefault(seed, []).append(int(action))
        return np.asarray(actions)
