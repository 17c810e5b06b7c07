"""The policy side shared by the four encoders: loss, action selection and the LeRobot hooks.

A subclass builds its encoder, then calls :meth:`PomdpPolicy.build_heads` with its feature size, and
implements three hooks: :meth:`PomdpPolicy.sequence_features` (batched, causal, over a left-aligned
:class:`StepBatch`), :meth:`PomdpPolicy.step_features` (one step, advancing the per-episode state) and
:meth:`PomdpPolicy.reset`. It may override :meth:`PomdpPolicy.last_features` where the last step alone is
cheaper than the whole sequence. A step's features are its belief: the belief head (:mod:`.belief`)
reads them, which the belief loss trains on the privileged full state, and so does the action head, or,
with ``belief.head_reads_belief`` (the sequence models' default), the step's own view encoding and the
belief head's probabilities instead (:meth:`PomdpPolicy.action_logits`); the sequence models append that
view encoding after their features (:meth:`PomdpPolicy.with_view`).

A policy whose config has a mission vocabulary (``config.mission``, policies/common/mission.py) also reads
each row's mission, from the batch's ``task`` (text) or ``observation.language.tokens`` (token ids):
:meth:`PomdpPolicy.parse` puts the rows' mission vectors in the :class:`StepBatch`, ``select_action`` passes
them to :meth:`PomdpPolicy.step_features`, and the encoders hand them to their step encoder.
"""

import abc
import dataclasses
from collections.abc import Iterator
from typing import Any, Unpack

import torch
import torch.nn.functional as F
from lerobot.configs import PolicyFeature
from lerobot.policies.pretrained import ActionSelectKwargs, PreTrainedPolicy
from torch import Tensor, nn

from pomdp_datasets.env_state import StateLayout
from pomdp_datasets.loader import read_feature
from pomdp_datasets.schema import DIRECTION, ENV_STATE, GRID, NUM_ACTIONS

from .batch import StepBatch, gather_steps, parse_batch, parse_step
from .belief import BeliefHead, find_belief_targets
from .blocks import MLPHead
from .config import PomdpConfig
from .mission import MissionEncoder
from .seen import seen_so_far


