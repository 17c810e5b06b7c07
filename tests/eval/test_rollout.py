"""Rollouts and metrics: the DP expert is perfect through the eval path, random is reproduced by a plain
loop, batching and workers do not change a number, and policies for another observation space are refused."""

import json

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature

from collect.collector import episode_seeds
from collect.envs import get_task, make_env
from eval.agents import ExpertAgent, PolicyAgent, RandomAgent
from eval.metrics import EvalResult, study_reward, wilson_interval
from eval.rollout import eval_seeds, evaluate
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.schema import ENV_STATE, GRID
from tests.collect.bfs_oracle import ALL_ACTIONS, NO_DROP, shortest_solution
from tests.eval.conftest import RecordingAgent

DP_CASES = [("memory-s11", start) for start in get_task("memory-s11").starts] + [("doorkey-8x8", "default")]


def cue_visible(env, obs) -> bool:
    """Independent of the shard's check: MiniGrid's own visibility mask at the cue's view cell."""
    u = env.unwrapped
    cue = (1, u.height // 2 - 1)
    view = u.relative_coords(*cue)
    if view is None:
        return False
    _, vis_mask = u.gen_obs_grid()
    return bool(vis_mask[view]) and obs["image"][view][0] == u.grid.get(*cue).encode()[0]


@pytest.mark.parametrize(("task", "start"), DP_CASES, ids=[f"{t}-{s}" for t, s in DP_CASES])
def test_dp_expert_is_perfect_and_optimal(task, start):
    result = evaluate(ExpertAgent(), task, start, episodes=16, seed=3, batch_size=8)
    assert result.episodes == 16 and result.successes == 16 and result.success_rate == 1.0
    memory = get_task(task).family == "memory"
    env = make_env(task, start)
    for record in result.records:
        env.reset(seed=record.seed)
        optimum = shortest_solution(env, ALL_ACTIONS if memory else NO_DROP)
        assert record.length == optimum, record
        # The study's reward is MiniGrid's own at the successful step, to the last bit.
        env.unwrapped.step_count = optimum
        assert record.reward == env.unwrapped._reward() == study_reward(optimum, result.max_steps, True)
    assert result.mean_reward == pytest.approx(np.mean([r.reward for r in result.records]))
    if memory:
        assert result.wrong_rate == 0.0
        if start == "left_room":
            assert all(r.saw_cue for r in result.records) and result.saw_cue_rate == 1.0
        if start == "aisle":
            assert not any(r.saw_cue for r in result.records) and result.saw_cue_rate == 0.0
    else:
        assert result.saw_cue_rate is None and all(r.saw_cue is None for r in result.records)


def test_random_agent_is_reproduced_by_a_plain_loop():
    """One env, gymnasium's own step loop, the agent's documented stream: the same episodes exactly."""
    task, seeds = "memory-s11", eval_seeds(5, 16)
    result = evaluate(RandomAgent(seed=9), task, seeds=seeds, batch_size=8)
    env = make_env(task)
    expected = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng([9, seed])
        saw_cue, length = cue_visible(env, obs), 0
        while True:
            obs, reward, terminated, truncated, _ = env.step(int(rng.integers(7)))
            length += 1
            if terminated or truncated:
                break
            saw_cue |= cue_visible(env, obs)
        success = terminated and reward > 0
        wrong = terminated and tuple(env.unwrapped.agent_pos) == env.unwrapped.failure_pos
        expected.append((seed, length, success, reward if success else 0.0, saw_cue, wrong))
    got = [(r.seed, r.length, r.success, r.reward, r.saw_cue, r.wrong) for r in result.records]
    assert got == expected
    # Random play reaches a choice now and then in 605 steps (measured: ~26% right, ~31% wrong over
    # 400 episodes), picking a side blindly: far from the expert, and success never dominates.
    assert result.success_rate < 0.5 and result.successes + round(result.wrong_rate * 16) < 16
    assert result.mean_length > 10 * 6.5


@pytest.mark.parametrize(
    ("agent_kind", "task", "episodes"),
    [("random", "memory-s11", 12), ("pomdp_transformer", "memory-s7", 10), ("pomdp_lstm", "memory-s7", 9)],
    ids=["random", "transformer", "lstm"],
)
def test_batching_and_workers_do_not_change_results(make_policy, agent_kind, task, episodes):
    def agent():
        if agent_kind == "random":
            return RandomAgent(seed=1)
        return PolicyAgent(make_policy(agent_kind, seed=0))

    runs = {}
    for label, kwargs in {
        "B=8": {"batch_size": 8},
        "B=8 w=2": {"batch_size": 8, "workers": 2},
        "B=1": {"batch_size": 1},
    }.items():
        recorder = RecordingAgent(agent())
        result = evaluate(recorder, task, episodes=episodes, seed=2, **kwargs)
        runs[label] = (result.records, recorder.actions)
    reference = runs["B=8"]
    for label, run in runs.items():
        assert run == reference, label
    if (
        agent_kind != "pomdp_lstm"
    ):  # an untrained LSTM repeats one action; its state handling is still checked
        assert len({a for actions in reference[1].values() for a in actions}) >= 3


def test_policy_agent_matches_select_action_on_one_env(make_policy):
    """The adapter's batch is what a hand-built single-env loop hands ``select_action``."""
    policy = make_policy("pomdp_transformer", seed=1)
    result = evaluate(PolicyAgent(policy), "memory-s7", episodes=3, seed=4, batch_size=2)
    env = make_env("memory-s7")
    for record in result.records:
        obs, _ = env.reset(seed=record.seed)
        policy.reset()
        length = 0
        while True:
            batch = {
                GRID: torch.from_numpy(obs["image"])[None],
                "observation.direction": torch.tensor([[obs["direction"]]]),
            }
            obs, _, terminated, truncated, _ = env.step(int(policy.select_action(batch)))
            length += 1
            if terminated or truncated:
                break
        assert record.length == length


@pytest.mark.parametrize(
    ("key", "feature", "message"),
    [
        (GRID, PolicyFeature(FeatureType.STATE, (5, 5, 3)), "another observation space"),
        ("observation.image", PolicyFeature(FeatureType.VISUAL, (3, 64, 64)), "does not give"),
        (ENV_STATE, PolicyFeature(FeatureType.ENV, (369,)), "privileged"),
    ],
    ids=["grid-5x5", "camera", "env-state"],
)
def test_policy_for_another_observation_space_is_refused(make_policy, key, feature, message):
    policy = make_policy("pomdp_lstm")
    policy.config.input_features = {**policy.config.input_features, key: feature}
    with pytest.raises(BadInputError, match=message):
        evaluate(PolicyAgent(policy), "memory-s11", episodes=1)


def test_transformer_must_cover_the_episode_length(make_policy):
    policy = make_policy("pomdp_transformer", max_len=100)
    with pytest.raises(BadInputError, match="max_len=100"):
        evaluate(PolicyAgent(policy), "memory-s11", episodes=1)


def test_dp_expert_needs_the_envs_in_process():
    with pytest.raises(BadInputError, match="workers=1"):
        evaluate(ExpertAgent(), "memory-s11", episodes=2, workers=2)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"task": "memory-s99"},
        {"start": "left_room", "task": "doorkey-8x8"},
        {"episodes": 0},
        {"seed": -1},
        {"seeds": []},
        {"seeds": [1, -2]},
        {"workers": 0},
        {"batch_size": 0},
    ],
    ids=["task", "start", "episodes", "seed", "no-seeds", "bad-seed", "workers", "batch"],
)
def test_bad_input(kwargs):
    kwargs = {"task": "memory-s11", **kwargs}
    with pytest.raises(BadInputError):
        evaluate(RandomAgent(), **kwargs)


