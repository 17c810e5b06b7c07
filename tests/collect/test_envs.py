"""The task table, the starts (checked on the real observation) and make_env's errors."""

import re

import gymnasium
import numpy as np
import pytest
from minigrid.minigrid_env import MiniGridEnv

from collect.envs import (
    REFUSED,
    TASKS,
    MemoryStartEnv,
    canonical_task,
    check_start,
    get_task,
    is_task,
    make_env,
    task_names,
)
from collect.envs.minigrid_ids import short_name
from pomdp_datasets.errors import BadInputError

SEEDS = range(200)
# Every task and start; a BabyAI level (default start only: MiniGrid's env itself) gets fewer seeds below.
CASES = [(task, start) for task in task_names() for start in get_task(task).starts]
IDS = [f"{task}-{start}" for task, start in CASES]


def _seeds(task: str, count: int) -> range:
    return range(count if get_task(task).suite == "minigrid" else 2)


MEMORY = [t for t in task_names() if get_task(t).family == "memory"]


def _cue(u) -> tuple[int, int]:
    return 1, u.height // 2 - 1


def _hallway_end(u) -> int:
    """The x of the split's wall, read from the grid: one left of the choice objects."""
    row = u.height // 2 - 2
    xs = [x for x in range(2, u.width) if (c := u.grid.get(x, row)) is not None and c.type in ("key", "ball")]
    assert len(xs) == 1
    return xs[0] - 1


def _pose(u) -> tuple[int, int, int]:
    return int(u.agent_pos[0]), int(u.agent_pos[1]), int(u.agent_dir)


def _cue_seen(obs, u) -> bool:
    """Does the observation show the cue object in the cue's cell (not just a look-alike elsewhere)?"""
    rel = u.relative_coords(*_cue(u))
    return rel is not None and tuple(obs["image"][rel[0], rel[1]]) == u.grid.get(*_cue(u)).encode()


def test_table_names_every_registered_memory_env():
    memory_ids = sorted(
        s.id
        for s in gymnasium.registry.values()
        if s.entry_point == "minigrid.envs:MemoryEnv" and s.id.startswith("MiniGrid-Memory")
    )
    assert sorted(get_task(t).env_id for t in MEMORY) == memory_ids
    assert MEMORY == [
        "memory-s7",
        "memory-s9",
        "memory-s11",
        "memory-s13",
        "memory-s13-random",
        "memory-s17-random",
    ]
    assert TASKS["doorkey-8x8"].starts == ("default",)
    assert TASKS["doorkey-8x8"].env_id == "MiniGrid-DoorKey-8x8-v0"
    for task in MEMORY:
        assert get_task(task).starts == ("default", "left_room", "aisle", "midpoint")
    assert get_task("memory-s11").gym_id("left_room") == "PomdpIL/MiniGrid-MemoryS11-left_room-v0"


def test_every_minigrid_id_is_a_task_named_by_the_rule_or_refused_with_a_reason():
    ids = {s.id for s in gymnasium.registry.values() if s.id.startswith("MiniGrid-")}
    served = {spec.env_id for spec in TASKS.values() if spec.suite == "minigrid"}
    assert served | set(REFUSED) == ids and not served & set(REFUSED)
    assert len(served) >= 40 and len(ids) == 82
    assert all(name == short_name(spec.env_id) for name, spec in TASKS.items())
    assert len({short_name(i) for i in ids}) == len(ids)  # the rule never names two ids alike
    assert short_name("MiniGrid-KeyCorridorS3R1-v0") == "keycorridor-s3-r1"
    assert short_name("MiniGrid-MemoryS17Random-v0") == "memory-s17-random"
    assert short_name("MiniGrid-ObstructedMaze-2Dlhb-v1") == "obstructedmaze-2dlhb-v1"
    assert all(
        "Dynamic-Obstacles" in i or "Playground" in i or "WFC" in i for i in REFUSED if "Obstructed" not in i
    )
    superseded = {i for i in REFUSED if "Obstructed" in i}
    assert superseded == {f"MiniGrid-ObstructedMaze-{v}-v0" for v in ("1Q", "2Q", "2Dlhb", "Full")}
    assert all(i.replace("-v0", "-v1") in served and "Minigrid#334" in REFUSED[i] for i in superseded)
    for spec in TASKS.values():
        assert spec.starts == (
            ("default", "left_room", "aisle", "midpoint") if spec.family == "memory" else ("default",)
        )


