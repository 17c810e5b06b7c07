"""One recorded episode in memory, before it is written."""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Episode:
    """The arrays of one episode, one entry per step (length T).

    Attributes:
        seed: The reset seed that produced this episode's layout and start.
        task: The natural-language task (MiniGrid's mission string).
        grid: (T, 7, 7, 3) uint8 egocentric views.
        direction: (T,) int64 agent directions.
        env_state: (T, N) uint8 full states (grid encoding + agent pose + carried object).
        action: (T,) int64 actions taken.
        reward: (T,) float32 rewards received after each action.
        done: (T,) bool, True on the last step (terminated or truncated).
        success: (T,) bool, True on the step that reached the goal.
    """

    seed: int
    task: str
    grid: np.ndarray
    direction: np.ndarray
    env_state: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    success: np.ndarray

    def __len__(self) -> int:
        return int(self.action.shape[0])

    @property
    def succeeded(self) -> bool:
        return bool(self.success.any())


FRAME_FIELDS = ("grid", "direction", "env_state", "action", "reward", "done", "success")


@dataclass(frozen=True)
class EpisodeBatch:
    """Consecutive episodes in columns: each per-step field concatenated over their steps.

    Collection workers send their episodes to the writer this way: a handful of arrays per batch instead
    of nine per episode, so passing them between processes and writing them costs almost nothing per
    episode. Episode ``i`` holds frames ``starts[i] : starts[i] + lengths[i]``.

    Attributes:
        seeds: (E,) reset seeds.
        tasks: The E missions.
        lengths: (E,) int64 episode lengths.
        grid, direction, env_state, action, reward, done, success: (N, ...) with N = ``lengths.sum()``,
            as in :class:`Episode`.
    """

    seeds: np.ndarray
    tasks: tuple[str, ...]
    lengths: np.ndarray
    grid: np.ndarray
    direction: np.ndarray
    env_state: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    success: np.ndarray

    @classmethod
    def from_episodes(cls, episodes: Sequence[Episode]) -> "EpisodeBatch":
        if not episodes:
            raise ValueError("an EpisodeBatch needs at least one episode")
        return cls(
            seeds=np.array([ep.seed for ep in episodes], dtype=np.int64),
            tasks=tuple(ep.task for ep in episodes),
            lengths=np.array([len(ep) for ep in episodes], dtype=np.int64),
            **{name: np.concatenate([getattr(ep, name) for ep in episodes]) for name in FRAME_FIELDS},
        )

    @classmethod
    def concat(cls, batches: Sequence["EpisodeBatch"]) -> "EpisodeBatch":
        if len(batches) == 1:
            return batches[0]
        return cls(
            seeds=np.concatenate([b.seeds for b in batches]),
            tasks=tuple(task for b in batches for task in b.tasks),
            lengths=np.concatenate([b.lengths for b in batches]),
            **{name: np.concatenate([getattr(b, name) for b in batches]) for name in FRAME_FIELDS},
        )

    def __len__(self) -> int:
        """Number of episodes."""
        return int(self.lengths.shape[0])

    @property
    def frames(self) -> int:
        return int(self.action.shape[0])

    @property
    def starts(self) -> np.ndarray:
        """(E,) index of each episode's first frame."""
        return np.cumsum(self.lengths) - self.lengths

    @property
    def succeeded(self) -> np.ndarray:
        """(E,) bool: whether each episode reached the goal."""
        return np.logical_or.reduceat(self.success, self.starts)

    def take(self, first: int, end: int) -> "EpisodeBatch":
        """Episodes ``first .. end-1`` (views, no copy)."""
        bounds = np.r_[0, np.cumsum(self.lengths)]
        lo, hi = int(bounds[first]), int(bounds[end])
        return EpisodeBatch(
            seeds=self.seeds[first:end],
            tasks=self.tasks[first:end],
            lengths=self.lengths[first:end],
            **{name: getattr(self, name)[lo:hi] for name in FRAME_FIELDS},
        )

    def episodes(self) -> list[Episode]:
        """The batch as one :class:`Episode` each."""
        bounds = np.r_[0, np.cumsum(self.lengths)]
        return [
            Episode(
                seed=int(self.seeds[i]),
                task=self.tasks[i],
                **{name: getattr(self, name)[bounds[i] : bounds[i + 1]] for name in FRAME_FIELDS},
            )
            for i in range(len(self))
        ]
