"""The full state of any MiniGrid env: the grid's encoding, the agent, and what the encoding hides.

``grid.encode()`` shows every cell's (object, color, state), but an env can keep more that decides the
episode (:mod:`pomdp_datasets.env_state` describes the whole vector). The *hidden* entries appended after
the agent's, per env class (``x``, ``y`` are cells; ``object``, ``color``, ``state`` MiniGrid's indices):

- boxes that hold something (ObstructedMaze's keys): per box, counted column by column at reset,
  ``box[k].x``, ``box[k].y``, ``box[k].object``, ``box[k].color``, ``box[k].state``: where it is and what
  it holds; x = y = 0 while it is carried (cell (0, 0) is the outer wall's, never a box's) and all five 0
  once it was opened (the grid then shows what it held) or where the reset made fewer boxes. As many
  slots as the task's reset can make boxes with contents (:func:`box_slot_count`: fixed per task; a reset that
  makes more is refused).
- the mission's target where the env keeps one: ``target.object``, ``target.color`` (Fetch,
  KeyCorridor, UnlockPickup, BlockedUnlockPickup, ObstructedMaze: the object to pick up); with
  ``target.x``, ``target.y`` (GoToObject; GoToDoor, whose target is a door); PutNear has its object to
  move first, ``move.object``, ``move.color``, ``move.x``, ``move.y``, then its target.

Every other MiniGrid env hides nothing: Memory and DoorKey among them, whose full state stays the grid and
the agent alone.
"""

import itertools
from collections.abc import Callable

import numpy as np
from minigrid.core.constants import COLOR_TO_IDX, OBJECT_TO_IDX
from minigrid.core.world_object import Box, WorldObj
from minigrid.envs import (
    BlockedUnlockPickupEnv,
    DynamicObstaclesEnv,
    FetchEnv,
    GoToDoorEnv,
    GoToObjectEnv,
    KeyCorridorEnv,
    ObstructedMaze_1Dlhb,
    ObstructedMaze_Full,
    ObstructedMaze_Full_V1,
    ObstructedMazeEnv,
    PutNearEnv,
    UnlockPickupEnv,
)
from minigrid.minigrid_env import MiniGridEnv

from pomdp_datasets.env_state import StateLayout

EMPTY_CARRY = (0, 0, 0)
EMPTY_CELL = (OBJECT_TO_IDX["empty"], 0, 0)
BOX_ENTRIES = ("x", "y", "object", "color", "state")
# Envs whose step moves objects whatever the action (the obstacles walk): their grid is encoded every step.
GRID_MOVES_EVERY_STEP = (DynamicObstaclesEnv,)


def encode_grid(grid) -> np.ndarray:
    """``grid.encode()`` (W, H, 3) uint8, computed in one pass: about 3x faster than MiniGrid's own loop.

    An episode's full state starts from this encoding, so it is paid once per episode, a sizeable share of
    a short Memory episode's cost.
    """
    codes = (EMPTY_CELL if cell is None else cell.encode() for cell in grid.grid)
    flat = np.fromiter(
        itertools.chain.from_iterable(codes), dtype=np.uint8, count=grid.width * grid.height * 3
    )
    return flat.reshape(grid.height, grid.width, 3).transpose(1, 0, 2)


def _kind(type_name: str, color: str) -> tuple[int, int]:
    return OBJECT_TO_IDX[type_name], COLOR_TO_IDX[color]


def _obj_target(base) -> tuple[int, ...]:
    return _kind(base.obj.type, base.obj.color)


def _fetch_target(base: FetchEnv) -> tuple[int, ...]:
    return _kind(base.targetType, base.targetColor)


def _object_target(base: GoToObjectEnv) -> tuple[int, ...]:
    return (*_kind(base.targetType, base.target_color), *base.target_pos)


def _door_target(base: GoToDoorEnv) -> tuple[int, ...]:
    return (*base.target_pos, COLOR_TO_IDX[base.target_color])


def _put_near(base: PutNearEnv) -> tuple[int, ...]:
    move = (*_kind(base.move_type, base.moveColor), *base.move_pos)
    return (*move, *_kind(base.target_type, base.target_color), *base.target_pos)


_OBJECT, _PLACED = ("target.object", "target.color"), ("target.x", "target.y")
_MOVE = ("move.object", "move.color", "move.x", "move.y")
# (env class, hidden names, values); the first class the env is an instance of applies.
MISSION_TARGETS: tuple[tuple[type, tuple[str, ...], Callable], ...] = (
    (FetchEnv, _OBJECT, _fetch_target),
    (GoToObjectEnv, _OBJECT + _PLACED, _object_target),
    (GoToDoorEnv, (*_PLACED, "target.color"), _door_target),
    (PutNearEnv, _MOVE + _OBJECT + _PLACED, _put_near),
    (KeyCorridorEnv, _OBJECT, _obj_target),
    (UnlockPickupEnv, _OBJECT, _obj_target),
    (BlockedUnlockPickupEnv, _OBJECT, _obj_target),
    (ObstructedMazeEnv, _OBJECT, _obj_target),
)


