"""The full state's layout and its varying entries, checked against real MiniGrid envs."""

import numpy as np
import pytest

from collect.envs import make_env
from collect.recorder import encode_grid
from pomdp_datasets.env_state import StateLayout, varying_entries
from pomdp_datasets.schema import env_state_size


@pytest.mark.parametrize(
    "task, side", [("memory-s11", 11), ("doorkey-8x8", 8)], ids=["memory-s11", "doorkey"]
)
def test_cell_entries_name_minigrid_cells(task, side):
    env = make_env(task, "default")
    env.reset(seed=3)
    base = env.unwrapped
    layout = StateLayout.from_size(env_state_size(base.width, base.height))
    assert layout.side == side
    flat = encode_grid(base.grid).reshape(-1)
    for x in range(side):
        for y in range(side):
            cell = base.grid.get(x, y)
            code = (1, 0, 0) if cell is None else cell.encode()  # MiniGrid's empty cell is (1, 0, 0)
            for channel, value in zip(("object", "color", "state"), code, strict=True):
                index = layout.cell_index(x, y, channel)
                assert flat[index] == value
                assert layout.name(index) == f"cell({x},{y}).{channel}"
    agent = layout.grid_entries
    names = [layout.name(agent + i) for i in range(6)]
    assert names == [
        "agent.x",
        "agent.y",
        "agent.direction",
        "carried.object",
        "carried.color",
        "carried.state",
    ]


def test_sizes_of_no_square_grid_are_named_by_position():
    layout = StateLayout.from_size(10)
    assert layout.side is None and layout.name(7) == "state[7]"
    with pytest.raises(ValueError, match="no entry for cell"):
        layout.cell_index(0, 0)
    with pytest.raises(ValueError, match="outside a full state of 10"):
        layout.name(10)


def test_varying_entries_are_the_columns_that_change_with_their_values():
    states = np.zeros((5, 4), dtype=np.uint8)
    states[:, 1] = [3, 3, 7, 3, 200]
    states[:, 3] = [0, 1, 0, 1, 0]
    states[:, 2] = 9  # constant, however large
    assert varying_entries(states) == [(1, [3, 7, 200]), (3, [0, 1])]
    assert varying_entries(states[:1]) == []
    with pytest.raises(ValueError, match="non-empty \\(N, S\\) uint8"):
        varying_entries(states.astype(np.int64))
