"""The mission encoder: words and vocabulary, its config, its round trip, and how the policies read it."""

import json

import pytest
import torch
from lerobot.policies.factory import get_policy_class

from policies.common.configuration_mission import MissionConfig, build_vocabulary, mission_words
from policies.common.mission import PAD, UNK, MissionEncoder, Tokenizer
from tests.policies.synthetic import POLICY_IDS, POLICY_TYPES, random_episodes, step

MISSIONS = ["go to the red door", "go to the blue door", "Go to the GREEN door."]
VOCABULARY = build_vocabulary(MISSIONS)


def test_words_are_lower_case_and_split_on_punctuation():
    assert mission_words("Go to the red door, then pick up the key.") == [
        *("go", "to", "the", "red", "door", "then", "pick", "up", "the", "key"),
    ]
    assert VOCABULARY == ["blue", "door", "go", "green", "red", "the", "to"]


def test_unknown_words_are_unk_and_every_mission_has_a_token():
    tokenizer = Tokenizer(VOCABULARY)
    ids = tokenizer(["go to the purple door", "", "red"])
    offset = VOCABULARY.index
    assert ids[0].tolist() == [offset("go") + 2, offset("to") + 2, offset("the") + 2, UNK, offset("door") + 2]
    assert ids[1].tolist() == [UNK, PAD, PAD, PAD, PAD]
    assert ids[2].tolist() == [offset("red") + 2, PAD, PAD, PAD, PAD]


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"hidden_dim": 0}, "mission.hidden_dim must be an integer >= 1, got 0"),
        ({"enabled": "yes"}, "mission.enabled must be true, false or null, got 'yes'"),
        ({"vocabulary": ["red", "blue"]}, "distinct sorted words"),
        ({"vocabulary": ["Red"]}, "distinct sorted words"),
        ({"enabled": False, "vocabulary": ["red"]}, "mission.enabled=false reads no mission"),
    ],
)
def test_bad_mission_settings_name_the_value(fields, message):
    with pytest.raises(ValueError, match=message):
        MissionConfig(**fields)


@pytest.mark.parametrize(
    "enabled, missions, active",
    [
        (None, ["go to the red door"], False),
        (None, MISSIONS, True),
        (False, MISSIONS, False),
        (True, ["go to the red door"], True),
    ],
)
def test_the_encoder_is_on_with_two_missions_unless_told(enabled, missions, active):
    config = MissionConfig(enabled=enabled)
    config.resolve(missions)
    assert config.active is active
    assert config.vocabulary == (build_vocabulary(missions) if active else None)


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_a_constant_mission_adds_no_parameters_and_changes_no_output(make_policy, policy_type):
    blind = make_policy(policy_type, seed=1)
    constant = make_policy(policy_type, seed=1)
    constant.config.mission.resolve(["go to the matching object at the end of the hallway"] * 3)
    assert constant.mission_encoder is None and not constant.config.mission.active
    names = [name for name, _ in blind.named_parameters()]
    assert not [name for name in names if "mission" in name or "film" in name]
    episodes = random_episodes(batch=2, steps=4)
    with_task = {**episodes, "task": "go to the matching object at the end of the hallway"}
    assert torch.equal(blind.eval().predict_logits(episodes), constant.eval().predict_logits(with_task))


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_the_vocabulary_and_weights_round_trip_exactly(make_policy, policy_type, tmp_path):
    policy = make_policy(policy_type, seed=2, mission={"vocabulary": VOCABULARY})
    policy.save_pretrained(tmp_path)
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path)
    assert loaded.config.mission == policy.config.mission
    assert loaded.mission_encoder.tokenizer.ids == policy.mission_encoder.tokenizer.ids
    state, loaded_state = policy.state_dict(), loaded.state_dict()
    assert state.keys() == loaded_state.keys()
    assert any(key.startswith("mission_encoder.") for key in state)
    for key, value in state.items():
        torch.testing.assert_close(loaded_state[key], value, rtol=0, atol=0, msg=key)
    unseen = ["go to the purple door", "walk to the red door"]  # words the vocabulary never held
    episodes = {**random_episodes(batch=2, steps=4), "task": unseen}
    assert torch.equal(loaded.predict_logits(episodes), policy.eval().predict_logits(episodes))


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_select_action_reads_task_as_a_str_or_a_list(make_policy, policy_type):
    policy = make_policy(policy_type, mission={"vocabulary": VOCABULARY}).eval()
    episodes = random_episodes(batch=3, steps=3)

    def logits(task) -> torch.Tensor:
        policy.reset()
        steps = [policy.select_action_logits({**step(episodes, t), "task": task}) for t in range(3)]
        return torch.stack(steps)

    red = logits("go to the red door")
    assert torch.equal(red, logits(["go to the red door"] * 3))
    mixed = logits(["go to the red door", "go to the blue door", "go to the red door"])
    assert torch.equal(mixed[:, [0, 2]], red[:, [0, 2]])
    assert not torch.allclose(mixed[:, 1], red[:, 1])
    # The stateless path agrees with the step by step one.
    stateless = policy.predict_logits({**episodes, "task": ["go to the red door"] * 3})
    torch.testing.assert_close(stateless.transpose(0, 1), red, rtol=1e-4, atol=1e-5)


