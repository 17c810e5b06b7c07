"""``pomdp_lstm``: recurrent over the whole episode."""

from .configuration_lstm import LstmConfig
from .modeling_lstm import LstmPolicy
from .processor_lstm import make_pomdp_lstm_pre_post_processors

__all__ = ["LstmConfig", "LstmPolicy", "make_pomdp_lstm_pre_post_processors"]
