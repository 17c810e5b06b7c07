"""The frame-stack actor that PPO and GAIL train: a fresh one, or a saved policy folder to fine-tune.

The actor *is* a :class:`~policies.framestack.FramestackPolicy`, so a BC checkpoint starts a run and the
result saves back as a policy folder that ``from_pretrained`` and ``eval`` load.
"""

import math

import torch
from lerobot.policies.factory import make_policy_config
from lerobot.utils.feature_utils import dataset_to_policy_features
from torch import nn

from policies.framestack import FramestackPolicy
from policies.loading import load_policy
from policies.train.config import nest_overrides
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.schema import ACTION, episode_features


def layer_init(layer: nn.Linear, std: float = math.sqrt(2), bias: float = 0.0) -> nn.Linear:
    """CleanRL's orthogonal weights (gain ``std``) and constant bias."""
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


def fresh_actor(overrides: dict, seed: int) -> FramestackPolicy:
    """An untrained frame-stack policy, last layer scaled down (CleanRL: std 0.01) to start near uniform;
    no belief head (PPO trains on rewards, with no full state to decode)."""
    features = dataset_to_policy_features(episode_features(8, 8))  # the env state is dropped by the policy
    inputs = {key: ft for key, ft in features.items() if key != ACTION}
    fields = {"belief": {"weight": 0}, **nest_overrides(overrides)}
    try:
        config = make_policy_config(
            "pomdp_framestack", input_features=inputs, output_features={ACTION: features[ACTION]},
            device="cpu", **fields,
        )  # fmt: skip
    except (TypeError, ValueError) as err:
        raise BadInputError(f"bad policy option for pomdp_framestack: {err}") from err
    torch.manual_seed(seed)
    actor = FramestackPolicy(config)
    layer_init(actor.head.net[-1], std=0.01)
    return actor


def load_actor(path: str) -> FramestackPolicy:
    """A saved frame-stack policy, to fine-tune.

    Raises:
        BadInputError: A missing folder or a policy of another type.
    """
    actor = load_policy(path, device="cpu")
    if not isinstance(actor, FramestackPolicy):
        raise BadInputError(
            f"--init {path!r} is a {actor.config.type} policy; PPO fine-tunes pomdp_framestack"
        )
    return actor
