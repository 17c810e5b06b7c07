"""Every layout a task's reset can make, by enumeration where the task has few: each random draw of the
env's generator is tried with each of its values, depth first, so a count is exact; else an estimate from
a sample of seeded resets, stated as such (:func:`count_layouts`).

MiniGrid draws every random choice of a reset through ``np_random.integers(low, high)`` (``_rand_int``,
``_rand_elem``, ``_rand_bool``, ``_rand_pos``). :class:`ScriptedDraws` stands in for ``np_random`` and
answers those draws from a path of choices; :func:`enumerate_layouts` walks every path like an odometer.
Rejection sampling (``place_obj`` re-drawing a position until a free cell comes up, as DoorKey's key and
agent do) would make the tree infinite, so it is given one try: a path whose draw is rejected ends there,
and the sibling paths hold the positions a retry would have reached.
"""

import collections
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from minigrid.minigrid_env import MiniGridEnv

from collect.envs.registry import make_env
from collect.full_state import full_state
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.layouts import layout_id

MAX_PATHS = 200_000  # resets one enumeration may try before it gives up
MAX_DRAWS = 10_000  # draws one scripted reset may make
SAMPLED_RESETS = 2_000  # resets sampled to estimate the layouts of a task too large to enumerate
PROBES = 200  # random paths that estimate the size of a task's draw tree


class ScriptedDraws:
    """An ``np_random`` whose ``integers`` draws follow ``path``, then take their lowest value.

    Attributes:
        path: The choices, extended with ``low`` for each draw past its end (or, given ``extend``, a value
            drawn from it: a random path, for :func:`estimate_paths`).
        ranges: ``(low, high)`` of each draw made, in order.
    """

    def __init__(self, path: list[int], extend: np.random.Generator | None = None):
        self.path, self.ranges, self._extend = list(path), [], extend

    def integers(self, low, high=None, size=None, dtype=np.int64, endpoint=False):
        if size is not None:
            raise NotImplementedError("the enumeration answers single draws only")
        low, high = (0, low) if high is None else (low, high)
        high = high + 1 if endpoint else high
        depth = len(self.ranges)
        if depth >= MAX_DRAWS:  # a generator that re-draws until it likes a value loops on a fixed path
            raise RuntimeError(f"a reset drew more than {MAX_DRAWS:,} values: not enumerable")
        self.ranges.append((int(low), int(high)))
        if depth == len(self.path):
            self.path.append(int(low) if self._extend is None else int(self._extend.integers(low, high)))
        return dtype(self.path[depth])

    def __getattr__(self, name):
        raise NotImplementedError(f"the enumeration cannot answer np_random.{name}: only integers draws")


def initial_state(base: MiniGridEnv) -> np.ndarray:
    """The full state right after a reset, as a dataset stores frame 0 (:mod:`collect.full_state`: with
    what the env hides, so episodes that differ only in the mission's target are different layouts)."""
    return full_state(base)


def _one_try(place_obj: Callable) -> Callable:
    @functools.wraps(place_obj)
    def place(*args, **kwargs):
        return place_obj(*args, **{**kwargs, "max_tries": 0})  # it raises once more than max_tries failed

    return place


def _next_path(path: list[int], ranges: list[tuple[int, int]]) -> list[int] | None:
    """The odometer's next path after one that made the draws ``ranges``; None after the last."""
    path = path[: len(ranges)]
    while path and path[-1] + 1 >= ranges[len(path) - 1][1]:
        path.pop()
    if not path:
        return None
    path[-1] += 1
    return path


def enumerate_layouts(task: str, start: str = "default") -> dict[str, int]:
    """``{layout id: how many draw paths make it}`` over every path of ``task``'s reset from ``start``.

    Raises:
        RuntimeError: The task's generator draws more than ``MAX_PATHS`` paths.
    """
    env = _scripted(task, start)
    base = env.unwrapped
    layouts: dict[str, int] = {}
    path: list[int] | None = []
    for _ in range(MAX_PATHS):
        draws = ScriptedDraws(path)
        if _scripted_reset(env, draws):
            layout = layout_id(initial_state(base))
            layouts[layout] = layouts.get(layout, 0) + 1
        path = _next_path(draws.path, draws.ranges)
        if path is None:
            env.close()
            return layouts
    raise RuntimeError(f"{task} from {start} draws more than {MAX_PATHS:,} paths; not enumerable here")


