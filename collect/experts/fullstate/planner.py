"""The full-state planner: plan once per episode at ``reset``, follow the plan, replan when off it."""

from functools import partial

from collect.experts.fullstate.doors import LockBound
from collect.experts.fullstate.goals import UNREACHABLE
from collect.experts.fullstate.model import LOCKED, build_layout, door_state, matches, read_state
from collect.experts.fullstate.rules import make_rule
from collect.experts.fullstate.search import Capped, relaxed_distance, relaxed_free, shortest_plan
from collect.experts.fullstate.sequences import Instruction

PLAIN_EXPANSIONS = 400
SEQUENCE_EXPANSIONS = 100_000  # ~10 s here; levels measured to pass it are refused (dp.DP_REFUSED)
CACHE_SIZE = 256
PAST_LIMIT_CELLS = 100  # act(past_limit=True): steps left per grid cell, far past any shortest solution


class FullStatePlanner:
    """Shortest solutions of a deterministic MiniGrid task from the env's current full state.

    ``reset(env)`` reads the layout, the task's rule (by the env's class) and plans; ``act(env)`` returns
    the next planned action while the env is in a planned state, else plans again from where it is.
    """

    def __init__(self):
        self._u = None
        self._states: list[tuple] = []
        self._actions: list[int] = []
        self._next = 0
        self._cache: dict[tuple, tuple[list[bool], list[int]]] = {}

    def reset(self, env) -> None:
        """Plan the episode that ``env`` (gymnasium or unwrapped) was just reset to.

        Raises:
            BadInputError: The env's class is not served.
            RuntimeError: As ``act``: the search for put next or a sequence passed its cap.
        """
        u = env.unwrapped
        self._u, self._grid = u, u.grid
        self._layout = build_layout(u)
        self._rule = make_rule(u, self._layout)
        self._index: dict[tuple, int] | None = None
        if isinstance(self._rule, Instruction):  # put next, sequences: the state holds the progress
            self._read, self._matches = self._rule.read, self._rule.matches
            self._plan(self._read(u), u.max_steps - u.step_count)
            return
        self._read, self._matches = partial(read_state, self._layout), partial(matches, self._layout)
        free, self._nav = self._relaxed()
        self._bound = None
        if self._rule.hands is not None and any(door_state(d) == LOCKED for d in self._layout.doors):
            ends = {s[0] >> 2 for s in self._rule.sources}
            self._bound = LockBound(self._layout, free, self._nav, ends, self._rule.hands)
        self._plan(self._read(u), u.max_steps - u.step_count)

    def act(self, env, past_limit: bool = False) -> int:
        """The next action of a shortest solution from the env's current state.

        Args:
            env: The env (gymnasium or unwrapped), in the episode ``reset`` planned.
            past_limit: Plan as if the episode had ``PAST_LIMIT_CELLS`` steps a cell left, not the steps
                its limit leaves: what a shortest solution does from a state the limit has doomed (a
                label for a learner's state, where the learner spent the steps).

        Raises:
            RuntimeError: No success is reachable within the steps left, or (put next, sequences) none was
                found within ``SEQUENCE_EXPANSIONS`` states.
        """
        i = self._locate(env.unwrapped, past_limit)
        if i < 0:
            raise RuntimeError("full-state planner: no success is reachable in the steps left")
        self._next = i + 1
        return self._actions[i]

    def value(self, env) -> int:
        """Steps of a shortest solution from the env's current state (``UNREACHABLE`` if none in time)."""
        i = self._locate(env.unwrapped, False)
        return UNREACHABLE if i < 0 else len(self._actions) - i

    @property
    def plan(self) -> list[int]:
        """The actions of the current plan, from its first state."""
        return list(self._actions)

    def _locate(self, u, past_limit: bool) -> int:
        """The plan index of the env's state (planning again if off the plan); -1 if no plan exists."""
        if u.grid is not self._grid:  # a reset we were not told about
            self.reset(u)
        left = PAST_LIMIT_CELLS * u.width * u.height if past_limit else u.max_steps - u.step_count
        i = self._next
        if i < len(self._states) and self._matches(u, self._states[i]):
            return i if len(self._actions) - i <= left else -1
        state = self._read(u)
        if self._index is None:
            self._index = {s: k for k, s in enumerate(self._states)}
        i = self._index.get(state, -1)
        if i >= 0 and len(self._actions) - i <= left:
            return i
        return self._plan(state, left)

    def _relaxed(self) -> tuple[list[bool], list[int]]:
        """The relaxed grid and distance, cached by what they depend on (a fixed layout plans once)."""
        layout, rule = self._layout, self._rule
        key = (layout.width, tuple(layout.kind), tuple(rule.sources), rule.blocked)
        if key not in self._cache:
            if len(self._cache) >= CACHE_SIZE:
                self._cache.clear()
            free = relaxed_free(layout, rule.blocked)
            self._cache[key] = free, relaxed_distance(layout, rule, free)
        return self._cache[key]

    def _search(self, state: tuple, left: int):
        """A* with the plain heuristic first: where it takes more than ``PLAIN_EXPANSIONS`` states and a
        lock bound exists, again with the bound (dearer per state, far fewer states behind locked doors)."""
        if isinstance(self._rule, Instruction):
            try:
                return self._rule.plan(state, left, SEQUENCE_EXPANSIONS)
            except Capped:
                raise RuntimeError(
                    f"full-state planner: no plan within {SEQUENCE_EXPANSIONS:,} states for "
                    f"{self._u.mission!r}; benchmarks/babyai_check.py measures how often a level needs more"
                ) from None
        args = (self._layout, self._rule, self._nav, state, left)
        if self._bound is None:
            return shortest_plan(*args)
        try:
            return shortest_plan(*args, max_expanded=PLAIN_EXPANSIONS)
        except Capped:
            return shortest_plan(*args, bound=self._bound)

    def _plan(self, state: tuple, left: int) -> int:
        found = self._search(state, left)
        self._states, self._actions = found if found is not None else ([], [])
        self._index, self._next = None, 0
        return 0 if found is not None else -1
