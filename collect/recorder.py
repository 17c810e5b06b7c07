"""Record a MiniGrid env's steps as an ``Episode``: a ``gym.Wrapper`` plus a small step callback."""

import itertools
from typing import Any, TypedDict

import gymnasium as gym
import numpy as np
from minigrid.core.actions import Actions
from minigrid.core.constants import OBJECT_TO_IDX
from minigrid.minigrid_env import MiniGridEnv

from pomdp_datasets.episode import Episode

# Only these actions can change the grid (a key picked up or dropped, a door opened or unlocked);
# after any other action the cached full-grid encoding is still exact.
GRID_CHANGING_ACTIONS = frozenset({Actions.pickup, Actions.drop, Actions.toggle})
EMPTY_CARRY = (0, 0, 0)
EMPTY_CELL = (OBJECT_TO_IDX["empty"], 0, 0)


class StepData(TypedDict):
    """One recorded step: what the agent saw and did, and what came of it."""

    grid: np.ndarray
    direction: int
    env_state: np.ndarray
    action: int
    reward: float
    done: bool
    success: bool


def encode_grid(grid) -> np.ndarray:
    """``grid.encode()`` (W, H, 3) uint8, computed in one pass: about 3x faster than MiniGrid's own loop.

    An episode's full state starts from this encoding, so it is paid once per episode, a sizeable share of
    a short Memory episode's cost.
    """
    codes = (EMPTY_CELL if cell is None else cell.encode() for cell in grid.grid)
    flat = np.fromiter(
        itertools.chain.from_iterable(codes), dtype=np.uint8, count=grid.width * grid.height * 3
    )
    return flat.reshape(grid.height, grid.width, 3).transpose(1, 0, 2)


class FullStateCallback:
    """Builds the full-state vector: the whole grid's encoding, then agent x, y, direction, carried object.

    ``Grid.encode`` costs about as much as an env step, so the grid part is re-encoded only after an
    action that can change the grid.
    """

    def __init__(self) -> None:
        self._grid_code: np.ndarray | None = None

    def reset(self, env: gym.Env) -> None:
        self._grid_code = encode_grid(env.unwrapped.grid).reshape(-1)

    def __call__(self, env: gym.Env, last_action: int | None) -> np.ndarray:
        base = env if isinstance(env, MiniGridEnv) else env.unwrapped
        if self._grid_code is None or last_action in GRID_CHANGING_ACTIONS:
            self.reset(env)
        carry = base.carrying.encode() if base.carrying is not None else EMPTY_CARRY
        agent = np.array([*base.agent_pos, base.agent_dir, *carry], dtype=np.uint8)
        return np.concatenate([self._grid_code, agent])


class EpisodeRecorder(gym.Wrapper):
    """Records every step of a MiniGrid env; ``pop_episode()`` returns the finished ``Episode``.

    A frame holds the observation the action was chosen from, the action, and the reward/done/success
    that followed (LeRobot's ``next.*`` convention); the observation after the last step is not stored.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self._full_state = FullStateCallback()
        self._base: MiniGridEnv = env.unwrapped
        self._steps: list[StepData] = []
        self._obs: dict[str, Any] | None = None
        self._state: np.ndarray | None = None
        self._seed: int | None = None
        self._mission = ""

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._steps = []
        self._seed = seed
        self._obs = obs
        self._mission = obs["mission"]
        self._full_state.reset(self._base)
        self._state = self._full_state(self._base, None)
        return obs, info

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._steps.append(
            StepData(
                grid=self._obs["image"],
                direction=int(self._obs["direction"]),
                env_state=self._state,
                action=int(action),
                reward=float(reward),
                done=bool(terminated or truncated),
                success=bool(terminated and reward > 0),
            )
        )
        self._obs = obs
        self._state = self._full_state(self._base, int(action))
        return obs, reward, terminated, truncated, info

    def pop_episode(self) -> Episode:
        """The steps recorded since the last reset, as an ``Episode``."""
        if not self._steps or self._seed is None:
            raise RuntimeError("no recorded steps: reset(seed=...) and step() first")
        steps, self._steps = self._steps, []
        return Episode(
            seed=self._seed,
            task=self._mission,
            grid=np.stack([s["grid"] for s in steps]).astype(np.uint8, copy=False),
            direction=np.array([s["direction"] for s in steps], dtype=np.int64),
            env_state=np.stack([s["env_state"] for s in steps]),
            action=np.array([s["action"] for s in steps], dtype=np.int64),
            reward=np.array([s["reward"] for s in steps], dtype=np.float32),
            done=np.array([s["done"] for s in steps], dtype=bool),
            success=np.array([s["success"] for s in steps], dtype=bool),
        )
