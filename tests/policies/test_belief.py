"""The belief head: targets found from real data, the loss it adds, saved with the policy, never acting."""

import json
from dataclasses import asdict

import numpy as np
import pytest
import torch
from lerobot.policies.factory import get_policy_class

from collect.collector import CollectRequest, collect
from policies.common.batch import parse_batch
from policies.common.belief import (
    ABSENT,
    EXTRA_ENTRIES,
    MAX_OBJECTS,
    OBJECT_ENTRIES,
    PAIRS,
    BeliefHead,
    BeliefTarget,
    entry_name,
    find_belief_targets,
    object_facts,
    object_types,
    relations,
    with_relations,
)
from policies.common.configuration_belief import BeliefConfig
from policies.train.data import load_training_data
from pomdp_datasets.env_state import StateLayout, varying_entries
from pomdp_datasets.sampling import EpisodeSampler, WindowSampler
from pomdp_datasets.schema import ACTION, ENV_STATE, GRID
from tests.policies.synthetic import POLICY_IDS, POLICY_TYPES, memory_episodes, random_episodes, step

# A target on each of two entries of a 198-long (8x8) state, as random_episodes draws it (0..254).
TARGETS = [
    {"index": 45, "name": "cell(2,7).object", "classes": list(range(0, 255, 2))},
    {"index": 196, "name": "carried.color", "classes": list(range(255))},
]
# The belief loss of TARGETS with every option off: the head reads the encoder's features, and every
# target counts at every step (random episodes' views do not show the full grid's cells).
BELIEF = {"weight": 0.5, "targets": TARGETS, "seen_only": False, "head_reads_belief": False}


def without(targets: list[BeliefTarget], prefix: str) -> list[BeliefTarget]:
    """The targets whose names do not start with ``prefix``: the objects' cells and the agent's entries
    for ``object[`` (types) or ``same_type`` (relations)."""
    return [t for t in targets if not t.name.startswith(prefix)]


@pytest.fixture(scope="module")
def memory_states(tmp_path_factory):
    """The full states of 20 real DP episodes of Memory S11 from the start room."""
    from pomdp_datasets.store import LocalStore

    store = LocalStore(tmp_path_factory.mktemp("belief-store"))
    collect(CollectRequest(env="memory-s11", start="left_room", episodes=20, seed=0), store, progress=False)
    return load_training_data("memory-s11-dp-left_room@r1", store)


def test_memory_targets_are_the_cue_the_choices_and_the_agent_pose(memory_states):
    targets = find_belief_targets(memory_states.tensors.environment_state.numpy())
    names = [t.name for t in targets]
    # MemoryS11: the cue at (1, h//2 - 1), the choices at (hallway_end + 1, h//2 -/+ 2), key 5 or ball 6.
    assert names == [
        "cell(1,4).object",
        "cell(9,3).object",
        "cell(9,7).object",
        "agent.x",
        "agent.y",
        "agent.direction",
        "object[0].type",
        "object[1].type",
        "object[2].type",
    ]
    assert [t.classes for t in targets[:3]] == [[5, 6]] * 3 == [t.classes for t in targets[-3:]]
    assert targets[0].index == 45 and targets[3].index == 11 * 11 * 3


@pytest.fixture(scope="module")
def random_length_states(tmp_path_factory):
    """The full states of 40 real DP episodes of Memory S13Random from the env's own start."""
    from pomdp_datasets.store import LocalStore

    store = LocalStore(tmp_path_factory.mktemp("random-length-store"))
    collect(CollectRequest(env="memory-s13-random", episodes=40, seed=0), store, progress=False)
    return load_training_data("memory-s13-random-dp-default@r1", store).tensors.environment_state.numpy()


