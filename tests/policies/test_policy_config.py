"""Config validation, LeRobot hooks and factory discovery."""

import subprocess
import sys

import pytest
import torch
from lerobot.configs import PreTrainedConfig
from lerobot.optim import AdamWConfig
from lerobot.policies.factory import get_policy_class, make_policy_config, make_pre_post_processors

import policies
from policies.common.batch import parse_batch
from pomdp_datasets.schema import DIRECTION, GRID
from tests.policies.synthetic import POLICY_IDS, POLICY_TYPES, random_episodes

BAD = [
    ("pomdp_framestack", {"n_obs_steps": 0}, "n_obs_steps", "0"),
    ("pomdp_framestack", {"n_obs_steps": -2}, "n_obs_steps", "-2"),
    ("pomdp_single", {"n_obs_steps": 3}, "n_obs_steps", "3"),
    ("pomdp_single", {"feature_dim": 0}, "feature_dim", "0"),
    ("pomdp_framestack", {"head_hidden_dim": -8}, "head_hidden_dim", "-8"),
    ("pomdp_lstm", {"lstm_hidden_dim": 0}, "lstm_hidden_dim", "0"),
    ("pomdp_lstm", {"lstm_layers": 1.5}, "lstm_layers", "1.5"),
    ("pomdp_transformer", {"d_model": 30, "n_heads": 4}, "d_model", "30"),
    ("pomdp_transformer", {"positional_encoding": "rotary"}, "positional_encoding", "rotary"),
    ("pomdp_transformer", {"max_len": 16, "n_obs_steps": 32}, "max_len", "16"),
    ("pomdp_transformer", {"dropout": 1.0}, "dropout", "1.0"),
    ("pomdp_single", {"normalization_mapping": {"STATE": "MEAN_STD"}}, "normalization_mapping", "MEAN_STD"),
    ("pomdp_lstm", {"belief": {"weight": -1.0}}, "belief.weight", "-1.0"),
    ("pomdp_lstm", {"belief": {"weight": float("nan")}}, "belief.weight", "nan"),
    ("pomdp_lstm", {"belief": {"weight": True}}, "belief.weight", "True"),
    (
        "pomdp_single",
        {"belief": {"targets": [{"index": 3, "name": "c", "classes": [5]}]}},
        "belief target",
        "[5]",
    ),
    ("pomdp_single", {"belief": {"targets": [{"index": -1, "name": "c", "classes": [5, 6]}]}}, "index", "-1"),
    ("pomdp_single", {"belief": {"targets": []}}, "belief.targets", "None"),
    ("pomdp_single", {"belief": {"objects": "cells"}}, "belief.objects", "types, relations"),
    ("pomdp_framestack", {"belief": {"seen_only": True}}, "belief.seen_only", "lstm and transformer"),
    ("pomdp_lstm", {"belief": {"head_reads_belief": 1}}, "belief.head_reads_belief", "1"),
    ("pomdp_lstm", {"belief": {"weight": 0, "objects": "relations"}}, "belief.objects", "belief.weight > 0"),
    ("pomdp_lstm", {"belief": "heavy"}, "belief", "heavy"),
]


@pytest.mark.parametrize(
    ("policy_type", "kwargs", "field", "value"), BAD, ids=[f"{t}-{f}={v}" for t, _, f, v in BAD]
)
def test_bad_config_names_the_value(policy_type, kwargs, field, value):
    with pytest.raises(ValueError, match=field) as error:
        make_policy_config(policy_type, device="cpu", **kwargs)
    assert value in str(error.value)


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_factory_finds_the_policy(make_config, policy_type):
    config = make_policy_config(policy_type, device="cpu")
    assert config.type == policy_type and type(config) is PreTrainedConfig.get_choice_class(policy_type)
    policy_cls = get_policy_class(policy_type)
    assert policy_cls is getattr(policies, type(config).__name__.removesuffix("Config") + "Policy")
    assert policy_cls.config_class is type(config) and policy_cls.name == policy_type
    preprocessor, postprocessor = make_pre_post_processors(make_config(policy_type))
    assert preprocessor.name == "policy_preprocessor" and postprocessor.name == "policy_postprocessor"


def test_missing_features_are_named(make_config):
    config = make_policy_config("pomdp_lstm", device="cpu")
    with pytest.raises(ValueError, match="observation.grid"):
        get_policy_class("pomdp_lstm")(config)


@pytest.mark.parametrize(
    ("policy_type", "window", "per_step"),
    [
        ("pomdp_single", None, False),
        ("pomdp_framestack", [-4, -3, -2, -1, 0], False),
        ("pomdp_lstm", list(range(-31, 1)), True),
        ("pomdp_transformer", list(range(-31, 1)), True),
    ],
    ids=POLICY_IDS,
)
def test_delta_indices_and_presets(policy_type, window, per_step):
    config = make_policy_config(policy_type, device="cpu")
    assert config.observation_delta_indices == window
    assert config.action_delta_indices == (window if per_step else None)
    assert config.reward_delta_indices is None
    assert isinstance(config.get_optimizer_preset(), AdamWConfig)
    assert config.get_scheduler_preset() is None


def test_timestamp_gives_the_episode_step():
    """A window ending at episode step 9 (timestamp 0.9 at 10 fps) starts at step 6; padded, at step 0."""
    episodes = random_episodes(batch=2, steps=4)
    batch = {GRID: episodes[GRID], DIRECTION: episodes[DIRECTION], "timestamp": [0.9, 0.2]}
    batch["observation.grid_is_pad"] = [[False] * 4, [True, False, False, False]]
    steps = parse_batch({**batch, "timestamp": torch.tensor([0.9, 0.2])}, fps=10)
    assert steps.first_step.tolist() == [6, 0] and steps.lengths.tolist() == [4, 3]


def test_lerobot_plugin_loading_finds_the_policies():
    """What ``lerobot-train --policy.discover_packages_path=policies`` does, in a fresh interpreter."""
    code = (
        "from lerobot.configs.parser import load_plugin; load_plugin('policies'); "
        "from lerobot.policies.factory import get_policy_class; "
        "print(*(get_policy_class(t).__name__ for t in ('pomdp_single', 'pomdp_framestack', "
        "'pomdp_lstm', 'pomdp_transformer')))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.split() == ["SinglePolicy", "FramestackPolicy", "LstmPolicy", "TransformerPolicy"]


def test_lstm_forget_gate_starts_open_unless_asked_not_to(make_policy):
    policy = make_policy("pomdp_lstm")
    lstm, h = policy.lstm, policy.lstm.hidden_size
    forget = lstm.bias_ih_l0[h : 2 * h] + lstm.bias_hh_l0[h : 2 * h]
    torch.testing.assert_close(forget, torch.full((h,), 4.0))
    default = make_policy("pomdp_lstm", lstm_forget_bias=None)
    kept = default.lstm.bias_ih_l0[h : 2 * h]
    assert 0 < kept.abs().max() <= 1 / h**0.5  # PyTorch's own uniform init
    # Only the forget-gate biases differ: the init draws the same random numbers either way.
    for (name, a), (_, b) in zip(policy.named_parameters(), default.named_parameters(), strict=True):
        if "bias" in name and "lstm" in name:
            torch.testing.assert_close(a[:h], b[:h], msg=name)
            torch.testing.assert_close(a[2 * h :], b[2 * h :], msg=name)
        else:
            torch.testing.assert_close(a, b, msg=name)
