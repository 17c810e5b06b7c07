"""``pomdp train``: behaviour cloning of the four encoders on a named dataset version.

The fast path beside ``lerobot-train``: the version is loaded into memory once (sha256-verified), batches
are gathered by index arithmetic (windows for ``single``/``framestack``, whole padded episodes for
``lstm``/``transformer``), and every run is reproducible from its seed and resumable bit for bit.

The config loads without torch (``pomdp train --help`` reads it); the training loop on first use.
"""

from pomdp_datasets.lazy import lazy_attributes

from .config import ENCODERS, TrainConfig

_LAZY = {
    "Progress": ".checkpoint",
    "latest_checkpoint": ".checkpoint",
    "TrainResult": ".loop",
    "train": ".loop",
}


__getattr__ = lazy_attributes(__name__, _LAZY)


__all__ = ["ENCODERS", "Progress", "TrainConfig", "TrainResult", "latest_checkpoint", "train"]