@pytest.mark.parametrize(
    "name", ["MiniGrid-KeyCorridorS3R1-v0", "keycorridor-s3-r1", "minigrid-keycorridors3r1-v0"]
)
def test_a_task_is_found_by_our_name_or_minigrids_id_in_any_case(name):
    assert get_task(name).name == canonical_task(name) == "keycorridor-s3-r1"
    assert is_task(name) and make_env(name).unwrapped.spec.id == "MiniGrid-KeyCorridorS3R1-v0"


def test_a_refused_id_says_why_and_an_unknown_one_names_the_nearest_in_one_line():
    with pytest.raises(BadInputError) as refused:
        get_task("MiniGrid-Dynamic-Obstacles-5x5-v0")
    assert re.match(r"env 'MiniGrid-Dynamic-Obstacles-5x5-v0' is not served: stochastic", str(refused.value))
    assert "\n" not in str(refused.value) and "; nearest valid: MiniGrid-" in str(refused.value)
    with pytest.raises(BadInputError, match="not served: it has no goal"):
        get_task("playground")
    with pytest.raises(BadInputError) as err:
        get_task("MiniGrid-KeyCoridorS3R1-v0")
    assert "\n" not in str(err.value) and "nearest valid: MiniGrid-KeyCorridorS3R1-v0" in str(err.value)
    assert not is_task("keycoridor") and not is_task(None)


@pytest.mark.parametrize(("task", "start"), CASES, ids=IDS)
def test_obs_format_and_gymnasium_make(task, start):
    env = make_env(task, start)
    obs, _ = env.reset(seed=3)
    assert isinstance(env.unwrapped, MiniGridEnv)
    assert obs["image"].shape == (7, 7, 3) and obs["image"].dtype == np.uint8
    assert obs["direction"] == env.unwrapped.agent_dir and isinstance(obs["mission"], str)
    twin = gymnasium.make(get_task(task).gym_id(start))
    assert np.array_equal(twin.reset(seed=3)[0]["image"], obs["image"])


@pytest.mark.parametrize(("task", "start"), CASES, ids=IDS)
def test_same_seed_same_layout_and_start(task, start):
    a, b, default = make_env(task, start), make_env(task, start), make_env(task)
    for seed in _seeds(task, 50):
        obs_a, _ = a.reset(seed=seed)
        obs_b, _ = b.reset(seed=seed)
        default.reset(seed=seed)
        assert np.array_equal(obs_a["image"], obs_b["image"])
        assert _pose(a.unwrapped) == _pose(b.unwrapped)
        # The grid encoding leaves the agent out: the layout is the default start's for every start.
        assert np.array_equal(a.unwrapped.grid.encode(), default.unwrapped.grid.encode())


def _check_default(task, env, reference, seed, rng):
    obs, _ = env.reset(seed=seed)
    ref_obs, _ = reference.reset(seed=seed)
    assert _pose(env.unwrapped) == _pose(reference.unwrapped)
    for _ in range(8):
        assert np.array_equal(obs["image"], ref_obs["image"])
        assert obs["direction"] == ref_obs["direction"] and obs["mission"] == ref_obs["mission"]
        action = int(rng.integers(0, 7))
        obs, reward, term, trunc, _ = env.step(action)
        ref_obs, ref_reward, ref_term, ref_trunc, _ = reference.step(action)
        assert (reward, term, trunc) == (ref_reward, ref_term, ref_trunc)
        if term or trunc:
            break


