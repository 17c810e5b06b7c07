"""Belief targets and seen cells of non-square grids and hidden entries, read through the recorded layout."""

import numpy as np
import pytest
import torch
from lerobot.policies.factory import get_policy_class
from minigrid.core.constants import OBJECT_TO_IDX

from collect.collector import CollectRequest, collect
from collect.envs.layouts import initial_state
from policies.common.belief import (
    ABSENT,
    MAX_OBJECTS,
    OBJECT_ENTRIES,
    BeliefHead,
    find_belief_targets,
    object_facts,
    object_types,
)
from policies.common.seen import seen_so_far, visible_cells
from policies.train import TrainConfig, train
from policies.train.data import load_training_data, state_layout
from pomdp_datasets import schema
from pomdp_datasets.store import LocalStore
from tests.fixtures.minigrid_ids import layout_of, make, random_batch
from tests.fixtures.policies import TINY, TINY_EXTRA
from tests.fixtures.publish import publish_episodes

ENV_IDS = ("MiniGrid-KeyCorridorS3R1-v0", "MiniGrid-ObstructedMaze-1Dlh-v0", "MiniGrid-RedBlueDoors-6x6-v0")
IDS = [i.removeprefix("MiniGrid-").removesuffix("-v0") for i in ENV_IDS]


@pytest.mark.parametrize("env_id", ENV_IDS, ids=IDS)
def test_belief_targets_name_the_entries_of_a_non_square_grid(env_id):
    layout = layout_of(env_id)
    batch = random_batch(env_id, seeds=range(20), steps=20)
    targets = find_belief_targets(batch.env_state, "types", layout)
    assert targets and all(t.name == layout.name(t.index) for t in targets if t.index < layout.size)
    for target in targets:  # each takes exactly the values its entry takes in the data
        if target.index < layout.size:
            assert target.classes == np.unique(batch.env_state[:, target.index]).tolist(), target.name
    names = [t.name for t in targets]
    for name in layout.hidden:  # a hidden entry is a target wherever it varies, as the agent's are
        varies = len(np.unique(batch.env_state[:, layout.index(name)])) > 1
        assert (name in names) == varies, name
    assert any(name in names for name in layout.hidden) == (env_id != "MiniGrid-RedBlueDoors-6x6-v0")
    if layout.side is None:  # the length alone names no grid: the recorded layout is needed
        with pytest.raises(ValueError, match="known layout"):
            find_belief_targets(batch.env_state, "types")


@pytest.mark.parametrize("env_id", ENV_IDS, ids=IDS)
def test_object_types_count_a_non_square_grids_objects_column_by_column(env_id):
    env, layout = make(env_id), layout_of(env_id)
    for seed in range(5):
        env.reset(seed=seed)
        base = env.unwrapped
        want = [
            cell.encode()[0]
            for x in range(base.width)
            for y in range(base.height)
            if (cell := base.grid.get(x, y)) is not None and cell.encode()[0] > OBJECT_TO_IDX["floor"]
        ][:MAX_OBJECTS]
        want += [ABSENT] * (MAX_OBJECTS - len(want))
        state = torch.as_tensor(initial_state(base)).long()
        assert object_types(state, layout).tolist() == want
        facts = [  # each object's (type, color, state, x, y), column by column
            (*cell.encode(), x, y)
            for x in range(base.width)
            for y in range(base.height)
            if (cell := base.grid.get(x, y)) is not None and cell.encode()[0] > OBJECT_TO_IDX["floor"]
        ][:MAX_OBJECTS]
        facts += [(ABSENT,) * len(OBJECT_ENTRIES)] * (MAX_OBJECTS - len(facts))
        got = object_facts(state, layout).view(len(OBJECT_ENTRIES), MAX_OBJECTS).T
        assert got.tolist() == [list(f) for f in facts]


