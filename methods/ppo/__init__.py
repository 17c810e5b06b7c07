"""PPO fine-tuning of the frame-stack policy (CleanRL style): ``main(Args(...))``, ``pomdp ppo``."""

from .ppo import Agent, Args, FrameStack, main

__all__ = ["Agent", "Args", "FrameStack", "main"]
