"""One recorded episode in memory, before it is written."""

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
