"""``pomdp_transformer``: causal self-attention over the episode so far."""

from .configuration_transformer import TransformerConfig
from .modeling_transformer import TransformerPolicy
from .processor_transformer import make_pomdp_transformer_pre_post_processors

__all__ = ["TransformerConfig", "TransformerPolicy", "make_pomdp_transformer_pre_post_processors"]
