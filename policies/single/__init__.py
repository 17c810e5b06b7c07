"""``pomdp_single``: the current observation only."""

from .configuration_single import SingleConfig
from .modeling_single import SinglePolicy
from .processor_single import make_pomdp_single_pre_post_processors

__all__ = ["SingleConfig", "SinglePolicy", "make_pomdp_single_pre_post_processors"]
