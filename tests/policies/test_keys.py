"""The ``--policy-arg`` keys read from the policy configs' source are exactly the configs' own fields,
with their defaults (the imported classes are the truth; the reader must follow them)."""

import dataclasses

import pytest
from lerobot.configs import PreTrainedConfig

import policies
from policies.keys import ENCODER_CLASSES, NOT_SETTINGS, policy_keys
from pomdp_datasets.cliutil import key_value


def own_fields(cls) -> dict[str, object]:
    """Fields a pomdp config declares (LeRobot's base fields only where a pomdp class redeclares them)."""
    declared = {
        name for klass in cls.__mro__ if issubclass(klass, PreTrainedConfig) and klass is not PreTrainedConfig
        for name in klass.__dict__.get("__annotations__", {})
    }  # fmt: skip
    fields = {}
    for f in dataclasses.fields(cls):
        if f.name in declared and f.name not in NOT_SETTINGS:
            fields[f.name] = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    return fields


@pytest.mark.parametrize("encoder", list(ENCODER_CLASSES), ids=list(ENCODER_CLASSES))
def test_the_source_reader_finds_every_field_and_its_default(encoder):
    expected = own_fields(getattr(policies, ENCODER_CLASSES[encoder]))
    keys = policy_keys()[encoder]
    assert set(keys) == set(expected)
    for name, default in expected.items():
        # what the help shows is what a user types: --policy-arg KEY=SHOWN gives the default back
        assert key_value(f"{name}={keys[name]}") == (name, default), name
