"""MiniGrid's Memory env with the study's starts: ``default``, ``left_room``, ``aisle``, ``midpoint``."""

from collections.abc import Callable

import numpy as np
from minigrid.envs import MemoryEnv

from pomdp_datasets.errors import bad_choice

Pose = tuple[int, int, int]  # (x, y, direction); direction 0=east, 1=south, 2=west, 3=north
EAST = 0

# Start-room poses from which the cue is in view, per (width, height, view size): the geometry is the same
# on every reset, and probing 36 poses with ``in_view`` would double the reset cost.
_LEFT_ROOM_POSES: dict[tuple[int, int, int], tuple[Pose, ...]] = {}


def _hallway(env: MemoryEnv) -> tuple[int, int, int]:
    """Return ``(first_x, last_x, y)`` of the hallway: the corridor cells with a wall north and south.

    The first is the gap in the start room's east wall (x=4), the last is the gap in the split's wall
    (``hallway_end``), which sits one left of the choice objects.
    """
    hallway_end = env.success_pos[0] - 1
    return 4, hallway_end, env.height // 2


def _cue(env: MemoryEnv) -> tuple[int, int]:
    return 1, env.height // 2 - 1


def _left_room_poses(env: MemoryEnv) -> tuple[Pose, ...]:
    key = (env.width, env.height, env.agent_view_size)
    poses = _LEFT_ROOM_POSES.get(key)
    if poses is None:
        cue = _cue(env)
        mid = env.height // 2
        found = []
        for x in range(1, 4):
            for y in range(mid - 1, mid + 2):
                if (x, y) == cue:
                    continue
                for direction in range(4):
                    env.agent_pos, env.agent_dir = np.array((x, y)), direction
                    if env.in_view(*cue):
                        found.append((x, y, direction))
        if not found:
            raise ValueError(f"no start-room pose sees the cue with agent_view_size={env.agent_view_size}")
        poses = _LEFT_ROOM_POSES[key] = tuple(found)
    return poses


def _place_default(env: MemoryEnv) -> Pose:
    return int(env.agent_pos[0]), int(env.agent_pos[1]), int(env.agent_dir)


def _place_left_room(env: MemoryEnv) -> Pose:
    poses = _left_room_poses(env)
    return poses[env._rand_int(0, len(poses))]


def _place_aisle(env: MemoryEnv) -> Pose:
    first, last, y = _hallway(env)
    return int(env._rand_int(first, last + 1)), y, EAST


def _place_midpoint(env: MemoryEnv) -> Pose:
    first, last, y = _hallway(env)
    return (first + last) // 2, y, EAST


PLACERS: dict[str, Callable[[MemoryEnv], Pose]] = {
    "default": _place_default,
    "left_room": _place_left_room,
    "aisle": _place_aisle,
    "midpoint": _place_midpoint,
}
MEMORY_STARTS: tuple[str, ...] = tuple(PLACERS)


class MemoryStartEnv(MemoryEnv):
    """
    ## Description

    MiniGrid's Memory env (`minigrid.envs.MemoryEnv`) with a choice of where the agent starts. The layout
    (hallway length, cue object, order of the two choice objects) is drawn exactly as in MiniGrid, so the
    same seed gives the same layout for every start; the start is then placed with the env's own
    `np_random`, so the same seed also gives the same start. Let `c = height // 2` (the corridor row),
    the cue be at `(1, c - 1)` and the hallway be the corridor cells `x = 4 .. hallway_end` on row `c`
    (those with a wall directly north and south; `hallway_end = width - 3` unless `random_length`).

    | Start       | Agent pose                                                                            |
    |-------------|---------------------------------------------------------------------------------------|
    | `default`   | MiniGrid's own: `x` uniform in `1 .. hallway_end`, row `c`, facing east                |
    | `left_room` | uniform over the start-room poses (`x` in 1..3, `y` in `c-1 .. c+1`, any direction)    |
    |             | from which the cue is inside the 7x7 view (20 poses for the default view size)         |
    | `aisle`     | `x` uniform in the hallway `4 .. hallway_end`, row `c`, facing east: the cue is behind |
    | `midpoint`  | `x = (4 + hallway_end) // 2` (the middle hallway cell, west one if two), facing east   |

    ## Action Space

    | Num | Name    | Action                                   |
    |-----|---------|------------------------------------------|
    | 0   | left    | Turn left                                |
    | 1   | right   | Turn right                               |
    | 2   | forward | Move forward                             |
    | 3   | pickup  | Treated as toggle by MemoryEnv (no-op)   |
    | 4   | drop    | Unused                                   |
    | 5   | toggle  | Unused (keys and balls do not toggle)    |
    | 6   | done    | Unused                                   |

    ## Rewards

    `1 - 0.9 * (step_count / max_steps)` for stepping next to the matching object, `0` otherwise.

    ## Termination

    The episode ends when the agent steps onto the cell next to either choice object (matching: success,
    other: failure), or is truncated after `max_steps = 5 * size**2` steps.

    ## Registered Configurations

    One id per registered MiniGrid Memory env and non-default start, made by `collect.envs.registry`:
    `PomdpIL/MiniGrid-MemoryS{7,9,11,13}-{left_room,aisle,midpoint}-v0` and
    `PomdpIL/MiniGrid-MemoryS{13,17}Random-{left_room,aisle,midpoint}-v0`. The `default` start is
    MiniGrid's own id (e.g. `MiniGrid-MemoryS11-v0`).
    """

    def __init__(
        self,
        size: int = 8,
        random_length: bool = False,
        start: str = "default",
        max_steps: int | None = None,
        **kwargs,
    ):
        if start not in PLACERS:
            raise bad_choice("start", start, MEMORY_STARTS)
        self.start = start
        super().__init__(size=size, random_length=random_length, max_steps=max_steps, **kwargs)

    def _gen_grid(self, width: int, height: int) -> None:
        super()._gen_grid(width, height)
        x, y, direction = PLACERS[self.start](self)
        self.agent_pos = np.array((x, y))
        self.agent_dir = direction
