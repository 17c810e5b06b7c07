"""The four observation encoders as LeRobot policies: ``pomdp_single``, ``pomdp_framestack``,
``pomdp_lstm``, ``pomdp_transformer``.

Importing this package registers their configs with LeRobot's ``PreTrainedConfig``, after which
``lerobot.policies.factory`` (``make_policy_config``, ``get_policy_class``, ``make_policy``,
``make_pre_post_processors``) finds them by name. ``lerobot-train`` imports it when given
``--discover_packages_path=policies`` (this top-level form also works with ``--policy.path``).
"""

from .common import BeliefConfig
from .framestack import FramestackConfig, FramestackPolicy
from .lstm import LstmConfig, LstmPolicy
from .single import SingleConfig, SinglePolicy
from .transformer import TransformerConfig, TransformerPolicy

POLICY_TYPES = ("pomdp_single", "pomdp_framestack", "pomdp_lstm", "pomdp_transformer")

__all__ = [
    "POLICY_TYPES",
    "BeliefConfig",
    "FramestackConfig",
    "FramestackPolicy",
    "LstmConfig",
    "LstmPolicy",
    "SingleConfig",
    "SinglePolicy",
    "TransformerConfig",
    "TransformerPolicy",
]
