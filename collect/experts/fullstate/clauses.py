"""The four BabyAI action clauses (go to, pick up, open, put next) as parts of a longer instruction.

Each clause judges a step as its verifier does (minigrid 3.2's ``envs/babyai/core/verifier.py``) and
gives a lower bound on the steps it still needs. Two things the single-instruction rules
(``instructions.py``) may take as fixed are not fixed here, since other clauses may move objects first:

* where the described objects are. A verifier's object cells (``obj_poss``) are re-read after every drop,
  so they are the cells of the described objects on the grid, plus stale cells: that of a described
  object picked up since the last drop, or of a described box toggled away. A clause here counts only
  the cells of described objects on the grid now: it may miss a success the env would give (the plan is
  then longer than it could be, never wrong);
* what the hands held before the step. A pick-up or put-next verifier compares the hands with what they
  held when it was last asked (``preCarrying``); one that was not asked before this step (``fresh``: the
  second part of ``then``/``after`` at the step the first part ends) compares with empty hands.

The bounds are relaxed distances (all doors open, no object in the way) to the poses facing a cell,
solved once per cell by ``FacingDistances``. They are admissible; where objects move (a drop, a pickup)
they may fall by more than one step, so the search that uses them reopens states (``search.best_first``).
"""

from minigrid.envs.babyai.core.verifier import GoToInstr, OpenInstr, PickupInstr, PutNextInstr

from collect.experts.fullstate.goals import UNREACHABLE, carrying_extra, facing_sources
from collect.experts.fullstate.model import (
    CONTINUE,
    DROP,
    EMPTY,
    FAILURE,
    LOCKED,
    NOTHING,
    OPEN,
    PICKUP,
    SUCCESS,
    TOGGLE,
    Layout,
)
from collect.experts.gridbfs import solve_layer


class FacingDistances:
    """Per set of cells, the relaxed steps from every pose to a pose facing one of them (cached)."""

    def __init__(self, layout: Layout, free: list[bool]):
        self.layout, self.free = layout, free
        self._tables: dict[frozenset, list[int]] = {}

    def __call__(self, cells: frozenset) -> list[int]:
        table = self._tables.get(cells)
        if table is None:
            sources = [(pose, 0, 0) for pose, _, _ in facing_sources(self.layout, sorted(cells), 0)]
            table = solve_layer(self.layout.width, self.free, [s for s in sources if self.free[s[0] >> 2]])
            table = self._tables[cells] = table.dist
        return table


def _indices(layout: Layout, objs) -> frozenset[int]:
    return frozenset(i for i, o in enumerate(layout.objects) if any(o is t for t in objs))


def _door_cells(layout: Layout, objs) -> frozenset[int]:
    return frozenset(
        c for c, i in enumerate(layout.door_at) if i >= 0 and any(layout.doors[i] is t for t in objs)
    )


def _on_grid(where: tuple, objects: frozenset[int]) -> frozenset[int]:
    return frozenset(where[i] for i in objects if where[i] >= 0)


class GoTo:
    """Go to: a step after which the agent faces a described object's cell wins."""

    def __init__(self, instr: GoToInstr, layout: Layout, distances: FacingDistances):
        self.objects = _indices(layout, instr.desc.obj_set)
        self.doors = _door_cells(layout, instr.desc.obj_set)
        self.front, self.distances = layout.front, distances

    def cells(self, state: tuple) -> frozenset[int]:
        return self.doors | _on_grid(state[2], self.objects)

    def judge(self, action: int, state: tuple, nxt: tuple, fresh: bool) -> int:
        return SUCCESS if self.front[nxt[0]] in self.cells(nxt) else CONTINUE

    def bound(self, state: tuple) -> int:
        cells = self.cells(state)
        h = self.distances(cells)[state[0]] if cells else UNREACHABLE
        return min(h, 1) if state[1] in self.objects else h  # dropping it in front wins


class Pickup:
    """Pick up: a pickup into empty hands of a described object wins; in strict mode a pickup that
    leaves anything else in the hands loses."""

    def __init__(self, instr: PickupInstr, layout: Layout, distances: FacingDistances):
        self.objects = _indices(layout, instr.desc.obj_set)
        self.strict, self.distances = instr.strict, distances

    def judge(self, action: int, state: tuple, nxt: tuple, fresh: bool) -> int:
        if action != PICKUP or nxt[1] == NOTHING:
            return CONTINUE
        if nxt[1] in self.objects and (fresh or state[1] == NOTHING):
            return SUCCESS
        return FAILURE if self.strict else CONTINUE

    def bound(self, state: tuple) -> int:
        if state[1] in self.objects:
            return 2  # drop it, pick it up again
        cells = _on_grid(state[2], self.objects)
        return self.distances(cells)[state[0]] + 1 + carrying_extra(state) if cells else UNREACHABLE


