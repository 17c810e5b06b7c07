"""A loaded learner stepped through one env, for this folder's scripts (trace.py, junction.py)."""

import torch

from policies.common.batch import parse_step
from pomdp_datasets.schema import DIRECTION, GRID


def observe(policy, obs: dict) -> torch.Tensor:
    """The policy's features of one env observation, (1, F), advancing its episode state."""
    batch = {GRID: torch.as_tensor(obs["image"])[None].long(), DIRECTION: torch.tensor([obs["direction"]])}
    return policy.step_features(*parse_step(batch))