def test_targets_leave_out_the_varying_walls_of_a_random_length_hallway(random_length_states):
    states = random_length_states
    varying = {i for i, _ in varying_entries(states)}
    objects = without(find_belief_targets(states), "object[")
    assert {t.index for t in objects} < varying and len(objects) < len(varying) / 3
    assert objects[0].name == "cell(1,5).object" and objects[0].classes == [5, 6]  # the cue
    # Left out: every cell that holds structure (unseen, empty, wall, floor) in some frame: the walls, and
    # the cells the choice objects move between with the hallway's length. Kept: an object in every frame.
    layout = StateLayout.from_size(states.shape[1])
    left_out = sorted(i for i in varying - {t.index for t in objects} if i < layout.grid_entries)
    assert left_out and all(states[:, i - i % 3].min() <= 3 for i in left_out)
    assert any(states[:, i - i % 3].max() > 3 for i in left_out)  # the choice cells
    kept = [t for t in objects if t.name.startswith("cell")]
    assert all(states[:, t.index - t.index % 3].min() > 3 for t in kept)
    assert {t.name for t in objects if not t.name.startswith("cell")} == {"agent.x", "agent.direction"}


def test_relations_pair_the_objects_column_by_column():
    side = 8  # 8x8: 192 grid entries, then the agent's six
    state = torch.zeros(198, dtype=torch.long)
    state[: side * side * 3 : 3] = 2  # walls everywhere
    cells = {(6, 2): (5, 1, 0), (1, 6): (4, 2, 1), (1, 5): (6, 1, 0)}  # a key, a closed door, a ball
    for (x, y), fields in cells.items():
        state[(x * side + y) * 3 : (x * side + y) * 3 + 3] = torch.tensor(fields)
    assert len(PAIRS) == MAX_OBJECTS * (MAX_OBJECTS - 1) // 2
    same = dict(zip(PAIRS, relations(state).tolist(), strict=True))
    # Objects 0, 1, 2 are the ball (1,5), the door (1,6) and the key (6,2): no two of the same type.
    assert (same[0, 1], same[0, 2], same[1, 2]) == (0, 0, 0)
    assert {v for pair, v in same.items() if max(pair) > 2} == {ABSENT}
    ball_door = state.clone()
    ball_door[(1 * side + 6) * 3] = 6  # the door becomes a ball: objects 0 and 1 are of the same type
    both = relations(torch.stack([state, ball_door]))  # batched states are paired one by one
    assert both[:, :2].tolist() == [[0, 0], [1, 0]]
    extended = with_relations(state)
    assert torch.equal(extended[:198], state) and torch.equal(
        extended[198 : 198 + len(PAIRS)], relations(state)
    )
    assert object_types(state).tolist() == [6, 4, 5] + [ABSENT] * (MAX_OBJECTS - 3)
    assert object_types(ball_door)[1] == 6
    facts = object_facts(state).view(len(OBJECT_ENTRIES), MAX_OBJECTS)  # type, color, state of each
    # The ball at (1, 5), the closed (1) blue door at (1, 6), the green key at (6, 2).
    assert facts[:, :3].tolist() == [[6, 4, 5], [1, 2, 1], [0, 1, 0], [1, 1, 6], [5, 6, 2]]
    assert (facts[:, 3:] == ABSENT).all()
    assert (
        torch.equal(extended[198 + len(PAIRS) :], object_facts(state))
        and len(extended) == 198 + EXTRA_ENTRIES
    )
    layout = StateLayout.from_size(198)
    named = (45, 192, 198, 199, 198 + len(PAIRS) - 1, 198 + len(PAIRS), 198 + len(PAIRS) + MAX_OBJECTS - 1)
    named += (198 + len(PAIRS) + MAX_OBJECTS, 198 + EXTRA_ENTRIES - 1)
    assert [entry_name(layout, i) for i in named] == [
        "cell(1,7).object",
        "agent.x",
        "same_type[0,1]",
        "same_type[0,2]",
        f"same_type[{MAX_OBJECTS - 2},{MAX_OBJECTS - 1}]",
        "object[0].type",
        f"object[{MAX_OBJECTS - 1}].type",
        "object[0].color",
        f"object[{MAX_OBJECTS - 1}].y",
    ]
    message = "entry 266 is outside a full state of 198, its 28 relations and 8 objects. type, color, state"
    with pytest.raises(ValueError, match=message):
        entry_name(layout, 198 + EXTRA_ENTRIES)
    # Objects past MAX_OBJECTS are left out: x = 0 holds keys in every row, then the ball and the door.
    crowded = state.clone()
    crowded[0 : 3 * side : 3] = 5
    assert relations(crowded).tolist() == [1] * len(PAIRS)
    with pytest.raises(ValueError, match="need a full state of known layout, not one of 50 entries"):
        relations(torch.zeros(50, dtype=torch.long))


