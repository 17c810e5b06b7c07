"""Synthetic episodes for the policy tests: (B, T, ...) tensors in the batch contract's layout."""

import torch

from policies import POLICY_TYPES
from pomdp_datasets.schema import ACTION, DIRECTION, ENV_STATE, GRID

POLICY_IDS = [name.removeprefix("pomdp_") for name in POLICY_TYPES]


def random_episodes(batch: int, steps: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """Random (valid-range) views, directions, actions and full states: (B, T, ...)."""
    g = torch.Generator().manual_seed(seed)
    grid = torch.stack(
        [
            torch.randint(0, 11, (batch, steps, 7, 7), generator=g),
            torch.randint(0, 6, (batch, steps, 7, 7), generator=g),
            torch.randint(0, 3, (batch, steps, 7, 7), generator=g),
        ],
        dim=-1,
    ).to(torch.uint8)
    return {
        GRID: grid,
        DIRECTION: torch.randint(0, 4, (batch, steps), generator=g),
        ENV_STATE: torch.randint(0, 255, (batch, steps, 198), generator=g).to(torch.uint8),
        ACTION: torch.randint(0, 7, (batch, steps), generator=g),
    }


def memory_episodes(batch: int, steps: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """Episodes whose every action is set by a cue seen only in the first frame.

    Step 0 is a view full of keys (cue 0) or of balls (cue 1) in random colors; every later step is the
    same all-wall view facing the same way, so only memory of step 0 tells the action.
    """
    episodes = random_episodes(batch, steps, seed)
    cue = torch.arange(batch) % 2
    grid = episodes[GRID]
    grid[:, 1:] = torch.tensor([2, 5, 0], dtype=torch.uint8)  # grey walls
    grid[:, 0, ..., 0] = (5 + cue).view(batch, 1, 1).to(torch.uint8)  # key = 5, ball = 6
    grid[:, 0, ..., 2] = 0
    episodes[DIRECTION][:, 1:] = 0
    episodes[ACTION] = cue[:, None].expand(batch, steps).clone()
    return episodes


def step(episodes: dict[str, torch.Tensor], t: int) -> dict[str, torch.Tensor]:
    """The environments' observation at step t, as ``select_action`` receives it."""
    return {GRID: episodes[GRID][:, t], DIRECTION: episodes[DIRECTION][:, t, None]}
