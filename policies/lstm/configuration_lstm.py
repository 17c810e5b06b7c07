"""Config of the recurrent policy: an LSTM over the whole episode."""

from dataclasses import dataclass
from typing import ClassVar

from lerobot.configs import PreTrainedConfig

from policies.common.config import PomdpConfig


@PreTrainedConfig.register_subclass("pomdp_lstm")
@dataclass
class LstmConfig(PomdpConfig):
    """An LSTM over per-step features; ``select_action`` carries its state over the whole episode.

    lerobot-train can only load fixed windows: it trains on the last ``n_obs_steps`` steps (padded
    before the episode start), with the action of every step as a target, the LSTM starting from zero
    state at the window's first real step. ``pomdp train`` trains on whole episodes.
    """

    # Encoder.
    n_obs_steps: int = 32
    lstm_hidden_dim: int = 128
    lstm_layers: int = 1

    per_step_targets: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_positive("lstm_hidden_dim", "lstm_layers")
