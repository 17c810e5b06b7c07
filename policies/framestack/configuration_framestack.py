"""Config of the frame-stack policy: the last ``n_obs_steps`` observations, stacked."""

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from policies.common.config import PomdpConfig


@PreTrainedConfig.register_subclass("pomdp_framestack")
@dataclass
class FramestackConfig(PomdpConfig):
    """The last k observations, zero-padded before the episode start, stacked on the CNN's channels.

    ``n_obs_steps`` is k (LeRobot's field: lerobot-train then loads ``observation_delta_indices``
    ``[-k+1, ..., 0]`` and one target, the action of the last step).
    """

    # Encoder.
    n_obs_steps: int = 5
