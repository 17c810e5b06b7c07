"""The recurrent policy: per-step CNN features and direction into an LSTM, MLP head."""

from typing import Any

import torch
from torch import Tensor, nn

from policies.common.batch import StepBatch
from policies.common.blocks import StepEncoder
from policies.common.policy import PomdpPolicy

from .configuration_lstm import LstmConfig


def init_forget_gate(lstm: nn.LSTM, bias: float) -> None:
    """Start every layer's forget gate at ``sigmoid(bias)``: input-side bias ``bias``, hidden-side 0.

    PyTorch orders each layer's gate biases (input, forget, cell, output), ``hidden_size`` each.
    """
    h = lstm.hidden_size
    with torch.no_grad():
        for layer in range(lstm.num_layers):
            getattr(lstm, f"bias_ih_l{layer}")[h : 2 * h].fill_(bias)
            getattr(lstm, f"bias_hh_l{layer}")[h : 2 * h].zero_()


class LstmPolicy(PomdpPolicy):
    """An LSTM over the episode; ``select_action`` carries (h, c) from step to step."""

    config_class = LstmConfig
    name = "pomdp_lstm"

    def __init__(self, config: LstmConfig, **kwargs: Any):
        super().__init__(config, **kwargs)
        self.encoder = StepEncoder.from_config(config)
        # Unnormalized CNN features saturate the LSTM's gates from the start (training then stalls at
        # the action prior on some seeds): normalize each step's features first.
        self.norm = nn.LayerNorm(self.encoder.out_dim)
        self.lstm = nn.LSTM(
            self.encoder.out_dim, config.lstm_hidden_dim, config.lstm_layers, batch_first=True
        )
        if config.lstm_forget_bias is not None:
            init_forget_gate(self.lstm, config.lstm_forget_bias)
        self.build_heads(config.lstm_hidden_dim, self.encoder.out_dim)
        self._state: tuple[Tensor, Tensor] | None = None

    def sequence_features(self, steps: StepBatch) -> Tensor:
        # Rows are left-aligned, so starting from zero state is starting at the episode's first step,
        # and the end padding comes after every real step: no packing needed.
        features = self.norm(self.encoder(steps.grid, steps.direction, mission=steps.mission))  # (B, T, D)
        hidden, _ = self.lstm(features)  # -> (B, T, H)
        return self.with_view(hidden, features)

    def step_features(self, grid: Tensor, direction: Tensor, mission: Tensor | None = None) -> Tensor:
        self._check_batch_size(None if self._state is None else self._state[0].shape[1], grid.shape[0])
        features = self.norm(self.encoder(grid[:, None], direction[:, None], mission=mission))  # (B, 1, D)
        hidden, self._state = self.lstm(features, self._state)
        return self.with_view(hidden[:, 0], features[:, 0])

    def reset(self) -> None:
        """Back to zero state."""
        self._state = None
