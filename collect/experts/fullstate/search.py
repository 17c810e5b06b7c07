"""A* over the full state, with unit step costs, a bucket queue and a consistent heuristic.

The heuristic is ``h(s) = nav[pose] + extra(s)``, or its max with ``doors.LockBound`` where locked doors
stand between the agent and the end. ``nav`` is the exact number of steps from a pose to
one of the rule's end poses on a *relaxed* grid: walls, lava and the rule's blocked cells stay, every
door is open and no object is in the way (one backward breadth-first search, ``gridbfs.solve_layer``).
Each real step moves the pose along a relaxed edge or not at all, so ``nav`` falls by at most one per
step; ``extra`` (steps owed beyond moving, e.g. emptying the hands) changes only on steps that leave the
pose alone, by at most one. So ``h`` is consistent, A* pops every state at its optimal cost, and the
first success popped is a shortest solution. A success is queued as a node of its own at its cost, so it
is taken only once no cheaper state is left open. The loop itself (``best_first``) also serves searches
whose heuristic is admissible but not consistent (``sequences.py``): a state found again more cheaply is
opened again.

Ties within an ``f`` bucket go last in, first out: the deepest state first, which reaches the end of an
f-optimal path without widening the front.
"""

from collect.experts.fullstate.goals import UNREACHABLE, Rule
from collect.experts.fullstate.model import CONTINUE, LAVA, SUCCESS, WALL, Layout, step
from collect.experts.gridbfs import solve_layer

_END = "end"


class Capped(Exception):
    """The search reached its ``max_expanded`` without an answer."""


def relaxed_free(layout: Layout, blocked=()) -> list[bool]:
    """The relaxed grid's standable cells: not a wall, lava, a ``blocked`` cell (a rule's), or the border."""
    width, kind = layout.width, layout.kind
    height = len(kind) // width
    free = [k not in (WALL, LAVA) for k in kind]
    for cell in blocked:
        free[cell] = False
    for x in range(width):  # the border blocked, so that every free cell has four neighbours
        free[x] = free[(height - 1) * width + x] = False
    for y in range(height):
        free[y * width] = free[y * width + width - 1] = False
    return free


def relaxed_distance(layout: Layout, rule: Rule, free: list[bool]) -> list[int]:
    """``nav``: per pose, steps to an end pose of ``rule`` on the relaxed grid (``UNREACHABLE`` if none)."""
    sources = [s for s in rule.sources if free[s[0] >> 2]]
    return solve_layer(layout.width, free, sources).dist


def heuristic(nav: list[int], rule: Rule, state: tuple, bound=None) -> int:
    """``h(state)``: a lower bound on the steps to the end of the task."""
    h = nav[state[0]]
    h = h if rule.extra is None else h + rule.extra(state)
    return h if bound is None else max(h, bound(state))


def shortest_plan(
    layout: Layout, rule: Rule, nav: list[int], start: tuple, limit: int, bound=None, max_expanded=None
):
    """A shortest successful action sequence from ``start`` within ``limit`` steps.

    Args:
        layout: The env's fixed part.
        rule: The task's rule.
        nav: ``relaxed_distance(layout, rule)``.
        start: The current full state.
        limit: The steps left before the env truncates the episode.
        bound: A second consistent lower bound (``doors.LockBound``), or ``None``.
        max_expanded: Give up (raise ``Capped``) after expanding this many states; ``None``: no cap.

    Returns:
        ``(states, actions)``: ``actions[i]`` is taken in ``states[i]``, the last one ends the episode with
        success; or ``None`` if no success is reachable within ``limit`` steps.

    Raises:
        Capped: ``max_expanded`` states were expanded first.
    """

    def expand(s, g, f, frontier):
        _expand(layout, rule, (nav, bound), s, g, f, limit, frontier)

    return best_first(start, heuristic(nav, rule, start, bound), expand, limit, max_expanded)


class Frontier:
    """A*'s open list: one list per ``f`` value (made as far as a push needs: a limit may be thousands of
    steps), the best cost found per state and each state's parent ``(state, action)``."""

    def __init__(self):
        self.lists: list[list] = []
        self.best: dict = {}
        self.parent: dict = {}

    def push(self, f: int, g: int, state, parent) -> None:
        while len(self.lists) <= f:
            self.lists.append([])
        self.lists[f].append((g, state))
        self.best[state] = g
        self.parent[state] = parent

    def end(self, s, a, g: int) -> None:
        """A success reached by ``a`` from ``s`` at cost ``g``: queued at ``f = g``, kept if cheapest."""
        if _END not in self.parent or self.parent[_END][2] > g:
            self.parent[_END] = (s, a, g)
            while len(self.lists) <= g:
                self.lists.append([])
            self.lists[g].append((g, _END))


def best_first(start, h0: int, expand, limit: int, max_expanded=None):
    """A* over any states, from ``start`` with ``h(start) = h0``, within ``limit`` steps.

    ``expand(state, g, f, frontier)`` pushes the successors of a state popped at cost ``g`` from bucket
    ``f`` (``Frontier.push`` at ``f`` at least: the pop order must not go back) and its successes
    (``Frontier.end``). A state found again at a lower cost is opened again, so an admissible heuristic
    that is not consistent still gives a shortest solution; with a consistent one no state is reopened.

    Returns / Raises: as ``shortest_plan``.
    """
    if h0 > limit:
        return None
    frontier = Frontier()
    frontier.push(h0, 0, start, None)
    best, parent, lists = frontier.best, frontier.parent, frontier.lists
    expanded, cap = 0, UNREACHABLE if max_expanded is None else max_expanded
    f = h0
    while f < len(lists):
        bucket = lists[f]
        while bucket:
            g, s = bucket.pop()
            if s is _END:
                return _unwind(parent, g)
            if best[s] != g:  # found again more cheaply since it was queued
                continue
            expanded += 1
            if expanded > cap:
                raise Capped
            expand(s, g, f, frontier)
        f += 1
    return None


def _expand(layout, rule, bounds, s, g, fcur, limit, frontier) -> None:
    judge, extra = rule.judge, rule.extra
    nav, bound = bounds
    best = frontier.best
    ng = g + 1
    for a in rule.actions:
        nxt, outcome = step(layout, s, a)
        if judge is not None:
            outcome = judge(a, s, nxt, outcome)
        if outcome == SUCCESS:
            if ng <= limit:
                frontier.end(s, a, ng)
            continue
        if outcome != CONTINUE or nxt is s:
            continue
        known = best.get(nxt)
        if known is not None and known <= ng:
            continue
        h = nav[nxt[0]] + (0 if extra is None else extra(nxt))
        if bound is not None and h <= limit - ng:
            h = max(h, bound(nxt))
        f = ng + h
        if f > limit:
            continue
        frontier.push(max(f, fcur), ng, nxt, (s, a))


def _unwind(parent: dict, g: int) -> tuple[list, list]:
    s, a, _ = parent[_END]
    states, actions = [s], [a]
    while parent[s] is not None:
        s, a = parent[s]
        states.append(s)
        actions.append(a)
    states.reverse()
    actions.reverse()
    return states, actions


__all__ = [
    "UNREACHABLE",
    "Capped",
    "Frontier",
    "best_first",
    "heuristic",
    "relaxed_distance",
    "relaxed_free",
    "shortest_plan",
]
