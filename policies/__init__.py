"""The four observation encoders as LeRobot policies: ``pomdp_single``, ``pomdp_framestack``,
``pomdp_lstm``, ``pomdp_transformer``.

Importing an encoder's package (``policies.lstm``, ...) registers its config with LeRobot's
``PreTrainedConfig``; :func:`register_policies` imports all four, after which ``lerobot.policies.factory``
(``make_policy_config``, ``get_policy_class``, ``make_policy``, ``make_pre_post_processors``) finds them by
name. ``lerobot-train`` imports every sub-package when given ``--discover_packages_path=policies`` (this
top-level form also works with ``--policy.path``).

This package itself imports nothing heavy: the classes below load (with torch and lerobot) on first use,
so that what only needs a light part of it (``TrainConfig`` for ``pomdp train --help``) stays fast.
"""

import importlib

from pomdp_datasets.lazy import lazy_attributes

POLICY_TYPES = ("pomdp_single", "pomdp_framestack", "pomdp_lstm", "pomdp_transformer")

# Public name -> the sub-package that defines it (imported on first access).
_LAZY = {
    f"{encoder.capitalize()}{kind}": f".{encoder}"
    for encoder in ("single", "framestack", "lstm", "transformer")
    for kind in ("Config", "Policy")
} | {"BeliefConfig": ".common.configuration_belief", "MissionConfig": ".common.configuration_mission"}


def register_policies() -> None:
    """Import the four encoder packages, which registers their configs with LeRobot (idempotent)."""
    for policy_type in POLICY_TYPES:
        importlib.import_module(f"{__name__}.{policy_type.removeprefix('pomdp_')}")


__getattr__ = lazy_attributes(__name__, _LAZY)


__all__ = [
    "POLICY_TYPES",
    "BeliefConfig",
    "FramestackConfig",
    "FramestackPolicy",
    "LstmConfig",
    "LstmPolicy",
    "MissionConfig",
    "SingleConfig",
    "SinglePolicy",
    "TransformerConfig",
    "TransformerPolicy",
    "register_policies",
]
