"""The in-memory loader and its samplers: LeRobot's windows exactly, whole episodes, seeds, integrity."""

import dataclasses
import os

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from policies.common.batch import parse_batch
from pomdp_datasets import schema, v3_writer
from pomdp_datasets.loader import EpisodeTensors, read_feature
from pomdp_datasets.manifest import IntegrityError
from pomdp_datasets.sampling import (
    ACTION_IS_PAD,
    DIRECTION_IS_PAD,
    GRID_IS_PAD,
    EpisodeSampler,
    WindowSampler,
)
from pomdp_datasets.v3_writer import V3Writer
from tests.fixtures.publish import publish_episodes

LENGTHS = [5, 1, 9, 3, 7, 2]  # shorter and longer than a 5-frame window, and a single step
GRID, DIRECTION, ACTION = schema.GRID, schema.DIRECTION, schema.ACTION


def write(root, episodes, **kwargs) -> None:
    writer = V3Writer(root, schema.episode_features(11, 11), **kwargs)
    for episode in episodes:
        writer.add([episode])
    writer.finalize()


@pytest.fixture
def episodes(make_episode):
    return [make_episode(length, seed=i) for i, length in enumerate(LENGTHS)]


@pytest.fixture
def folder(tmp_path, episodes, monkeypatch):
    """The episodes in a v3 folder split across several data files, so the loader must concatenate."""
    root = tmp_path / "ds"
    monkeypatch.setattr(v3_writer, "WRITE_BATCH_EPISODES", 1, raising=False)  # one write per add()
    write(root, episodes, data_files_size_in_mb=1e-6)
    assert len(list((root / "data").rglob("*.parquet"))) == len(LENGTHS)
    return root


@pytest.fixture
def published(store, episodes):
    return publish_episodes(store, episodes, "loader")


def test_loads_every_frame_into_flat_tensors(folder, episodes):
    data = EpisodeTensors.from_folder(folder)
    assert data.grid.dtype == torch.uint8 and data.grid.shape == (sum(LENGTHS), 7, 7, 3)
    assert data.grid.is_contiguous() and data.direction.dtype == data.action.dtype == torch.int64
    np.testing.assert_array_equal(data.grid.numpy(), np.concatenate([ep.grid for ep in episodes]))
    np.testing.assert_array_equal(data.action.numpy(), np.concatenate([ep.action for ep in episodes]))
    np.testing.assert_array_equal(data.direction.numpy(), np.concatenate([ep.direction for ep in episodes]))
    assert data.lengths.tolist() == LENGTHS
    assert data.starts.tolist() == np.cumsum([0, *LENGTHS[:-1]]).tolist()
    assert (data.num_frames, data.num_episodes, data.fps) == (sum(LENGTHS), len(LENGTHS), schema.FPS)
    states = np.concatenate([ep.env_state for ep in episodes])
    assert data.environment_state.dtype == torch.uint8
    np.testing.assert_array_equal(data.environment_state.numpy(), states)
    np.testing.assert_array_equal(read_feature(folder, schema.ENV_STATE), states)


def test_samplers_add_the_full_state_of_each_target_only_when_asked(folder, episodes):
    data = EpisodeTensors.from_folder(folder)
    assert schema.ENV_STATE not in WindowSampler(data, k=5).batch(torch.arange(3))
    assert schema.ENV_STATE not in EpisodeSampler(data).batch(torch.arange(3))
    frames = torch.arange(data.num_frames)
    windows = WindowSampler(data, k=5, state=True).batch(frames)
    assert torch.equal(windows[schema.ENV_STATE], data.environment_state)  # each window's last frame
    (batch,) = list(EpisodeSampler(data, batch_size=len(LENGTHS), shuffle=False, state=True))
    for row, episode in enumerate(episodes):
        n = len(episode)
        np.testing.assert_array_equal(batch[schema.ENV_STATE][row, :n].numpy(), episode.env_state)
        assert (batch[schema.ENV_STATE][row, n:] == batch[schema.ENV_STATE][row, n - 1]).all()
    for parsed, shape in (
        (parse_batch(windows, state=True), (len(frames), 1, 369)),
        (parse_batch(batch, state=True), (len(LENGTHS), max(LENGTHS), 369)),
    ):
        assert parsed.target_state().shape == shape


