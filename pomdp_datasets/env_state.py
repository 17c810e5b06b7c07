"""What each entry of ``observation.environment_state`` is, and which entries vary within a dataset.

The full state of a frame (:mod:`pomdp_datasets.schema`) is MiniGrid's ``grid.encode()`` of the whole grid,
flattened in (x, y, channel) order, then agent x, y, direction and the carried object's (object, color,
state). The feature stores only its length, ``W * H * 3 + 6``; every grid of this project's tasks is
square, so the side is recovered from it (entries of any other length are named by position alone).
"""

import math
from dataclasses import dataclass

import numpy as np

from pomdp_datasets.schema import AGENT_STATE_SIZE, GRID_CHANNELS

CHANNELS = ("object", "color", "state")
AGENT_ENTRIES = ("agent.x", "agent.y", "agent.direction", "carried.object", "carried.color", "carried.state")


@dataclass(frozen=True)
class StateLayout:
    """The layout of a full-state vector of ``size`` entries.

    Attributes:
        size: The vector's length.
        side: The square grid's side, or None when ``size`` is not ``side * side * 3 + 6``.
    """

    size: int
    side: int | None

    @classmethod
    def from_size(cls, size: int) -> "StateLayout":
        cells, rest = divmod(size - AGENT_STATE_SIZE, GRID_CHANNELS)
        side = math.isqrt(cells) if cells > 0 and not rest else None
        return cls(size, side if side is not None and side * side == cells else None)

    @property
    def grid_entries(self) -> int:
        """How many leading entries encode the grid (0 when the layout is unknown)."""
        return self.side * self.side * GRID_CHANNELS if self.side else 0

    def cell_index(self, x: int, y: int, channel: str = "object") -> int:
        """The entry of cell ``(x, y)``'s ``channel`` (``object``, ``color`` or ``state``).

        Raises:
            ValueError: For a layout of unknown side, a cell off the grid or an unknown channel.
        """
        if self.side is None or not (0 <= x < self.side and 0 <= y < self.side) or channel not in CHANNELS:
            raise ValueError(f"no entry for cell ({x}, {y}) {channel!r} in a full state of {self.size}")
        return (x * self.side + y) * GRID_CHANNELS + CHANNELS.index(channel)

    def name(self, index: int) -> str:
        """A readable name: ``cell(1,4).object``, ``agent.x``, ``carried.object`` or ``state[i]``."""
        if not 0 <= index < self.size:
            raise ValueError(f"entry {index} is outside a full state of {self.size}")
        if index < self.grid_entries:
            cell, channel = divmod(index, GRID_CHANNELS)
            x, y = divmod(cell, self.side)
            return f"cell({x},{y}).{CHANNELS[channel]}"
        if self.side is not None:
            return AGENT_ENTRIES[index - self.grid_entries]
        return f"state[{index}]"


def varying_entries(states: np.ndarray) -> list[tuple[int, list[int]]]:
    """The entries whose value is not the same in every frame, with the values each takes.

    Args:
        states: (N, S) uint8 full states of a dataset's frames.

    Returns:
        ``(index, sorted distinct values)`` per varying entry, in index order.

    Raises:
        ValueError: If ``states`` is not a non-empty (N, S) uint8 array.
    """
    if states.ndim != 2 or states.dtype != np.uint8 or not len(states):
        raise ValueError(f"states must be a non-empty (N, S) uint8 array; got {states.dtype} {states.shape}")
    varying = np.flatnonzero((states != states[0]).any(axis=0))
    present = np.zeros((len(varying), 256), dtype=bool)
    if len(varying):
        columns = states[:, varying].astype(np.int64) + 256 * np.arange(len(varying))
        present.reshape(-1)[np.unique(columns)] = True
    return [(int(i), np.flatnonzero(row).tolist()) for i, row in zip(varying, present, strict=True)]


__all__ = ["AGENT_ENTRIES", "CHANNELS", "StateLayout", "varying_entries"]
