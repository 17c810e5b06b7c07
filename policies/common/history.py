"""Per-episode history kept by ``select_action`` between calls."""

import torch
from torch import Tensor

from .batch import VIEW_SHAPE


class FrameBuffer:
    """The last ``size`` observations of a batch of episodes, oldest first, padded at the start.

    Its window has the layout of a lerobot-train window (``observation_delta_indices = [-k+1..0]``):
    steps before the episode start are flagged as padding, so a policy reads both the same way.
    """

    def __init__(self, size: int):
        self.size = size
        self.clear()

    def clear(self) -> None:
        """Forget every episode."""
        self.grid: Tensor | None = None  # (B, K, 7, 7, 3)
        self.direction: Tensor | None = None  # (B, K)
        self.is_pad: Tensor | None = None  # (B, K)

    @property
    def batch_size(self) -> int | None:
        return None if self.grid is None else self.grid.shape[0]

    def push(self, grid: Tensor, direction: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Append the current step of each episode.

        Args:
            grid: (B, 7, 7, 3).
            direction: (B,).

        Returns:
            The window ``grid`` (B, K, 7, 7, 3), ``direction`` (B, K) and ``is_pad`` (B, K).
        """
        if self.grid is None:
            b = grid.shape[0]
            self.grid = grid.new_zeros(b, self.size, *VIEW_SHAPE)
            self.direction = direction.new_zeros(b, self.size)
            self.is_pad = torch.ones(b, self.size, dtype=torch.bool, device=grid.device)
        self.grid = torch.cat([self.grid[:, 1:], grid[:, None]], dim=1)
        self.direction = torch.cat([self.direction[:, 1:], direction[:, None]], dim=1)
        self.is_pad = torch.cat([self.is_pad[:, 1:], self.is_pad.new_zeros(grid.shape[0], 1)], dim=1)
        return self.grid, self.direction, self.is_pad
