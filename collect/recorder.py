"""Record a MiniGrid env's steps as an ``Episode``: a ``gym.Wrapper`` plus a small step callback."""

import itertools
from typing import Any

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
    """Writes the full-state vector: the whole grid's encoding, then agent x, y, direction, carried object.

    ``Grid.encode`` costs about as much as an env step, so the grid part is re-encoded only after an
    action that can change the grid.
    """

    def __init__(self) -> None:
        self._grid_code: np.ndarray | None = None

    def reset(self, env: gym.Env) -> None:
        self._grid_code = encode_grid(env.unwrapped.grid).reshape(-1)

    def size(self, env: gym.Env) -> int:
        base = env.unwrapped
        return base.width * base.height * 3 + 6

    def write(self, base: MiniGridEnv, last_action: int | None, out: np.ndarray) -> None:
        """Write the state of ``base`` (the unwrapped env) into ``out``, after ``last_action``."""
        if self._grid_code is None or last_action in GRID_CHANGING_ACTIONS:
            self.reset(base)
        cells = self._grid_code.shape[0]
        out[:cells] = self._grid_code
        x, y = base.agent_pos
        carried = base.carrying.encode() if base.carrying is not None else EMPTY_CARRY
        out[cells:] = (x, y, base.agent_dir, *carried)


class EpisodeRecorder(gym.Wrapper):
    """Records every step of a MiniGrid env; ``pop_episode()`` returns the finished ``Episode``.

    A frame holds the observation the action was chosen from, the action, and the reward/done/success
    that followed (LeRobot's ``next.*`` convention); the observation after the last step is not stored.
    Steps are written into arrays kept from episode to episode (grown when an episode outlasts them),
    so a step costs a few array stores and an episode one copy per field.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self._full_state = FullStateCallback()
        self._base: MiniGridEnv = env.unwrapped
        self._t = 0
        self._buffers: dict[str, np.ndarray] = {}
        self._obs: dict[str, Any] | None = None
        self._seed: int | None = None
        self._mission = ""

    def _allocate(self, capacity: int) -> None:
        view = self.env.observation_space["image"].shape
        old, self._buffers = (
            self._buffers,
            {
                "grid": np.empty((capacity, *view), dtype=np.uint8),
                "direction": np.empty(capacity, dtype=np.int64),
                "env_state": np.empty((capacity + 1, self._full_state.size(self._base)), dtype=np.uint8),
                "action": np.empty(capacity, dtype=np.int64),
                "reward": np.empty(capacity, dtype=np.float32),
                "done": np.empty(capacity, dtype=bool),
                "success": np.empty(capacity, dtype=bool),
            },
        )
        for name, values in old.items():  # a longer episode than the buffers: keep its steps so far
            self._buffers[name][: len(values)] = values

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        width = self._full_state.size(self._base)
        if not self._buffers or self._buffers["env_state"].shape[1] != width:
            self._buffers = {}
            self._allocate(max(1, self._base.max_steps))
        self._t = 0
        self._seed = seed
        self._obs = obs
        self._mission = obs["mission"]
        self._full_state.reset(self._base)
        self._full_state.write(self._base, None, self._buffers["env_state"][0])
        return obs, info

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        t, buffers = self._t, self._buffers
        if t == len(buffers["action"]):
            self._allocate(2 * len(buffers["action"]))
            buffers = self._buffers
        last = self._obs
        buffers["grid"][t] = last["image"]
        buffers["direction"][t] = last["direction"]
        buffers["action"][t] = action
        buffers["reward"][t] = reward
        buffers["done"][t] = terminated or truncated
        buffers["success"][t] = terminated and reward > 0
        self._full_state.write(self._base, int(action), buffers["env_state"][t + 1])
        self._obs, self._t = obs, t + 1
        return obs, reward, terminated, truncated, info

    def pop_episode(self) -> Episode:
        """The steps recorded since the last reset, as an ``Episode`` (copies, not views)."""
        if self._t == 0 or self._seed is None:
            raise RuntimeError("no recorded steps: reset(seed=...) and step() first")
        t, self._t = self._t, 0
        return Episode(
            seed=self._seed,
            task=self._mission,
            **{name: values[:t].copy() for name, values in self._buffers.items()},
        )
