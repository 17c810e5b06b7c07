"""The full state of MiniGrid's own envs: any grid size, and what the grid encoding hides (a box's
contents, the mission's target), recorded, written, read back and decoded to the env's true state."""

import hashlib
import json

import gymnasium
import numpy as np
import pytest
from minigrid.core.constants import COLOR_TO_IDX, OBJECT_TO_IDX
from minigrid.core.world_object import Box

from collect.envs import make_env
from collect.envs.layouts import initial_state
from collect.full_state import state_layout
from collect.recorder import EpisodeRecorder
from pomdp_cli import main as pomdp_main
from pomdp_datasets import schema
from pomdp_datasets.env_state import StateLayout
from pomdp_datasets.layouts import layout_id
from pomdp_datasets.loader import read_feature
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_writer import INFO_PATH
from tests.fixtures.minigrid_ids import (
    DROP,
    FORWARD,
    PICKUP,
    TOGGLE,
    actions_to_face,
    layout_of,
    make,
    random_batch,
    write,
)
from tests.fixtures.publish import publish_episodes

# Non-square grids, boxes with keys in them, missions whose target the env keeps, objects that move.
ENV_IDS = (
    "MiniGrid-KeyCorridorS3R1-v0",
    "MiniGrid-ObstructedMaze-1Dlh-v0",
    "MiniGrid-ObstructedMaze-2Dlh-v0",
    "MiniGrid-Fetch-5x5-N2-v0",
    "MiniGrid-GoToDoor-5x5-v0",
    "MiniGrid-GoToObject-6x6-N2-v0",
    "MiniGrid-PutNear-6x6-N2-v0",
    "MiniGrid-BlockedUnlockPickup-v0",
    "MiniGrid-LockedRoom-v0",
    "MiniGrid-RedBlueDoors-6x6-v0",
    "MiniGrid-Dynamic-Obstacles-5x5-v0",
)


def mission_facts(mission: str) -> dict[str, int]:
    """What the mission's words name: its last two are the target's color and type; PutNear's third and
    fourth the object to move."""
    words = mission.split()
    facts = {"target.color": COLOR_TO_IDX[words[-2]], "target.object": OBJECT_TO_IDX[words[-1]]}
    if mission.startswith("put the"):
        facts |= {"move.color": COLOR_TO_IDX[words[2]], "move.object": OBJECT_TO_IDX[words[3]]}
    return facts


def check_decodes(base, state: np.ndarray, layout: StateLayout, mission: str, first: bool) -> None:
    """Every entry of ``state`` read back by its name is what ``base`` holds now."""
    np.testing.assert_array_equal(layout.grid(state), base.grid.encode())  # MiniGrid's own encoding
    agent = state[layout.grid_entries : layout.hidden_start]
    carried = base.carrying.encode() if base.carrying is not None else (0, 0, 0)
    assert agent.tolist() == [*base.agent_pos, base.agent_dir, *carried]
    entry = {name: int(state[layout.index(name)]) for name in layout.hidden}
    facts = mission_facts(mission) if "target.color" in entry else {}  # envs that keep no target
    for name, value in facts.items():
        assert entry.get(name, value) == value, name
    for role in ("move", "target"):
        if first and f"{role}.x" in entry:  # where it stood at reset: the object the mission names
            cell = base.grid.get(entry[f"{role}.x"], entry[f"{role}.y"])
            assert cell.encode()[1] == entry[f"{role}.color"]
            assert cell.encode()[0] == entry.get(f"{role}.object", OBJECT_TO_IDX["door"])
    check_boxes(base, entry)


def check_boxes(base, entry: dict[str, int]) -> None:
    """The box slots name exactly the env's boxes that hold something, where they are, what they hold."""
    filled = [
        (x, y, box.contains.encode())
        for x in range(base.width)
        for y in range(base.height)
        if isinstance(box := base.grid.get(x, y), Box) and box.contains is not None
    ]
    if isinstance(base.carrying, Box) and base.carrying.contains is not None:
        filled.append((0, 0, base.carrying.contains.encode()))  # a carried box sits at (0, 0)
    slots = sum(name.endswith(".x") and name.startswith("box[") for name in entry)
    decoded = []
    for k in range(slots):
        values = [entry[f"box[{k}].{part}"] for part in ("x", "y", "object", "color", "state")]
        if any(values):  # all 0: opened
            decoded.append((values[0], values[1], tuple(values[2:])))
    assert sorted(decoded) == sorted(filled)


