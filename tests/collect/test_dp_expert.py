"""The DP expert is optimal (against an independent BFS over real env copies), succeeds, and recovers."""

import json

import numpy as np
import pytest

from collect.envs import get_task, make_env, task_names
from collect.experts import DPExpert, Expert, expert_names, make_expert
from pomdp_datasets.errors import BadInputError
from tests.collect.bfs_oracle import ALL_ACTIONS, NO_DROP, shortest_solution, state_key

SEEDS = range(200)
# The layer solver's families at the sizes its datasets use; every other task is the planner's (test_planner).
LAYER_TASKS = [t for t in task_names() if get_task(t).family == "memory"] + ["doorkey-8x8"]
CASES = [(task, start) for task in LAYER_TASKS for start in get_task(task).starts]
IDS = [f"{task}-{start}" for task, start in CASES]
USED = {"memory": {0, 1, 2}, "doorkey": {0, 1, 2, 3, 5}}  # never done, drop, or Memory's no-op pickup/toggle

# Many seeds share an initial state (a Memory layout has few variants); the optimum is a function of it.
_OPTIMA: dict[tuple, int | None] = {}


def optimum(env, actions: tuple[int, ...]) -> int | None:
    """The BFS optimum from the env's current state (cached by the full state)."""
    key = (env.unwrapped.spec.id, actions, state_key(env))
    if key not in _OPTIMA:
        _OPTIMA[key] = shortest_solution(env, actions)
    return _OPTIMA[key]


def oracle_actions(task: str) -> tuple[int, ...]:
    # Drop is left out for DoorKey to keep the search small; test_drop_never_helps checks it costs nothing.
    return NO_DROP if get_task(task).family == "doorkey" else ALL_ACTIONS


def finish(env, expert, family: str) -> tuple[int, bool]:
    """Run the expert to the end of the episode; return (steps, success)."""
    steps = 0
    while True:
        action = expert.act(env)
        assert action in USED[family]
        _, reward, terminated, truncated, _ = env.step(action)
        steps += 1
        if terminated or truncated:
            return steps, terminated and reward > 0


@pytest.mark.parametrize(("task", "start"), CASES, ids=IDS)
def test_dp_is_optimal_and_succeeds_on_every_seed(task, start):
    env, expert = make_env(task, start), make_expert("dp", task)
    family = get_task(task).family
    for seed in SEEDS:
        env.reset(seed=seed)
        expert.reset(env)
        best = optimum(env, oracle_actions(task))
        assert expert.value(env) == best, f"seed {seed}"
        assert finish(env, expert, family) == (best, True), f"seed {seed}"


def test_drop_never_helps_doorkey():
    env, expert = make_env("doorkey-8x8"), make_expert("dp", "doorkey-8x8")
    for seed in range(6):
        env.reset(seed=seed)
        expert.reset(env)
        assert shortest_solution(env, ALL_ACTIONS) == expert.value(env) == optimum(env, NO_DROP)


@pytest.mark.parametrize(
    ("task", "start"),
    [
        ("doorkey-8x8", "default"),
        ("memory-s11", "default"),
        ("memory-s11", "left_room"),
        ("memory-s7", "aisle"),
    ],
    ids=["doorkey-8x8", "memory-s11-default", "memory-s11-left_room", "memory-s7-aisle"],
)
def test_dp_recovers_optimally_after_an_off_plan_action(task, start):
    env, expert = make_env(task, start), make_expert("dp", task)
    family = get_task(task).family
    rng = np.random.default_rng(0)
    for seed in range(100):
        env.reset(seed=seed)
        expert.reset(env)
        # Follow the plan for a while, then take one random action (drop included: the key moves).
        for _ in range(int(rng.integers(0, expert.value(env)))):
            env.step(expert.act(env))
        _, _, terminated, truncated, _ = env.step(int(rng.integers(0, 7)))
        if terminated or truncated:
            continue
        best = shortest_solution(env, oracle_actions(task))
        assert expert.value(env) == best, f"seed {seed}"
        assert finish(env, expert, family) == (best, True), f"seed {seed}"


@pytest.mark.parametrize("task", ["doorkey-8x8", "memory-s11"])
def test_dp_value_drops_by_one_per_step_after_a_random_mixture(task):
    """After a mixture of random (any of the 7) and expert actions, every expert step is one step closer."""
    env, expert = make_env(task, "default"), make_expert("dp", task)
    rng = np.random.default_rng(1)
    drops = 0
    for seed in SEEDS:
        env.reset(seed=seed)
        expert.reset(env)
        ended = False
        for _ in range(int(rng.integers(0, 12))):
            mixed = int(rng.integers(0, 7)) if rng.random() < 0.5 else expert.act(env)
            drops += mixed == 4 and env.unwrapped.carrying is not None
            _, _, terminated, truncated, _ = env.step(mixed)
            if terminated or truncated:
                ended = True
                break
        if ended:
            continue
        togo = expert.value(env)
        steps, success = finish(env, expert, get_task(task).family)
        assert success and steps == togo, f"seed {seed}"
    assert task != "doorkey-8x8" or drops > 0


def test_act_accepts_the_unwrapped_env_and_replans_after_an_unseen_reset():
    env, expert = make_env("doorkey-8x8"), make_expert("dp", "doorkey-8x8")
    env.reset(seed=1)
    expert.reset(env.unwrapped)
    env.reset(seed=2)  # no expert.reset: act sees a new grid and plans for it
    assert expert.value(env.unwrapped) == shortest_solution(env, NO_DROP)
    assert finish(env.unwrapped, expert, "doorkey")[1]


def test_expert_registry_and_params():
    assert "dp" in expert_names()
    expert = make_expert("dp", "memory-s11")
    assert isinstance(expert, DPExpert) and isinstance(expert, Expert) and expert.name == "dp"
    assert json.loads(json.dumps(expert.params()))["task"] == "memory-s11"


@pytest.mark.parametrize(
    ("call", "names"),
    [
        (lambda: make_expert("oracle", "memory-s11"), ["'oracle'", "dp"]),
        (lambda: make_expert("dp", "memory-s5"), ["'memory-s5'", "nearest valid: memory-s"]),
        (lambda: make_expert("dp", "memory-s11", depth=3), ["'depth'"]),
    ],
    ids=["expert", "task", "param"],
)
def test_bad_input(call, names):
    with pytest.raises(BadInputError) as info:
        call()
    for name in names:
        assert name in str(info.value)


def test_reset_rejects_another_family():
    expert = make_expert("dp", "doorkey-8x8")
    env = make_env("memory-s7")
    env.reset(seed=0)
    with pytest.raises(BadInputError, match="MemoryEnv"):
        expert.reset(env)
