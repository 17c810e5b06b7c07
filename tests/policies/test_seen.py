"""What a step's view shows of the full grid, and the belief loss that asks only for what was seen."""

import numpy as np
import pytest
import torch
from lerobot.policies.factory import get_policy_class

from collect.collector import CollectRequest, collect
from collect.envs import make_env
from collect.envs.layouts import initial_state
from policies.common.belief import IGNORE, BeliefHead, find_belief_targets
from policies.common.seen import seen_so_far, visible_cells
from policies.train.data import load_training_data
from pomdp_datasets.env_state import StateLayout
from pomdp_datasets.sampling import EpisodeSampler
from pomdp_datasets.schema import ENV_STATE, GRID
from pomdp_datasets.store import LocalStore
from tests.policies.synthetic import POLICY_IDS, POLICY_TYPES


@pytest.fixture(scope="module")
def random_length(tmp_path_factory):
    """20 real DP episodes of Memory S13Random from the env's own start, as whole padded episodes."""
    store = LocalStore(tmp_path_factory.mktemp("seen-store"))
    collect(CollectRequest(env="memory-s13-random", episodes=20, seed=0), store, progress=False)
    data = load_training_data("memory-s13-random-dp-default@r1", store).tensors
    (episodes,) = list(EpisodeSampler(data, batch_size=data.num_episodes, shuffle=False, state=True))
    return data, episodes


@pytest.mark.parametrize("task", ["memory-s13-random", "doorkey-8x8"])
def test_visible_cells_are_the_cells_minigrid_shows(task):
    env = make_env(task, "default")
    rng = np.random.default_rng(0)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        for _ in range(30):
            base = env.unwrapped
            _, shown = base.gen_obs_grid()
            want = torch.zeros(base.width * base.height, dtype=torch.bool)
            for x in range(base.width):
                for y in range(base.height):
                    view = base.relative_coords(x, y)
                    want[x * base.height + y] = view is not None and bool(shown[view])
            state = torch.as_tensor(initial_state(base)).long()
            assert torch.equal(visible_cells(torch.as_tensor(obs["image"]).long(), state), want)
            obs, *_ = env.step(int(rng.integers(0, 3)))  # turns and forward moves


def test_visible_cells_refuse_a_state_that_is_not_a_grid():
    with pytest.raises(ValueError, match="need a square grid's full state, not one of 50"):
        visible_cells(torch.zeros(7, 7, 3, dtype=torch.long), torch.zeros(50, dtype=torch.long))


def test_seen_so_far_keeps_what_each_episode_has_shown(random_length):
    _, episodes = random_length
    view, state = episodes[GRID].long(), episodes[ENV_STATE].long()
    now, seen = visible_cells(view, state), seen_so_far(view, state)
    assert torch.equal(seen[:, 0], now[:, 0]) and (seen[:, 1:] >= seen[:, :-1]).all()
    assert torch.equal(seen, torch.stack([now[:, : t + 1].any(1) for t in range(now.shape[1])], 1))
    cue = StateLayout.from_size(state.shape[-1]).cell_index(1, 5) // 3
    # The DP expert acts on the full state: only some of its episodes ever have the cue in view.
    assert not seen[:, 0, cue].all() and seen[:, -1, cue].any() and not seen[:, -1, cue].all()