def test_reward_formula_on_a_hand_made_case():
    # MemoryS7 from the midpoint (4, 3) facing east: forward to the split (5, 3), turn, forward onto the
    # matching object's cell. 3 steps of max_steps = 5 * 7**2 = 245.
    result = evaluate(ExpertAgent(), "memory-s7", "midpoint", episodes=2)
    assert result.max_steps == 245
    assert all(r.length == 3 and r.reward == pytest.approx(1 - 0.9 * 3 / 245) for r in result.records)
    assert study_reward(3, 245, False) == 0.0
    assert study_reward(245, 245, True) == pytest.approx(0.1)


def test_wilson_interval():
    low, high = wilson_interval(5, 10)
    assert (low, high) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))
    assert wilson_interval(0, 10) == (0.0, pytest.approx(0.2775, abs=1e-4))
    assert wilson_interval(10, 10)[1] == 1.0 and wilson_interval(10, 10)[0] == pytest.approx(0.7225, abs=1e-4)


def test_eval_seeds_are_their_own_stream():
    seeds = eval_seeds(0, 500)
    assert seeds[:10] == eval_seeds(0, 10) and len(set(seeds)) == 500
    assert not set(seeds) & set(episode_seeds(0, 500))
    assert eval_seeds(1, 10) != eval_seeds(0, 10)


def test_explicit_seeds_and_json_round_trip():
    seeds = episode_seeds(7, 3)  # e.g. a dataset's own seeds
    result = evaluate(RandomAgent(), "memory-s7", seeds=seeds)
    assert [r.seed for r in result.records] == seeds and result.seed is None and result.episodes == 3
    assert EvalResult.from_dict(json.loads(json.dumps(result.to_dict()))) == result
    assert evaluate(RandomAgent(), "memory-s7", seeds=seeds) == result  # same seeds, same numbers
