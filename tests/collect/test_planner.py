"""The full-state planner against the real env: every plan replayed in a fresh ``gymnasium.make`` succeeds,
and an independent BFS over env copies (``bfs_oracle``, all 7 actions) finds no shorter solution."""

import gymnasium
import minigrid  # noqa: F401  (registers the MiniGrid ids)
import numpy as np
import pytest
from minigrid.envs import DoorKeyEnv

import collect.experts.fullstate.planner as planner_module
from collect.experts import DPExpert
from collect.experts.fullstate import FullStatePlanner
from pomdp_datasets.errors import BadInputError
from tests.collect.bfs_oracle import shortest_solution

# family -> (ids, seeds replayed, seeds checked by the oracle from the start)
FAMILIES = {
    "goal": (
        [
            "MiniGrid-Empty-5x5-v0",
            "MiniGrid-Empty-Random-6x6-v0",
            "MiniGrid-FourRooms-v0",
            "MiniGrid-DoorKey-5x5-v0",
            "MiniGrid-LavaGapS5-v0",
            "MiniGrid-LavaCrossingS9N1-v0",
            "MiniGrid-SimpleCrossingS9N2-v0",
            "MiniGrid-DistShift1-v0",
            "MiniGrid-DistShift2-v0",
            "MiniGrid-MultiRoom-N2-S4-v0",
        ],
        20,
        5,
    ),
    "memory": (["MiniGrid-MemoryS7-v0", "MiniGrid-MemoryS11-v0"], 20, 5),
    "unlock": (["MiniGrid-Unlock-v0"], 10, 5),
    "pickup": (
        ["MiniGrid-KeyCorridorS3R1-v0", "MiniGrid-UnlockPickup-v0", "MiniGrid-ObstructedMaze-1Dl-v0"],
        10,
        2,
    ),
    "fetch": (["MiniGrid-Fetch-5x5-N2-v0", "MiniGrid-Fetch-8x8-N3-v0"], 20, 10),
    "goto": (
        ["MiniGrid-GoToDoor-5x5-v0", "MiniGrid-GoToDoor-8x8-v0", "MiniGrid-GoToObject-8x8-N2-v0"],
        20,
        10,
    ),
    "putnear": (["MiniGrid-PutNear-6x6-N2-v0", "MiniGrid-PutNear-8x8-N3-v0"], 20, 5),
    "redblue": (["MiniGrid-RedBlueDoors-6x6-v0", "MiniGrid-RedBlueDoors-8x8-v0"], 10, 3),
}
CASES = [(family, env_id) for family, (ids, _, _) in FAMILIES.items() for env_id in ids]
# Too slow for the oracle from the start (minutes): checked from a detour near the end of the plan instead.
TAILS = [
    "MiniGrid-LockedRoom-v0",
    "MiniGrid-KeyCorridorS3R2-v0",
    "MiniGrid-BlockedUnlockPickup-v0",
    "MiniGrid-ObstructedMaze-1Dlhb-v0",
    "MiniGrid-ObstructedMaze-2Dlhb-v1",
]


def replay(env_id: str, seed: int, actions: list[int]) -> bool:
    """Do ``actions`` in a fresh env: does the last one, and only it, end the episode with success?"""
    env = gymnasium.make(env_id)
    env.reset(seed=seed)
    for i, action in enumerate(actions):
        _, reward, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            return i == len(actions) - 1 and terminated and reward > 0
    return False


@pytest.mark.parametrize(("family", "env_id"), CASES, ids=[env_id for _, env_id in CASES])
def test_plans_succeed_in_the_real_env_and_are_shortest(family, env_id):
    _, seeds, oracle_seeds = FAMILIES[family]
    env, planner = gymnasium.make(env_id), FullStatePlanner()
    for seed in range(seeds):
        env.reset(seed=seed)
        planner.reset(env)
        plan = planner.plan
        assert planner.value(env) == len(plan) > 0, f"seed {seed}"
        assert replay(env_id, seed, plan), f"seed {seed}"
        if seed < oracle_seeds:
            assert shortest_solution(env, max_depth=len(plan)) == len(plan), f"seed {seed}"


