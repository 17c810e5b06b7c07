"""Policy fixtures: dataset features, tiny policies of every encoder, synthetic episodes."""

import pytest
import torch
from lerobot.policies.factory import get_policy_class, make_policy_config
from lerobot.utils.feature_utils import dataset_to_policy_features

import policies  # noqa: F401  (registers the four configs)
from pomdp_datasets.schema import ACTION, episode_features

# Small sizes keep the whole suite fast on two CPU cores.
TINY = {
    "tile_embed_dim": 4,
    "cnn_channels": 8,
    "feature_dim": 32,
    "direction_embed_dim": 4,
    "head_hidden_dim": 32,
}
TINY_EXTRA = {
    "pomdp_lstm": {"lstm_hidden_dim": 32},
    "pomdp_transformer": {"d_model": 32, "n_heads": 2, "n_layers": 2, "dim_feedforward": 64},
}


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Tiny models: one thread is faster, and far faster on a shared two-core machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def features():
    """Policy features of an 8x8 task, as ``make_policy`` derives them (ENV state included)."""
    return dataset_to_policy_features(episode_features(8, 8))


@pytest.fixture
def make_config(features):
    """Factory: a tiny config of a registered policy type."""

    def factory(policy_type: str, **overrides):
        inputs = {k: v for k, v in features.items() if k != ACTION}
        kwargs = {**TINY, **TINY_EXTRA.get(policy_type, {}), "device": "cpu", **overrides}
        return make_policy_config(
            policy_type, input_features=inputs, output_features={ACTION: features[ACTION]}, **kwargs
        )

    return factory


@pytest.fixture
def make_policy(make_config):
    """Factory: a tiny, seeded policy of a registered type."""

    def factory(policy_type: str, seed: int = 0, **overrides):
        torch.manual_seed(seed)
        return get_policy_class(policy_type)(make_config(policy_type, **overrides))

    return factory
