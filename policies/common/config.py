"""The fields and LeRobot hooks shared by every pomdp policy config."""

import math
from dataclasses import dataclass, field
from typing import ClassVar

from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamWConfig

from pomdp_datasets.schema import ACTION, DIRECTION, GRID

from .batch import VIEW_SHAPE
from .belief import BeliefTarget, check_belief_entries

# What the action head reads (PomdpConfig.head_input).
HEAD_INPUTS = ("features", "belief", "belief_relations")


def _identity_mapping() -> dict[str, NormalizationMode]:
    return {kind.value: NormalizationMode.IDENTITY for kind in FeatureType}


@dataclass
class PomdpConfig(PreTrainedConfig):
    """Base of the four encoder configs; each registers itself as ``pomdp_<name>``.

    ``n_obs_steps`` keeps LeRobot's meaning, the observation window that ``lerobot-train`` loads through
    ``delta_timestamps``: 1 for ``single``, the stack size for ``framestack`` and the training window for
    the sequence models (which still use the whole episode in ``select_action``).
    """

    # Encoder.
    tile_embed_dim: int = 8
    cnn_channels: int = 32
    feature_dim: int = 128
    direction_embed_dim: int = 8

    # Head. ``head_input`` is what the action head reads: ``features`` (the encoder's, memory included)
    # or ``belief`` (the step's own view encoding and the belief head's class probabilities, so memory
    # reaches the action only through the belief; needs the belief loss; policy.py), or
    # ``belief_relations`` (those, and for each two objects the probability that the belief gives them
    # the same type, computed from its type probabilities; needs ``belief_entries="types"``).
    head_hidden_dim: int = 128
    head_input: str = "features"

    # Training.
    optimizer_lr: float = 1e-3
    optimizer_weight_decay: float = 1e-4
    optimizer_grad_clip_norm: float = 10.0

    # Belief (training only, see policies/common/belief.py). A weight > 0 adds the belief head's loss;
    # the targets are found from the training data when training starts (``pomdp train``, or lerobot-train
    # from the dataset folder) and saved here, so ``from_pretrained`` rebuilds the same head.
    belief_weight: float = 0.0
    belief_targets: list[BeliefTarget] | None = None
    belief_hidden_dim: int = 0
    # Which entries the targets are found among: ``varying`` (all that vary), ``objects`` (those of the
    # cells that always hold an object, and the agent's: for layouts whose walls vary), ``relations``
    # (those, and which objects are of the same type: for objects that move with the layout) or ``types``
    # (the objects' entries, and each object's type instead of the relations; belief.py).
    belief_entries: str = "varying"
    # Ask for an entry only from the step its cells have first been in the agent's view (the agent's own
    # entries always): the belief is then a memory of what was seen, never a guess from the layouts the
    # data holds. Needs whole episodes, so the sequence models only (policies/common/seen.py).
    belief_seen_only: bool = False
    # With ``belief_seen_only``: ask for a target not yet seen too, as one more class, "not seen yet",
    # so the belief also says what is still to be looked at (for an action head that reads the belief),
    # instead of leaving the head's output there untrained.
    belief_unseen_class: bool = False

    # Processors. LeRobot's field, kept so lerobot-train can override its processors; the grid and the
    # actions are categorical, so every feature type must stay IDENTITY.
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=_identity_mapping)

    # Sequence models get one target per step of the window; the others one for its last step.
    per_step_targets: ClassVar[bool] = False

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_positive(
            "n_obs_steps",
            "tile_embed_dim",
            "cnn_channels",
            "feature_dim",
            "direction_embed_dim",
            "head_hidden_dim",
        )
        if self.optimizer_lr <= 0:
            raise ValueError(f"optimizer_lr must be > 0, got {self.optimizer_lr}")
        self._check_belief()
        for kind, mode in self.normalization_mapping.items():
            if NormalizationMode(mode) is not NormalizationMode.IDENTITY:
                raise ValueError(
                    f"normalization_mapping[{kind!r}] must be IDENTITY (nothing is normalized), got {mode}"
                )

    def _check_belief(self) -> None:
        weight = self.belief_weight
        if isinstance(weight, bool) or not isinstance(weight, int | float) or not math.isfinite(weight):
            raise ValueError(f"belief_weight must be a number >= 0, got {weight!r}")
        if weight < 0:
            raise ValueError(f"belief_weight must be >= 0 (0 = plain behaviour cloning), got {weight!r}")
        hidden = self.belief_hidden_dim
        if not isinstance(hidden, int) or isinstance(hidden, bool) or hidden < 0:
            raise ValueError(f"belief_hidden_dim must be an integer >= 0 (0 = linear), got {hidden!r}")
        check_belief_entries(self.belief_entries)
        if not isinstance(self.belief_seen_only, bool):
            raise ValueError(f"belief_seen_only must be true or false, got {self.belief_seen_only!r}")
        if self.belief_seen_only and not type(self).per_step_targets:
            raise ValueError(
                f"belief_seen_only needs whole episodes (what each step's episode has shown so far), which "
                f"{self.type} is not trained on; use it with lstm or transformer"
            )
        if not isinstance(self.belief_unseen_class, bool):
            raise ValueError(f"belief_unseen_class must be true or false, got {self.belief_unseen_class!r}")
        if self.belief_unseen_class and not self.belief_seen_only:
            raise ValueError(
                "belief_unseen_class is the class of a target not seen yet, which only belief_seen_only "
                "tells apart: set belief_seen_only=true too"
            )
        if self.head_input not in HEAD_INPUTS:
            raise ValueError(f"head_input must be one of {', '.join(HEAD_INPUTS)}, got {self.head_input!r}")
        if self.reads_belief and not self.belief_active:
            raise ValueError(
                f"head_input={self.head_input!r} reads the belief head, which only the belief loss trains: "
                f"it needs belief_weight > 0, got {self.belief_weight!r}"
            )
        if self.head_input == "belief_relations" and self.belief_entries != "types":
            raise ValueError(
                "head_input='belief_relations' compares the objects' believed types, which only "
                f"belief_entries='types' asks for, got belief_entries={self.belief_entries!r}"
            )
        if self.belief_targets is not None:
            targets = [t if isinstance(t, BeliefTarget) else BeliefTarget(**t) for t in self.belief_targets]
            if not targets:
                raise ValueError("belief_targets must name at least one entry, or be None")
            self.belief_targets = targets

    @property
    def reads_belief(self) -> bool:
        """Whether the action head reads the belief head's probabilities (``head_input`` not ``features``)."""
        return self.head_input != "features"

    @property
    def belief_active(self) -> bool:
        """Whether training adds the belief loss."""
        return self.belief_weight > 0

    def _check_positive(self, *names: str) -> None:
        for name in names:
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")

    @property
    def observation_delta_indices(self) -> list[int] | None:
        return None if self.n_obs_steps == 1 else list(range(1 - self.n_obs_steps, 1))

    @property
    def action_delta_indices(self) -> list[int] | None:
        return self.observation_delta_indices if self.per_step_targets else None

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        """Check the two inputs the policies read and the discrete action.

        Raises:
            ValueError: If ``observation.grid``, ``observation.direction`` or ``action`` is missing or
                has the wrong shape.
        """
        inputs, outputs = self.input_features or {}, self.output_features or {}
        for key, shape in ((GRID, VIEW_SHAPE), (DIRECTION, (1,))):
            if key not in inputs:
                raise ValueError(f"input_features must include {key!r}; got {sorted(inputs)}")
            if tuple(inputs[key].shape) != shape:
                raise ValueError(f"{key} must have shape {shape}, got {tuple(inputs[key].shape)}")
        if ACTION not in outputs or tuple(outputs[ACTION].shape) != (1,):
            raise ValueError(f"output_features must hold {ACTION!r} of shape (1,); got {outputs}")
