"""A2D's reward-learnable copy of MiniGrid Memory: the learner's information state and a learned reward on it.

## State

The learner sees a 7x7 egocentric view. What it can know of the full state is its pose (the view and its
history pin it down) and what it has seen of the cue, the only way to tell which choice object is right.
The learnable env is indexed by that *information state*

    s = (x, y, direction, m),   index  ((y * width + x) * 4 + direction) * (memory_cap + 1) + m

where ``m`` is the cue's age: 0 if the cue cell has not been visible (inside the view and not occluded,
MiniGrid's own ``gen_obs_grid`` visibility) in any observation of the episode so far, the current one
included; else ``1 + `` the steps since it was last visible, capped at ``memory_cap``. So ``m = 1``: in view
now. ``memory_cap = 1`` is the plain "seen the cue yet" flag; a larger cap lets the reward tell a cue seen
just now from one seen long ago, which matters for a learner whose memory is short. The goal identity is
*not* in ``s``: episodes that differ only in which object is right share every ``s``.

## Reward and update

``LearnedReward`` holds one value ``R(s)`` per information state (0 where the learner never was). It is
learned from the learner's real episodes: a trajectory ``s_0 .. s_T`` (``s_T`` the state the last action
entered: a choice cell, or where it was cut off) with rewards ``r_1 .. r_T`` that are MiniGrid's own except
that the wrong terminal gives ``wrong_reward`` (< 0) instead of 0 (a timeout gives 0), is credited
backward:

    R_T = r_T,   R_t = r_t + gamma * R_{t+1}   (r_t = 0 for t < T: Memory pays only at the end)

which is the study's ``R(s_t) = gamma * R(s_{t-1}) + r`` with ``t`` counted from the episode's end. Every
state visited in a batch of trajectories then moves toward the mean of its credits,
``R(s) <- (1 - alpha) * R(s) + alpha * mean(R_t over the visits to s)``, or that mean itself at a state's
first visits; unvisited states keep their value.
So ``R(s)`` estimates the learner's own discounted return from ``s``: high where the learner finishes well,
about ``(success - 1) / 2`` where it can only guess, ``wrong_reward`` on the wrong terminal.

## The env

``LearnableMemoryEnv`` wraps a Memory env and pays the learned reward instead of MiniGrid's, once, when
its episode ends: ``wrong_reward`` on entering the wrong choice cell, ``R(s')`` on entering the right one,
or ``R(s)`` of the state the episode is *handed over* in: after ``horizon`` steps, or earlier when the
agent hands over (the ``handover()`` call; the A2D expert's "go"). Its optimal policy is
``collect.experts.look_planner.LookPlanner``, a finite-horizon DP: it ends the look phase where the
learner does best.
"""

import hashlib
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from minigrid.envs import MemoryEnv

from collect.experts.gridbfs import FORWARD, LEFT, RIGHT, steps
from pomdp_datasets.errors import BadInputError

MOVES = (LEFT, RIGHT, FORWARD)  # the only Memory actions that change the state
WALK, END_SUCCESS, END_FAILURE = 0, 1, 2
LAYOUT_CACHE = 64
DEFAULT_MEMORY_CAP = 8


def info_state(width: int, x: int, y: int, direction: int, m: int, memory_cap: int) -> int:
    """The index of information state ``(x, y, direction, m)``."""
    return ((y * width + x) * 4 + direction) * (memory_cap + 1) + m


def decode_state(width: int, s: int, memory_cap: int) -> tuple[int, int, int, int]:
    """``(x, y, direction, m)`` of an index."""
    pose, m = divmod(s, memory_cap + 1)
    cell, direction = divmod(pose, 4)
    return cell % width, cell // width, direction, m


def next_memory(m: int, visible: bool, memory_cap: int) -> int:
    """The cue's age after a step to a pose from which it is ``visible`` (or not)."""
    if visible:
        return 1
    return 0 if m == 0 else min(m + 1, memory_cap)


@dataclass(frozen=True)
class MemoryLayout:
    """What the learnable env needs of one Memory layout: free cells, the choice cells, cue visibility.

    Attributes:
        width: Grid width.
        height: Grid height.
        free: Per cell: the agent can stand there (choice cells included).
        success: Cell index of the matching object's cell.
        failure: Cell index of the other object's cell.
        visible: Per pose ``cell * 4 + direction``: the cue is visible from there.
    """

    width: int
    height: int
    free: tuple[bool, ...]
    success: int
    failure: int
    visible: tuple[bool, ...]

    def move(self, pose: int, action: int) -> int:
        """The pose after a left, right or forward (forward into a wall or object stays)."""
        cell, d = divmod(pose, 4)
        if action == LEFT:
            d = (d + 3) & 3
        elif action == RIGHT:
            d = (d + 1) & 3
        else:
            ahead = cell + steps(self.width)[d]
            if self.free[cell] and self.free[ahead]:  # the border is never free
                cell = ahead
        return cell * 4 + d

    def end(self, pose: int) -> int:
        cell = pose // 4
        return END_SUCCESS if cell == self.success else END_FAILURE if cell == self.failure else WALK


