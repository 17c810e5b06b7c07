"""``pomdp eval``'s rollouts hand each env's mission to the agent (``obs["mission"]``), in one process and
across workers, and a mission-reading policy acts on it as a plain loop that passes ``task`` does."""

import numpy as np
import pytest
import torch
from lerobot.policies.factory import get_policy_class

from collect.envs import make_env
from eval.agents import PolicyAgent, RandomAgent
from eval.rollout import evaluate
from policies.common.configuration_mission import build_vocabulary
from pomdp_datasets.schema import DIRECTION, GRID
from tests.fixtures.policies import task_features, tiny_config

TASK, START, SEEDS = "memory-s7", "default", [3, 4, 5, 6, 7]


def mission_of(seed: int) -> str:
    return make_env(TASK, START).reset(seed=seed)[0]["mission"]


class MissionRecorder(RandomAgent):
    """The random agent, keeping the missions it was shown, by seed."""

    def reset(self, seeds):
        super().reset(seeds)
        self.seeds, self.seen = list(seeds), getattr(self, "seen", {})

    def act(self, obs, envs, active):
        for seed, mission, running in zip(self.seeds, obs["mission"], active, strict=True):
            if running:
                self.seen.setdefault(seed, set()).add(mission)
        return super().act(obs, envs, active)


@pytest.mark.parametrize("workers", [1, 2])
def test_the_agent_sees_each_envs_own_mission(workers):
    agent = MissionRecorder(seed=0)
    evaluate(agent, TASK, START, seeds=SEEDS, workers=workers, batch_size=2)
    assert agent.seen == {seed: {mission_of(seed)} for seed in SEEDS}


def test_a_mission_reading_policy_acts_in_rollouts_as_with_task_given_by_hand():
    vocabulary = build_vocabulary([mission_of(SEEDS[0]), "go to the red door"])
    config = tiny_config("pomdp_lstm", task_features(7), mission={"vocabulary": vocabulary})
    torch.manual_seed(0)
    policy = get_policy_class("pomdp_lstm")(config).eval()
    result = evaluate(PolicyAgent(policy), TASK, START, seeds=SEEDS, batch_size=2)
    for seed, record in zip(SEEDS, result.records, strict=True):
        env = make_env(TASK, START)
        obs, _ = env.reset(seed=seed)
        policy.reset()
        length = 0
        for length in range(1, env.unwrapped.max_steps + 1):  # noqa: B007  (the length is the result)
            batch = {
                GRID: torch.from_numpy(obs["image"])[None],
                DIRECTION: torch.tensor([[obs["direction"]]]),
                "task": obs["mission"],
            }
            obs, _, terminated, truncated, _ = env.step(int(policy.select_action(batch)))
            if terminated or truncated:
                break
        assert record.length == length, seed
    assert np.isfinite(result.success_rate)
