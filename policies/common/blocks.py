"""Building blocks shared by the four encoders: tile embedding + CNN step encoder, and the MLP head."""

from typing import TYPE_CHECKING

import torch
from torch import Tensor, nn

from pomdp_datasets.schema import VIEW_SIZE

if TYPE_CHECKING:
    from .config import PomdpConfig

# Sizes of MiniGrid's OBJECT_TO_IDX, COLOR_TO_IDX and STATE_TO_IDX (minigrid.core.constants).
N_OBJECTS = 11
N_COLORS = 6
N_STATES = 3
N_DIRECTIONS = 4


class TileEmbedding(nn.Module):
    """Embeds each tile's (object, color, state) triple: (..., 7, 7, 3) int -> (..., 3E, 7, 7).

    The three indices are categorical, so each gets its own learned vector (one shared table with
    offsets) and the three vectors are concatenated into the tile's channels.
    """

    def __init__(self, dim: int):
        super().__init__()
        self.out_channels = 3 * dim
        self.table = nn.Embedding(N_OBJECTS + N_COLORS + N_STATES, dim)
        self.register_buffer("offsets", torch.tensor([0, N_OBJECTS, N_OBJECTS + N_COLORS]), persistent=False)

    def forward(self, grid: Tensor) -> Tensor:
        x = self.table(grid + self.offsets)  # (..., 7, 7, 3) -> (..., 7, 7, 3, E)
        x = x.flatten(-2)  # -> (..., 7, 7, 3E)
        return x.movedim(-1, -3)  # -> (..., 3E, 7, 7)


class GridCNN(nn.Module):
    """Two 3x3 convolutions over the 7x7 view and a linear layer: (N, C, 7, 7) -> (N, D)."""

    def __init__(self, in_channels: int, channels: int, out_dim: int):
        super().__init__()
        self.net = nn.Sequential(
            nn.Conv2d(in_channels, channels, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(channels, channels, 3, padding=1),
            nn.ReLU(),
            nn.Flatten(),
            nn.Linear(channels * VIEW_SIZE * VIEW_SIZE, out_dim),
            nn.ReLU(),
        )

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)


class StepEncoder(nn.Module):
    """Encodes the view and direction of each step, or of a stack of ``n_frames`` steps.

    A stack is laid along the CNN's channels (oldest first) and its directions are concatenated;
    frames flagged in ``frame_valid`` as absent (before the episode start) contribute zeros.
    """

    def __init__(
        self, tile_dim: int, cnn_channels: int, feature_dim: int, direction_dim: int, n_frames: int = 1
    ):
        super().__init__()
        self.n_frames = n_frames
        self.tiles = TileEmbedding(tile_dim)
        self.cnn = GridCNN(n_frames * self.tiles.out_channels, cnn_channels, feature_dim)
        self.direction = nn.Embedding(N_DIRECTIONS, direction_dim)
        self.out_dim = feature_dim + n_frames * direction_dim

    @classmethod
    def from_config(cls, config: "PomdpConfig", n_frames: int = 1) -> "StepEncoder":
        """The encoder a :class:`~policies.common.config.PomdpConfig` describes."""
        return cls(
            config.tile_embed_dim,
            config.cnn_channels,
            config.feature_dim,
            config.direction_embed_dim,
            n_frames,
        )

    def forward(self, grid: Tensor, direction: Tensor, frame_valid: Tensor | None = None) -> Tensor:
        """Encode steps.

        Args:
            grid: (B, T, 7, 7, 3), or (B, T, K, 7, 7, 3) stacks with K = ``n_frames``.
            direction: (B, T), or (B, T, K).
            frame_valid: (B, T, K) bool, stacks only; None = all frames present.

        Returns:
            (B, T, out_dim) features.
        """
        if self.n_frames == 1 and grid.dim() == 5:
            grid, direction = grid.unsqueeze(2), direction.unsqueeze(2)  # add K = 1
        b, t, k = grid.shape[:3]
        tiles = self.tiles(grid)  # (B, T, K, 7, 7, 3) -> (B, T, K, 3E, 7, 7)
        heading = self.direction(direction)  # (B, T, K) -> (B, T, K, Dd)
        if frame_valid is not None:
            tiles = tiles * frame_valid[..., None, None, None]
            heading = heading * frame_valid[..., None]
        features = self.cnn(tiles.flatten(0, 1).flatten(1, 2))  # -> (B*T, K*3E, 7, 7) -> (B*T, D)
        return torch.cat([features.view(b, t, -1), heading.flatten(2)], dim=-1)  # -> (B, T, D + K*Dd)


class MLPHead(nn.Module):
    """Two-layer MLP from features to action logits: (..., in_dim) -> (..., n_actions)."""

    def __init__(self, in_dim: int, hidden_dim: int, n_actions: int):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, n_actions))

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)
