"""What each entry of ``observation.environment_state`` is, and which entries vary within a dataset.

The full state of a frame (:mod:`pomdp_datasets.schema`) is MiniGrid's ``grid.encode()`` of the whole
``width`` x ``height`` grid, flattened in (x, y, channel) order (cell ``(x, y)``'s channels start at entry
``(x * height + y) * 3``), then agent x, y, direction and the carried object's (object, color, state), then
the *hidden* entries: what the env keeps that the grid encoding does not show (a box's contents, the
mission's target object: :mod:`collect.full_state` says which per env class), named by the task.

The layout is recorded with the dataset: the feature's ``names`` in ``meta/info.json`` name every entry
(``cell(x,y).object``, ..., ``agent.x``, ..., then each hidden entry's name), so the grid's width and height
are read, not guessed. A square grid with nothing hidden, the only layout of the datasets written before
layouts were recorded, keeps ``names: null``: its side is recovered from the length, ``side * side * 3 + 6``
(:meth:`StateLayout.from_size`), and those datasets keep their bytes.
"""

import itertools
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pomdp_datasets.schema import AGENT_STATE_SIZE, ENV_STATE, GRID_CHANNELS

CHANNELS = ("object", "color", "state")
AGENT_ENTRIES = ("agent.x", "agent.y", "agent.direction", "carried.object", "carried.color", "carried.state")
_CELL_NAME = re.compile(r"cell\((\d+),(\d+)\)\.state")