def replay_and_check(env_id: str, batch, layout: StateLayout, states: np.ndarray) -> int:
    """Replay ``batch``'s actions in a fresh env and check every stored frame against it; frames checked."""
    env = make(env_id)
    row = 0
    for episode in batch.episodes():
        obs, _ = env.reset(seed=int(episode.seed))
        for t, action in enumerate(episode.action):
            check_decodes(env.unwrapped, states[row], layout, obs["mission"], first=t == 0)
            if t == 0:  # the layout id the writer records is the one seeds are drawn by
                assert layout_id(states[row]) == layout_id(initial_state(env.unwrapped))
            obs, *_ = env.step(int(action))
            row += 1
    return row


@pytest.mark.parametrize("env_id", ENV_IDS, ids=lambda i: i.removeprefix("MiniGrid-").removesuffix("-v0"))
def test_every_written_frame_decodes_to_the_envs_true_state(env_id, tmp_path):
    env = make(env_id)
    env.reset(seed=0)
    layout = layout_of(env_id)
    batch = random_batch(env_id, seeds=range(3))
    folder = write(tmp_path / "ds", batch, env_id)
    feature = json.loads((folder / INFO_PATH).read_text())["features"][schema.ENV_STATE]
    recorded = StateLayout.from_feature(feature)
    assert recorded == layout and (recorded.width, recorded.height) == (
        env.unwrapped.width,
        env.unwrapped.height,
    )
    states = read_feature(folder, schema.ENV_STATE).astype(np.uint8)
    np.testing.assert_array_equal(states, batch.env_state)
    assert replay_and_check(env_id, batch, recorded, states) == len(states)


def minigrid_ids() -> list[str]:
    """Every MiniGrid id the toolkit serves, and the stochastic ones, whose grid changes every step; not
    the WFC ids, which cannot build here (``pomdp tasks --refused``)."""
    return sorted(i for i in gymnasium.registry if i.startswith("MiniGrid-") and "WFC" not in i)


@pytest.mark.parametrize("env_id", minigrid_ids(), ids=lambda i: i.removeprefix("MiniGrid-"))
def test_every_minigrid_id_records_frames_that_decode_to_its_state(env_id):
    layout = layout_of(env_id)
    batch = random_batch(env_id, seeds=range(1, 6), steps=25)  # every seed's boxes fit the slots
    assert batch.env_state.shape[1] == layout.size
    assert replay_and_check(env_id, batch, layout, batch.env_state) == len(batch.env_state)


def box_script(recorder) -> None:
    """Carry the key's box, walk with it, put it back, open it and take the key (ObstructedMaze-1Dlh)."""
    base = recorder.unwrapped
    (box_cell,) = [
        (x, y) for x in range(base.width) for y in range(base.height) if isinstance(base.grid.get(x, y), Box)
    ]
    for action in [*actions_to_face(base, box_cell), PICKUP]:
        recorder.step(action)
    back = 1 if base.grid.get(*base.front_pos) is None else 0
    for action in [0, 0, FORWARD, 0, 0, FORWARD][: 6 * back] + [DROP, TOGGLE, PICKUP]:
        recorder.step(action)


def test_a_box_carried_dropped_and_opened_keeps_its_contents_in_the_state(tmp_path):
    env_id = "MiniGrid-ObstructedMaze-1Dlh-v0"
    recorder = EpisodeRecorder(make(env_id))
    for seed in range(3):
        recorder.reset(seed=seed)
        box_script(recorder)
    batch = recorder.pop_batch()
    layout = layout_of(env_id)
    carried, opened = layout.index("carried.object"), layout.index("box[0].object")
    assert (batch.env_state[:, carried] == OBJECT_TO_IDX["box"]).any()  # the script carried it
    assert (batch.env_state[:, opened] == 0).any() and (
        batch.env_state[:, opened] == OBJECT_TO_IDX["key"]
    ).any()
    folder = write(tmp_path / "ds", batch, env_id)
    states = read_feature(folder, schema.ENV_STATE).astype(np.uint8)
    assert replay_and_check(env_id, batch, layout, states) == len(states)


