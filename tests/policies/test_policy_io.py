"""save_pretrained / from_pretrained round trips, and the processors around the policies."""

import pytest
import torch
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

from pomdp_datasets.schema import ACTION, DIRECTION, ENV_STATE, GRID
from tests.policies.synthetic import POLICY_IDS, POLICY_TYPES, random_episodes


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_save_load_round_trip(make_policy, policy_type, tmp_path):
    policy = make_policy(policy_type, seed=3)
    policy.save_pretrained(tmp_path)
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path)
    assert loaded.config == policy.config
    assert ENV_STATE not in loaded.config.input_features
    state, loaded_state = policy.state_dict(), loaded.state_dict()
    assert state.keys() == loaded_state.keys()
    for key, value in state.items():
        torch.testing.assert_close(loaded_state[key], value, rtol=0, atol=0, msg=key)
    episodes = random_episodes(batch=2, steps=5)
    assert torch.equal(loaded.predict_logits(episodes), policy.eval().predict_logits(episodes))


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_processors_pass_categorical_data_through(make_policy, policy_type, tmp_path):
    policy = make_policy(policy_type)
    preprocessor, postprocessor = make_pre_post_processors(policy.config, dataset_stats=None)
    episodes = random_episodes(batch=2, steps=3)
    batch = preprocessor(
        {
            GRID: episodes[GRID][:, -1],
            DIRECTION: episodes[DIRECTION][:, -1:],
            ACTION: episodes[ACTION][:, -1:],
        }
    )
    assert batch[GRID].dtype == torch.uint8 and torch.equal(batch[GRID], episodes[GRID][:, -1])
    assert torch.equal(batch[ACTION], episodes[ACTION][:, -1:])
    action = policy.select_action(batch)
    assert torch.equal(postprocessor(action), action)

    # A lone environment observation gets its batch dimension; the pipelines reload from disk.
    preprocessor.save_pretrained(tmp_path)
    postprocessor.save_pretrained(tmp_path)
    preprocessor, postprocessor = make_pre_post_processors(policy.config, pretrained_path=str(tmp_path))
    lone = preprocessor({GRID: episodes[GRID][0, 0], DIRECTION: episodes[DIRECTION][0, 0]})
    assert lone[GRID].shape == (1, 7, 7, 3) and lone[DIRECTION].shape == (1, 1)
    policy.reset()
    assert policy.select_action(lone).shape == (1, 1)


def test_preprocessor_keeps_a_batch_of_scalar_actions(make_policy):
    """lerobot-train collates scalar actions to (B,): LeRobot's own batch step would make them (1, B)."""
    policy = make_policy("pomdp_framestack")
    preprocessor, _ = make_pre_post_processors(policy.config)
    episodes = random_episodes(batch=4, steps=5)
    batch = preprocessor({**episodes, ACTION: episodes[ACTION][:, -1]})
    assert torch.equal(batch[ACTION], episodes[ACTION][:, -1])
    assert torch.isfinite(policy.forward(batch)[0])
