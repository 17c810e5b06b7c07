"""Policy fixtures: dataset features, tiny policies of every encoder, synthetic episodes."""

import pytest
import torch
from lerobot.policies.factory import get_policy_class

from tests.fixtures.policies import (  # noqa: F401  (fixtures and names the tests import from here)
    TINY,
    TINY_EXTRA,
    one_torch_thread,
    task_features,
    tiny_config,
)


@pytest.fixture
def features():
    """Policy features of an 8x8 task, as ``make_policy`` derives them (ENV state included)."""
    return task_features(8)


@pytest.fixture
def make_config(features):
    """Factory: a tiny config of a registered policy type."""

    def factory(policy_type: str, **overrides):
        return tiny_config(policy_type, features, **overrides)

    return factory


@pytest.fixture
def make_policy(make_config):
    """Factory: a tiny, seeded policy of a registered type."""

    def factory(policy_type: str, seed: int = 0, **overrides):
        torch.manual_seed(seed)
        return get_policy_class(policy_type)(make_config(policy_type, **overrides))

    return factory
