"""The fields and LeRobot hooks shared by every pomdp policy config."""

from dataclasses import dataclass, field
from typing import ClassVar

from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamWConfig

from pomdp_datasets.schema import ACTION, DIRECTION, GRID

from .batch import VIEW_SHAPE
from .configuration_belief import BeliefConfig
from .configuration_mission import MissionConfig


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

    # Head.
    head_hidden_dim: int = 128

    # Training.
    optimizer_lr: float = 1e-3
    optimizer_weight_decay: float = 1e-4
    optimizer_grad_clip_norm: float = 10.0

    # Belief (training only): the belief loss's settings, on by default (configuration_belief.py).
    belief: BeliefConfig = field(default_factory=BeliefConfig)

    # Mission: MiniGrid's mission string as an input, on when the training data has several
    # (configuration_mission.py).
    mission: MissionConfig = field(default_factory=MissionConfig)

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
        self._check_mission()
        for kind, mode in self.normalization_mapping.items():
            if NormalizationMode(mode) is not NormalizationMode.IDENTITY:
                raise ValueError(
                    f"normalization_mapping[{kind!r}] must be IDENTITY (nothing is normalized), got {mode}"
                )

    def _check_belief(self) -> None:
        if isinstance(self.belief, dict):  # from --policy-arg belief.KEY=VALUE or a hand-written config
            self.belief = BeliefConfig(**self.belief)
        if not isinstance(self.belief, BeliefConfig):
            raise ValueError(f"belief must be a BeliefConfig, got {self.belief!r}")
        self.belief.resolve(type(self).per_step_targets)

    def _check_mission(self) -> None:
        if isinstance(self.mission, dict):  # from --policy-arg mission.KEY=VALUE or a hand-written config
            self.mission = MissionConfig(**self.mission)
        if not isinstance(self.mission, MissionConfig):
            raise ValueError(f"mission must be a MissionConfig, got {self.mission!r}")

    @property
    def reads_belief(self) -> bool:
        """Whether the action head reads the belief head's probabilities (``belief.head_reads_belief``)."""
        return bool(self.belief.head_reads_belief)

    @property
    def belief_active(self) -> bool:
        """Whether training adds the belief loss."""
        return self.belief.active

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