def test_relations_ask_for_the_turn_wherever_the_hallway_ends(random_length_states):
    states = random_length_states
    targets = find_belief_targets(states, "relations")
    objects = without(find_belief_targets(states), "object[")
    assert targets[: len(objects)] == objects  # the cue and the agent's entries, then the relations
    # and the choice objects' column (the hallway's end): the same facts as with types
    moving = ["object[1].x", "object[2].x"]
    assert [t.name for t in targets[len(objects) :]] == ["same_type[0,1]", "same_type[0,2]", *moving]
    assert [t.name for t in find_belief_targets(states)[-2:]] == moving
    # Object 0 is the cue at (1, 5), object 1 the upper choice object at (hallway end + 1, 4): it moves.
    h = 13
    upper_x = [np.flatnonzero(s[4 * 3 : h * h * 3 : h * 3] > 3)[0] for s in states]
    assert len(set(upper_x)) > 3
    upper = states[np.arange(len(states)), [(x * h + 4) * 3 for x in upper_x]]
    cue = states[:, (1 * h + 5) * 3]
    head = BeliefHead(4, targets)
    classes = head.classes_of(torch.from_numpy(states).long())
    assert (classes >= 0).all()
    assert (classes[:, -4].numpy() == (cue == upper)).all()  # the cue matches the upper object
    assert (classes[:, -3].numpy() == (cue != upper)).all()
    assert (np.array(targets[-2].classes)[classes[:, -2].numpy()] == np.array(upper_x)).all()
    assert {(int(c), int(u)) for c, u in zip(cue, upper, strict=True)} == {(5, 5), (5, 6), (6, 5), (6, 6)}


def test_types_ask_for_the_choice_objects_wherever_the_hallway_ends(random_length_states):
    states = random_length_states
    targets = find_belief_targets(states, "types")
    assert targets == find_belief_targets(states)  # the default
    # The objects' cells and the agent's entries, then the objects' types, no relation, then the
    # choice objects' column.
    assert targets[:-5] + targets[-2:] == without(find_belief_targets(states, "relations"), "same_type")
    assert [t.name for t in targets[-5:-2]] == ["object[0].type", "object[1].type", "object[2].type"]
    h = 13  # object 1 is the upper choice object at (hallway end + 1, 4), object 2 the lower at (.., 8)
    upper_x = [np.flatnonzero(s[4 * 3 : h * h * 3 : h * 3] > 3)[0] for s in states]
    upper = states[np.arange(len(states)), [(x * h + 4) * 3 for x in upper_x]]
    lower = states[np.arange(len(states)), [(x * h + 8) * 3 for x in upper_x]]
    head = BeliefHead(4, targets)
    classes = head.classes_of(torch.from_numpy(states).long())
    assert (classes >= 0).all() and all(t.classes == [5, 6] for t in targets[-5:-2])  # a key or a ball
    assert (classes[:, -4].numpy() == upper - 5).all() and (classes[:, -3].numpy() == lower - 5).all()
    assert (upper != lower).all()


@pytest.mark.parametrize("policy_type", ["pomdp_lstm", "pomdp_transformer"], ids=["lstm", "transformer"])
def test_a_head_reading_the_belief_of_object_types_reloads(
    random_length_states, make_policy, policy_type, tmp_path
):
    types = [t.__dict__ for t in find_belief_targets(random_length_states, "types")]
    policy = make_policy(policy_type, belief={"weight": 1.0, "targets": types})
    assert policy.config.reads_belief  # the sequence models' default
    width = len(types) * max(len(t["classes"]) for t in types)  # every target's classes
    assert policy.head.net[0].in_features == policy.view_dim + width
    episodes = random_episodes(batch=2, steps=5)
    policy.eval().save_pretrained(tmp_path)
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path)
    assert loaded.config.belief.head_reads_belief is True and loaded.config.belief.objects == "types"
    torch.testing.assert_close(loaded.predict_logits(episodes), policy.predict_logits(episodes))