def reset_layouts(task: str, start: str, seeds: Sequence[int]) -> list[str]:
    """The layout each reset seed makes in ``task`` from ``start``, as a collected episode records it."""
    env = make_env(task, start)
    try:
        return [_reset_layout(env, seed) for seed in seeds]
    finally:
        env.close()


def _reset_layout(env, seed: int) -> str:
    env.reset(seed=int(seed))
    return layout_id(initial_state(env.unwrapped))


class TooFewLayouts(BadInputError):
    """A seed stream ran out of draws before it gave as many eligible episodes as asked (exit code 2)."""


@dataclass(frozen=True)
class SeedDraw:
    """Reset seeds drawn from a stream, keeping those whose layout is eligible.

    Attributes:
        seeds: The kept seeds, in stream order.
        layouts: The layout of each kept seed.
        skipped: How many seeds of the stream were passed over before the last kept one.
    """

    seeds: tuple[int, ...]
    layouts: tuple[str, ...]
    skipped: int


def draw_seeds(
    task: str,
    start: str,
    stream: Callable[[int], Sequence[int]],
    episodes: int,
    eligible: Callable[[str], bool],
    max_draws: int | None = None,
    what: str = "eligible",
) -> SeedDraw:
    """The first ``episodes`` seeds of ``stream`` (prefix-stable: ``stream(n)`` starts with ``stream(m)``
    for ``m < n``) whose reset layout is ``eligible``, trying at most ``max_draws`` seeds
    (``max(10_000, 100 * episodes)`` when None).

    Raises:
        TooFewLayouts: ``max_draws`` seeds gave fewer than ``episodes`` eligible ones; the message has
            the counts and calls the kept ones ``what``.
    """
    max_draws = max(10_000, 100 * episodes) if max_draws is None else max_draws
    env = make_env(task, start)
    seeds: list[int] = []
    layouts: list[str] = []
    tried, count = 0, min(max_draws, episodes)
    try:
        while len(seeds) < episodes and tried < max_draws:
            for seed in list(stream(count))[tried:count]:
                tried += 1
                layout = _reset_layout(env, seed)
                if eligible(layout):
                    seeds.append(int(seed))
                    layouts.append(layout)
                    if len(seeds) == episodes:
                        break
            count = min(max_draws, 2 * count)
    finally:
        env.close()
    if len(seeds) < episodes:
        raise TooFewLayouts(
            f"{task} from {start}: only {len(seeds)} of the first {tried:,} reset seeds are {what} "
            f"({len(set(layouts))} distinct layouts); {episodes} episodes were asked for"
        )
    return SeedDraw(tuple(seeds), tuple(layouts), tried - len(seeds))


def layout_seeds(
    task: str, start: str, stream: Callable[[int], Sequence[int]], episodes: int, eligible=None
) -> list[int]:
    """The first ``episodes`` seeds of ``stream``; with ``eligible`` (a layout predicate), only those whose
    reset layout it keeps (:func:`draw_seeds`), else every seed, no env reset."""
    if eligible is None:
        return [int(seed) for seed in stream(episodes)]
    return list(draw_seeds(task, start, stream, episodes, eligible).seeds)


