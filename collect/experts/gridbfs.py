"""Shortest paths to a goal over a MiniGrid navigation layer: the states (cell, direction) of one fixed grid.

A state is ``s = cell * 4 + direction`` with ``cell = y * width + x`` (MiniGrid's own cell order) and
directions 0=east, 1=south, 2=west, 3=north. Within a layer only left, right and forward act; every way
out of the layer (entering a goal cell, picking up, toggling) is a *source*: a state with a known cost to
go and the action that achieves it. ``solve_layer`` runs one backward breadth-first search from all the
sources at once, so its result answers every state of the layer, not just the start.
"""

from dataclasses import dataclass

LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE, DONE = range(7)  # MiniGrid's Actions
UNREACHABLE = 1 << 30


def steps(width: int) -> tuple[int, int, int, int]:
    """The cell offset of one forward move, per direction."""
    return 1, width, -1, -width


@dataclass(frozen=True)
class Layer:
    """The solved layer.

    Attributes:
        dist: Steps to the goal per state (``UNREACHABLE`` if the goal cannot be reached).
        action: The first action of one shortest solution per state (``-1`` if unreachable).
    """

    dist: list[int]
    action: list[int]


def solve_layer(width: int, free: list[bool], sources: list[tuple[int, int, int]]) -> Layer:
    """Solve one layer by a backward multi-source breadth-first search (Dial's buckets for the sources).

    Args:
        width: The grid's width.
        free: Per cell: can the agent stand there (and stay in the episode)? The border must be False.
        sources: ``(state, cost, action)`` exits from the layer.

    Returns:
        The steps to go and an optimal action for every state of the layer.
    """
    n = len(free) * 4
    dist = [UNREACHABLE] * n
    action = [-1] * n
    buckets: dict[int, list[int]] = {}
    for s, cost, a in sources:
        if cost < dist[s]:
            dist[s], action[s] = cost, a
            buckets.setdefault(cost, []).append(s)
    step = steps(width)
    k, frontier = 0, []
    while frontier or buckets:
        if not frontier:
            k = min(buckets)
            frontier = buckets.pop(k)
        nk = k + 1
        nxt = buckets.pop(nk, [])
        for s in frontier:
            if dist[s] != k:  # improved since it was queued
                continue
            d = s & 3
            base = s - d
            p = base + ((d + 1) & 3)  # turning left from d+1 faces d
            if dist[p] > nk:
                dist[p], action[p] = nk, LEFT
                nxt.append(p)
            p = base + ((d + 3) & 3)
            if dist[p] > nk:
                dist[p], action[p] = nk, RIGHT
                nxt.append(p)
            c = (s >> 2) - step[d]
            if free[c]:
                p = (c << 2) | d
                if dist[p] > nk:
                    dist[p], action[p] = nk, FORWARD
                    nxt.append(p)
        frontier, k = nxt, nk
    return Layer(dist, action)


def facing(width: int, free: list[bool], target: int) -> list[int]:
    """The free-cell states that face cell ``target`` (where forward, pickup or toggle acts on it)."""
    out = []
    for d, off in enumerate(steps(width)):
        c = target - off
        if free[c]:
            out.append((c << 2) | d)
    return out
