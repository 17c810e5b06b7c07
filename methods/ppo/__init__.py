"""PPO fine-tuning of the frame-stack policy (CleanRL style): ``main(Args(...))``, ``pomdp ppo``."""

from .ppo import ActorCritic, Args, main
from .rollouts import FrameStack

__all__ = ["ActorCritic", "Args", "FrameStack", "main"]