def test_relations_on_fixed_layouts_add_the_match_to_the_objects_targets(memory_states):
    states = memory_states.tensors.environment_state.numpy()
    targets = find_belief_targets(states, "relations")
    assert targets[:-2] == without(find_belief_targets(states), "object[")
    assert [t.name for t in targets[-2:]] == ["same_type[0,1]", "same_type[0,2]"]  # choices never match
    cue, upper = states[:, targets[0].index], states[:, targets[1].index]  # cells (1,4) and (9,3)
    match = BeliefHead(4, targets).classes_of(torch.from_numpy(states).long())[:, -2]
    assert (match.numpy() == (cue == upper)).all()


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_belief_loss_is_added_with_its_weight(make_policy, policy_type):
    episodes = random_episodes(batch=3, steps=6)
    plain = make_policy(policy_type, seed=1)
    assert plain.belief is None and not any(k.startswith("belief.") for k in plain.state_dict())
    policy = make_policy(policy_type, seed=1, belief=BELIEF)
    # The belief head is built last: every other weight is plain BC's, drawn from the same seed.
    for key, value in plain.state_dict().items():
        assert torch.equal(policy.state_dict()[key], value), key
    per_step = (
        {**episodes}
        if policy.config.per_step_targets
        else {**{k: v[:, -5:] for k, v in episodes.items() if k != ACTION}, ACTION: episodes[ACTION][:, -1:]}
    )
    loss, info = policy.forward(per_step)
    base, base_info = plain.forward(per_step)
    assert info["ce_loss"] == pytest.approx(base_info["ce_loss"], rel=1e-6)
    assert set(info["belief_target_accuracy"]) == {"cell(2,7).object", "carried.color"}
    assert 0 <= info["belief_accuracy"] <= 1
    assert loss.item() == pytest.approx(info["ce_loss"] + 0.5 * info["belief_loss"], rel=1e-5)
    # The belief loss alone trains the encoder too: its gradient reaches the first layer.
    steps = parse_batch(per_step, fps=policy._fps(), state=True)
    features = policy.last_features(steps)[:, None] if steps.last_only else policy.sequence_features(steps)
    mask = torch.ones(features.shape[:2], dtype=torch.bool)
    belief_loss, _, _ = policy.belief.loss(features, steps.target_state(), mask)
    assert belief_loss.item() == pytest.approx(info["belief_loss"], rel=1e-5)
    policy.zero_grad()
    belief_loss.backward()
    assert policy.encoder.tiles.table.weight.grad.abs().sum() > 0
    rows, _ = policy.forward(per_step, reduction="none")
    assert rows.shape == (3,)


def test_belief_needs_the_full_state_in_the_batch(make_policy):
    policy = make_policy("pomdp_lstm", belief={"weight": 1.0, "targets": TARGETS})
    episodes = random_episodes(batch=2, steps=4)
    del episodes[ENV_STATE]
    with pytest.raises(ValueError, match="belief loss needs observation.environment_state"):
        policy.forward(episodes)
    # Plain behaviour cloning has no belief head and needs no state.
    plain = make_policy("pomdp_lstm")
    assert plain.belief is None and "belief_loss" not in plain.forward(episodes)[1]
    with pytest.raises(ValueError, match="has no belief head \\(it was trained with belief.weight=0\\)"):
        plain.predict_belief(episodes)


@pytest.mark.parametrize("belief", [{"weight": 1.0}, BeliefConfig()], ids=["weight-1", "default"])
def test_belief_weight_without_targets_or_dataset_is_refused(make_config, belief):
    config = make_config("pomdp_lstm", belief=belief)
    with pytest.raises(ValueError, match="the belief loss needs belief.targets: .* or set belief.weight=0"):
        get_policy_class("pomdp_lstm")(config)


