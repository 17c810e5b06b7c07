"""Experts that label episodes from the full state: the interface, the registry and the DP expert."""

from collect.experts.base import Expert, expert_names, make_expert, register_expert
from collect.experts.dp import DPExpert

__all__ = ["DPExpert", "Expert", "expert_names", "make_expert", "register_expert"]
