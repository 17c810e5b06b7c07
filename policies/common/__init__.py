"""Blocks, batch contract, base config/policy and processors shared by the four encoders."""

from .batch import StepBatch, gather_steps, parse_batch, parse_step
from .blocks import GridCNN, MLPHead, StepEncoder, TileEmbedding
from .config import PomdpConfig
from .configuration_belief import BeliefConfig
from .history import FrameBuffer
from .policy import PomdpPolicy
from .processor import AddGridBatchDimStep, make_pomdp_pre_post_processors

__all__ = [
    "AddGridBatchDimStep",
    "BeliefConfig",
    "FrameBuffer",
    "GridCNN",
    "MLPHead",
    "PomdpConfig",
    "PomdpPolicy",
    "StepBatch",
    "StepEncoder",
    "TileEmbedding",
    "gather_steps",
    "make_pomdp_pre_post_processors",
    "parse_batch",
    "parse_step",
]