def test_the_belief_remembers_the_red_door_and_where_the_blue_one_is(tmp_path):
    # The doors' rows vary with the layout, so no cell always holds a door: their state and rows are
    # asked for as the objects' facts, from the step the door was first seen.
    store = LocalStore(tmp_path / "store")
    collect(CollectRequest(env="redbluedoors-6x6", episodes=20, seed=0), store, progress=False)
    data = load_training_data("redbluedoors-6x6-dp-default@r1", store)
    layout = state_layout(data)
    targets = find_belief_targets(data.tensors.environment_state.numpy(), "types", layout)
    facts = {t.name: t.classes for t in targets if t.name.startswith("object[")}
    open_, closed = 0, 1  # MiniGrid's door states
    assert facts["object[0].state"] == [open_, closed]  # the red door (left wall), opened on the way
    assert len(facts["object[0].y"]) > 1 and len(facts["object[1].y"]) > 1  # both doors' rows vary
    assert "object[1].state" not in facts  # opening the blue door ends the episode: never seen open
    head = BeliefHead(4, targets, grid=(layout.width, layout.height))
    frames = data.tensors
    first = slice(int(frames.starts[0]), int(frames.starts[0] + frames.lengths[0]))  # the first episode
    state = torch.as_tensor(frames.environment_state[first]).long()[None]  # (1, T, S)
    seen = seen_so_far(torch.as_tensor(frames.grid[first]).long()[None], state, (layout.width, layout.height))
    facts = object_facts(state[0, 0], layout)
    x, y = (int(facts[OBJECT_ENTRIES.index(name) * MAX_OBJECTS]) for name in ("x", "y"))  # the red door's
    known = head.known(state, seen)[0, :, [t.name for t in targets].index("object[0].state")]
    assert torch.equal(known, seen[0, :, x * layout.height + y])  # asked for once the door has been in view
    assert bool(known[-1])  # the red door was opened, so seen, before the episode ended


@pytest.mark.parametrize("env_id", ENV_IDS, ids=IDS)
def test_visible_cells_of_a_non_square_grid_are_the_cells_minigrid_shows(env_id):
    env, layout = make(env_id), layout_of(env_id)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        base = env.unwrapped
        _, shown = base.gen_obs_grid()
        want = torch.zeros(base.width * base.height, dtype=torch.bool)
        for x in range(base.width):
            for y in range(base.height):
                cell = base.relative_coords(x, y)
                want[x * base.height + y] = cell is not None and bool(shown[cell])
        state = torch.as_tensor(initial_state(base)).long()
        got = visible_cells(torch.as_tensor(obs["image"]).long(), state, (layout.width, layout.height))
        assert torch.equal(got, want)
        obs, *_ = env.step(int(rng.integers(0, 3)))


def test_the_belief_head_asks_for_seen_cells_and_hidden_entries_of_a_non_square_grid():
    env_id = "MiniGrid-KeyCorridorS3R1-v0"
    layout = layout_of(env_id)
    batch = random_batch(env_id, seeds=range(10), steps=20)
    targets = find_belief_targets(batch.env_state, "types", layout)
    head = BeliefHead(16, targets, grid=(layout.width, layout.height))
    episode = batch.episodes()[0]
    state = torch.as_tensor(episode.env_state).long()[None]  # (1, T, S)
    seen = seen_so_far(torch.as_tensor(episode.grid).long()[None], state, (layout.width, layout.height))
    known = head.known(state, seen)  # (1, T, K)
    for k, target in enumerate(targets):
        if target.index < layout.grid_entries:  # a cell's entry: known from the step its cell was seen
            cell = target.index // 3
            assert torch.equal(known[0, :, k], seen[0, :, cell]), target.name
        elif target.index < layout.size:  # the agent's and the hidden entries: always asked for
            assert bool(known[0, :, k].all()), target.name
    mask = torch.ones(1, len(episode), dtype=torch.bool)
    loss, _, counted = head.loss(torch.zeros(1, len(episode), 16), state, mask, seen)
    assert torch.isfinite(loss) and int(counted.sum()) > 0


@pytest.mark.parametrize("encoder", ["lstm", "framestack"])
def test_training_with_the_belief_loss_on_a_non_square_grid_keeps_its_grid(encoder, tmp_path):
    env_id = "MiniGrid-KeyCorridorS3R1-v0"
    layout = layout_of(env_id)
    store = LocalStore(tmp_path / "store")
    episodes = random_batch(env_id, seeds=range(6), steps=12).episodes()
    features = schema.episode_features(layout.width, layout.height, layout.hidden)
    ref = publish_episodes(store, episodes, "keycorridor", features=features).ref
    overrides = {**TINY, **TINY_EXTRA.get(f"pomdp_{encoder}", {})}
    config = TrainConfig(
        policy=encoder,
        dataset=ref,
        epochs=2,
        batch_size=3,
        eval_every=0,
        save_every=0,
        belief_weight=2.0,
        policy_overrides=overrides,
        out=str(tmp_path / "run"),
    )
    result = train(config, store, progress=False)
    loaded = get_policy_class(f"pomdp_{encoder}").from_pretrained(result.final)
    assert loaded.config.belief.grid == [7, 3] and loaded.belief.grid == (7, 3)
    names = [t.name for t in loaded.config.belief.targets]
    assert "target.color" in names and all(n in layout.names() or "[" in n for n in names)
    assert np.isfinite(result.metrics["loss"])
