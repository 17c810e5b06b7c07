"""Behaviour-cloning loss: finite, decreasing, and memory where the task needs it."""

import pytest
import torch
import torch.nn.functional as F

from policies import POLICY_TYPES
from policies.common.batch import GRID_IS_PAD
from pomdp_datasets.schema import ACTION, DIRECTION, ENV_STATE, GRID
from tests.policies.synthetic import POLICY_IDS, memory_episodes, random_episodes


def overfit(policy, batch, steps: int = 150) -> list[float]:
    optimizer = torch.optim.Adam(policy.parameters(), lr=3e-3)
    losses = []
    policy.train()
    for _ in range(steps):
        loss, info = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    return losses


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_loss_decreases_on_memory_task(make_policy, policy_type):
    policy = make_policy(policy_type)
    batch = memory_episodes(batch=8, steps=6)
    losses = overfit(policy, batch)
    assert all(torch.isfinite(torch.tensor(losses)))
    assert losses[-1] < 0.5 * losses[0]
    # The cue is in step 0 only: the single-step policy acts right there alone (chance after), the 5-frame
    # stack up to step 4, the sequence models all along.
    solved = {"pomdp_single": 1, "pomdp_framestack": 5}.get(policy_type, 6)
    accuracy = (policy.predict_logits(batch).argmax(-1) == batch[ACTION]).float().mean(0)  # (T,)
    assert torch.equal(accuracy[:solved], torch.ones(solved))
    assert torch.equal(accuracy[solved:], torch.full((6 - solved,), 0.5))


def rows(batch: dict, row: int, steps: slice) -> dict:
    return {key: value[row : row + 1, steps] for key, value in batch.items()}


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_padding_is_invisible(make_policy, policy_type):
    """A padded row's loss is the loss of its real steps alone, padding at the start or the end."""
    policy = make_policy(policy_type)
    episodes = random_episodes(batch=3, steps=7)
    pad = torch.zeros(3, 7, dtype=torch.bool)
    pad[0, :3] = True  # a lerobot-train window reaching before the episode start
    pad[1, 5:] = True  # a shorter episode padded at the end
    loss, info = policy.forward({**episodes, GRID_IS_PAD: pad, f"{ACTION}_is_pad": pad})
    per_row, _ = policy.forward({**episodes, GRID_IS_PAD: pad, f"{ACTION}_is_pad": pad}, reduction="none")
    assert set(info) == {"ce_loss", "accuracy"} and per_row.shape == (3,)
    alone = [
        policy.forward(rows(episodes, 0, slice(3, 7)))[0],
        policy.forward(rows(episodes, 1, slice(0, 5)))[0],
    ]
    torch.testing.assert_close(per_row[:2], torch.stack(alone), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(
        loss, (per_row * torch.tensor([4.0, 5.0, 7.0])).sum() / 16, rtol=1e-5, atol=1e-6
    )


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_last_step_targets(make_policy, policy_type):
    """One target per row, (B,) or (B, 1), is the last real step's: the per-step loss there."""
    policy = make_policy(policy_type)
    episodes = random_episodes(batch=2, steps=5)
    per_step = F.cross_entropy(policy.predict_logits(episodes)[:, -1], episodes[ACTION][:, -1])
    for action in (episodes[ACTION][:, -1], episodes[ACTION][:, -1:]):
        loss, _ = policy.forward({**episodes, ACTION: action})
        torch.testing.assert_close(loss, per_step, rtol=1e-5, atol=1e-6)
    one_step = {
        GRID: episodes[GRID][:, 0],
        DIRECTION: episodes[DIRECTION][:, 0],
        ACTION: episodes[ACTION][:, 0],
    }
    assert torch.isfinite(policy.forward(one_step)[0])


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_full_state_is_ignored(make_policy, policy_type):
    policy = make_policy(policy_type)
    episodes = random_episodes(batch=2, steps=4)
    scrambled = {**episodes, ENV_STATE: torch.zeros_like(episodes[ENV_STATE])}
    assert torch.equal(policy.forward(episodes)[0], policy.forward(scrambled)[0])
    assert ENV_STATE not in policy.config.input_features
