"""The belief sub-config (``config.belief``): its defaults, its refusals, what it resolves per encoder."""

import pytest
from lerobot.policies.factory import make_policy_config

from policies import BeliefConfig
from policies.common.belief import BeliefTarget, find_belief_targets
from policies.common.configuration_belief import DEFAULT_BELIEF_WEIGHT, OBJECT_FACTS
from tests.policies.synthetic import POLICY_IDS, POLICY_TYPES, random_episodes

SEQUENCE_MODELS = ("pomdp_lstm", "pomdp_transformer")
TARGET = {"index": 45, "name": "cell(2,7).object", "classes": [5, 6]}


def test_the_defaults_are_the_measured_recipe():
    belief = BeliefConfig()
    assert belief.weight == DEFAULT_BELIEF_WEIGHT == 2.0 and belief.active
    assert belief.objects == OBJECT_FACTS[0] == "types"
    assert belief.seen_only is None and belief.head_reads_belief is None and belief.targets is None
    assert OBJECT_FACTS == ("types", "relations")


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_a_policy_config_resolves_its_belief_per_encoder(policy_type):
    """With the belief loss, the sequence models ask only for what was seen and act through the belief;
    the frame-based encoders do neither; plain behaviour cloning never does; a choice given is kept."""
    sequence = policy_type in SEQUENCE_MODELS
    config = make_policy_config(policy_type, device="cpu")
    assert config.belief == BeliefConfig(seen_only=sequence, head_reads_belief=sequence)
    assert config.belief_active and config.reads_belief is sequence
    plain = make_policy_config(policy_type, device="cpu", belief={"weight": 0})
    assert plain.belief == BeliefConfig(weight=0, seen_only=False, head_reads_belief=False)
    assert not plain.belief_active and not plain.reads_belief
    flipped = make_policy_config(policy_type, device="cpu", belief={"head_reads_belief": not sequence})
    assert flipped.reads_belief is not sequence and flipped.belief.seen_only is sequence
    if sequence:
        kept = make_policy_config(policy_type, device="cpu", belief={"seen_only": False})
        assert kept.belief.seen_only is False and kept.belief.head_reads_belief is True
    # A BeliefConfig and the dict of its fields build the same config.
    given = make_policy_config(
        policy_type, device="cpu", belief=BeliefConfig(weight=0.5, objects="relations")
    )
    assert (
        given.belief
        == make_policy_config(
            policy_type, device="cpu", belief={"weight": 0.5, "objects": "relations"}
        ).belief
    )


def test_resolve_fills_only_what_is_unset():
    belief = BeliefConfig(head_reads_belief=False)
    belief.resolve(sequence_model=True)
    assert belief.seen_only is True and belief.head_reads_belief is False
    belief.resolve(sequence_model=True)  # resolving again changes nothing
    assert belief == BeliefConfig(seen_only=True, head_reads_belief=False)
    windows = BeliefConfig()
    windows.resolve(sequence_model=False)
    assert windows.seen_only is False and windows.head_reads_belief is False


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"objects": "relations"}, "belief.objects"),
        ({"seen_only": True}, "belief.seen_only"),
        ({"head_reads_belief": True}, "belief.head_reads_belief"),
        ({"targets": [TARGET]}, "belief.targets"),
        (
            {"objects": "relations", "seen_only": True, "head_reads_belief": True},
            "belief.seen_only, belief.head_reads_belief, belief.objects",
        ),
    ],
    ids=["objects", "seen_only", "head_reads_belief", "targets", "all"],
)
def test_weight_zero_refuses_every_belief_option_it_would_ignore(options, named):
    with pytest.raises(ValueError) as error:
        BeliefConfig(weight=0, **options)
    message = str(error.value)
    assert message.startswith("belief.weight=0 is plain behaviour cloning")
    assert f", so {named} would do nothing; drop it or give belief.weight > 0" in message
    with pytest.raises(ValueError, match=f"so {named} would do nothing"):
        make_policy_config("pomdp_lstm", device="cpu", belief={"weight": 0.0, **options})


def test_weight_zero_takes_the_options_at_their_defaults_or_off():
    for options in ({}, {"objects": "types"}, {"seen_only": False, "head_reads_belief": False}):
        assert not BeliefConfig(weight=0, **options).active


@pytest.mark.parametrize("policy_type", ["pomdp_single", "pomdp_framestack"], ids=["single", "framestack"])
def test_seen_only_is_refused_for_the_frame_based_encoders(policy_type):
    with pytest.raises(
        ValueError, match="belief.seen_only needs whole episodes .* only lstm and transformer"
    ):
        make_policy_config(policy_type, device="cpu", belief={"seen_only": True})
    with pytest.raises(ValueError, match="belief.seen_only needs whole episodes"):
        BeliefConfig(seen_only=True).resolve(sequence_model=False)
    assert (
        make_policy_config(policy_type, device="cpu", belief={"seen_only": False}).belief.seen_only is False
    )


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"objects": "cells"}, "belief.objects must be one of types, relations, got 'cells'"),
        ({"objects": "varying"}, "belief.objects must be one of types, relations, got 'varying'"),
        ({"weight": -1}, "belief.weight must be >= 0 (0 = plain behaviour cloning), got -1"),
        ({"weight": "2"}, "belief.weight must be a number >= 0, got '2'"),
        ({"weight": float("inf")}, "belief.weight must be a number >= 0, got inf"),
        ({"seen_only": "yes"}, "belief.seen_only must be true or false, got 'yes'"),
        ({"head_reads_belief": 0}, "belief.head_reads_belief must be true or false, got 0"),
        ({"targets": []}, "belief.targets must name at least one entry, or be None"),
    ],
    ids=[
        "objects",
        "old-entries",
        "negative",
        "string",
        "infinite",
        "seen_only",
        "head_reads_belief",
        "targets",
    ],
)
def test_bad_belief_values_are_named_with_the_choices(options, message):
    with pytest.raises(ValueError) as error:
        BeliefConfig(**options)
    assert str(error.value) == message


def test_the_targets_refuse_unknown_objects_as_the_config_does():
    message = "belief.objects must be one of types, relations, got 'cells'"
    with pytest.raises(ValueError, match=message):
        find_belief_targets(
            random_episodes(batch=1, steps=2)["observation.environment_state"][0].numpy(), "cells"
        )


def test_targets_given_as_dicts_become_belief_targets():
    belief = BeliefConfig(targets=[TARGET])
    assert belief.targets == [BeliefTarget(**TARGET)]
    assert BeliefConfig(targets=belief.targets) == belief
    with pytest.raises(
        ValueError, match="needs two or more distinct sorted classes in 0..255, got \\[6, 5\\]"
    ):
        BeliefConfig(targets=[{**TARGET, "classes": [6, 5]}])
