"""``pomdp_framestack``: the last k observations stacked."""

from .configuration_framestack import FramestackConfig
from .modeling_framestack import FramestackPolicy
from .processor_framestack import make_pomdp_framestack_pre_post_processors

__all__ = ["FramestackConfig", "FramestackPolicy", "make_pomdp_framestack_pre_post_processors"]
