"""Record a MiniGrid env's steps: a ``gym.Wrapper`` that keeps episodes until they are popped as columns."""

from typing import Any

import gymnasium as gym
import numpy as np
from minigrid.core.actions import Actions
from minigrid.minigrid_env import MiniGridEnv

from collect.full_state import (
    EMPTY_CARRY,
    EMPTY_CELL,
    GRID_MOVES_EVERY_STEP,
    HiddenFacts,
    carried_code,
    encode_grid,
)
from pomdp_datasets.episode import Episode, EpisodeBatch

# Only these actions can change the grid, what the agent carries or what a box holds (a key picked up or
# dropped, a door opened or unlocked, a box opened); after any other action the last full-grid encoding is
# still exact, except in the envs whose objects move by themselves (GRID_MOVES_EVERY_STEP).
GRID_CHANGING_ACTIONS = frozenset({Actions.pickup, Actions.drop, Actions.toggle})


class EpisodeRecorder(gym.Wrapper):
    """Records every step of a MiniGrid env, episode after episode, until ``pop_batch()`` returns them.

    A frame holds the observation the action was chosen from, the action (or the label given with it:
    :meth:`step`), and the reward/done/success that followed (LeRobot's ``next.*`` convention); the
    observation after the last step is not stored.
    The full state of a frame is the whole grid's encoding, then agent x, y, direction and the carried
    object, then what the env hides from the encoding (:mod:`collect.full_state`; nothing for most envs).
    The grid part is encoded at reset and again only after an action that can change the grid;
    a step appends the agent's pose and which encoding holds, so a step costs a few list appends and the
    columns are built once per batch. Views are kept by reference until then: the env must return a new
    image array each step, as MiniGrid does.

    Args:
        env: The env (a MiniGrid env, maybe wrapped).
        box_slots: How many filled boxes the full state has slots for (the dataset's layout); None: as many
            as the first reset makes. A reset that makes more is refused.
    """

    def __init__(self, env: gym.Env, box_slots: int | None = None):
        super().__init__(env)
        self._base: MiniGridEnv = env.unwrapped
        self._obs: dict[str, Any] | None = None
        self._box_slots = box_slots
        self._hidden: HiddenFacts | None = None
        self._every_step = isinstance(self._base, GRID_MOVES_EVERY_STEP)
        self._clear()

    def _clear(self) -> None:
        self._seeds: list[int | None] = []
        self._tasks: list[str] = []
        self._lengths: list[int] = []
        self._views: list[np.ndarray] = []
        self._directions: list[int] = []
        self._poses: list[tuple[int, int, int]] = []
        self._actions: list[int] = []
        self._rewards: list[float] = []
        self._terminated: list[bool] = []
        self._truncated: list[bool] = []
        self._grid_codes: list[np.ndarray] = []  # one per grid version
        self._carried: list[tuple[int, int, int]] = []
        self._hidden_values: list[np.ndarray] = []  # one per grid version
        self._versions: list[int] = []  # per step: the grid version it was taken in
        self._version = -1

    def _encode_grid(self) -> None:
        base = self._base
        self._grid_codes.append(encode_grid(base.grid).reshape(-1))
        self._carried.append(carried_code(base))
        self._hidden_values.append(self._hidden.values())
        self._version = len(self._grid_codes) - 1

    def _forget_stepless_episode(self) -> None:
        """Drop the last episode if it was reset but never stepped (reset twice, or popped right away)."""
        if self._lengths and self._lengths[-1] == 0:
            del self._seeds[-1], self._tasks[-1], self._lengths[-1]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._forget_stepless_episode()
        self._seeds.append(seed)
        self._tasks.append(obs["mission"])
        self._lengths.append(0)
        self._hidden = HiddenFacts(self._base, self._box_slots)
        self._box_slots = self._hidden.slots
        self._encode_grid()
        self._obs = obs
        return obs, info

    def step(self, action, label: int | None = None):
        """Step the env with ``action``; the frame records ``label`` as its action when given (the action
        an expert would take there, in a DAgger collection where a learner acts), else ``action``."""
        last = self._obs
        if last is None:
            raise RuntimeError("call reset() before step()")
        base = self._base
        x, y = base.agent_pos
        self._poses.append((x, y, base.agent_dir))
        self._versions.append(self._version)
        self._views.append(last["image"])
        self._directions.append(last["direction"])
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._actions.append(action if label is None else label)
        self._rewards.append(reward)
        self._terminated.append(terminated)
        self._truncated.append(truncated)
        self._lengths[-1] += 1
        if self._every_step or action in GRID_CHANGING_ACTIONS:
            self._encode_grid()
        self._obs = obs
        return obs, reward, terminated, truncated, info

    def cut(self) -> None:
        """End the episode in progress at its last recorded step, as a truncation (for a caller that stops
        an episode before the env ends it); a reset must follow.

        Raises:
            RuntimeError: The episode has no step yet.
        """
        if not self._lengths or self._lengths[-1] == 0:
            raise RuntimeError("cut() needs a recorded step in the episode")
        self._truncated[-1] = True
        self._obs = None

    def pop_batch(self) -> EpisodeBatch:
        """Every episode recorded since the last pop, in order, as one :class:`EpisodeBatch` (new arrays).

        The episode in progress ends here: the next step needs a ``reset()`` first.

        Raises:
            RuntimeError: Nothing was recorded, or an episode was reset without a seed.
        """
        self._forget_stepless_episode()
        if not self._lengths or None in self._seeds:
            raise RuntimeError("no recorded steps: reset(seed=...) and step() first")
        versions = np.array(self._versions, dtype=np.intp)
        grid_codes = np.stack(self._grid_codes)
        cells = grid_codes.shape[1]
        hidden = np.stack(self._hidden_values)
        env_state = np.empty((len(versions), cells + 6 + hidden.shape[1]), dtype=np.uint8)
        env_state[:, :cells] = grid_codes[versions]
        env_state[:, cells : cells + 3] = self._poses
        env_state[:, cells + 3 : cells + 6] = np.array(self._carried, dtype=np.uint8)[versions]
        env_state[:, cells + 6 :] = hidden[versions]
        reward = np.array(self._rewards, dtype=np.float32)
        terminated = np.array(self._terminated, dtype=bool)
        batch = EpisodeBatch(
            seeds=np.array(self._seeds, dtype=np.int64),
            tasks=tuple(self._tasks),
            lengths=np.array(self._lengths, dtype=np.int64),
            grid=np.stack(self._views),
            direction=np.array(self._directions, dtype=np.int64),
            env_state=env_state,
            action=np.array(self._actions, dtype=np.int64),
            reward=reward,
            done=terminated | np.array(self._truncated, dtype=bool),
            success=terminated & (reward > 0),
        )
        self._clear()
        self._obs = None
        return batch

    def pop_episode(self) -> Episode:
        """The one episode recorded since the last pop (see :meth:`pop_batch`).

        Raises:
            RuntimeError: Nothing was recorded, or more than one episode was.
        """
        batch = self.pop_batch()
        if len(batch) != 1:
            raise RuntimeError(f"{len(batch)} episodes were recorded since the last pop; use pop_batch()")
        return batch.episodes()[0]


__all__ = ["EMPTY_CARRY", "EMPTY_CELL", "GRID_CHANGING_ACTIONS", "EpisodeRecorder", "encode_grid"]
