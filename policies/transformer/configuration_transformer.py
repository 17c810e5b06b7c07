"""Config of the attention policy: causal self-attention over the episode so far."""

from dataclasses import dataclass
from typing import ClassVar

from lerobot.configs import PreTrainedConfig

from policies.common.config import PomdpConfig
from pomdp_datasets.schema import FPS

POSITIONAL_ENCODINGS = ("learned", "sinusoidal")


@PreTrainedConfig.register_subclass("pomdp_transformer")
@dataclass
class TransformerConfig(PomdpConfig):
    """A causal transformer over per-step features, positions given by the episode step index.

    ``select_action`` attends to the whole episode so far (a key/value cache), up to ``max_len`` steps:
    keep ``max_len`` at or above the environment's ``max_steps``. lerobot-train can only load fixed
    windows: it trains on the last ``n_obs_steps`` steps with a target at every step, and positions
    read from the batch's ``timestamp`` at ``fps``. ``pomdp train`` trains on whole episodes.
    """

    # Encoder.
    n_obs_steps: int = 32
    d_model: int = 64
    n_heads: int = 4
    n_layers: int = 2
    dim_feedforward: int = 256
    dropout: float = 0.0
    max_len: int = 1024
    positional_encoding: str = "learned"
    fps: float = float(FPS)

    per_step_targets: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_positive("d_model", "n_heads", "n_layers", "dim_feedforward", "max_len")
        if self.d_model % self.n_heads:
            raise ValueError(f"d_model must be a multiple of n_heads ({self.n_heads}), got {self.d_model}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")
        if self.positional_encoding not in POSITIONAL_ENCODINGS:
            raise ValueError(
                f"positional_encoding must be one of {POSITIONAL_ENCODINGS}, got {self.positional_encoding!r}"
            )
        if self.max_len < self.n_obs_steps:
            raise ValueError(f"max_len must be >= n_obs_steps ({self.n_obs_steps}), got {self.max_len}")
        if self.fps <= 0:
            raise ValueError(f"fps must be > 0, got {self.fps}")
