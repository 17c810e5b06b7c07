"""Each task's own end of an episode, read from its env's ``step`` override, chosen by the env's class.

A ``Rule`` says which actions the search tries, how a step ends (``judge``: it sees the base outcome of
``model.step`` and may override it, as the env's ``step`` does), and where the heuristic's relaxed
navigation ends (``sources``, plus a per-state ``extra`` lower bound). Actions left out, and why:

* ``done`` does nothing except in GoToObject/GoToDoor, where it ends the episode;
* ``toggle`` ends GoToObject/GoToDoor at once (a failure), so it is never tried there;
* ``drop`` only where a task has two or more movable objects, or drop is the goal (PutNear): with one
  object, an agent that keeps it can copy every move of one that drops it (a carried object blocks
  nothing, and no other object needs free hands), so a drop cannot shorten a solution;
* ``pickup`` where nothing can be picked up (no objects, or Memory, whose env turns pickup into a toggle
  that does nothing to its key and ball);
* Fetch ends at any pickup, so it never drops or toggles (no doors or boxes).

Which rule an env gets is ``rules.py``'s to say; BabyAI levels' rules are in ``instructions.py``.
"""

from collections.abc import Callable
from dataclasses import dataclass

from minigrid.core.world_object import Box

from collect.experts.fullstate.model import (
    DONE,
    DROP,
    EMPTY,
    FAILURE,
    FORWARD,
    GOAL,
    GONE,
    LAVA,
    LEFT,
    LOCKED,
    NOTHING,
    OPEN,
    PICKUP,
    RIGHT,
    SUCCESS,
    TOGGLE,
    WALL,
    Layout,
)
from pomdp_datasets.errors import BadInputError

UNREACHABLE = 1 << 30


@dataclass
class Rule:
    """One task's actions, end of episode and heuristic targets.

    Attributes:
        actions: The actions the search tries, in order.
        judge: ``(action, state, next_state, base) -> outcome``; ``None`` keeps the base outcome.
        sources: ``(pose, cost, action)``: poses from which the task can end at ``cost`` (relaxed).
        extra: ``state -> steps`` still owed beyond the navigation (admissible, changes by at most 1 per
            non-moving step), or ``None``.
        blocked: Cells the relaxed navigation must avoid beyond walls and lava (entering them fails).
        hands: For ``doors.LockBound``: steps to empty the hands between opening a locked door and the
            end (1 where the end is a pickup); ``None``: the task gets no such bound.
    """

    actions: tuple[int, ...]
    judge: Callable | None
    sources: list[tuple[int, int, int]]
    extra: Callable | None = None
    blocked: tuple[int, ...] = ()
    hands: int | None = None


def _cell(u, pos) -> int:
    return int(pos[1]) * u.width + int(pos[0])


def cell_of(u, obj) -> int:
    """The cell that holds ``obj`` (by identity: ``cur_pos`` is not kept by every env).

    Raises:
        BadInputError: ``obj`` is not on the grid (carried, or inside a box).
    """
    for c, o in enumerate(u.grid.grid):
        if o is obj:
            return c
    raise BadInputError(f"the full-state planner needs the {type(u).__name__} target on the grid")


def _standable(layout: Layout, cell: int) -> bool:
    return 0 <= cell < len(layout.kind) and layout.kind[cell] not in (WALL, LAVA)


def _neighbours(layout: Layout, cell: int) -> list[tuple[int, int]]:
    """``(here, d)``: the cells from which direction ``d`` faces ``cell``."""
    out = []
    for d in range(4):
        for here in _around(layout, cell):
            if layout.front[here * 4 + d] == cell:
                out.append((here, d))
    return out


def _around(layout: Layout, cell: int) -> list[int]:
    w = layout.width
    x, y = cell % w, cell // w
    height = len(layout.kind) // w
    return [
        (y + dy) * w + x + dx
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
        if 0 <= x + dx < w and 0 <= y + dy < height
    ]


def facing_sources(layout: Layout, cells, action: int, blocked=()) -> list[tuple[int, int, int]]:
    """The poses that face one of ``cells`` from a cell the agent can stand on."""
    return [
        (here * 4 + d, 1, action)
        for cell in cells
        for here, d in _neighbours(layout, cell)
        if _standable(layout, here) and here not in blocked
    ]


def object_actions(layout: Layout, drop_goal: bool = False) -> tuple[int, ...]:
    """left, right, forward and the object actions that can matter here (see the module docstring)."""
    actions = [LEFT, RIGHT, FORWARD]
    if layout.objects:
        actions.append(PICKUP)
    if len(layout.objects) >= 2 or drop_goal:
        actions.append(DROP)
    if layout.doors or any(isinstance(o, Box) for o in layout.objects):  # toggling a key or ball: nothing
        actions.append(TOGGLE)
    return tuple(actions)


def goal_rule(u, layout: Layout) -> Rule:
    """Reach a goal cell (the base step's own success); lava ends the episode (the base step's failure)."""
    goals = [c for c, k in enumerate(layout.kind) if k == GOAL]
    return Rule(object_actions(layout), None, facing_sources(layout, goals, FORWARD), hands=0)


