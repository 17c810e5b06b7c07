"""select_action step by step agrees with the batched forward; reset() really forgets."""

import pytest
import torch

from policies import POLICY_TYPES
from policies.common.batch import GRID_IS_PAD
from pomdp_datasets.schema import DIRECTION, GRID
from tests.policies.synthetic import POLICY_IDS, random_episodes, step

STATEFUL = [name for name in POLICY_TYPES if name != "pomdp_single"]


def stepwise(policy, episodes, steps: int) -> torch.Tensor:
    policy.reset()
    return torch.stack([policy.select_action_logits(step(episodes, t)) for t in range(steps)], 1)


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_select_action_matches_batched_forward(make_policy, policy_type):
    policy = make_policy(policy_type).eval()
    episodes = random_episodes(batch=3, steps=12)
    batched = policy.predict_logits(episodes)  # (B, T, 7)
    policy.reset()
    actions = torch.cat([policy.select_action(step(episodes, t)) for t in range(12)], 1)  # (B, T)
    assert actions.dtype == torch.int64
    assert torch.equal(actions, batched.argmax(-1))
    torch.testing.assert_close(stepwise(policy, episodes, 12), batched, rtol=1e-5, atol=1e-5)
    chunk = policy.predict_action_chunk(episodes)
    assert chunk.shape == (3, 1, 1) and torch.equal(chunk[:, 0, 0], batched[:, -1].argmax(-1))


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_padded_windows_match_select_action(make_policy, policy_type):
    """A lerobot-train window before the episode start (first frame repeated, flagged) and an episode
    padded at the end give select_action's logits on their real steps."""
    policy = make_policy(policy_type).eval()
    episodes = random_episodes(batch=2, steps=8)
    expected = stepwise(policy, episodes, 8)
    window = torch.tensor([0, 0, 0, 0, 1, 2])  # delta indices -5..0 at episode step 2, clamped
    pad = torch.tensor([True, True, True, False, False, False]).expand(2, 6)
    padded = policy.predict_logits(
        {GRID: episodes[GRID][:, window], DIRECTION: episodes[DIRECTION][:, window], GRID_IS_PAD: pad}
    )
    torch.testing.assert_close(padded[:, 3:], expected[:, :3], rtol=1e-5, atol=1e-5)
    end_pad = torch.arange(8).expand(2, 8) >= 5
    garbage = {GRID: episodes[GRID].clone(), DIRECTION: episodes[DIRECTION], GRID_IS_PAD: end_pad}
    garbage[GRID][:, 5:] = 0
    torch.testing.assert_close(policy.predict_logits(garbage)[:, :5], expected[:, :5], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_reset_clears_episode_state(make_policy, policy_type):
    policy = make_policy(policy_type).eval()
    first, second = random_episodes(batch=2, steps=6, seed=1), random_episodes(batch=2, steps=6, seed=2)
    fresh = stepwise(policy, second, 6)
    stepwise(policy, first, 6)
    torch.testing.assert_close(stepwise(policy, second, 6), fresh, rtol=0, atol=0)
    # Without reset, the stateful policies still carry the first episode.
    stepwise(policy, first, 6)
    carried = torch.stack([policy.select_action_logits(step(second, t)) for t in range(6)], 1)
    assert torch.equal(carried, fresh) == (policy_type == "pomdp_single")


@pytest.mark.parametrize("policy_type", STATEFUL, ids=POLICY_IDS[1:])
def test_batch_size_change_needs_reset(make_policy, policy_type):
    policy = make_policy(policy_type).eval()
    episodes = random_episodes(batch=3, steps=2)
    policy.select_action(step(episodes, 0))
    with pytest.raises(ValueError, match="reset"):
        policy.select_action({GRID: episodes[GRID][:2, 1], DIRECTION: episodes[DIRECTION][:2, 1]})
    policy.reset()
    assert policy.select_action(
        {GRID: episodes[GRID][:2, 1], DIRECTION: episodes[DIRECTION][:2, 1]}
    ).shape == (2, 1)


def test_transformer_past_max_len_raises(make_policy):
    policy = make_policy("pomdp_transformer", max_len=32, n_obs_steps=4).eval()
    episodes = random_episodes(batch=1, steps=33)
    with pytest.raises(ValueError, match="max_len"):
        policy.predict_logits(episodes)
    for t in range(32):
        policy.select_action(step(episodes, t))
    with pytest.raises(ValueError, match="max_len"):
        policy.select_action(step(episodes, 32))
