"""Config of the memoryless baseline: the current view and direction only."""

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from policies.common.config import PomdpConfig


@PreTrainedConfig.register_subclass("pomdp_single")
@dataclass
class SingleConfig(PomdpConfig):
    """The current observation only; encoder, head and training fields come from ``PomdpConfig``."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_obs_steps != 1:
            raise ValueError(
                f"pomdp_single sees one observation, so n_obs_steps must be 1, got {self.n_obs_steps}"
            )