def test_a_mission_policy_without_a_task_says_what_to_give(make_policy):
    policy = make_policy("pomdp_lstm", mission={"vocabulary": VOCABULARY})
    with pytest.raises(ValueError, match="this policy reads the mission: give the batch a 'task'"):
        policy.select_action(step(random_episodes(batch=2, steps=1), 0))
    with pytest.raises(ValueError, match=r"'task' must hold one mission per row \(2\), got 3"):
        policy.select_action({**step(random_episodes(batch=2, steps=1), 0), "task": MISSIONS})


def test_a_folder_saved_before_missions_loads_as_mission_blind(make_policy, tmp_path):
    """A ``config.json`` without the ``mission`` key (every folder saved before it existed) loads, with
    the same outputs."""
    policy = make_policy("pomdp_lstm", seed=4).eval()
    policy.save_pretrained(tmp_path)
    config = json.loads((tmp_path / "config.json").read_text())
    del config["mission"]
    (tmp_path / "config.json").write_text(json.dumps(config))
    loaded = get_policy_class("pomdp_lstm").from_pretrained(tmp_path)
    assert loaded.mission_encoder is None and loaded.config.mission == MissionConfig()
    episodes = random_episodes(batch=2, steps=4)
    assert torch.equal(loaded.predict_logits(episodes), policy.predict_logits(episodes))


def test_a_rollouts_missions_are_encoded_once_and_again_after_the_weights_change():
    encoder = MissionEncoder(
        MissionConfig(enabled=True, vocabulary=sorted(["go", "to", "the", "red", "ball", "door"]))
    )
    encoder.eval()
    calls = []
    encoder.register_forward_hook(lambda module, args, out: calls.append(args[0].shape[0]))
    batch = {"task": ["go to the red ball", "go to the door", "go to the red ball"]}
    with torch.no_grad():
        first = encoder.encode_batch(batch, 3, torch.device("cpu"))
        again = encoder.encode_batch(batch, 3, torch.device("cpu"))
        assert calls == [2] and torch.equal(first, again)  # two distinct missions, encoded once
        assert torch.equal(first[0], first[2])
        assert torch.allclose(first, encoder(encoder.batch_tokens(batch, 3, torch.device("cpu"))))
        encoder.gru.weight_hh_l0.add_(0.5)  # what an optimizer step does: the kept vectors are stale
        changed = encoder.encode_batch(batch, 3, torch.device("cpu"))
    assert calls == [2, 3, 2] and not torch.allclose(changed, first)
    encoder.encode_batch(batch, 3, torch.device("cpu"))  # with autograd on: encoded every time
    assert calls == [2, 3, 2, 3]