@pytest.mark.parametrize("objects", ["relations", "types"])
def test_relations_belief_loss_trains_and_reloads(random_length_states, make_config, tmp_path, objects):
    targets = find_belief_targets(random_length_states, objects)
    episodes = random_episodes(batch=3, steps=6)
    episodes[ENV_STATE] = torch.from_numpy(random_length_states[:18]).view(3, 6, -1)  # real 13x13 states
    config = make_config(
        "pomdp_lstm",
        belief={
            "weight": 1.0,
            "objects": objects,
            "targets": [t.__dict__ for t in targets],
            "seen_only": False,
        },
    )
    policy = get_policy_class("pomdp_lstm")(config)
    _, info = policy.forward(episodes)
    assert set(info["belief_target_accuracy"]) == {t.name for t in targets}
    policy.save_pretrained(tmp_path)
    loaded = get_policy_class("pomdp_lstm").from_pretrained(tmp_path)
    assert loaded.config.belief.objects == objects and loaded.belief.names == [t.name for t in targets]
    assert loaded.forward(episodes)[1]["belief_loss"] == pytest.approx(info["belief_loss"], rel=1e-6)


# Belief settings a saved config must give back exactly: the defaults, and every field changed.
SAVED_BELIEFS = {
    "defaults": {"weight": 1.0, "targets": TARGETS},
    "changed": {"weight": 0.25, "objects": "relations", "head_reads_belief": True, "targets": TARGETS},
}


@pytest.mark.parametrize("belief", SAVED_BELIEFS.values(), ids=SAVED_BELIEFS.keys())
@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_save_load_rebuilds_the_same_belief_head(make_policy, policy_type, tmp_path, belief):
    policy = make_policy(policy_type, seed=2, belief=belief)
    sequence = policy.config.per_step_targets
    assert policy.config.belief.seen_only is sequence  # resolved before saving
    assert policy.config.belief.head_reads_belief is (sequence or "head_reads_belief" in belief)
    policy.save_pretrained(tmp_path)
    saved = json.loads((tmp_path / "config.json").read_text())["belief"]
    assert saved == asdict(policy.config.belief)
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path)
    assert isinstance(loaded.config.belief, BeliefConfig)
    assert loaded.config.belief == policy.config.belief
    assert loaded.config.belief.targets == [BeliefTarget(**t) for t in TARGETS]
    assert loaded.config == policy.config
    for key, value in policy.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[key], value, rtol=0, atol=0, msg=key)
    episodes = random_episodes(batch=2, steps=5)
    torch.testing.assert_close(loaded.predict_belief(episodes), policy.eval().predict_belief(episodes))


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_a_plain_policy_reloads_plain(make_policy, policy_type, tmp_path):
    policy = make_policy(policy_type)
    assert policy.config.belief == BeliefConfig(weight=0, seen_only=False, head_reads_belief=False)
    policy.save_pretrained(tmp_path)
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path)
    assert loaded.config.belief == policy.config.belief and loaded.belief is None


@pytest.mark.parametrize("reads_belief", [False, True], ids=["features", "belief"])
@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_actions_never_read_the_full_state(memory_states, policy_type, reads_belief, make_config):
    """A policy trained a few steps with the belief loss on real data acts the same on the dataset's
    episodes with the full state given, scrambled, or removed, batched and step by step; also where the
    action head reads the belief head (``belief.head_reads_belief``)."""
    data = memory_states.tensors
    targets = [t.__dict__ for t in find_belief_targets(data.environment_state.numpy())]
    config = make_config(
        policy_type, belief={"weight": 2.0, "targets": targets, "head_reads_belief": reads_belief}
    )
    assert config.reads_belief is reads_belief
    torch.manual_seed(0)
    policy = get_policy_class(policy_type)(config)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=3e-3)
    if config.per_step_targets:
        sampler = EpisodeSampler(data, batch_size=8, state=True)
    else:
        sampler = WindowSampler(data, k=config.n_obs_steps, batch_size=64, state=True)
    for batch in list(sampler)[:5]:
        loss, _ = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    policy.eval()
    (episodes,) = list(EpisodeSampler(data, batch_size=data.num_episodes, shuffle=False, state=True))
    with_state = policy.predict_logits(episodes)
    scrambled = {**episodes, ENV_STATE: torch.randint_like(episodes[ENV_STATE], 0, 255)}
    removed = {k: v for k, v in episodes.items() if k != ENV_STATE}
    assert torch.equal(policy.predict_logits(scrambled), with_state)
    assert torch.equal(policy.predict_logits(removed), with_state)
    steps = episodes[ACTION].shape[1]

    def act(observe) -> torch.Tensor:
        policy.reset()
        return torch.cat([policy.select_action(observe(t)) for t in range(steps)], 1)  # (B, T)

    plain = act(lambda t: step(episodes, t))
    noisy = act(lambda t: {**step(episodes, t), ENV_STATE: torch.randint(0, 255, (data.num_episodes, 369))})
    valid = ~episodes["action_is_pad"]
    assert torch.equal(plain, noisy)
    assert torch.equal(plain[valid], with_state.argmax(-1)[valid])
    assert parse_batch(episodes).state is None  # only the belief loss asks for it
    probabilities = policy.predict_belief(removed)  # (B, T, K, C)
    assert torch.allclose(probabilities.sum(-1), torch.ones(()))


