"""The attention policy: per-step CNN features and direction, causal transformer by step index, MLP head."""

from typing import Any

import torch
from torch import Tensor, nn

from policies.common.batch import StepBatch
from policies.common.blocks import StepEncoder
from policies.common.policy import PomdpPolicy

from .attention import Block, KVCache, sinusoidal_table
from .configuration_transformer import TransformerConfig


class TransformerPolicy(PomdpPolicy):
    """Causal self-attention over the episode so far; ``select_action`` keeps a key/value cache."""

    config_class = TransformerConfig
    name = "pomdp_transformer"

    def __init__(self, config: TransformerConfig, **kwargs: Any):
        """Build the policy; ``dataset_meta`` (from ``make_policy``) must have the config's fps.

        Raises:
            ValueError: If the dataset's fps differs from ``config.fps`` (positions would be wrong).
        """
        super().__init__(config, **kwargs)
        meta = kwargs.get("dataset_meta")
        if meta is not None and float(meta.fps) != config.fps:
            raise ValueError(
                f"the dataset has fps {meta.fps} but the config has fps={config.fps}; set --policy.fps"
            )
        self.encoder = StepEncoder.from_config(config)
        self.input = nn.Linear(self.encoder.out_dim, config.d_model)
        if config.positional_encoding == "learned":
            self.position = nn.Embedding(config.max_len, config.d_model)
        else:
            self.register_buffer(
                "sinusoid", sinusoidal_table(config.max_len, config.d_model), persistent=False
            )
        self.blocks = nn.ModuleList(
            Block(config.d_model, config.n_heads, config.dim_feedforward, config.dropout)
            for _ in range(config.n_layers)
        )
        self.norm = nn.LayerNorm(config.d_model)
        self.build_heads(config.d_model, self.encoder.out_dim)
        self.reset()

    def _fps(self) -> float:
        return self.config.fps

    def _embed(self, view: Tensor, position: Tensor) -> Tensor:
        """The steps' view encodings (B, T, D) and positions (B, T) -> tokens (B, T, d_model)."""
        x = self.input(view)
        if self.config.positional_encoding == "learned":
            return x + self.position(position)
        return x + self.sinusoid[position]

    def _check_positions(self, last: Tensor) -> None:
        if bool((last >= self.config.max_len).any()):
            raise ValueError(
                f"episode step {int(last.max())} is past max_len ({self.config.max_len}); raise max_len"
            )

    def sequence_features(self, steps: StepBatch) -> Tensor:
        b, t = steps.direction.shape
        self._check_positions(steps.first_step + steps.lengths - 1)
        position = steps.first_step[:, None] + torch.arange(t, device=steps.grid.device)  # (B, T)
        # Padding only follows a row's real steps, so the causal mask alone keeps it out of them.
        view = self.encoder(steps.grid, steps.direction, mission=steps.mission)  # -> (B, T, D)
        x = self._embed(view, position.clamp(max=self.config.max_len - 1))
        for block in self.blocks:
            x, _ = block(x)
        return self.with_view(self.norm(x), view)  # (B, T, d_model [+ D])

    def step_features(self, grid: Tensor, direction: Tensor, mission: Tensor | None = None) -> Tensor:
        cached = None if not self._cache else self._cache[0][0].shape[0]
        self._check_batch_size(cached, grid.shape[0])
        position = torch.full((grid.shape[0], 1), self._step, dtype=torch.long, device=grid.device)
        self._check_positions(position)
        view = self.encoder(grid[:, None], direction[:, None], mission=mission)  # (B, 1, D)
        x = self._embed(view, position)  # (B, 1, d_model)
        caches: list[KVCache] = []
        for i, block in enumerate(self.blocks):
            x, cache = block(x, self._cache[i] if self._cache else None)
            caches.append(cache)
        self._cache, self._step = caches, self._step + 1
        return self.with_view(self.norm(x[:, 0]), view[:, 0])

    def reset(self) -> None:
        """Forget the episode: empty cache, back to step 0."""
        self._cache: list[KVCache] = []
        self._step = 0