@dataclass(frozen=True)
class LayoutCount:
    """A task's layouts from one start: all of them, by enumeration, or those a sample of resets made.

    Attributes:
        layouts: The layouts found (every one when ``exact``).
        exact: Counted by enumeration; else estimated from ``resets`` sampled resets.
        resets: The sampled resets behind an estimate (0 when exact).
        estimate: The count: exact, or Chao1's estimate of the total from the sample's singletons and
            doubletons (a lower bound in expectation), or None when no layout came up twice: then all that
            is known is that there are more than the sample held.
    """

    layouts: frozenset[str]
    exact: bool
    resets: int
    estimate: int | None

    def describe(self) -> str:
        """``32 layouts (counted by enumeration)``, ``~5,120 layouts (estimated from 2,000 sampled resets)``
        or ``more than 2,000 layouts (...)``."""
        if self.exact:
            return f"{self.estimate:,} layouts (counted by enumeration)"
        how = f"estimated from {self.resets:,} sampled resets"
        if self.estimate is None:
            return f"more than {len(self.layouts):,} layouts ({how}: none came up twice)"
        return f"~{self.estimate:,} layouts ({how})"


def chao1(counts: Sequence[int]) -> int | None:
    """Chao1's bias-corrected estimate of how many kinds there are, from how often each seen kind was seen;
    None when none was seen twice (the sample then bounds the count from below only)."""
    singletons, doubletons = sum(c == 1 for c in counts), sum(c == 2 for c in counts)
    if singletons and not doubletons:
        return None
    return len(counts) + round(singletons * (singletons - 1) / (2 * (doubletons + 1)))


def _scripted(task: str, start: str):
    env = make_env(task, start)
    env.unwrapped.place_obj = _one_try(env.unwrapped.place_obj)
    return env


def _scripted_reset(env, draws: ScriptedDraws) -> bool:
    """Reset ``env`` on ``draws``; False where a placement's one try was rejected."""
    env.unwrapped.np_random = draws
    try:
        env.reset()
    except RecursionError:  # place_obj's one try was rejected: the siblings cover the retry
        return False
    return True


def estimate_paths(task: str, start: str = "default", probes: int = PROBES) -> float:
    """How many paths :func:`enumerate_layouts` would walk, by Knuth's estimator: along a random path the
    product of every draw's number of values is an unbiased estimate of the tree's leaves; the mean over
    ``probes`` paths (fixed seed, so the same number every run).

    Raises:
        RuntimeError, NotImplementedError: The generator draws what the odometer cannot answer.
    """
    rng = np.random.default_rng(0)
    env = _scripted(task, start)
    total = 0.0
    try:
        for _ in range(probes):
            draws = ScriptedDraws([], extend=rng)
            _scripted_reset(env, draws)
            total += math.prod(float(high - low) for low, high in draws.ranges)  # inf past a float's range
    finally:
        env.close()
    return total / probes


@functools.cache
def count_layouts(task: str, start: str = "default") -> LayoutCount:
    """The layouts of ``task`` from ``start``: by enumeration where its draw tree is estimated to hold at
    most ``MAX_PATHS`` paths (:func:`estimate_paths`), else estimated from ``SAMPLED_RESETS`` seeded resets
    (seeds 0, 1, ...). Computed once per process."""
    try:
        if estimate_paths(task, start) <= MAX_PATHS:
            layouts = enumerate_layouts(task, start)
            return LayoutCount(frozenset(layouts), True, 0, len(layouts))
    except (RuntimeError, NotImplementedError):  # too many paths, or draws the odometer cannot answer
        pass
    sample = collections.Counter(reset_layouts(task, start, range(SAMPLED_RESETS)))
    return LayoutCount(frozenset(sample), False, SAMPLED_RESETS, chao1(list(sample.values())))


def task_layouts(task: str, start: str) -> frozenset[str]:
    """The layouts of ``task`` from ``start`` that :func:`count_layouts` found (all of them where exact)."""
    return count_layouts(task, start).layouts


def check_eligible(task: str, start: str, eligible: Callable[[str], bool], what: str) -> tuple[int, int]:
    """``(eligible layouts, all layouts)`` of ``task`` from ``start``, by enumeration or among a sample.

    Raises:
        TooFewLayouts: No layout is eligible; the message says so plainly, with the counts.
    """
    counted = count_layouts(task, start)
    count = sum(map(eligible, counted.layouts))
    if count == 0:
        raise TooFewLayouts(
            f"{task} from {start} has {counted.describe()} and none of them is {what}: there is no such "
            "episode to draw"
        )
    return count, len(counted.layouts)
