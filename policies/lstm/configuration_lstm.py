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
    # Initial forget-gate bias. PyTorch starts it near 0 (the gate near 1/2), so a cue seen 8 steps
    # before the choice reaches it at ~1/256 of its strength and BC sits on the chance plateau for
    # hundreds of epochs; a bias of 4 (gate ~0.98) keeps most of it (Jozefowicz et al. 2015, Gers 2000).
    # None keeps PyTorch's own init (what results made before this field existed used).
    lstm_forget_bias: float | None = 4.0

    per_step_targets: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_positive("lstm_hidden_dim", "lstm_layers")