_LAYOUTS: dict[tuple, MemoryLayout] = {}


def memory_layout(env) -> MemoryLayout:
    """The layout of the Memory episode ``env`` was reset to (cached by walls, objects and goal).

    Visibility is MiniGrid's own: ``gen_obs_grid`` from every pose (the agent is put back afterwards).

    Raises:
        BadInputError: ``env`` is not a MiniGrid Memory env.
    """
    u = env.unwrapped
    if not isinstance(u, MemoryEnv):
        raise BadInputError(f"the learnable env needs a MiniGrid Memory env, not {type(u).__name__}")
    width, height = u.width, u.height
    types = tuple(type(c).__name__ for c in u.grid.grid)
    success = u.success_pos[1] * width + u.success_pos[0]
    failure = u.failure_pos[1] * width + u.failure_pos[0]
    key = (width, height, u.agent_view_size, types, success, failure)
    layout = _LAYOUTS.get(key)
    if layout is not None:
        return layout
    cue = (1, height // 2 - 1)
    free = [t == "NoneType" for t in types]
    for x in range(width):
        free[x] = free[(height - 1) * width + x] = False
    for y in range(height):
        free[y * width] = free[y * width + width - 1] = False
    visible = [False] * (width * height * 4)
    pos, direction = u.agent_pos, u.agent_dir
    try:
        for cell in range(width * height):
            if not free[cell]:
                continue
            for d in range(4):
                u.agent_pos, u.agent_dir = np.array((cell % width, cell // width)), d
                view = u.relative_coords(*cue)
                if view is not None:
                    _, mask = u.gen_obs_grid()
                    visible[cell * 4 + d] = bool(mask[view])
    finally:
        u.agent_pos, u.agent_dir = pos, direction
    layout = MemoryLayout(width, height, tuple(free), success, failure, tuple(visible))
    if len(_LAYOUTS) >= LAYOUT_CACHE:
        _LAYOUTS.clear()
    _LAYOUTS[key] = layout
    return layout


class CueTracker:
    """Follows one episode's information state from the env: call ``reset`` after reset, ``step`` after
    every step (whoever acted)."""

    def __init__(self, memory_cap: int = DEFAULT_MEMORY_CAP):
        self.memory_cap = memory_cap
        self.layout: MemoryLayout | None = None
        self.m = 0
        self.state = 0

    def _pose(self, env) -> int:
        u = env.unwrapped
        x, y = (int(v) for v in u.agent_pos)
        return (y * u.width + x) * 4 + int(u.agent_dir)

    def reset(self, env) -> int:
        self.layout = memory_layout(env)
        pose = self._pose(env)
        self.m = 1 if self.layout.visible[pose] else 0
        self.state = pose * (self.memory_cap + 1) + self.m
        return self.state

    def step(self, env) -> int:
        pose = self._pose(env)
        self.m = next_memory(self.m, self.layout.visible[pose], self.memory_cap)
        self.state = pose * (self.memory_cap + 1) + self.m
        return self.state


@dataclass(frozen=True)
class Trajectory:
    """One learner episode in information states: ``states`` ``s_0 .. s_T`` and ``rewards`` ``r_1 .. r_T``."""

    states: tuple[int, ...]
    rewards: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.states) != len(self.rewards) + 1 or not self.rewards:
            raise ValueError(
                f"a trajectory needs T >= 1 rewards and T + 1 states, got {len(self.rewards)} and "
                f"{len(self.states)}"
            )

    @classmethod
    def from_outcome(
        cls, states: Sequence[int], success_reward: float, success: bool, wrong: bool, wrong_reward: float
    ) -> "Trajectory":
        """A Memory episode: 0 until the end, then the success reward, ``wrong_reward`` or 0 (timeout)."""
        last = success_reward if success else wrong_reward if wrong else 0.0
        return cls(tuple(states), (0.0,) * (len(states) - 2) + (float(last),))


@dataclass
class LearnedReward:
    """The learned state reward ``R(s)`` (see the module docstring for the state and the update).

    Attributes:
        width: Grid width the indices are for.
        memory_cap: The cap of the cue's age ``m`` (1: seen or not).
        gamma: Discount of the backward credit (the study needs > 0.9).
        alpha: Step size of the update toward this batch's mean credit (1: replace).
        wrong_reward: Reward of the wrong terminal (< 0).
        values: ``R(s)`` per visited information state.
        visits: Visits per state, summed over every update.
    """

    width: int
    memory_cap: int = DEFAULT_MEMORY_CAP
    gamma: float = 0.95
    alpha: float = 1.0
    wrong_reward: float = -1.0
    values: dict[int, float] = field(default_factory=dict)
    visits: dict[int, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.memory_cap, int) or self.memory_cap < 1:
            raise BadInputError(f"bad memory_cap {self.memory_cap!r}; it must be a whole number >= 1")
        if not 0 < self.gamma <= 1:
            raise BadInputError(f"bad gamma {self.gamma!r}; it must be in (0, 1]")
        if not 0 < self.alpha <= 1:
            raise BadInputError(f"bad alpha {self.alpha!r}; it must be in (0, 1]")
        if not self.wrong_reward < 0:
            raise BadInputError(f"bad wrong_reward {self.wrong_reward!r}; it must be < 0")

    def __call__(self, s: int) -> float:
        return self.values.get(s, 0.0)

    def state(self, x: int, y: int, direction: int, m: int) -> int:
        return info_state(self.width, x, y, direction, m, self.memory_cap)

    def credits(self, trajectory: Trajectory) -> list[float]:
        """``R_t`` for ``t = 0 .. T``: ``R_T = r_T``, ``R_t = r_t + gamma * R_{t+1}`` (``r_0 = 0``)."""
        rewards = (0.0, *trajectory.rewards)
        out = [0.0] * len(rewards)
        running = 0.0
        for t in range(len(rewards) - 1, -1, -1):
            running = rewards[t] + self.gamma * running
            out[t] = running
        return out

    def update(self, trajectories: Iterable[Trajectory]) -> int:
        """Move every visited state toward its mean credit over ``trajectories``; returns states updated."""
        sums: dict[int, float] = {}
        counts: dict[int, int] = {}
        for trajectory in trajectories:
            for s, credit in zip(trajectory.states, self.credits(trajectory), strict=True):
                sums[s] = sums.get(s, 0.0) + credit
                counts[s] = counts.get(s, 0) + 1
        for s, total in sums.items():
            mean = total / counts[s]
            old = self.values.get(s)
            self.values[s] = mean if old is None else (1 - self.alpha) * old + self.alpha * mean
            self.visits[s] = self.visits.get(s, 0) + counts[s]
        return len(sums)

    def to_dict(self) -> dict:
        """JSON-able; states keyed ``"x,y,direction,m"``, values rounded to 1e-6."""
        keys = {s: ",".join(map(str, decode_state(self.width, s, self.memory_cap))) for s in self.values}
        order = sorted(self.values)
        return {
            "width": self.width,
            "memory_cap": self.memory_cap,
            "gamma": self.gamma,
            "alpha": self.alpha,
            "wrong_reward": self.wrong_reward,
            "values": {keys[s]: round(self.values[s], 6) for s in order},
            "visits": {keys[s]: self.visits.get(s, 0) for s in order},
        }

    @classmethod
    def from_dict(cls, data: dict) -> "LearnedReward":
        """Inverse of :meth:`to_dict`.

        Raises:
            BadInputError: A malformed table.
        """
        try:
            width, cap = int(data["width"]), int(data.get("memory_cap", DEFAULT_MEMORY_CAP))

            def index(key: str) -> int:
                x, y, d, m = (int(v) for v in key.split(","))
                if not 0 <= m <= cap:
                    raise ValueError(f"state {key!r} has m > memory_cap {cap}")
                return info_state(width, x, y, d, m, cap)

            return cls(
                width=width,
                memory_cap=cap,
                gamma=float(data.get("gamma", 0.95)),
                alpha=float(data.get("alpha", 1.0)),
                wrong_reward=float(data.get("wrong_reward", -1.0)),
                values={index(k): float(v) for k, v in data.get("values", {}).items()},
                visits={index(k): int(v) for k, v in data.get("visits", {}).items()},
            )
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise BadInputError(f"bad learned reward table: {err}") from err

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1, sort_keys=True) + "\n"

    def fingerprint(self) -> str:
        """``sha256:`` of the table's canonical JSON."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


class LearnableMemoryEnv(gym.Wrapper):
    """A Memory env that pays the learned reward (module docstring) when its look episode ends.

    ``info["info_state"]`` is the information state after each reset and step. The episode ends on a
    choice cell, at the env's own limit, after ``horizon`` steps, or at :meth:`handover`.

    Args:
        env: A MiniGrid Memory env (any start).
        reward: The learned state reward.
        horizon: Steps after which the look episode is handed over (and paid ``R`` of its state); None:
            only the env's own ``max_steps`` (paid ``R`` too).
    """

    def __init__(self, env: gym.Env, reward: LearnedReward, horizon: int | None = None):
        super().__init__(env)
        self.reward_table, self.horizon = reward, horizon
        self.tracker = CueTracker(reward.memory_cap)
        self._steps = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._steps = 0
        return obs, {**info, "info_state": self.tracker.reset(self.env)}

    def handover(self) -> float:
        """End the look episode here; returns its reward, ``R`` of the current state."""
        return self.reward_table(self.tracker.state)

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        u = self.env.unwrapped
        self._steps += 1
        state = self.tracker.step(self.env)
        wrong = terminated and tuple(int(v) for v in u.agent_pos) == tuple(u.failure_pos)
        cut = self.horizon is not None and self._steps >= self.horizon
        if wrong:
            reward = self.reward_table.wrong_reward
        elif terminated or truncated or cut:
            reward = self.reward_table(state)
        else:
            reward = 0.0
        truncated = truncated or (cut and not terminated)
        return obs, reward, terminated, truncated, {**info, "info_state": state}
