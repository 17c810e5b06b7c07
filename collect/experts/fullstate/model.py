"""MiniGrid 3.2's ``MiniGridEnv.step`` over a compact full state, read from a live env.

The grid splits into what never changes (walls, floor, goal and lava cells, where the doors are) and what
can: the agent's pose, what it carries, where each movable object is (keys, balls, boxes, and what a box
holds once it is opened) and each door's state. A state is the tuple ``(pose, carried, objects, doors)``:

* ``pose = cell * 4 + direction`` with ``cell = y * width + x`` (MiniGrid's cell order);
* ``carried``: the index of the carried object, ``NOTHING`` if none;
* ``objects``: per object its cell, ``CARRIED``, or ``GONE`` (a toggled box, or contents not yet out);
* ``doors``: per door ``OPEN``, ``CLOSED`` or ``LOCKED`` (MiniGrid's encoding).

The step rules, read from ``minigrid_env.py`` and ``core/world_object.py``: forward enters an empty cell,
floor, an open door, a goal (the episode ends with reward) or lava (it ends without) and is blocked by
walls, closed or locked doors and objects; pickup takes the key, ball or box in front when the hands are
empty; drop puts the carried object on the empty cell in front (not on a door, goal, floor or lava);
toggle opens a closed door, opens a locked one while carrying a key of its colour, closes an open one,
and replaces a box by its contents (or by nothing); done does nothing. The env's own ``step`` override on
top of this is a ``Rule`` (``goals.py``).
"""

from dataclasses import dataclass
from functools import lru_cache

from minigrid.core.world_object import Ball, Box, Door, Floor, Goal, Key, Lava, Wall

from pomdp_datasets.errors import BadInputError

NOTHING, CARRIED, GONE = -1, -1, -2
OPEN, CLOSED, LOCKED = 0, 1, 2  # MiniGrid's door state encoding
EMPTY, WALL, GOAL, LAVA, FLOOR, DOOR = range(6)  # static cell kinds
_STATIC = {Wall: WALL, Goal: GOAL, Lava: LAVA, Floor: FLOOR, Door: DOOR}
_MOVABLE = (Key, Ball, Box)


def door_state(door: Door) -> int:
    """A door's state in MiniGrid's encoding."""
    return OPEN if door.is_open else (LOCKED if door.is_locked else CLOSED)


@dataclass
class Layout:
    """What a state does not hold: the fixed cells, the door and object references, the forward table.

    Attributes:
        width: The grid's width.
        kind: Per cell, its static kind (``EMPTY`` where a movable object or nothing lies).
        door_at: Per cell, the index of the door there, or -1.
        front: Per pose, the cell in front, or -1 outside the grid.
        doors: The ``Door`` objects, in cell order.
        objects: The movable objects: those on the grid in cell order, the carried one, then box contents.
        content: Per object, the index of what it holds (a box), or -1.
        opens: Per object, the door indices a key opens (its colour), else an empty tuple.
    """

    width: int
    kind: list[int]
    door_at: list[int]
    front: tuple[int, ...]
    doors: list[Door]
    objects: list
    content: list[int]
    opens: list[tuple[int, ...]]


@lru_cache(maxsize=64)
def _front_table(width: int, height: int) -> tuple[int, ...]:
    front = []
    for cell in range(width * height):
        x, y = cell % width, cell // width
        for dx, dy in ((1, 0), (0, 1), (-1, 0), (0, -1)):
            fx, fy = x + dx, y + dy
            front.append(fy * width + fx if 0 <= fx < width and 0 <= fy < height else -1)
    return tuple(front)


def build_layout(u) -> Layout:
    """Read the fixed part of an unwrapped env's grid (at reset: every object that can ever exist is there).

    Raises:
        BadInputError: A cell holds an object type this model does not know.
    """
    cells = u.grid.grid
    kind, door_at, doors, objects = [], [], [], []
    for cell in cells:
        t = type(cell)
        door_at.append(len(doors) if t is Door else -1)
        if t is Door:
            doors.append(cell)
        if cell is None or isinstance(cell, _MOVABLE):
            kind.append(EMPTY)
            if cell is not None:
                objects.append(cell)
        elif t in _STATIC:
            kind.append(_STATIC[t])
        else:
            raise BadInputError(f"the full-state planner does not model grid objects of type {t.__name__}")
    if u.carrying is not None:
        objects.append(u.carrying)
    content = _add_contents(objects)
    opens = [
        tuple(i for i, d in enumerate(doors) if d.color == o.color) if isinstance(o, Key) else ()
        for o in objects
    ]
    front = _front_table(u.width, u.height)
    return Layout(u.width, kind, door_at, front, doors, objects, content, opens)


