"""The memoryless policy: CNN over the current view, direction embedding, MLP head."""

from typing import Any

from torch import Tensor

from policies.common.batch import StepBatch, gather_steps
from policies.common.blocks import StepEncoder
from policies.common.policy import PomdpPolicy

from .configuration_single import SingleConfig


class SinglePolicy(PomdpPolicy):
    """Acts on the current observation alone; it keeps no episode state."""

    config_class = SingleConfig
    name = "pomdp_single"

    def __init__(self, config: SingleConfig, **kwargs: Any):
        super().__init__(config, **kwargs)
        self.encoder = StepEncoder.from_config(config)
        self.build_heads(self.encoder.out_dim)

    def sequence_features(self, steps: StepBatch) -> Tensor:
        return self.encoder(steps.grid, steps.direction, mission=steps.mission)  # (B, T, ...) -> (B, T, F)

    def last_features(self, steps: StepBatch) -> Tensor:
        last = (steps.lengths - 1)[:, None]  # (B, 1)
        grid, direction = gather_steps(steps.grid, last), gather_steps(steps.direction, last)
        return self.encoder(grid, direction, mission=steps.mission)[:, 0]  # (B, 1, ...) -> (B, F)

    def step_features(self, grid: Tensor, direction: Tensor, mission: Tensor | None = None) -> Tensor:
        return self.encoder(grid[:, None], direction[:, None], mission=mission)[:, 0]

    def reset(self) -> None:
        """Nothing to clear: the policy is memoryless."""