class Open:
    """Open: a toggle that opens a described door wins; in strict mode a toggle facing any other door
    loses. The model never closes a door, so a described door already open counts as lost."""

    def __init__(self, instr: OpenInstr, layout: Layout, distances: FacingDistances):
        self.doors = [i for i, d in enumerate(layout.doors) if any(d is t for t in instr.desc.obj_set)]
        self.cell = {i: c for c, i in enumerate(layout.door_at) if i in self.doors}
        self.openers = {i: {k for k, o in enumerate(layout.opens) if i in o} for i in self.doors}
        self.strict, self.layout, self.distances = instr.strict, layout, distances

    def judge(self, action: int, state: tuple, nxt: tuple, fresh: bool) -> int:
        if action != TOGGLE:
            return CONTINUE
        door = self.layout.door_at[self.layout.front[state[0]]]
        if door < 0:
            return CONTINUE
        if door in self.cell and state[3][door] != OPEN and nxt[3][door] == OPEN:
            return SUCCESS
        return FAILURE if self.strict else CONTINUE

    def bound(self, state: tuple) -> int:
        best = UNREACHABLE
        for i in self.doors:
            if state[3][i] == OPEN:
                continue
            owed = 0 if state[3][i] != LOCKED or state[1] in self.openers[i] else 1 + carrying_extra(state)
            best = min(best, self.distances(frozenset((self.cell[i],)))[state[0]] + 1 + owed)
        return best


class PutNext:
    """Put next: a drop of a described moving object (held since the verifier was last asked) onto a cell
    next to (4-neighbour of) a described fixed object's cell wins.

    Its bound while the hands do not hold a moving object is the lesser of two ways: carry a moving object
    from where it lies to beside the fixed objects where they lie (the way to it, the pickup, the least
    way from a pose facing it to a pose facing a cell beside them, the drop), or move a fixed object
    first (the way to it, its pickup, the least way on to a pose facing a moving object, the drop of the
    fixed object and the moving one's pickup and drop).
    """

    def __init__(self, instr: PutNextInstr, layout: Layout, distances: FacingDistances):
        self.move = _indices(layout, instr.desc_move.obj_set)
        self.fixed = _indices(layout, instr.desc_fixed.obj_set)
        self.fixed_doors = _door_cells(layout, instr.desc_fixed.obj_set)
        self.layout, self.distances = layout, distances
        self._onward: dict[tuple[int, frozenset], int] = {}

    def _next_to(self, state: tuple) -> frozenset[int]:
        """The empty-kind cells next to a fixed object's cell now."""
        w, kind = self.layout.width, self.layout.kind
        out = set()
        for c in self.fixed_doors | _on_grid(state[2], self.fixed):
            for n in (c - 1, c + 1, c - w, c + w):
                if 0 <= n < len(kind) and kind[n] == EMPTY:
                    out.add(n)
        return frozenset(out)

    def judge(self, action: int, state: tuple, nxt: tuple, fresh: bool) -> int:
        if action != DROP or fresh or state[1] not in self.move or nxt[1] != NOTHING:
            return CONTINUE
        return SUCCESS if nxt[2][state[1]] in self._next_to(nxt) else CONTINUE

    def _carry(self, cell: int, spots: frozenset) -> int:
        """The least relaxed way from a pose facing ``cell`` to a pose facing one of ``spots``."""
        key = (cell, spots)
        if key not in self._onward:
            table = self.distances(spots)
            poses = [pose for pose, _, _ in facing_sources(self.layout, [cell], 0)]
            self._onward[key] = min((table[q] for q in poses), default=UNREACHABLE)
        return self._onward[key]

    def bound(self, state: tuple) -> int:
        pose, carried = state[0], state[1]
        spots = self._next_to(state)
        if carried in self.move:
            return self.distances(spots)[pose] + 1 if spots else UNREACHABLE
        extra, moving = carrying_extra(state), _on_grid(state[2], self.move)
        best = UNREACHABLE
        if spots:
            for c in moving:
                best = min(best, self.distances(frozenset((c,)))[pose] + self._carry(c, spots) + 2 + extra)
        if carried in self.fixed:  # drop it; then a moving object's pickup and drop
            best = min(best, self.distances(moving)[pose] + 3 if moving else UNREACHABLE)
        elif moving:
            for f in _on_grid(state[2], self.fixed):
                way = self.distances(frozenset((f,)))[pose] + self._carry(f, moving)
                best = min(best, way + 4 + extra)
        return best


CLAUSES = {GoToInstr: GoTo, PickupInstr: Pickup, OpenInstr: Open, PutNextInstr: PutNext}
