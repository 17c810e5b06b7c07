"""The memoryless policy: CNN over the current view, direction embedding, MLP head."""

from typing import Any

from torch import Tensor

from policies.common.batch import StepBatch, gather_steps
from policies.common.blocks import MLPHead, StepEncoder
from policies.common.policy import PomdpPolicy
from pomdp_datasets.schema import NUM_ACTIONS

from .configuration_single import SingleConfig


class SinglePolicy(PomdpPolicy):
    """Acts on the current observation alone; it keeps no episode state."""

    config_class = SingleConfig
    name = "pomdp_single"

    def __init__(self, config: SingleConfig, **kwargs: Any):
        super().__init__(config, **kwargs)
        self.encoder = StepEncoder.from_config(config)
        self.head = MLPHead(self.encoder.out_dim, config.head_hidden_dim, NUM_ACTIONS)

    def sequence_logits(self, steps: StepBatch) -> Tensor:
        return self.head(self.encoder(steps.grid, steps.direction))  # (B, T, ...) -> (B, T, 7)

    def last_logits(self, steps: StepBatch) -> Tensor:
        last = (steps.lengths - 1)[:, None]  # (B, 1)
        grid, direction = gather_steps(steps.grid, last), gather_steps(steps.direction, last)
        return self.head(self.encoder(grid, direction))[:, 0]  # (B, 1, ...) -> (B, 7)

    def step_logits(self, grid: Tensor, direction: Tensor) -> Tensor:
        return self.head(self.encoder(grid[:, None], direction[:, None]))[:, 0]

    def reset(self) -> None:
        """Nothing to clear: the policy is memoryless."""
