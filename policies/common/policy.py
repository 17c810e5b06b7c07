"""The policy side shared by the four encoders: loss, action selection and the LeRobot hooks.

A subclass builds its modules and implements three hooks: :meth:`PomdpPolicy.sequence_logits` (batched,
causal, over a left-aligned :class:`StepBatch`), :meth:`PomdpPolicy.step_logits` (one step, advancing the
per-episode state) and :meth:`PomdpPolicy.reset`. It may override :meth:`PomdpPolicy.last_logits` where
the last step alone is cheaper than the whole sequence.
"""

import abc
from collections.abc import Iterator
from typing import Any, Unpack

import torch
import torch.nn.functional as F
from lerobot.configs import PolicyFeature
from lerobot.policies.pretrained import ActionSelectKwargs, PreTrainedPolicy
from torch import Tensor, nn

from pomdp_datasets.schema import DIRECTION, GRID

from .batch import StepBatch, parse_batch, parse_step
from .config import PomdpConfig


class PomdpPolicy(PreTrainedPolicy):
    """Behaviour cloning over MiniGrid's 7 discrete actions from the egocentric view and direction."""

    config_class = PomdpConfig
    name = "pomdp"

    def __init__(self, config: PomdpConfig, **kwargs: Any):
        """Check the features; ``dataset_stats``/``dataset_meta`` from ``make_policy`` are unused."""
        super().__init__(config)
        config.validate_features()
        # The full state is privileged: keep only the inputs the policy reads, so neither the processors
        # nor a saved config claim it. Shapes as tuples, as a saved config reloads them.
        inputs, outputs = config.input_features, config.output_features
        config.input_features = {
            key: PolicyFeature(inputs[key].type, tuple(inputs[key].shape)) for key in (GRID, DIRECTION)
        }
        config.output_features = {key: PolicyFeature(ft.type, tuple(ft.shape)) for key, ft in outputs.items()}

    # Hooks.

    @abc.abstractmethod
    def sequence_logits(self, steps: StepBatch) -> Tensor:
        """Causal logits of every step: (B, T, 7). Padded steps (t >= lengths) may hold anything."""

    @abc.abstractmethod
    def step_logits(self, grid: Tensor, direction: Tensor) -> Tensor:
        """Logits for the current step, (B, 7, 7, 3), (B,) -> (B, 7), advancing the episode state."""

    def last_logits(self, steps: StepBatch) -> Tensor:
        """Logits of each row's last non-pad step: (B, 7)."""
        logits = self.sequence_logits(steps)  # (B, T, 7)
        last = (steps.lengths - 1).view(-1, 1, 1).expand(-1, 1, logits.shape[-1])
        return logits.gather(1, last).squeeze(1)

    def _fps(self) -> float | None:
        """Frames per second to read ``timestamp`` with; None where no step index is needed."""
        return None

    # LeRobot interface.

    def get_optim_params(self) -> Iterator[nn.Parameter]:
        """All parameters, one group: the AdamW preset applies to every block alike."""
        return self.parameters()

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict]:
        """Cross-entropy behaviour-cloning loss.

        Args:
            batch: A batch following :mod:`policies.common.batch`, with ``action``.
            reduction: ``"mean"`` over all counted steps, or ``"none"`` for one loss per row (the mean of
                its counted steps), as lerobot-train's sample weighting asks.

        Returns:
            The loss and ``{"ce_loss", "accuracy"}`` as floats.
        """
        if reduction not in ("mean", "none"):
            raise ValueError(f"reduction must be 'mean' or 'none', got {reduction!r}")
        steps = parse_batch(batch, fps=self._fps())
        if steps.target is None:
            raise ValueError("forward needs 'action' in the batch")
        if steps.last_only:
            logits = self.last_logits(steps).unsqueeze(1)  # (B, 1, 7)
            target = steps.target.gather(1, (steps.lengths - 1)[:, None])  # (B, 1)
            mask = torch.ones_like(target, dtype=torch.bool)
        else:
            logits, target, mask = self.sequence_logits(steps), steps.target, steps.target_mask
        ce = F.cross_entropy(logits.flatten(0, 1), target.flatten(), reduction="none").view_as(target)
        ce = ce * mask
        counted = mask.sum()
        loss = ce.sum() / counted.clamp(min=1)
        with torch.no_grad():
            correct = ((logits.argmax(-1) == target) & mask).sum()
            info = {"ce_loss": loss.item(), "accuracy": (correct / counted.clamp(min=1)).item()}
        if reduction == "none":
            return ce.sum(1) / mask.sum(1).clamp(min=1), info
        return loss, info

    @torch.no_grad()
    def predict_logits(self, batch: dict[str, Tensor]) -> Tensor:
        """Stateless logits of every step of a batch, in the batch's own time layout: (B, T, 7)."""
        steps = parse_batch(batch, fps=self._fps())
        return steps.unalign(self.sequence_logits(steps))

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: Unpack[ActionSelectKwargs]) -> Tensor:
        """Stateless greedy action of each row's last non-pad step, the batch being its history: (B, 1, 1)."""
        return self.last_logits(parse_batch(batch, fps=self._fps())).argmax(-1).view(-1, 1, 1)

    @torch.no_grad()
    def select_action_logits(self, batch: dict[str, Tensor]) -> Tensor:
        """Like :meth:`select_action`, advancing the episode state, but returns the logits: (B, 7)."""
        grid, direction = parse_step(batch)
        return self.step_logits(grid, direction)

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: Unpack[ActionSelectKwargs]) -> Tensor:
        """Greedy action for the current step of each environment, (B, 1) int64; keeps the history.

        Call :meth:`reset` when the (batch of) episodes restarts.
        """
        return self.select_action_logits(batch).argmax(-1, keepdim=True)

    def _check_batch_size(self, state_batch_size: int | None, batch_size: int) -> None:
        if state_batch_size is not None and state_batch_size != batch_size:
            raise ValueError(
                f"select_action got {batch_size} environments but the episode state holds "
                f"{state_batch_size}; call reset() first"
            )