@pytest.mark.parametrize("k", [5, 3, 1], ids=["k5", "k3", "k1"])
def test_windows_equal_lerobot_delta_timestamps_items(folder, k):
    deltas = [i / schema.FPS for i in range(1 - k, 1)]
    lerobot = LeRobotDataset("local/loader", root=folder, delta_timestamps={GRID: deltas, DIRECTION: deltas})
    sampler = WindowSampler(EpisodeTensors.from_folder(folder), k=k, shuffle=False)
    frames = torch.arange(lerobot.num_frames)  # every episode start, middle and end
    ours = sampler.batch(frames)
    assert ours[GRID].shape == (len(frames), k, 7, 7, 3) and ours[GRID].dtype == torch.uint8
    for i in frames.tolist():
        item = lerobot[i]
        assert torch.equal(ours[GRID][i], item[GRID]), i
        assert torch.equal(ours[DIRECTION][i], item[DIRECTION]), i
        assert torch.equal(ours[GRID_IS_PAD][i], item[f"{GRID}_is_pad"]), i
        assert torch.equal(ours[DIRECTION_IS_PAD][i], item[f"{DIRECTION}_is_pad"]), i
        assert ours[ACTION][i].tolist() == [int(item[ACTION])]
        assert ours["timestamp"][i].tolist() == [float(item["timestamp"])]


def test_window_batches_follow_the_policy_batch_contract(folder):
    batch = next(iter(WindowSampler(EpisodeTensors.from_folder(folder), k=5, batch_size=8)))
    parsed = parse_batch(batch, fps=schema.FPS)
    assert parsed.last_only and parsed.grid.shape == (8, 5, 7, 7, 3)
    assert torch.equal(parsed.lengths, (~batch[GRID_IS_PAD]).sum(1))


def test_episode_batches_reproduce_each_episode_padded_at_the_end(folder, episodes):
    sampler = EpisodeSampler(EpisodeTensors.from_folder(folder), batch_size=len(LENGTHS), shuffle=False)
    (batch,) = list(sampler)
    longest = max(LENGTHS)
    assert batch[GRID].shape == (len(LENGTHS), longest, 7, 7, 3) and batch[ACTION].shape == (
        len(LENGTHS),
        longest,
    )
    for row, episode in enumerate(episodes):
        n = len(episode)
        np.testing.assert_array_equal(batch[GRID][row, :n].numpy(), episode.grid)
        np.testing.assert_array_equal(batch[DIRECTION][row, :n].numpy(), episode.direction)
        np.testing.assert_array_equal(batch[ACTION][row, :n].numpy(), episode.action)
        for key in (GRID_IS_PAD, DIRECTION_IS_PAD, ACTION_IS_PAD):
            assert batch[key][row].tolist() == [False] * n + [True] * (longest - n)
        # Padding repeats the last frame, as LeRobot's clamping does for deltas past the episode end.
        assert (batch[GRID][row, n:] == batch[GRID][row, n - 1]).all()
        assert batch["timestamp"][row].item() == pytest.approx((n - 1) / schema.FPS)
    parsed = parse_batch(batch, fps=schema.FPS)
    assert parsed.lengths.tolist() == LENGTHS and (parsed.first_step == 0).all()


def test_same_seed_same_batches_other_seed_or_epoch_other_batches(folder):
    data = EpisodeTensors.from_folder(folder)

    def orders(sampler_type, seed):
        sampler = sampler_type(data, batch_size=4, seed=seed)
        key = "index" if sampler_type is WindowSampler else "episode_index"
        return [torch.cat([b[key] for b in sampler]).tolist() for _ in range(2)]  # epochs 0 and 1

    for sampler_type in (WindowSampler, EpisodeSampler):
        first, again, other = orders(sampler_type, 0), orders(sampler_type, 0), orders(sampler_type, 1)
        assert first == again
        assert first != other
        assert first[0] != first[1]  # a fresh shuffle every epoch
    a = next(iter(WindowSampler(data, batch_size=4, seed=3)))
    b = next(iter(WindowSampler(data, batch_size=4, seed=3)))
    assert all(torch.equal(a[key], b[key]) for key in a)


