"""The frame-stack policy: CNN over the last k views stacked on channels, their directions, MLP head."""

import dataclasses
from typing import Any

import torch
from torch import Tensor

from policies.common.batch import GRID_IS_PAD, StepBatch, gather_steps, parse_batch
from policies.common.blocks import StepEncoder
from policies.common.history import FrameBuffer
from policies.common.policy import PomdpPolicy
from pomdp_datasets.schema import DIRECTION, GRID

from .configuration_framestack import FramestackConfig


class FramestackPolicy(PomdpPolicy):
    """Acts on a stack of the last ``n_obs_steps`` observations; frames before the episode start are zeros."""

    config_class = FramestackConfig
    name = "pomdp_framestack"

    def __init__(self, config: FramestackConfig, **kwargs: Any):
        super().__init__(config, **kwargs)
        self.encoder = StepEncoder.from_config(config, n_frames=config.n_obs_steps)
        self.build_heads(self.encoder.out_dim)
        self._buffer = FrameBuffer(config.n_obs_steps)

    def _stack_features(self, steps: StepBatch, index: Tensor) -> Tensor:
        """Features of the stacks that end at the given steps: index (B, S) -> (B, S, F)."""
        k = self.config.n_obs_steps
        frames = index[..., None] + torch.arange(1 - k, 1, device=index.device)  # (B, S, K), oldest first
        present = frames >= 0  # rows are left-aligned: t < 0 is before the episode start
        frames = frames.clamp(min=0)
        grid, direction = gather_steps(steps.grid, frames), gather_steps(steps.direction, frames)
        return self.encoder(grid, direction, present, steps.mission)  # (B, S, K, 7, 7, 3) -> (B, S, F)

    def sequence_features(self, steps: StepBatch) -> Tensor:
        b, t = steps.direction.shape
        index = torch.arange(t, device=steps.grid.device).expand(b, t)
        return self._stack_features(steps, index)

    def last_features(self, steps: StepBatch) -> Tensor:
        return self._stack_features(steps, (steps.lengths - 1)[:, None])[:, 0]

    def step_features(self, grid: Tensor, direction: Tensor, mission: Tensor | None = None) -> Tensor:
        self._check_batch_size(self._buffer.batch_size, grid.shape[0])
        window, directions, is_pad = self._buffer.push(grid, direction)
        # The buffer's window has the layout of a lerobot-train window: read it the same way.
        steps = parse_batch({GRID: window, DIRECTION: directions, GRID_IS_PAD: is_pad})
        return self.last_features(dataclasses.replace(steps, mission=mission))

    def reset(self) -> None:
        """Forget the stacked frames."""
        self._buffer.clear()
