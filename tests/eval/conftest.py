"""Eval fixtures: one torch thread, tiny seeded policies, and an agent wrapper that records actions."""

import numpy as np
import pytest

from tests.fixtures.policies import one_torch_thread, task_features, tiny_policy  # noqa: F401 (fixture)


@pytest.fixture
def make_policy():
    """Factory: a tiny untrained policy of a registered type, with a fixed torch seed (7x7 task features)."""

    def factory(policy_type: str, seed: int = 0, **overrides):
        return tiny_policy(policy_type, task_features(7), seed, **overrides)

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