def test_layouts_tell_apart_episodes_that_differ_only_in_the_mission_target():
    env = make("MiniGrid-GoToDoor-5x5-v0")  # four doors in fixed cells: grids repeat, targets differ
    by_grid: dict[bytes, set[str]] = {}
    targets: dict[bytes, set[int]] = {}
    layout = None
    for seed in range(400):
        env.reset(seed=seed)
        state = initial_state(env.unwrapped)
        layout = layout or state_layout(env.unwrapped)
        seen = state[: layout.hidden_start].tobytes()
        by_grid.setdefault(seen, set()).add(layout_id(state))
        targets.setdefault(seen, set()).add(
            int(state[layout.index("target.x")]) * 10 + state[layout.index("target.y")]
        )
    shared = [grid for grid, ids in targets.items() if len(ids) > 1]
    assert shared, "no two resets share a grid and differ in their target door: nothing is tested"
    for grid in shared:
        assert len(by_grid[grid]) == len(targets[grid])


@pytest.mark.parametrize("task", ["memory-s11", "doorkey-8x8"])
def test_tasks_that_hide_nothing_keep_their_old_state_features_and_layouts(task):
    """Memory and DoorKey: the old full state (grid encoding, pose, carried object) and nothing after it,
    the old feature (``names: null``, so meta/info.json is unchanged) and the old layout ids."""
    env = make_env(task)
    base = env.unwrapped
    recorder = EpisodeRecorder(env)
    rng = np.random.default_rng(1)
    old_states = []
    for seed in range(3):
        recorder.reset(seed=seed)
        old_initial = old_state(base)
        assert layout_id(initial_state(base)) == hashlib.sha256(old_initial.tobytes()).hexdigest()[:16]
        for _ in range(30):
            old_states.append(old_state(base))
            _, _, terminated, truncated, _ = recorder.step(int(rng.integers(0, 6)))
            if terminated or truncated:
                break
    np.testing.assert_array_equal(recorder.pop_batch().env_state, np.stack(old_states))
    features = schema.episode_features(base.width, base.height)
    assert features[schema.ENV_STATE] == {
        "dtype": "uint8",
        "shape": [base.width * base.height * 3 + 6],
        "names": None,
    }
    layout = state_layout(base)
    assert not layout.hidden and layout.feature_names() is None


def old_state(base) -> np.ndarray:
    """The full state as main wrote it before hidden entries: MiniGrid's grid.encode(), pose, carried."""
    carried = base.carrying.encode() if base.carrying is not None else (0, 0, 0)
    agent = [*base.agent_pos, base.agent_dir, *carried]
    return np.concatenate([base.grid.encode().reshape(-1), agent]).astype(np.uint8)


def test_a_layout_reads_back_from_its_names_and_refuses_names_that_are_not_one():
    layout = StateLayout.for_grid(7, 3, ("target.object", "target.color"))
    assert StateLayout.from_names(layout.names()) == layout
    assert (
        layout.cell_index(6, 2, "state") == layout.grid_entries - 1 and layout.name(62) == "cell(6,2).state"
    )
    assert layout.index("target.color") == layout.size - 1 == 7 * 3 * 3 + 7
    assert StateLayout.from_feature({"shape": [369], "names": None}).side == 11  # datasets before layouts
    with pytest.raises(ValueError, match="not a full state's layout"):
        StateLayout.from_names(layout.names()[:-3] + ["x", "y", "z"])
    with pytest.raises(ValueError, match="do not fit its shape"):
        StateLayout.from_feature({"shape": [72], "names": layout.names()})


def test_datasets_show_names_the_recorded_layout(tmp_path, capsys):
    store = LocalStore(tmp_path / "store")
    env_id = "MiniGrid-KeyCorridorS3R1-v0"
    layout = layout_of(env_id)
    features = schema.episode_features(layout.width, layout.height, layout.hidden)
    episodes = random_batch(env_id, seeds=range(2), steps=5).episodes()
    ref = publish_episodes(store, episodes, "corridor", features=features, env=env_id, env_id=env_id).ref
    assert pomdp_main(["datasets", "show", ref, "--store", str(store.root)]) == 0
    line = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("full state"))
    assert line.split(None, 2)[2] == "7 x 3 grid, agent, 2 hidden (target.object, target.color): 71 entries"