@dataclass(frozen=True)
class StateLayout:
    """The layout of a full-state vector of ``size`` entries.

    Attributes:
        size: The vector's length.
        width: The grid's width, or None when the layout is unknown (entries are named by position).
        height: The grid's height (None with ``width``).
        hidden: The names of the hidden entries after the agent's, in order.
    """

    size: int
    width: int | None = None
    height: int | None = None
    hidden: tuple[str, ...] = field(default=())

    @classmethod
    def for_grid(cls, width: int, height: int, hidden: Sequence[str] = ()) -> "StateLayout":
        """The layout of a ``width`` x ``height`` grid's full state with these ``hidden`` entries.

        Raises:
            ValueError: For a grid side under 1, or hidden names that repeat or reuse a grid or agent name.
        """
        if min(width, height) < 1:
            raise ValueError(f"a grid of {width} x {height} has no cells")
        hidden = tuple(str(name) for name in hidden)
        clash = [n for n in hidden if n in AGENT_ENTRIES or n.startswith("cell(") or n.startswith("state[")]
        if clash or len(set(hidden)) != len(hidden):
            raise ValueError(f"hidden entry names must be distinct and not a grid or agent entry's: {hidden}")
        size = width * height * GRID_CHANNELS + AGENT_STATE_SIZE + len(hidden)
        return cls(size, width, height, hidden)

    @classmethod
    def from_size(cls, size: int) -> "StateLayout":
        """The layout of a dataset that records none: a square grid with nothing hidden, recovered from
        ``size``; entries named by position alone when ``size`` is not ``side * side * 3 + 6``."""
        cells, rest = divmod(size - AGENT_STATE_SIZE, GRID_CHANNELS)
        side = math.isqrt(cells) if cells > 0 and not rest else 0
        return cls.for_grid(side, side) if side and side * side == cells else cls(size)

    @classmethod
    def of(cls, size: int, grid: Sequence[int] | None = None) -> "StateLayout":
        """The layout of a ``size``-entry state of a ``grid = (width, height)`` grid, its hidden entries
        named ``hidden[i]`` (what code that knows only the grid's size needs); None: :meth:`from_size`.

        Raises:
            ValueError: ``size`` is too short for the grid and the agent's entries.
        """
        if grid is None:
            return cls.from_size(size)
        width, height = (int(v) for v in grid)
        hidden = size - width * height * GRID_CHANNELS - AGENT_STATE_SIZE
        if hidden < 0:
            raise ValueError(f"a full state of {size} entries is too short for a {width} x {height} grid")
        return cls.for_grid(width, height, [f"hidden[{i}]" for i in range(hidden)])

    @classmethod
    def from_names(cls, names: Sequence[str]) -> "StateLayout":
        """The layout whose entries are ``names`` (:meth:`names`), as the feature's ``names`` record it.

        Raises:
            ValueError: Names that are not a layout's, in its order.
        """
        names = list(names)
        try:
            grid = names.index(AGENT_ENTRIES[0])
            width, height = (int(v) + 1 for v in _CELL_NAME.fullmatch(names[grid - 1]).groups())
            layout = cls.for_grid(width, height, names[grid + AGENT_STATE_SIZE :])
        except (ValueError, AttributeError, IndexError):
            layout = None
        if layout is None or layout.names() != names:
            raise ValueError(f"these {len(names)} names are not a full state's layout: {names[:4]}...")
        return layout

    @classmethod
    def from_feature(cls, feature: dict) -> "StateLayout":
        """The layout of a dataset's ``observation.environment_state`` feature (``meta/info.json``): its
        ``names`` where recorded, else :meth:`from_size` of its shape.

        Raises:
            ValueError: Recorded names that are not a layout's, or not as many as the shape says.
        """
        size = int(feature["shape"][0])
        names = feature.get("names")
        layout = cls.from_size(size) if names is None else cls.from_names(names)
        if layout.size != size:
            raise ValueError(f"the full state's {layout.size} names do not fit its shape [{size}]")
        return layout

    @property
    def known(self) -> bool:
        """Whether the grid's size is known (entries are named by what they are)."""
        return self.width is not None

    @property
    def side(self) -> int | None:
        """The grid's side where it is square, else None."""
        return self.width if self.width == self.height else None

    @property
    def cells(self) -> int:
        """How many cells the grid has (0 when the layout is unknown)."""
        return self.width * self.height if self.known else 0

    @property
    def grid_entries(self) -> int:
        """How many leading entries encode the grid (0 when the layout is unknown)."""
        return self.cells * GRID_CHANNELS

    @property
    def hidden_start(self) -> int:
        """The first hidden entry's index (the state's length when there is none)."""
        return self.grid_entries + AGENT_STATE_SIZE if self.known else self.size

    def summary(self) -> str:
        """One line: ``7 x 3 grid, agent, 2 hidden (target.object, target.color): 71 entries``."""
        if not self.known:
            return f"{self.size} entries of no known layout"
        hidden = f"{len(self.hidden)} hidden ({', '.join(self.hidden)})" if self.hidden else "nothing hidden"
        return f"{self.width} x {self.height} grid, agent, {hidden}: {self.size} entries"

    def feature_names(self) -> list[str] | None:
        """What the feature's ``names`` records: every entry's name, or None for a square grid with nothing
        hidden (recovered from the length, as datasets written before layouts were recorded are)."""
        if self.side is not None and not self.hidden:
            return None
        return self.names()

    def names(self) -> list[str]:
        """Every entry's name, in order (:meth:`name`)."""
        if not self.known:
            return [f"state[{i}]" for i in range(self.size)]
        cells = itertools.product(range(self.width), range(self.height), CHANNELS)
        cells = [f"cell({x},{y}).{c}" for x, y, c in cells]
        return cells + list(AGENT_ENTRIES) + list(self.hidden)

    def cell_index(self, x: int, y: int, channel: str = "object") -> int:
        """The entry of cell ``(x, y)``'s ``channel`` (``object``, ``color`` or ``state``).

        Raises:
            ValueError: For a layout of unknown size, a cell off the grid or an unknown channel.
        """
        on_grid = self.known and 0 <= x < self.width and 0 <= y < self.height
        if not on_grid or channel not in CHANNELS:
            raise ValueError(f"no entry for cell ({x}, {y}) {channel!r} in a full state of {self.size}")
        return (x * self.height + y) * GRID_CHANNELS + CHANNELS.index(channel)

    def index(self, name: str) -> int:
        """The entry called ``name`` (:meth:`name`).

        Raises:
            ValueError: No entry has that name (the hidden ones are listed).
        """
        if name in self.hidden:
            return self.hidden_start + self.hidden.index(name)
        if self.known and name in AGENT_ENTRIES:
            return self.grid_entries + AGENT_ENTRIES.index(name)
        match = re.fullmatch(r"cell\((\d+),(\d+)\)\.(\w+)", name)
        if match and self.known:
            return self.cell_index(int(match[1]), int(match[2]), match[3])
        raise ValueError(f"no entry {name!r} in this full state; its hidden entries: {list(self.hidden)}")

    def name(self, index: int) -> str:
        """A readable name: ``cell(1,4).object``, ``agent.x``, ``carried.object``, a hidden entry's name
        (``target.color``) or ``state[i]``."""
        if not 0 <= index < self.size:
            raise ValueError(f"entry {index} is outside a full state of {self.size}")
        if not self.known:
            return f"state[{index}]"
        if index < self.grid_entries:
            cell, channel = divmod(index, GRID_CHANNELS)
            x, y = divmod(cell, self.height)
            return f"cell({x},{y}).{CHANNELS[channel]}"
        if index < self.hidden_start:
            return AGENT_ENTRIES[index - self.grid_entries]
        return self.hidden[index - self.hidden_start]

    def grid(self, state: np.ndarray) -> np.ndarray:
        """The grid part of full states: (..., S) -> (..., width, height, 3), as ``grid.encode()`` gives.

        Raises:
            ValueError: For a layout of unknown size.
        """
        if not self.known:
            raise ValueError(f"a full state of {self.size} entries has no known grid")
        return state[..., : self.grid_entries].reshape(*state.shape[:-1], self.width, self.height, 3)