def _mission_target(base: MiniGridEnv) -> tuple[tuple[str, ...], Callable | None]:
    for cls, names, values in MISSION_TARGETS:
        if isinstance(base, cls):
            return names, values
    return (), None


def _boxes(grid) -> list[tuple[int, int, Box]]:
    """``(x, y, box)`` of every box on ``grid``, column by column (the full state's order)."""
    width = grid.width
    found = [(i % width, i // width, cell) for i, cell in enumerate(grid.grid) if isinstance(cell, Box)]
    return sorted(found, key=lambda item: item[:2])


def box_slot_count(base: MiniGridEnv) -> int:
    """How many box slots the task's full state has: the most filled boxes its reset can make.

    ObstructedMaze hides one key in a box per locked door where ``key_in_box``: one for 1Dlh(b), two per
    quarter for the others. Its v0 generator may then put a blocking ball over a box it placed before, so a
    reset can make fewer (the slot is all 0, as an opened box's). Every other env: the boxes this reset
    made that hold something (no other MiniGrid env fills one).
    """
    if isinstance(base, ObstructedMaze_1Dlhb | ObstructedMaze_Full | ObstructedMaze_Full_V1):
        doors = 1 if isinstance(base, ObstructedMaze_1Dlhb) else 2 * base.num_quarters
        return doors if base.key_in_box else 0
    return len(filled_boxes(base))


def filled_boxes(base: MiniGridEnv) -> list[Box]:
    """The boxes on the grid that hold something, column by column (the full state's order)."""
    return [box for _, _, box in _boxes(base.grid) if box.contains is not None]


class HiddenFacts:
    """What an env hides from its grid encoding, from one reset on: :meth:`values` now.

    Args:
        base: The unwrapped env, just reset.
        box_slots: How many box slots the task's layout has (None: :func:`box_slot_count`).

    Raises:
        ValueError: The reset made more filled boxes than ``box_slots``.
    """

    def __init__(self, base: MiniGridEnv, box_slots: int | None = None):
        self.base = base
        self.boxes = filled_boxes(base)
        self.slots = box_slot_count(base) if box_slots is None else box_slots
        if len(self.boxes) > self.slots:
            raise ValueError(
                f"{type(base).__name__}'s reset made {len(self.boxes)} boxes with contents; its full "
                f"state has {self.slots} box slots"
            )
        self.target_names, self._target = _mission_target(base)
        self._target_values = self._target(base) if self._target else ()

    def names(self) -> tuple[str, ...]:
        """The hidden entries' names, in order."""
        boxes = (f"box[{k}].{entry}" for k in range(self.slots) for entry in BOX_ENTRIES)
        return (*boxes, *self.target_names)

    def values(self) -> np.ndarray:
        """The hidden entries now: (len(names()),) uint8."""
        out = np.zeros(5 * self.slots + len(self.target_names), dtype=np.uint8)
        out[5 * self.slots :] = self._target_values
        if not self.boxes:  # most envs: no grid scan per grid change
            return out
        on_grid = {id(box): (x, y) for x, y, box in _boxes(self.base.grid)}
        for k, box in enumerate(self.boxes):
            where = on_grid.get(id(box), (0, 0) if self.base.carrying is box else None)
            if where is not None:  # else opened: its contents replaced it on the grid
                out[5 * k : 5 * k + 5] = (*where, *box.contains.encode())
        return out


def carried_code(base: MiniGridEnv) -> tuple[int, int, int]:
    """The carried object's (object, color, state), (0, 0, 0) for nothing."""
    carrying: WorldObj | None = base.carrying
    return carrying.encode() if carrying is not None else EMPTY_CARRY


def state_layout(base: MiniGridEnv) -> StateLayout:
    """The full state's layout of ``base``'s task, read from the env just reset (its box count)."""
    return StateLayout.for_grid(base.width, base.height, HiddenFacts(base).names())


def full_state(base: MiniGridEnv, hidden: HiddenFacts | None = None) -> np.ndarray:
    """The full state now, as a dataset stores a frame: grid, agent pose, carried object, hidden entries.

    Args:
        base: The unwrapped env.
        hidden: Its :class:`HiddenFacts` since the last reset (None: taken now, right after a reset).
    """
    hidden = HiddenFacts(base) if hidden is None else hidden
    pose = (*(int(v) for v in base.agent_pos), int(base.agent_dir))
    agent = np.array([*pose, *carried_code(base)], dtype=np.uint8)
    return np.concatenate([encode_grid(base.grid).reshape(-1), agent, hidden.values()])


__all__ = [
    "EMPTY_CARRY",
    "EMPTY_CELL",
    "GRID_MOVES_EVERY_STEP",
    "HiddenFacts",
    "box_slot_count",
    "carried_code",
    "encode_grid",
    "filled_boxes",
    "full_state",
    "state_layout",
]