@pytest.mark.parametrize("entries", ["objects", "relations", "types"])
def test_a_target_is_known_once_its_cells_have_been_seen(random_length, entries):
    data, episodes = random_length
    view, state = episodes[GRID].long(), episodes[ENV_STATE].long()
    targets = find_belief_targets(data.environment_state.numpy(), entries)
    head = BeliefHead(4, targets, entries=entries)
    seen = seen_so_far(view, state)
    known = head.known(state, seen)
    names = [t.name for t in targets]
    cue = StateLayout.from_size(state.shape[-1]).cell_index(1, 5) // 3
    assert torch.equal(known[..., names.index("cell(1,5).object")], seen[..., cue])
    assert known[..., names.index("agent.direction")].all()
    assert torch.equal(head.known(state, torch.ones_like(seen)), torch.ones_like(known))
    nothing = head.known(state, torch.zeros_like(seen))
    assert torch.equal(
        nothing,
        torch.tensor([not t.name.startswith(("cell", "same", "object")) for t in targets]).expand_as(nothing),
    )
    if entries == "objects":
        return
    # Object 0 is the cue, object 1 the upper choice object: known once both (or it) have been in view.
    upper = next(i for i, n in enumerate(names) if n in ("same_type[0,1]", "object[1].type"))
    h = 13
    upper_x = (state[..., 4 * 3 : h * h * 3 : h * 3] > 3).long().argmax(-1)  # its column
    upper_seen = seen.gather(-1, (upper_x * h + 4)[..., None])[..., 0]
    both = upper_seen & seen[..., cue] if entries == "relations" else upper_seen
    assert torch.equal(known[..., upper], both)
    assert (both != seen[..., cue]).any()  # the choice objects are seen at other steps than the cue


def test_the_seen_only_loss_counts_only_known_steps(random_length):
    data, episodes = random_length
    view, state = episodes[GRID].long(), episodes[ENV_STATE].long()
    targets = find_belief_targets(data.environment_state.numpy(), "types")
    head = BeliefHead(4, targets, entries="types")
    features, mask = torch.randn(*state.shape[:2], 4), ~episodes["action_is_pad"]
    seen = seen_so_far(view, state)
    _, _, counted = head.loss(features, state, mask, seen)
    _, _, every = head.loss(features, state, mask)
    assert torch.equal(counted, (head.known(state, seen) & mask[..., None]).sum((0, 1)))
    assert (counted <= every).all() and (counted < every).any()
    assert torch.equal(
        head.loss(features, state, mask, torch.ones_like(seen))[0], head.loss(features, state, mask)[0]
    )


def test_the_unseen_class_is_asked_for_where_a_target_is_not_yet_seen(random_length):
    data, episodes = random_length
    view, state = episodes[GRID].long(), episodes[ENV_STATE].long()
    targets = find_belief_targets(data.environment_state.numpy(), "types")
    masked = BeliefHead(4, targets, entries="types")
    unseen = BeliefHead(4, targets, entries="types", unseen_class=True)
    assert masked.unseen is None and unseen.unseen == masked.n_classes == unseen.n_classes - 1
    mask, seen = ~episodes["action_is_pad"], seen_so_far(view, state)
    steps = mask[..., None].expand(*mask.shape, len(targets))
    known = masked.known(state, seen) & steps
    asked = unseen.targets(state, mask, seen)
    assert torch.equal(asked != IGNORE, steps)  # every target at every counted step
    assert torch.equal(asked[known], masked.targets(state, mask, seen)[known])
    assert (asked[steps & ~known] == unseen.unseen).all() and (steps & ~known).any()
    assert torch.equal(unseen.targets(state, mask), masked.targets(state, mask))  # no seen: no class
    logits = unseen(torch.randn(*mask.shape, 4))
    assert logits.shape[-1] == unseen.n_classes and logits[..., unseen.unseen].isfinite().all()
    _, _, counted = unseen.loss(torch.randn(*mask.shape, 4), state, mask, seen)
    assert torch.equal(counted, steps.sum((0, 1)))