def _add_contents(objects: list) -> list[int]:
    """Append what the boxes hold (boxes in boxes too); return each object's content index."""
    content, i = [], 0
    while i < len(objects):
        inner = objects[i].contains if isinstance(objects[i], Box) else None
        if inner is not None and not isinstance(inner, _MOVABLE):
            raise BadInputError(f"the full-state planner does not model a box holding {type(inner).__name__}")
        content.append(-1 if inner is None else len(objects))
        if inner is not None:
            objects.append(inner)
        i += 1
    return content


def read_state(layout: Layout, u) -> tuple:
    """The env's current full state (``u`` unwrapped), in ``layout``'s indices.

    Raises:
        BadInputError: The grid holds an object that was not there at reset.
    """
    index = {id(o): i for i, o in enumerate(layout.objects)}
    where = [GONE] * len(layout.objects)
    for cell, obj in enumerate(u.grid.grid):
        if obj is not None and isinstance(obj, _MOVABLE):
            if id(obj) not in index:
                raise BadInputError("the grid holds an object the planner did not see at reset")
            where[index[id(obj)]] = cell
    carried = NOTHING
    if u.carrying is not None:
        carried = index[id(u.carrying)]
        where[carried] = CARRIED
    x, y = u.agent_pos
    pose = (int(y) * layout.width + int(x)) * 4 + int(u.agent_dir)
    return pose, carried, tuple(where), tuple(door_state(d) for d in layout.doors)


def matches(layout: Layout, u, state: tuple) -> bool:
    """Is ``state`` the env's current state? (cheaper than ``read_state``: identity checks only)."""
    pose, carried, where, doors = state
    x, y = u.agent_pos
    if (int(y) * layout.width + int(x)) * 4 + int(u.agent_dir) != pose:
        return False
    expect = None if carried == NOTHING else layout.objects[carried]
    if u.carrying is not expect:
        return False
    cells = u.grid.grid
    for obj, cell in zip(layout.objects, where, strict=True):
        if cell >= 0 and cells[cell] is not obj:
            return False
    return all(door_state(d) == s for d, s in zip(layout.doors, doors, strict=True))


LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE, DONE = range(7)  # MiniGrid's Actions
CONTINUE, SUCCESS, FAILURE = 0, 1, 2  # how a step ends: on, with reward, without


def step(layout: Layout, state: tuple, action: int) -> tuple[tuple, int]:
    """One ``MiniGridEnv.step`` without the env's override: ``(next state, outcome)``.

    A step that changes nothing returns ``state`` itself (the search skips it unless a rule ends the
    episode on it). Closing an open door is one of those: no task here is helped by a closed door (a plan
    that closes one and reopens it later, or never, is as good without both toggles: a closed door only
    blocks), so the search never closes one.
    """
    pose, carried, where, doors = state
    d = pose & 3
    if action == LEFT:
        return (pose - d + ((d + 3) & 3), carried, where, doors), CONTINUE
    if action == RIGHT:
        return (pose - d + ((d + 1) & 3), carried, where, doors), CONTINUE
    ahead = layout.front[pose]
    if ahead < 0:
        return state, CONTINUE
    if action == FORWARD:
        return _forward(layout, state, ahead)
    if action == PICKUP:
        if carried != NOTHING or ahead not in where:
            return state, CONTINUE
        j = where.index(ahead)
        return (pose, j, where[:j] + (CARRIED,) + where[j + 1 :], doors), CONTINUE
    if action == DROP:
        if carried == NOTHING or layout.kind[ahead] != EMPTY or ahead in where:
            return state, CONTINUE
        return (pose, NOTHING, where[:carried] + (ahead,) + where[carried + 1 :], doors), CONTINUE
    if action == TOGGLE:
        return _toggle(layout, state, ahead), CONTINUE
    return state, CONTINUE  # done


def _forward(layout: Layout, state: tuple, ahead: int) -> tuple[tuple, int]:
    pose, carried, where, doors = state
    kind = layout.kind[ahead]
    if kind == WALL or ahead in where:
        return state, CONTINUE
    if kind == DOOR and doors[layout.door_at[ahead]] != OPEN:
        return state, CONTINUE
    moved = (ahead << 2 | (pose & 3), carried, where, doors)
    return moved, SUCCESS if kind == GOAL else (FAILURE if kind == LAVA else CONTINUE)


def _toggle(layout: Layout, state: tuple, ahead: int) -> tuple:
    pose, carried, where, doors = state
    i = layout.door_at[ahead]
    if i >= 0:
        s = doors[i]
        if s == CLOSED or (s == LOCKED and carried != NOTHING and i in layout.opens[carried]):
            return pose, carried, where, doors[:i] + (OPEN,) + doors[i + 1 :]
        return state
    if ahead not in where:
        return state
    j = where.index(ahead)
    if not isinstance(layout.objects[j], Box):
        return state
    where = list(where)
    where[j] = GONE
    k = layout.content[j]
    if k >= 0:
        where[k] = ahead
    return pose, carried, tuple(where), doors
