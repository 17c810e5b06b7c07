"""Building blocks shared by the four encoders: tile embedding + CNN step encoder, and the MLP head."""

from typing import TYPE_CHECKING

import torch
from torch import Tensor, nn

from pomdp_datasets.schema import VIEW_SIZE

from .mission import FiLM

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
    """Two 3x3 convolutions over the 7x7 view and a linear layer: (N, C, 7, 7) -> (N, D).

    With ``film_dim``, a :class:`~policies.common.mission.FiLM` of the mission vector scales and shifts each
    convolution's maps before its ReLU (BabyAI's place); without, the layers are exactly the mission-blind
    ones (same parameters, same names).
    """

    FILM_AFTER = (0, 2)  # the two convolutions of net

    def __init__(self, in_channels: int, channels: int, out_dim: int, film_dim: int = 0):
        super().__init__()
        self.film = nn.ModuleList(FiLM(film_dim, channels) for _ in self.FILM_AFTER) if film_dim else None
        self.net = nn.Sequential(
            nn.Conv2d(in_channels, channels, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(channels, channels, 3, padding=1),
            nn.ReLU(),
            nn.Flatten(),
            nn.Linear(channels * VIEW_SIZE * VIEW_SIZE, out_dim),
            nn.ReLU(),
        )

    def forward(self, x: Tensor, mission: Tensor | None = None) -> Tensor:
        """x (N, C, 7, 7), and with FiLM the mission vector of each (N, M) -> (N, D)."""
        if self.film is None:
            return self.net(x)
        films = dict(zip(self.FILM_AFTER, self.film, strict=True))
        for i, layer in enumerate(self.net):
            x = layer(x)
            if i in films:
                x = films[i](x, mission)
        return x


class StepEncoder(nn.Module):
    """Encodes the view and direction of each step, or of a stack of ``n_frames`` steps.

    A stack is laid along the CNN's channels (oldest first) and its directions are concatenated;
    frames flagged in ``frame_valid`` as absent (before the episode start) contribute zeros. With
    ``mission_dim`` each step is conditioned on its row's mission vector, by FiLM in the CNN.
    """

    def __init__(
        self,
        tile_dim: int,
        cnn_channels: int,
        feature_dim: int,
        direction_dim: int,
        n_frames: int = 1,
        mission_dim: int = 0,
    ):
        super().__init__()
        self.n_frames = n_frames
        self.tiles = TileEmbedding(tile_dim)
        self.cnn = GridCNN(n_frames * self.tiles.out_channels, cnn_channels, feature_dim, mission_dim)
        self.direction = nn.Embedding(N_DIRECTIONS, direction_dim)
        self.mission_dim = mission_dim
        self.out_dim = feature_dim + n_frames * direction_dim

    @classmethod
    def from_config(cls, config: "PomdpConfig", n_frames: int = 1) -> "StepEncoder":
        """The encoder a :class:`~policies.common.config.PomdpConfig` describes (its mission conditioning
        where ``config.mission`` is active)."""
        mission = config.mission
        return cls(
            config.tile_embed_dim,
            config.cnn_channels,
            config.feature_dim,
            config.direction_embed_dim,
            n_frames,
            mission.hidden_dim if mission.active else 0,
        )

    def forward(
        self,
        grid: Tensor,
        direction: Tensor,
        frame_valid: Tensor | None = None,
        mission: Tensor | None = None,
    ) -> Tensor:
        """Encode steps.

        Args:
            grid: (B, T, 7, 7, 3), or (B, T, K, 7, 7, 3) stacks with K = ``n_frames``.
            direction: (B, T), or (B, T, K).
            frame_valid: (B, T, K) bool, stacks only; None = all frames present.
            mission: (B, M) each row's mission vector; needed (only) when the encoder has ``mission_dim``.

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
        film = None
        if self.mission_dim:
            if mission is None:
                raise ValueError("this encoder reads the mission: give each row's mission vector")
            film = mission[:, None].expand(b, t, mission.shape[-1]).reshape(b * t, -1)  # (B, M) -> (B*T, M)
        features = self.cnn(tiles.flatten(0, 1).flatten(1, 2), film)  # -> (B*T, K*3E, 7, 7) -> (B*T, D)
        return torch.cat([features.view(b, t, -1), heading.flatten(2)], dim=-1)  # -> (B, T, D + K*Dd)


class MLPHead(nn.Module):
    """Two-layer MLP from features to action logits: (..., in_dim) -> (..., n_actions)."""

    def __init__(self, in_dim: int, hidden_dim: int, n_actions: int):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, n_actions))

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)