@pytest.mark.parametrize("env_id", TAILS)
def test_replans_after_a_detour_near_the_end_are_shortest(env_id):
    env, planner = gymnasium.make(env_id), FullStatePlanner()
    rng = np.random.default_rng(0)
    for seed in range(2):
        env.reset(seed=seed)
        planner.reset(env)
        assert replay(env_id, seed, planner.plan), f"seed {seed}"
        for _ in range(max(0, len(planner.plan) - 6)):
            env.step(planner.act(env))
        _, _, terminated, truncated, _ = env.step(int(rng.integers(0, 6)))  # any action but done
        if terminated or truncated:
            continue
        togo = planner.value(env)
        assert shortest_solution(env, max_depth=togo) == togo, f"seed {seed}"
        for _ in range(togo):
            _, reward, terminated, truncated, _ = env.step(planner.act(env))
        assert terminated and reward > 0, f"seed {seed}"


@pytest.mark.parametrize(
    ("task", "env_id"),
    [
        ("doorkey-8x8", "MiniGrid-DoorKey-8x8-v0"),
        ("memory-s11", "MiniGrid-MemoryS11-v0"),
        ("memory-s17-random", "MiniGrid-MemoryS17Random-v0"),
    ],
)
def test_the_layer_solver_and_the_planner_agree_on_lengths(task, env_id):
    env, layers, planner = gymnasium.make(env_id), DPExpert(task), FullStatePlanner()
    assert layers.family in {"doorkey", "memory"}
    for seed in range(1000):
        env.reset(seed=seed)
        layers.reset(env)
        planner.reset(env)
        assert layers.value(env) == planner.value(env), f"seed {seed}"


def test_dp_expert_serves_a_minigrid_id_through_the_planner():
    expert = DPExpert("MiniGrid-KeyCorridorS3R1-v0")
    env = gymnasium.make("MiniGrid-KeyCorridorS3R1-v0")
    env.reset(seed=3)
    expert.reset(env)
    togo = expert.value(env)
    for _ in range(togo):
        _, reward, terminated, _, _ = env.step(expert.act(env))
    assert terminated and reward > 0 and "A*" in expert.params()["method"]


class _OwnStep(DoorKeyEnv):
    def step(self, action):
        return super().step(action)


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: gymnasium.make("MiniGrid-Dynamic-Obstacles-5x5-v0"), ["DynamicObstaclesEnv", "random"]),
        (lambda: gymnasium.make("MiniGrid-Playground-v0"), ["PlaygroundEnv", "no goal"]),
        (lambda: _OwnStep(size=5), ["_OwnStep", "overrides step"]),
    ],
    ids=["dynamic-obstacles", "playground", "own-step"],
)
def test_refused_envs(make, words):
    env = make()
    env.reset(seed=0)
    with pytest.raises(BadInputError) as info:
        FullStatePlanner().reset(env)
    for word in words:
        assert word in str(info.value)


@pytest.mark.parametrize(
    "env_id", ["MiniGrid-KeyCorridorS3R1-v0", "MiniGrid-PutNear-6x6-N2-v0", "MiniGrid-GoToObject-8x8-N2-v0"]
)
def test_value_drops_by_one_per_step_after_a_random_mixture(env_id):
    """After random actions mixed with the planner's, every planner step is one step closer, to success."""
    env, planner = gymnasium.make(env_id), FullStatePlanner()
    rng = np.random.default_rng(2)
    checked = 0
    for seed in range(30):
        env.reset(seed=seed)
        planner.reset(env)
        ended = False
        for _ in range(int(rng.integers(0, 6))):
            mixed = int(rng.integers(0, 7)) if rng.random() < 0.5 else planner.act(env)
            _, _, terminated, truncated, _ = env.step(mixed)
            if terminated or truncated:
                ended = True
                break
        if ended:
            continue
        togo = planner.value(env)
        if seed < 5:
            assert shortest_solution(env, max_depth=togo) == togo, f"seed {seed}"
        for left in range(togo, 0, -1):
            assert planner.value(env) == left, f"seed {seed}"
            _, reward, terminated, truncated, _ = env.step(planner.act(env))
        assert terminated and reward > 0, f"seed {seed}"
        checked += 1
    assert checked > 10


