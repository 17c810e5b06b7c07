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
    with pytest.raises(ValueError, match="need a full state of known layout, not one of 50"):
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


@pytest.mark.parametrize("objects", ["relations", "types"])
def test_a_target_is_known_once_its_cells_have_been_seen(random_length, objects):
    data, episodes = random_length
    view, state = episodes[GRID].long(), episodes[ENV_STATE].long()
    targets = find_belief_targets(data.environment_state.numpy(), objects)
    head = BeliefHead(4, targets)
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
    # Object 0 is the cue, object 1 the upper choice object: known once both (or it) have been in view.
    upper = next(i for i, n in enumerate(names) if n in ("same_type[0,1]", "object[1].type"))
    h = 13
    upper_x = (state[..., 4 * 3 : h * h * 3 : h * 3] > 3).long().argmax(-1)  # its column
    upper_seen = seen.gather(-1, (upper_x * h + 4)[..., None])[..., 0]
    both = upper_seen & seen[..., cue] if objects == "relations" else upper_seen
    assert torch.equal(known[..., upper], both)
    assert (both != seen[..., cue]).any()  # the choice objects are seen at other steps than the cue


def test_the_seen_only_loss_counts_only_known_steps(random_length):
    data, episodes = random_length
    view, state = episodes[GRID].long(), episodes[ENV_STATE].long()
    targets = find_belief_targets(data.environment_state.numpy(), "types")
    head = BeliefHead(4, targets)
    features, mask = torch.randn(*state.shape[:2], 4), ~episodes["action_is_pad"]
    seen = seen_so_far(view, state)
    _, _, counted = head.loss(features, state, mask, seen)
    _, _, every = head.loss(features, state, mask)
    assert torch.equal(counted, (head.known(state, seen) & mask[..., None]).sum((0, 1)))
    assert (counted <= every).all() and (counted < every).any()
    assert torch.equal(
        head.loss(features, state, mask, torch.ones_like(seen))[0], head.loss(features, state, mask)[0]
    )


def test_a_memory_names_the_cue_once_it_has_seen_it(random_length, make_policy):
    """An LSTM trained on real episodes (behaviour cloning and the belief loss, asked only for what was
    seen: the sequence models' default) names the cue at the steps after its first look."""
    data, episodes = random_length
    targets = [t.__dict__ for t in find_belief_targets(data.environment_state.numpy(), "types")]
    policy = make_policy("pomdp_lstm", belief={"weight": 1.0, "targets": targets})
    assert policy.config.belief.seen_only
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
    after, before = asked != IGNORE, ~seen[..., StateLayout.from_size(state.shape[-1]).cell_index(1, 5) // 3]
    assert after.any() and (before & ~episodes["action_is_pad"]).any()  # steps before the first look
    assert torch.equal(after, ~before & ~episodes["action_is_pad"])  # asked for only once seen
    assert (said[after] == asked[after]).float().mean() > 0.9


@pytest.mark.parametrize("policy_type", POLICY_TYPES, ids=POLICY_IDS)
def test_belief_seen_only_is_for_whole_episodes(make_config, policy_type):
    config = make_config(policy_type, belief={"weight": 1.0})
    assert config.belief.seen_only is config.per_step_targets  # the default: on for whole episodes
    if not config.per_step_targets:
        with pytest.raises(ValueError, match="belief.seen_only needs whole episodes"):
            make_config(policy_type, belief={"weight": 1.0, "seen_only": True})
    else:
        assert make_config(policy_type, belief={"weight": 1.0, "seen_only": True}).belief.seen_only
        assert not make_config(policy_type, belief={"weight": 1.0, "seen_only": False}).belief.seen_only
    with pytest.raises(ValueError, match="belief.seen_only must be true or false, got 'yes'"):
        make_config(policy_type, belief={"seen_only": "yes"})


@pytest.mark.parametrize("policy_type", ["pomdp_lstm", "pomdp_transformer"])
def test_seen_only_forward_asks_less_and_reloads(random_length, make_config, policy_type, tmp_path):
    data, episodes = random_length
    targets = [t.__dict__ for t in find_belief_targets(data.environment_state.numpy(), "types")]
    info = {}
    for seen_only in (False, True):
        config = make_config(
            policy_type,
            belief={"weight": 1.0, "objects": "types", "targets": targets, "seen_only": seen_only},
        )
        torch.manual_seed(0)
        policy = get_policy_class(policy_type)(config)
        info[seen_only] = policy.forward(episodes)[1]
    assert info[True]["belief_loss"] != info[False]["belief_loss"]
    policy.save_pretrained(tmp_path)
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path)
    assert loaded.config.belief.seen_only is True
    assert loaded.forward(episodes)[1]["belief_loss"] == pytest.approx(info[True]["belief_loss"], rel=1e-6)
