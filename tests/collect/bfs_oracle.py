"""An independent optimum for tests: breadth-first search over copies of the real env, stepped for real.

It shares no code with ``collect.experts``: states are whole env copies, successors come from the env's
own ``step``, and states are told apart by hashing the full grid encoding, the agent's pose and what it
carries. Two shortcuts keep it fast, neither of which models the dynamics: the copies skip building
observations (``step`` never reads them), and a copy is one level deep where ``step`` only rebinds
attributes: the env, the grid's cell list, each object that is not a wall or goal (``step`` never
changes those) and the carried one are copied; their attribute values are shared. The env's own
references to grid objects (``self.obj``, ``self.door``, ``self.red_door``, ...) are pointed at the copies,
so that the env's ``step`` override judges the copy's objects, not the root's. A BabyAI level's verifier
holds its own references (to the env and the described objects) and state, so there every child is a
``copy.deepcopy`` (``clone=copy.deepcopy``): slower, and still the env's own ``step``.
"""

import copy

from minigrid.core.world_object import Goal, Lava, Wall, WorldObj

ALL_ACTIONS = tuple(range(7))
NO_DROP = (0, 1, 2, 3, 5)  # left, right, forward, pickup, toggle: without drop and done
_IMMUTABLE = (Wall, Goal, Lava)


def state_key(env) -> tuple:
    """A hashable key of the full state (grid, agent pose, carried object)."""
    u = env.unwrapped
    carrying = None if u.carrying is None else u.carrying.encode()
    cells = tuple([None if c is None else c.encode() for c in u.grid.grid])
    return tuple(int(v) for v in u.agent_pos), int(u.agent_dir), carrying, cells


def _verifier_key(instr) -> tuple:
    """What a BabyAI instruction's verifier holds between steps: progress flags, object cells, hands."""
    parts = []
    for name in ("a_done", "b_done", "lastStepMatch"):
        parts.append(getattr(instr, name, None))
    carried = getattr(instr, "preCarrying", None)
    parts.append(None if carried is None else carried.encode())
    for name in ("desc", "desc_move", "desc_fixed"):
        desc = getattr(instr, name, None)
        if desc is not None:
            parts.append(tuple(tuple(int(v) for v in p) for p in desc.obj_poss))
    for name in ("instr_a", "instr_b"):
        if hasattr(instr, name):
            parts.append(_verifier_key(getattr(instr, name)))
    return tuple(parts)


def babyai_state_key(env) -> tuple:
    """``state_key`` plus the level's verifier state: two grids alike can differ in what is done."""
    return state_key(env), _verifier_key(env.unwrapped.instrs)


def _shallow(obj: WorldObj) -> WorldObj:
    """``copy.copy(obj)`` for a plain world object (no ``__copy__``, ``__getstate__`` or slots), faster."""
    child = object.__new__(type(obj))
    child.__dict__.update(obj.__dict__)
    return child


def _clone(env):
    """A copy that a ``step`` can change without touching ``env``."""
    child = copy.copy(env)
    child.grid = copy.copy(env.grid)
    cells = list(env.grid.grid)
    copies = {}
    for i in [i for i, c in enumerate(cells) if c is not None and not isinstance(c, _IMMUTABLE)]:
        original = cells[i]
        cells[i] = copies[id(original)] = _shallow(original)
    child.grid.grid = cells
    if env.carrying is not None:
        child.carrying = copies[id(env.carrying)] = _shallow(env.carrying)
    for name, value in vars(env).items():
        if isinstance(value, WorldObj) and id(value) in copies:
            setattr(child, name, copies[id(value)])
    return child


def shortest_solution(
    env, actions: tuple[int, ...] = ALL_ACTIONS, max_depth: int = 200, clone=_clone, key=state_key
) -> int | None:
    """The fewest steps from the env's current state to a successful end (positive reward).

    Args:
        env: A reset (gymnasium or unwrapped) MiniGrid env; it is not changed.
        actions: The actions to try in every state.
        max_depth: Give up beyond this many steps.
        clone: Makes a child that a ``step`` can change without touching its parent.
        key: Tells states apart (``babyai_state_key`` where a verifier holds state of its own).

    Returns:
        The optimal number of steps, or ``None`` if no success is reachable within ``max_depth``.
    """
    root = copy.deepcopy(env.unwrapped)
    root.render_mode = None
    root.gen_obs = lambda: None

    seen = {key(root)}
    frontier = [root]
    for depth in range(1, max_depth + 1):
        nxt = []
        for parent in frontier:
            for a in actions:
                child = clone(parent)
                _, reward, terminated, truncated, _ = child.step(a)
                if terminated:
                    if reward > 0:
                        return depth
                    continue
                if truncated:
                    continue
                seen_as = key(child)
                if seen_as not in seen:
                    seen.add(seen_as)
                    nxt.append(child)
        if not nxt:
            return None
        frontier = nxt
    return None