class PomdpPolicy(PreTrainedPolicy):
    """Behaviour cloning over MiniGrid's 7 discrete actions from the egocentric view and direction."""

    config_class = PomdpConfig
    name = "pomdp"

    def __init__(self, config: PomdpConfig, **kwargs: Any):
        """Check the features; find the belief targets from ``dataset_meta`` where they are still needed.

        ``make_policy`` (lerobot-train) passes ``dataset_meta``: with the belief loss on and no
        ``belief.targets`` yet, they are found from that dataset's full states, and with no
        ``mission.vocabulary`` yet, it is found from its tasks (``mission.enabled``). The mission encoder
        is built here, before the subclass's encoder, only where the config has a vocabulary.
        ``dataset_stats`` is unused.

        Raises:
            ValueError: Features the policies cannot read, or a belief weight with no way to its targets.
        """
        super().__init__(config)
        config.validate_features()
        if config.belief_active and getattr(kwargs.get("dataset_meta"), "features", None):
            config.belief.grid = _grid_from_meta(kwargs["dataset_meta"])  # the grid the targets index
        if config.belief_active and config.belief.targets is None:
            config.belief.targets = _targets_from_meta(kwargs.get("dataset_meta"), config.belief.objects)
        tasks = getattr(kwargs.get("dataset_meta"), "tasks", None)
        if tasks is not None:
            config.mission.resolve(str(task) for task in tasks.index)
        self.mission_encoder = MissionEncoder(config.mission) if config.mission.active else None
        # The full state is privileged: keep only the inputs the policy reads, so neither the processors
        # nor a saved config claim it. Shapes as tuples, as a saved config reloads them.
        inputs, outputs = config.input_features, config.output_features
        config.input_features = {
            key: PolicyFeature(inputs[key].type, tuple(inputs[key].shape)) for key in (GRID, DIRECTION)
        }
        config.output_features = {key: PolicyFeature(ft.type, tuple(ft.shape)) for key, ft in outputs.items()}

    def build_heads(self, feature_dim: int, view_dim: int = 0) -> None:
        """The action head, and the belief head where the config has targets; built after the encoder.

        Args:
            feature_dim: The width of the encoder's features (its memory, for the sequence models).
            view_dim: Where the action head reads the belief, the width of the step's own view
                encoding, which the model appends after its features (:meth:`with_view`); 0 where the
                features are the view's own (single state, frame stack).
        """
        config, targets = self.config, self.config.belief.targets
        self.memory_dim, self.view_dim = feature_dim, view_dim if config.reads_belief else 0
        head_dim = feature_dim
        if config.reads_belief:
            if not targets:
                raise ValueError(
                    "belief.head_reads_belief needs belief.targets (found from the training data)"
                )
            head_dim = (self.view_dim or feature_dim) + BeliefHead.width(targets)
        self.head = MLPHead(head_dim, config.head_hidden_dim, NUM_ACTIONS)
        self.belief: BeliefHead | None = None
        if targets:
            self.belief = BeliefHead(feature_dim, targets, config.belief.grid)

    def with_view(self, memory: Tensor, view: Tensor) -> Tensor:
        """The features the heads read: the encoder's, then, where the action head reads the belief
        (``belief.head_reads_belief``), the step's own view encoding after them."""
        return torch.cat([memory, view], -1) if self.view_dim else memory

    def memory(self, features: Tensor) -> Tensor:
        """The encoder's part of :meth:`with_view`'s features: what the belief head reads."""
        return features[..., : self.memory_dim]

    def belief_logits(self, features: Tensor) -> Tensor:
        """The belief head's logits of a step's features: (..., F) -> (..., K, C)."""
        return self.belief(self.memory(features))

    def action_logits(self, features: Tensor) -> Tensor:
        """Action logits of a step's features: (..., F) -> (..., 7).

        With ``belief.head_reads_belief`` the action head reads the step's view encoding (the features
        themselves where the model has no memory apart from them) and the belief head's class
        probabilities, not detached: behaviour cloning shapes the belief too.
        """
        if not self.config.reads_belief:
            return self.head(features)
        view = features[..., self.memory_dim :] if self.view_dim else features
        probabilities = self.belief_logits(features).softmax(-1)  # impossible classes: 0
        return self.head(torch.cat([view, probabilities.flatten(-2)], -1))

    # Hooks.

    @abc.abstractmethod
    def sequence_features(self, steps: StepBatch) -> Tensor:
        """Causal features of every step: (B, T, F). Padded steps (t >= lengths) may hold anything."""

    @abc.abstractmethod
    def step_features(self, grid: Tensor, direction: Tensor, mission: Tensor | None = None) -> Tensor:
        """Features of the current step, (B, 7, 7, 3), (B,) and the mission vectors (B, M) or None -> (B, F),
        advancing the episode state."""

    def last_features(self, steps: StepBatch) -> Tensor:
        """Features of each row's last non-pad step: (B, F)."""
        return gather_steps(self.sequence_features(steps), (steps.lengths - 1)[:, None])[:, 0]

    # Logits.

    def sequence_logits(self, steps: StepBatch) -> Tensor:
        """Causal logits of every step: (B, T, 7)."""
        return self.action_logits(self.sequence_features(steps))

    def last_logits(self, steps: StepBatch) -> Tensor:
        """Logits of each row's last non-pad step: (B, 7)."""
        return self.action_logits(self.last_features(steps))

    def step_logits(self, grid: Tensor, direction: Tensor, mission: Tensor | None = None) -> Tensor:
        """Logits for the current step: (B, 7), advancing the episode state."""
        return self.action_logits(self.step_features(grid, direction, mission))

    def mission_vectors(self, batch: dict, rows: int, device: torch.device) -> Tensor | None:
        """Each row's mission vector (B, M) from the batch's ``task`` or token ids; None where the policy
        reads no mission (it then ignores them)."""
        if self.mission_encoder is None:
            return None
        return self.mission_encoder.encode_batch(batch, rows, device)

    def parse(self, batch: dict, state: bool = False) -> StepBatch:
        """:func:`~policies.common.batch.parse_batch` at the policy's fps, with the rows' mission vectors."""
        steps = parse_batch(batch, fps=self._fps(), state=state)
        mission = self.mission_vectors(batch, steps.grid.shape[0], steps.grid.device)
        return steps if mission is None else dataclasses.replace(steps, mission=mission)

    def _fps(self) -> float | None:
        """Frames per second to read ``timestamp`` with; None where no step index is needed."""
        return None

    # LeRobot interface.

    def get_optim_params(self) -> Iterator[nn.Parameter]:
        """All parameters, one group: the AdamW preset applies to every block alike."""
        return self.parameters()

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict]:
        """Cross-entropy behaviour-cloning loss, plus ``belief.weight`` times the belief loss.

        Args:
            batch: A batch following :mod:`policies.common.batch`, with ``action`` (and, with a belief
                weight, ``observation.environment_state``).
            reduction: ``"mean"`` over all counted steps, or ``"none"`` for one loss per row (the mean of
                its counted steps), as lerobot-train's sample weighting asks; the belief loss, a batch
                mean, is added to every row.

        Returns:
            The loss and ``{"ce_loss", "accuracy"}`` as floats; with the belief loss also ``belief_loss``,
            ``belief_accuracy`` (over all targets) and ``belief_target_accuracy`` (target name -> accuracy,
            a dict, which lerobot-train's scalar logging skips).
        """
        if reduction not in ("mean", "none"):
            raise ValueError(f"reduction must be 'mean' or 'none', got {reduction!r}")
        belief = self.belief is not None and self.config.belief_active
        steps = self.parse(batch, state=belief)
        if steps.target is None:
            raise ValueError("forward needs 'action' in the batch")
        if steps.last_only:
            features = self.last_features(steps).unsqueeze(1)  # (B, 1, F)
            target = steps.target.gather(1, (steps.lengths - 1)[:, None])  # (B, 1)
            mask = torch.ones_like(target, dtype=torch.bool)
        else:
            features, target, mask = self.sequence_features(steps), steps.target, steps.target_mask
        logits = self.action_logits(features)  # (B, T, F) -> (B, T, 7)
        ce = F.cross_entropy(logits.flatten(0, 1), target.flatten(), reduction="none").view_as(target)
        ce = ce * mask
        counted = mask.sum()
        loss = ce.sum() / counted.clamp(min=1)
        with torch.no_grad():
            correct = ((logits.argmax(-1) == target) & mask).sum()
            info = {"ce_loss": loss.item(), "accuracy": (correct / counted.clamp(min=1)).item()}
        extra = 0.0
        if belief:
            state = steps.target_state()
            grid = self.config.belief.grid
            shown = seen_so_far(steps.grid, state, grid) if self.config.belief.seen_only else None
            belief_loss, hits, seen = self.belief.loss(self.memory(features), state, mask, shown)
            extra = self.config.belief.weight * belief_loss
            info.update(_belief_info(belief_loss, hits, seen, self.belief.names))
        if reduction == "none":
            return ce.sum(1) / mask.sum(1).clamp(min=1) + extra, info
        return loss + extra, info

    @torch.no_grad()
    def predict_logits(self, batch: dict[str, Tensor]) -> Tensor:
        """Stateless logits of every step of a batch, in the batch's own time layout: (B, T, 7)."""
        steps = self.parse(batch)
        return steps.unalign(self.sequence_logits(steps))

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: Unpack[ActionSelectKwargs]) -> Tensor:
        """Stateless greedy action of each row's last non-pad step, the batch being its history: (B, 1, 1)."""
        return self.last_logits(self.parse(batch)).argmax(-1).view(-1, 1, 1)

    @torch.no_grad()
    def select_action_logits(self, batch: dict[str, Tensor]) -> Tensor:
        """Like :meth:`select_action`, advancing the episode state, but returns the logits: (B, 7)."""
        grid, direction = parse_step(batch)
        return self.step_logits(grid, direction, self.mission_vectors(batch, grid.shape[0], grid.device))

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: Unpack[ActionSelectKwargs]) -> Tensor:
        """Greedy action for the current step of each environment, (B, 1) int64; keeps the history.

        A policy that reads the mission (``config.mission``) takes it from the batch's ``task``: a str for
        every environment, or a list of one str each, as LeRobot's language policies read it. Call
        :meth:`reset` when the (batch of) episodes restarts.
        """
        return self.select_action_logits(batch).argmax(-1, keepdim=True)

    @torch.no_grad()
    def predict_belief(self, batch: dict[str, Tensor]) -> Tensor:
        """The belief head's class probabilities at every step, in the batch's time layout: (B, T, K, C).

        Class ``c`` of target ``k`` is ``config.belief.targets[k].classes[c]``. Needs no full state.

        Raises:
            ValueError: If the policy has no belief head.
        """
        if self.belief is None:
            raise ValueError(f"{self.name} has no belief head (it was trained with belief.weight=0)")
        steps = self.parse(batch)
        return steps.unalign(self.belief_logits(self.sequence_features(steps)).softmax(-1))

    def _check_batch_size(self, state_batch_size: int | None, batch_size: int) -> None:
        if state_batch_size is not None and state_batch_size != batch_size:
            raise ValueError(
                f"select_action got {batch_size} environments but the episode state holds "
                f"{state_batch_size}; call reset() first"
            )