# Cue episodes (memory_episodes) with the cue as the full state's first entry: key 5, ball 6.
CUE_TARGET = [{"index": 0, "name": "cue", "classes": [5, 6]}]


def cue_episodes(batch: int, steps: int) -> dict[str, torch.Tensor]:
    episodes = memory_episodes(batch, steps)
    episodes[ENV_STATE][..., 0] = episodes[GRID][:, :1, 0, 0, 0]  # the cue, in every frame
    return episodes


@pytest.mark.parametrize("policy_type", ["pomdp_lstm", "pomdp_transformer"], ids=["lstm", "transformer"])
def test_a_belief_reading_head_gets_memory_only_through_the_belief(make_policy, policy_type):
    """Two episodes that differ only in their first frame (the cue): a memory model's action head reads
    the belief head's probabilities and the step's own view, so with the belief head silenced the two
    last steps act alike; with the default head, or the belief head on, they do not."""
    episodes = cue_episodes(batch=2, steps=4)
    belief = {"weight": 1.0, "targets": CUE_TARGET}
    reading = make_policy(policy_type, seed=3, belief=belief).eval()  # the sequence models' default
    assert reading.config.reads_belief
    features = make_policy(policy_type, seed=3, belief={**belief, "head_reads_belief": False}).eval()
    last = features.predict_logits(episodes)[:, -1]
    assert not torch.allclose(last[0], last[1])
    last = reading.predict_logits(episodes)[:, -1]
    assert not torch.allclose(last[0], last[1])
    with torch.no_grad():
        for weight in reading.belief.net.parameters():
            weight.zero_()
    last = reading.predict_logits(episodes)[:, -1]
    torch.testing.assert_close(last[0], last[1])
    reading.reset()
    for t in range(4):
        stepped = reading.select_action_logits(step(episodes, t))
    torch.testing.assert_close(stepped, last)


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_behaviour_cloning_through_the_belief_learns_the_cue(make_policy, policy_type, tmp_path):
    """With ``belief.head_reads_belief`` the action loss trains the belief head too (not detached), and a
    memory model learns cue episodes whose later views are all alike; every model saves and reloads it."""
    episodes = cue_episodes(batch=8, steps=4)
    # Every step asks for the cue (seen_only off): the cue episodes' views are not the full grid's.
    belief = {"weight": 1.0, "targets": CUE_TARGET, "head_reads_belief": True, "seen_only": False}
    policy = make_policy(policy_type, seed=0, belief=belief)
    steps = parse_batch(episodes, fps=policy._fps())
    policy.action_logits(policy.sequence_features(steps)).sum().backward()
    assert policy.belief.net.weight.grad.abs().sum() > 0
    if policy_type in ("pomdp_lstm", "pomdp_transformer"):
        optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-2)
        for _ in range(150):  # the transformer of seed 0 is right on every step from about 80 on here
            loss, info = policy.forward(episodes)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        assert info["accuracy"] == 1.0 and info["belief_target_accuracy"]["cue"] == 1.0
    policy.eval().save_pretrained(tmp_path)
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path)
    assert loaded.config.belief == policy.config.belief and loaded.config.reads_belief
    torch.testing.assert_close(loaded.predict_logits(episodes), policy.predict_logits(episodes))
