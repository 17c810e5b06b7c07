"""Processors of ``pomdp_single`` (found by lerobot's factory by name)."""

from policies.common.processor import make_pomdp_pre_post_processors as make_pomdp_single_pre_post_processors

__all__ = ["make_pomdp_single_pre_post_processors"]