def _belief_info(loss: Tensor, hits: Tensor, seen: Tensor, names: list[str]) -> dict:
    """The belief part of ``forward``'s info: its loss, accuracy over all targets, and per target."""
    accuracy = (hits / seen.clamp(min=1)).tolist()
    return {
        "belief_loss": loss.item(),
        "belief_accuracy": (hits.sum() / seen.sum().clamp(min=1)).item(),
        "belief_target_accuracy": dict(zip(names, accuracy, strict=True)),
    }


def _grid_from_meta(meta) -> list[int] | None:
    """The full grid's ``[width, height]`` (``BeliefConfig.grid``) of the dataset ``make_policy`` was given,
    from its recorded layout; None without a full state or a known layout."""
    if ENV_STATE not in meta.features:
        return None
    layout = StateLayout.from_feature(meta.features[ENV_STATE])
    return [layout.width, layout.height] if layout.known else None


def _targets_from_meta(meta, objects: str) -> list:
    """The belief targets of the dataset ``make_policy`` was given (lerobot-train), from its full states.

    Raises:
        ValueError: Without a dataset, or with one that has no full state.
    """
    if meta is None or getattr(meta, "root", None) is None:
        raise ValueError(
            "the belief loss needs belief.targets: pomdp train and lerobot-train find them from the "
            "dataset; give them (or a dataset) when building the policy by hand, or set belief.weight=0"
        )
    if ENV_STATE not in meta.features:
        raise ValueError(f"the belief loss needs the dataset's {ENV_STATE}; {meta.root} has none")
    layout = StateLayout.from_feature(meta.features[ENV_STATE])
    return find_belief_targets(read_feature(meta.root, ENV_STATE), objects, layout)