@pytest.mark.parametrize("drop_last", [False, True], ids=["keep_last", "drop_last"])
def test_an_epoch_covers_each_frame_and_episode_once(folder, drop_last):
    data = EpisodeTensors.from_folder(folder)
    windows = WindowSampler(data, batch_size=4, seed=5, drop_last=drop_last)
    seen = torch.cat([b["index"] for b in windows])
    episodes = EpisodeSampler(data, batch_size=4, seed=5, drop_last=drop_last)
    seen_episodes = torch.cat([b["episode_index"] for b in episodes])
    if drop_last:
        assert len(seen) == len(windows) * 4 == data.num_frames // 4 * 4
        assert len(seen.unique()) == len(seen) and len(seen_episodes) == 4
    else:
        assert sorted(seen.tolist()) == list(range(data.num_frames)) and len(windows) == 7
        assert sorted(seen_episodes.tolist()) == list(range(data.num_episodes)) and len(episodes) == 2


@pytest.mark.parametrize("batch_size", [1, 3, 64], ids=["b1", "b3", "b64"])
def test_iterated_window_batches_equal_direct_gathers(folder, batch_size):
    """Batches are gathered in blocks and split; each must be exactly the batch of its own frames."""
    sampler = WindowSampler(EpisodeTensors.from_folder(folder), k=5, batch_size=batch_size, seed=2)
    batches = list(sampler)
    assert [len(b["index"]) for b in batches[:-1]] == [batch_size] * (len(batches) - 1)
    for batch in batches:
        direct = sampler.batch(batch["index"])
        assert batch.keys() == direct.keys()
        assert all(torch.equal(batch[key], direct[key]) and batch[key].is_contiguous() for key in batch)


def test_from_store_loads_a_published_version(store, published, episodes):
    data = EpisodeTensors.from_store(published.ref)
    np.testing.assert_array_equal(data.grid.numpy(), np.concatenate([ep.grid for ep in episodes]))
    assert EpisodeTensors.from_store("loader", store=store).num_frames == sum(LENGTHS)


def make_writable(path) -> None:
    os.chmod(path.parent, 0o755)
    os.chmod(path, 0o644)


def test_a_modified_data_file_is_an_integrity_error_naming_it(store, published):
    data_file = store.path(published.ref) / "data/chunk-000/file-000.parquet"
    make_writable(data_file)
    raw = bytearray(data_file.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    data_file.write_bytes(bytes(raw))
    with pytest.raises(IntegrityError, match="modified: data/chunk-000/file-000.parquet"):
        EpisodeTensors.from_store(published.ref)


def test_missing_and_unexpected_files_are_integrity_errors(store, published):
    folder = store.path(published.ref)
    os.chmod(folder / "meta", 0o755)
    (folder / "meta/tasks.parquet").unlink()
    with pytest.raises(IntegrityError, match="missing: meta/tasks.parquet"):
        EpisodeTensors.from_folder(folder)
    (folder / "data/chunk-000/file-001.parquet").write_bytes(b"")
    with pytest.raises(IntegrityError, match="unexpected: data/chunk-000/file-001.parquet"):
        EpisodeTensors.from_folder(folder)


def test_verify_false_skips_the_manifest(store, published):
    stats = store.path(published.ref) / "meta/stats.json"
    make_writable(stats)
    stats.write_text("{}\n")
    with pytest.raises(IntegrityError, match="modified: meta/stats.json"):
        EpisodeTensors.from_store(published.ref)
    assert EpisodeTensors.from_store(published.ref, verify=False).num_frames == sum(LENGTHS)


def test_bad_sampler_arguments_are_value_errors(folder):
    data = EpisodeTensors.from_folder(folder)
    with pytest.raises(ValueError, match="k must be >= 1; got 0"):
        WindowSampler(data, k=0)
    with pytest.raises(ValueError, match="batch_size must be >= 1; got 0"):
        EpisodeSampler(data, batch_size=0)
    stateless = dataclasses.replace(data, environment_state=None)
    with pytest.raises(ValueError, match="state=True needs the dataset's observation.environment_state"):
        EpisodeSampler(stateless, state=True)