def test_a_plan_must_fit_the_steps_left():
    """With ``max_steps`` equal to the optimum the plan still succeeds (on the last step); one fewer, none."""
    env = gymnasium.make("MiniGrid-DoorKey-5x5-v0")
    env.reset(seed=0)
    best = shortest_solution(env)
    tight, short = (gymnasium.make("MiniGrid-DoorKey-5x5-v0", max_steps=n) for n in (best, best - 1))
    planner = FullStatePlanner()
    tight.reset(seed=0)
    planner.reset(tight)
    assert planner.value(tight) == best
    for _ in range(best):
        _, reward, terminated, truncated, _ = tight.step(planner.act(tight))
    assert terminated and truncated and reward > 0
    short.reset(seed=0)
    planner.reset(short)
    assert planner.value(short) > best
    with pytest.raises(RuntimeError, match="steps left"):
        planner.act(short)


def test_past_limit_plans_a_state_the_limit_has_doomed_and_leaves_the_env_alone():
    """``act(past_limit=True)`` gives a shortest solution's action where the steps left are too few; the
    env's limit and step count stay as they were, and a plain ``act`` still refuses."""
    env = gymnasium.make("MiniGrid-DoorKey-5x5-v0")
    env.reset(seed=0)
    best = shortest_solution(env)
    short = gymnasium.make("MiniGrid-DoorKey-5x5-v0", max_steps=best - 1)
    short.reset(seed=0)
    planner = FullStatePlanner()
    planner.reset(short)
    with pytest.raises(RuntimeError, match="steps left"):
        planner.act(short)
    first = planner.act(short, past_limit=True)
    assert (short.unwrapped.max_steps, short.unwrapped.step_count) == (best - 1, 0)
    assert len(planner.plan) == best and planner.plan[0] == first
    for action in planner.plan:
        _, reward, terminated, _, _ = env.step(action)
    assert terminated and reward > 0
    with pytest.raises(RuntimeError, match="steps left"):
        planner.act(short)


@pytest.mark.parametrize(
    "env_id", ["MiniGrid-DoorKey-5x5-v0", "MiniGrid-DoorKey-8x8-v0", "MiniGrid-DoorKey-16x16-v0"]
)
def test_the_lock_bound_keeps_plans_shortest_doorkey(env_id, monkeypatch):
    """With the lock bound from the first state on, DoorKey plans are as long as the layer solver's."""
    monkeypatch.setattr(planner_module, "PLAIN_EXPANSIONS", 0)
    env, layers, planner = gymnasium.make(env_id), DPExpert("doorkey-8x8"), FullStatePlanner()
    for seed in range(200):
        env.reset(seed=seed)
        layers.reset(env)
        planner.reset(env)
        assert planner._bound is not None and layers.value(env) == planner.value(env), f"seed {seed}"


@pytest.mark.parametrize(
    ("env_id", "seeds"), [("MiniGrid-KeyCorridorS3R1-v0", 10), ("MiniGrid-UnlockPickup-v0", 3)]
)
def test_the_lock_bound_keeps_plans_shortest_pickup(env_id, seeds, monkeypatch):
    monkeypatch.setattr(planner_module, "PLAIN_EXPANSIONS", 0)
    env, planner = gymnasium.make(env_id), FullStatePlanner()
    for seed in range(seeds):
        env.reset(seed=seed)
        planner.reset(env)
        assert shortest_solution(env, max_depth=len(planner.plan)) == len(planner.plan), f"seed {seed}"
