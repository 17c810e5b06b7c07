"""The ``--policy-arg`` keys read from the policy configs' source are exactly the configs' own fields,
sub-configs as ``belief.FIELD``, with their defaults (the imported classes are the truth)."""

import dataclasses

import pytest
from lerobot.configs import PreTrainedConfig

import policies
from policies.keys import ENCODER_CLASSES, NOT_SETTINGS, PER_ENCODER, policy_keys
from pomdp_datasets.cliutil import key_value


def field_defaults(cls, prefix: str = "") -> dict[str, object]:
    """``name -> default`` of a dataclass's fields, a sub-config's as ``prefix.name``."""
    found = {}
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if dataclasses.is_dataclass(default):
            found |= field_defaults(type(default), f"{prefix}{f.name}.")
        elif f"{prefix}{f.name}" not in NOT_SETTINGS:
            found[f"{prefix}{f.name}"] = default
    return found


def own_fields(cls) -> dict[str, object]:
    """The fields a pomdp config declares (LeRobot's base fields only where a pomdp class redeclares them)."""
    declared = {
        name for klass in cls.__mro__ if issubclass(klass, PreTrainedConfig) and klass is not PreTrainedConfig
        for name in klass.__dict__.get("__annotations__", {})
    }  # fmt: skip
    return {name: value for name, value in field_defaults(cls).items() if name.split(".")[0] in declared}


@pytest.mark.parametrize("encoder", list(ENCODER_CLASSES), ids=list(ENCODER_CLASSES))
def test_the_source_reader_finds_every_field_and_its_default(encoder):
    expected = own_fields(getattr(policies, ENCODER_CLASSES[encoder]))
    keys = policy_keys()[encoder]
    assert set(keys) == set(expected)
    for name, default in expected.items():
        if default is None:  # filled in per encoder by the config
            assert keys[name] == PER_ENCODER, name
        else:  # what the help shows is what a user types: --policy-arg KEY=SHOWN gives the default back
            assert key_value(f"{name}={keys[name]}") == (name, default), name
    assert any("." in name for name in keys), "the belief sub-config's fields are listed as belief.FIELD"
