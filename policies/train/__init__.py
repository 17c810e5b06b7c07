"""``pomdp train``: behaviour cloning of the four encoders on a named dataset version.

The fast path beside ``lerobot-train``: the version is loaded into memory once (sha256-verified), batches
are gathered by index arithmetic (windows for ``single``/``framestack``, whole padded episodes for
``lstm``/``transformer``), and every run is reproducible from its seed and resumable bit for bit.
"""

from .checkpoint import Progress, latest_checkpoint
from .config import ENCODERS, TrainConfig
from .loop import TrainResult, train

__all__ = ["ENCODERS", "Progress", "TrainConfig", "TrainResult", "latest_checkpoint", "train"]
