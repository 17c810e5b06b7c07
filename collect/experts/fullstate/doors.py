"""A second consistent lower bound, for tasks whose end lies behind locked doors (``LockBound``).

While the end cannot be reached with every locked door shut, the agent must first open one of the locked
doors on the edge of its region (the cells it reaches with locked doors shut; it cannot leave that region
before opening one, so the region and that set of doors stay fixed until a toggle). Opening door ``L``
takes a key of its colour in hand, then the toggle, then (where the task ends with a pickup) emptying the
hands, then the way to the end. Per door, all of it is one chain of relaxed shortest paths (all doors
open, no objects in the way), solved backwards like ``search.relaxed_distance``:

* ``after[L][pose]``: facing ``L`` the chain costs 1 (toggle) + ``hands`` + ``nav`` from there;
* ``fetch[L, c][pose]``: facing cell ``c`` where the key lies, 1 (pickup) + ``after[L]`` from there;

and the state's bound for ``L`` is ``after[L]`` with the key carried, ``fetch[L, c]`` with it at ``c``,
``fetch[L, c] + 1`` with it in an unopened box at ``c`` (the toggle), ``after[L] + 1`` with that box
carried, the least over the keys; plus 2 while an object stands on ``L``'s near cell (the only cell
facing it from the region: the object must be picked up and dropped elsewhere), plus 1 while the agent
carries an object that is neither such a key nor a box holding one (it must be dropped first; the near
cell's object counts only if it is neither, too: picking up that key is already in the chain). The bound
is the least over the doors. Each term is a shortest-path potential (it falls by at most one per move)
or changes by one on the pickup, drop or toggle that changes it, so the bound is consistent, and so is
the max with the first heuristic.
"""

from collect.experts.fullstate.model import CARRIED, LAVA, LOCKED, NOTHING, WALL, Layout
from collect.experts.gridbfs import UNREACHABLE, solve_layer


class LockBound:
    """``bound(state)``: steps still needed (0 where no locked door stands in the way).

    Args:
        layout: The env's fixed part.
        free: The relaxed grid's standable cells (as ``search.relaxed_distance`` builds it).
        nav: The relaxed distance to the end.
        end_cells: The cells the end is reached from (the rule's source cells).
        hands: Steps to empty the hands between the toggle and the end (1 if the end is a pickup).
    """

    def __init__(self, layout: Layout, free: list[bool], nav: list[int], end_cells: set[int], hands: int):
        self.layout, self.free, self.nav, self.end_cells = layout, free, nav, end_cells
        self.hands = hands
        self.keys = [[k for k, o in enumerate(layout.opens) if i in o] for i in range(len(layout.doors))]
        self.holder = {c: b for b, c in enumerate(layout.content) if c >= 0}
        self._after: dict[int, list[int]] = {}
        self._fetch: dict[tuple[int, int], list[int]] = {}
        self._regions: dict[tuple, tuple[list[int], set[int]]] = {}

    def __call__(self, state: tuple) -> int:
        pose, carried, where, doors = state
        if LOCKED not in doors:
            return 0
        region, ends = self._region(doors)
        here = region[pose >> 2]
        if here in ends:
            return 0
        best = UNREACHABLE
        for i, s in enumerate(doors):
            if s == LOCKED:
                near = self._near(i, region, here)
                if near:
                    best = min(best, self._door_bound(i, near, state))
        return best

    def _door_bound(self, i: int, near: list[int], state: tuple) -> int:
        pose, carried, where, _ = state
        after = self._after_door(i)
        keys = self.keys[i]
        bound = UNREACHABLE
        for k in keys:
            at = where[k]
            if at == CARRIED:
                bound = min(bound, after[pose])
            elif at >= 0:
                bound = min(bound, self._fetch_key(i, at)[pose])
            elif k in self.holder:
                box = where[self.holder[k]]
                if box == CARRIED:
                    bound = min(bound, after[pose] + 1)
                elif box >= 0:
                    bound = min(bound, self._fetch_key(i, box)[pose] + 1)
        if bound >= UNREACHABLE:
            return UNREACHABLE
        if len(near) == 1 and near[0] in where and not self._opens(where.index(near[0]), keys):
            bound += 2
        if carried != NOTHING and not self._opens(carried, keys):
            bound += 1
        return bound

    def _opens(self, j: int, keys: list[int]) -> bool:
        """Is object ``j`` one of ``keys`` or a box holding one?"""
        return j in keys or self.layout.content[j] in keys

    def _near(self, i: int, region: list[int], here: int) -> list[int]:
        """The cells beside door ``i`` inside the agent's region (none if the door is not on its edge)."""
        door = self.layout.door_at.index(i)
        cells = (self.layout.front[door * 4 + d] for d in range(4))
        return [c for c in cells if c >= 0 and region[c] == here]

    def _region(self, doors: tuple) -> tuple[list[int], set[int]]:
        """Region labels per cell with the locked doors shut, and the labels of the end's cells."""
        shut = tuple(i for i, s in enumerate(doors) if s == LOCKED)
        if shut not in self._regions:
            layout = self.layout
            blocked = [not f or k in (WALL, LAVA) for f, k in zip(self.free, layout.kind, strict=True)]
            for i in shut:
                blocked[layout.door_at.index(i)] = True
            region = _label(layout, blocked)
            self._regions[shut] = region, {region[c] for c in self.end_cells if region[c] >= 0}
        return self._regions[shut]

    def _after_door(self, i: int) -> list[int]:
        if i not in self._after:
            door = self.layout.door_at.index(i)
            sources = self._facing(door, lambda p: 1 + self.hands + self.nav[p])
            self._after[i] = solve_layer(self.layout.width, self.free, sources).dist
        return self._after[i]

    def _fetch_key(self, i: int, cell: int) -> list[int]:
        if (i, cell) not in self._fetch:
            after = self._after_door(i)
            sources = self._facing(cell, lambda p: 1 + after[p])
            self._fetch[i, cell] = solve_layer(self.layout.width, self.free, sources).dist
        return self._fetch[i, cell]

    def _facing(self, cell: int, cost) -> list[tuple[int, int, int]]:
        """``(pose, cost(pose), 0)`` for the standable poses that face ``cell``."""
        front, out = self.layout.front, []
        for e in range(4):
            here = front[cell * 4 + e]
            if here < 0 or not self.free[here]:
                continue
            for d in range(4):
                p = here * 4 + d
                if front[p] == cell and cost(p) < UNREACHABLE:
                    out.append((p, cost(p), 0))
        return out


def _label(layout: Layout, blocked: list[bool]) -> list[int]:
    """Connected regions of the unblocked cells (4-neighbour), -1 on blocked ones."""
    region = [-1] * len(blocked)
    label = 0
    for start in range(len(blocked)):
        if blocked[start] or region[start] >= 0:
            continue
        region[start], stack = label, [start]
        while stack:
            cell = stack.pop()
            for d in range(4):
                nxt = layout.front[cell * 4 + d]
                if nxt >= 0 and not blocked[nxt] and region[nxt] < 0:
                    region[nxt] = label
                    stack.append(nxt)
        label += 1
    return region