def folder_summary(folder: Path | str) -> str:
    """What a dataset folder's ``observation.environment_state`` holds, in one line
    (:meth:`StateLayout.summary`), read from its ``meta/info.json``; a dash and why where it cannot be."""
    from pomdp_datasets.v3_writer import INFO_PATH  # the writer's module is heavier than this one

    try:
        features = json.loads((Path(folder) / INFO_PATH).read_text())["features"]
        if ENV_STATE not in features:
            return "- (not stored)"
        return StateLayout.from_feature(features[ENV_STATE]).summary()
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
        return f"- (unreadable: {err})"


CHUNK_ROWS = 8192  # states counted at a time: a few MB of int32, whatever the dataset's size


class EntryValues:
    """The distinct values each entry of (N, S) uint8 states takes, counted chunk by chunk (constant
    memory: the states may be memory-mapped and larger than RAM).

    Args:
        size: S, the entries per state.
    """

    def __init__(self, size: int):
        self.present = np.zeros((size, 256), dtype=bool)  # (S, 256): whether entry i took value v
        self._offsets = (256 * np.arange(size, dtype=np.int32))[None, :]

    def add(self, states: np.ndarray) -> None:
        """Count the values of more states, (n, S) uint8."""
        for low in range(0, len(states), CHUNK_ROWS):
            part = np.asarray(states[low : low + CHUNK_ROWS]).astype(np.int32) + self._offsets
            self.present |= np.bincount(part.reshape(-1), minlength=self.present.size).reshape(-1, 256) > 0

    def varying(self) -> list[tuple[int, list[int]]]:
        """``(index, sorted distinct values)`` of each entry that took more than one value, in index order."""
        return [
            (int(i), np.flatnonzero(self.present[i]).tolist())
            for i in np.flatnonzero(self.present.sum(1) > 1)
        ]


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
    values = EntryValues(states.shape[1])
    values.add(states)
    return values.varying()


__all__ = ["AGENT_ENTRIES", "CHANNELS", "EntryValues", "StateLayout", "folder_summary", "varying_entries"]