def memory_rule(u, layout: Layout) -> Rule:
    """Memory: entering the success cell wins, the failure cell loses (after any action)."""
    win, lose = _cell(u, u.success_pos), _cell(u, u.failure_pos)

    def judge(action, state, nxt, base):
        cell = nxt[0] >> 2
        return SUCCESS if cell == win else (FAILURE if cell == lose else base)

    return Rule((LEFT, RIGHT, FORWARD), judge, facing_sources(layout, [win], FORWARD, (lose,)), None, (lose,))


def carrying_extra(state) -> int:
    return 0 if state[1] == NOTHING else 1  # the hands must be emptied first


def pickup_rule(u, layout: Layout) -> Rule:
    """Pick up ``env.obj`` (UnlockPickup, BlockedUnlockPickup, KeyCorridor, ObstructedMaze)."""
    target = next(i for i, o in enumerate(layout.objects) if o is u.obj)

    def judge(action, state, nxt, base):
        return SUCCESS if action == PICKUP and nxt[1] == target else base

    def extra(state):
        return UNREACHABLE if state[2][target] == GONE else carrying_extra(state)

    return Rule(
        object_actions(layout), judge, facing_sources(layout, [cell_of(u, u.obj)], PICKUP), extra, hands=1
    )


def fetch_rule(u, layout: Layout) -> Rule:
    """Fetch: any pickup ends it; success iff the object has the target type and colour."""
    wanted = {i for i, o in enumerate(layout.objects) if o.type == u.targetType and o.color == u.targetColor}
    cells = [
        c for c, o in enumerate(u.grid.grid) if o is not None and any(o is layout.objects[i] for i in wanted)
    ]

    def judge(action, state, nxt, base):
        if nxt[1] == NOTHING:
            return base
        return SUCCESS if nxt[1] in wanted else FAILURE

    return Rule((LEFT, RIGHT, FORWARD, PICKUP), judge, facing_sources(layout, cells, PICKUP))


def goto_rule(u, layout: Layout) -> Rule:
    """GoToObject/GoToDoor: ``done`` next to (4-neighbour of) ``target_pos`` wins, elsewhere it loses;
    toggle loses."""
    near = {c for c in _around(layout, _cell(u, u.target_pos)) if _standable(layout, c)}

    def judge(action, state, nxt, base):
        if action == DONE:
            return SUCCESS if nxt[0] >> 2 in near else FAILURE
        return FAILURE if action == TOGGLE else base

    actions = tuple(a for a in object_actions(layout) if a != TOGGLE) + (DONE,)
    return Rule(actions, judge, [(c * 4 + d, 1, DONE) for c in sorted(near) for d in range(4)])


def putnear_rule(u, layout: Layout) -> Rule:
    """PutNear: picking up anything but the object to move loses; a drop while carrying ends the episode,
    won iff the object landed on a cell within one (8-neighbourhood) of ``target_pos``."""
    move = next(i for i, o in enumerate(layout.objects) if o.type == u.move_type and o.color == u.moveColor)
    tx, ty = (int(v) for v in u.target_pos)
    w = u.width

    def judge(action, state, nxt, base):
        if action == PICKUP and nxt[1] != NOTHING and nxt[1] != move:
            return FAILURE
        if action == DROP and state[1] != NOTHING:
            ahead = layout.front[nxt[0]]
            won = nxt[1] == NOTHING and abs(ahead % w - tx) <= 1 and abs(ahead // w - ty) <= 1
            return SUCCESS if won else FAILURE
        return base

    def extra(state):
        return UNREACHABLE if state[2][move] == GONE else (0 if state[1] == move else 1)

    spots = [
        (ty + dy) * w + tx + dx
        for dx in (-1, 0, 1)
        for dy in (-1, 0, 1)
        if 0 <= tx + dx < w and 0 <= (ty + dy) * w + tx + dx < len(layout.kind)
    ]
    spots = [c for c in spots if layout.kind[c] == EMPTY]
    return Rule(object_actions(layout, drop_goal=True), judge, facing_sources(layout, spots, DROP), extra)


def unlock_rule(u, layout: Layout) -> Rule:
    """Unlock: a toggle after which ``env.door`` is open wins."""
    door = layout.doors.index(u.door)
    opens = {i for i, o in enumerate(layout.opens) if door in o}

    def judge(action, state, nxt, base):
        return SUCCESS if action == TOGGLE and nxt[3][door] == OPEN else base

    def extra(state):
        return 0 if state[3][door] != LOCKED or state[1] in opens else (1 + carrying_extra(state))

    return Rule(object_actions(layout), judge, facing_sources(layout, [cell_of(u, u.door)], TOGGLE), extra)


def red_blue_rule(u, layout: Layout) -> Rule:
    """RedBlueDoors: opening the blue door wins if the red one was open before the step, else loses;
    opening the red one while the blue one is open loses."""
    red, blue = layout.doors.index(u.red_door), layout.doors.index(u.blue_door)

    def judge(action, state, nxt, base):
        red_before, blue_before = state[3][red] == OPEN, state[3][blue] == OPEN
        if nxt[3][blue] == OPEN:
            return SUCCESS if red_before else FAILURE
        if nxt[3][red] == OPEN and blue_before:
            return FAILURE
        return base

    def extra(state):
        return 0 if state[3][red] == OPEN else 1

    blue_cell = cell_of(u, u.blue_door)
    return Rule(object_actions(layout), judge, facing_sources(layout, [blue_cell], TOGGLE), extra)