def test_a_memory_learns_what_it_has_not_seen_yet(random_length, make_policy):
    """An LSTM trained on real episodes (behaviour cloning and the belief loss) says the cue is not seen
    yet before its first look and names it after."""
    data, episodes = random_length
    targets = [t.__dict__ for t in find_belief_targets(data.environment_state.numpy(), "types")]
    policy = make_policy(
        "pomdp_lstm",
        belief_weight=1.0,
        belief_entries="types",
        belief_targets=targets,
        belief_seen_only=True,
        belief_unseen_class=True,
    )
    optimizer = torch.optim.Adam(policy.parameters(), lr=1e-2)
    for _ in range(150):
        optimizer.zero_grad()
        policy.forward(episodes)[0].backward()
        optimizer.step()
    view, state = episodes[GRID].long(), episodes[ENV_STATE].long()
    seen = seen_so_far(view, state)
    cue = [t["name"] for t in targets].index("cell(1,5).object")
    asked = policy.belief.targets(state, ~episodes["action_is_pad"], seen)[..., cue]
    said = policy.predict_belief(episodes)[..., cue, :].argmax(-1)
    before, after = asked == policy.belief.unseen, (asked != IGNORE) & (asked != policy.belief.unseen)
    assert before.any() and after.any()
    assert (said[before] == policy.belief.unseen).float().mean() > 0.9
    assert (said[after] == asked[after]).float().mean() > 0.9


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_belief_seen_only_is_for_whole_episodes(make_config, policy_type):
    config = make_config(policy_type, belief_weight=1.0, belief_entries="types")
    if not config.per_step_targets:
        with pytest.raises(ValueError, match="belief_seen_only needs whole episodes"):
            make_config(policy_type, belief_weight=1.0, belief_seen_only=True)
    else:
        assert make_config(policy_type, belief_weight=1.0, belief_seen_only=True).belief_seen_only
    with pytest.raises(ValueError, match="belief_seen_only must be true or false, got 'yes'"):
        make_config(policy_type, belief_seen_only="yes")
    with pytest.raises(ValueError, match="belief_unseen_class .* set belief_seen_only=true too"):
        make_config(policy_type, belief_weight=1.0, belief_unseen_class=True)
    with pytest.raises(ValueError, match="belief_unseen_class must be true or false, got 1"):
        make_config(policy_type, belief_unseen_class=1)


@pytest.mark.parametrize("policy_type", ["pomdp_lstm", "pomdp_transformer"])
def test_seen_only_forward_asks_less_and_reloads(random_length, make_config, policy_type, tmp_path):
    data, episodes = random_length
    targets = [t.__dict__ for t in find_belief_targets(data.environment_state.numpy(), "types")]
    info = {}
    for seen_only in (False, True):
        config = make_config(
            policy_type,
            belief_weight=1.0,
            belief_entries="types",
            belief_targets=targets,
            belief_seen_only=seen_only,
        )
        torch.manual_seed(0)
        policy = get_policy_class(policy_type)(config)
        info[seen_only] = policy.forward(episodes)[1]
    assert info[True]["belief_loss"] != info[False]["belief_loss"]
    policy.save_pretrained(tmp_path)
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path)
    assert loaded.config.belief_seen_only
    assert loaded.forward(episodes)[1]["belief_loss"] == pytest.approx(info[True]["belief_loss"], rel=1e-6)


@pytest.mark.parametrize("policy_type", ["pomdp_lstm", "pomdp_transformer"])
def test_the_unseen_class_reaches_the_action_head_and_reloads(
    random_length, make_config, policy_type, tmp_path
):
    data, episodes = random_length
    targets = find_belief_targets(data.environment_state.numpy(), "types")
    config = make_config(
        policy_type,
        belief_weight=1.0,
        belief_entries="types",
        belief_targets=[t.__dict__ for t in targets],
        belief_seen_only=True,
        belief_unseen_class=True,
        head_input="belief",
    )
    torch.manual_seed(0)
    policy = get_policy_class(policy_type)(config)
    loss, info = policy.forward(episodes)
    width = len(targets) * (max(len(t.classes) for t in targets) + 1)
    assert policy.head.net[0].in_features == policy.view_dim + width
    belief = policy.predict_belief(episodes)
    assert belief.shape[-2:] == (len(targets), policy.belief.n_classes)
    assert torch.allclose(belief.sum(-1), torch.ones(belief.shape[:-1]))
    policy.save_pretrained(tmp_path)
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path)
    assert loaded.config.belief_unseen_class and loaded.belief.unseen == policy.belief.unseen
    assert loaded.forward(episodes)[0].item() == pytest.approx(loss.item(), rel=1e-6)
