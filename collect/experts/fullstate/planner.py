"""The full-state planner: plan once per episode at ``reset``, follow the plan, replan when off it."""

from collect.experts.fullstate.goals import UNREACHABLE, make_rule
from collect.experts.fullstate.model import build_layout, matches, read_state
from collect.experts.fullstate.search import relaxed_distance, shortest_plan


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

    def reset(self, env) -> None:
        """Plan the episode that ``env`` (gymnasium or unwrapped) was just reset to.

        Raises:
            BadInputError: The env's class is not served.
        """
        u = env.unwrapped
        self._u, self._grid = u, u.grid
        self._layout = build_layout(u)
        self._rule = make_rule(u, self._layout)
        self._nav = relaxed_distance(self._layout, self._rule)
        self._index: dict[tuple, int] | None = None
        self._plan(read_state(self._layout, u))

    def act(self, env) -> int:
        """The next action of a shortest solution from the env's current state.

        Raises:
            RuntimeError: No success is reachable within the steps left.
        """
        i = self._locate(env.unwrapped)
        if i < 0:
            raise RuntimeError("full-state planner: no success is reachable in the steps left")
        self._next = i + 1
        return self._actions[i]

    def value(self, env) -> int:
        """Steps of a shortest solution from the env's current state (``UNREACHABLE`` if none in time)."""
        i = self._locate(env.unwrapped)
        return UNREACHABLE if i < 0 else len(self._actions) - i

    @property
    def plan(self) -> list[int]:
        """The actions of the current plan, from its first state."""
        return list(self._actions)

    def _locate(self, u) -> int:
        """The plan index of the env's state (planning again if off the plan); -1 if no plan exists."""
        if u.grid is not self._grid:  # a reset we were not told about
            self.reset(u)
        left = u.max_steps - u.step_count
        i = self._next
        if i < len(self._states) and matches(self._layout, u, self._states[i]):
            return i if len(self._actions) - i <= left else -1
        state = read_state(self._layout, u)
        if self._index is None:
            self._index = {s: k for k, s in enumerate(self._states)}
        i = self._index.get(state, -1)
        if i >= 0 and len(self._actions) - i <= left:
            return i
        return self._plan(state)

    def _plan(self, state: tuple) -> int:
        u = self._u
        found = shortest_plan(self._layout, self._rule, self._nav, state, u.max_steps - u.step_count)
        self._states, self._actions = found if found is not None else ([], [])
        self._index, self._next = None, 0
        return 0 if found is not None else -1
