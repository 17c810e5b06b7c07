"""Blocks, batch contract, base config/policy and processors shared by the four encoders.

This package imports nothing heavy itself: each name below loads its module (with torch and lerobot) on
first use, so what needs only a light part (``configuration_belief`` for the commands' help) stays fast.
"""

from pomdp_datasets.lazy import lazy_attributes

# Public name -> the module that defines it (imported on first access).
_LAZY = {
    "AddGridBatchDimStep": ".processor",
    "BeliefConfig": ".configuration_belief",
    "FrameBuffer": ".history",
    "GridCNN": ".blocks",
    "MLPHead": ".blocks",
    "MissionConfig": ".configuration_mission",
    "MissionEncoder": ".mission",
    "PomdpConfig": ".config",
    "PomdpPolicy": ".policy",
    "StepBatch": ".batch",
    "StepEncoder": ".blocks",
    "TileEmbedding": ".blocks",
    "gather_steps": ".batch",
    "make_pomdp_pre_post_processors": ".processor",
    "parse_batch": ".batch",
    "parse_step": ".batch",
}


__getattr__ = lazy_attributes(__name__, _LAZY)


__all__ = sorted(_LAZY)