def _check_left_room(task, env, reference, seed, rng):
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    x, y, _ = _pose(u)
    assert 1 <= x <= 3 and abs(y - u.height // 2) <= 1
    assert u.in_view(*_cue(u)) and _cue_seen(obs, u)


def _check_aisle(task, env, reference, seed, rng):
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    x, y, direction = _pose(u)
    assert y == u.height // 2 and 4 <= x <= _hallway_end(u) and direction == 0
    assert u.grid.get(x, y - 1).type == "wall" and u.grid.get(x, y + 1).type == "wall"
    assert not u.in_view(*_cue(u)) and not _cue_seen(obs, u)


def _check_midpoint(task, env, reference, seed, rng):
    env.reset(seed=seed)
    u = env.unwrapped
    assert _pose(u) == ((4 + _hallway_end(u)) // 2, u.height // 2, 0)


CHECKS = {
    "default": _check_default,
    "left_room": _check_left_room,
    "aisle": _check_aisle,
    "midpoint": _check_midpoint,
}


@pytest.mark.parametrize(("task", "start"), CASES, ids=IDS)
def test_start(task, start):
    env, reference = make_env(task, start), gymnasium.make(get_task(task).env_id)
    rng = np.random.default_rng(0)
    # Memory's starts are ours and get every seed; any other task's default is MiniGrid's env itself.
    for seed in SEEDS if get_task(task).family == "memory" else _seeds(task, 20):
        CHECKS[start](task, env, reference, seed, rng)


@pytest.mark.parametrize("task", MEMORY)
def test_left_room_samples_all_twenty_poses_that_see_the_cue(task):
    env = make_env(task, "left_room")
    seen = set()
    for seed in SEEDS:
        env.reset(seed=seed)
        seen.add(_pose(env.unwrapped))
    assert len(seen) == 20
    # Every pose of the start room not in that set has the cue out of view.
    u = env.unwrapped
    mid = u.height // 2
    for x in range(1, 4):
        for y in range(mid - 1, mid + 2):
            for d in range(4):
                if (x, y) != _cue(u) and (x, y, d) not in seen:
                    u.agent_pos, u.agent_dir = np.array((x, y)), d
                    assert not u.in_view(*_cue(u)) and not _cue_seen(u.gen_obs(), u)


def test_vector_env_of_a_variant():
    envs = gymnasium.make_vec("PomdpIL/MiniGrid-MemoryS7-aisle-v0", num_envs=2, vectorization_mode="sync")
    obs, _ = envs.reset(seed=0)
    assert obs["image"].shape == (2, 7, 7, 3)
    envs.close()


def test_module_prefixed_id_imports_the_registry():
    env = gymnasium.make("collect.envs:PomdpIL/MiniGrid-MemoryS11-midpoint-v0")
    assert isinstance(env.unwrapped, MemoryStartEnv) and env.unwrapped.start == "midpoint"


@pytest.mark.parametrize(
    ("call", "names"),
    [
        (lambda: make_env("memory-s12"), ["'memory-s12'", "nearest valid", "memory-s11", "memory-s13"]),
        (lambda: get_task("nope"), ["'nope'", "nearest valid", "pomdp tasks lists them"]),
        (lambda: make_env("memory-s11", "nowhere"), ["'nowhere'", "left_room", "midpoint"]),
        (lambda: check_start("memory-s7", "corner"), ["'corner'", "aisle"]),
        (lambda: make_env("doorkey-8x8", "aisle"), ["'aisle'", "'doorkey-8x8'", "does not have", "default"]),
        (lambda: check_start("doorkey-8x8", "left_room"), ["'left_room'", "'doorkey-8x8'", "default"]),
        (lambda: MemoryStartEnv(size=11, start="top"), ["'top'", "left_room"]),
    ],
    ids=[
        "make-env",
        "get-task",
        "start",
        "check-start",
        "start-task-lacks",
        "check-start-task-lacks",
        "class",
    ],
)
def test_bad_input_names_value_and_choices(call, names):
    with pytest.raises(BadInputError) as info:
        call()
    for name in names:
        assert name in str(info.value)
