"""The pyarrow writer produces a folder that LeRobot 0.6.1 itself loads."""

import json

import numpy as np
import pandas as pd
import pytest
from lerobot.datasets.compute_stats import aggregate_stats, compute_episode_stats
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from pomdp_datasets import schema, v3_writer
from pomdp_datasets.stats import QUANTILES
from pomdp_datasets.v3_writer import V3Writer, hf_features


@pytest.fixture
def written(tmp_path, make_episode):
    episodes = [make_episode(length, seed=i) for i, length in enumerate([5, 1, 9, 3])]
    writer = V3Writer(tmp_path / "ds", schema.episode_features(11, 11))
    writer.add(episodes[:2])
    writer.add(episodes[2:])
    writer.finalize()
    return tmp_path / "ds", episodes


def test_layout_is_lerobot_v3(written):
    root, episodes = written
    info = json.loads((root / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0"
    assert info["total_episodes"] == 4 and info["total_frames"] == 18
    for rel in (
        "meta/stats.json",
        "meta/tasks.parquet",
        "meta/episodes/chunk-000/file-000.parquet",
        "data/chunk-000/file-000.parquet",
    ):
        assert (root / rel).is_file(), rel


def test_lerobot_dataset_loads_every_frame_exactly(written):
    root, episodes = written
    dataset = LeRobotDataset("local/test", root=root)
    assert dataset.num_episodes == 4 and dataset.num_frames == 18
    index = 0
    for ep_index, episode in enumerate(episodes):
        for t in range(len(episode)):
            item = dataset[index]
            assert item["observation.grid"].shape == (7, 7, 3)
            np.testing.assert_array_equal(item["observation.grid"].numpy(), episode.grid[t])
            np.testing.assert_array_equal(item["observation.environment_state"].numpy(), episode.env_state[t])
            assert int(item["action"]) == episode.action[t]
            assert int(item["episode_index"]) == ep_index and int(item["frame_index"]) == t
            assert bool(item["next.done"]) == episode.done[t]
            assert item["task"] == "go"
            index += 1


def test_lerobot_delta_timestamps_pad_at_episode_start(written):
    root, episodes = written
    fps = schema.FPS
    dataset = LeRobotDataset(
        "local/test", root=root, delta_timestamps={schema.GRID: [k / fps for k in range(-4, 1)]}
    )
    item = dataset[7]  # episode 2, frame 1
    assert item[schema.GRID].shape == (5, 7, 7, 3)
    assert item[f"{schema.GRID}_is_pad"].tolist() == [True, True, True, False, False]
    np.testing.assert_array_equal(item[schema.GRID][-1].numpy(), episodes[2].grid[1])


def test_stats_match_numpy(written):
    root, episodes = written
    stats = json.loads((root / "meta/stats.json").read_text())
    grid = np.concatenate([ep.grid for ep in episodes]).reshape(-1, 3)
    np.testing.assert_allclose(stats[schema.GRID]["mean"], grid.mean(axis=0))
    np.testing.assert_allclose(stats[schema.GRID]["max"], grid.max(axis=0))
    assert stats[schema.ACTION]["count"] == [18]


def test_same_episodes_give_identical_bytes(tmp_path, make_episode):
    digests = []
    for run in ("a", "b"):
        writer = V3Writer(tmp_path / run, schema.episode_features(11, 11))
        writer.add([make_episode(4, seed=1), make_episode(6, seed=2)])
        writer.finalize()
        digests.append(
            sorted((p.relative_to(tmp_path / run), p.read_bytes()) for p in (tmp_path / run).rglob("*.*"))
        )
    assert digests[0] == digests[1]


def test_finalize_without_episodes_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="no episodes"):
        V3Writer(tmp_path / "empty", schema.episode_features(11, 11)).finalize()


def test_lerobot_loads_a_dataset_split_across_data_files(tmp_path, make_episode, monkeypatch):
    episodes = [make_episode(3 + i, seed=i) for i in range(4)]
    writer = V3Writer(tmp_path / "split", schema.episode_features(11, 11), data_files_size_in_mb=1e-6)
    monkeypatch.setattr(v3_writer, "WRITE_BATCH_EPISODES", 1)
    for episode in episodes:
        writer.add([episode])
    writer.finalize()
    assert len(list((tmp_path / "split/data").glob("chunk-000/file-*.parquet"))) == 4
    dataset = LeRobotDataset("local/split", root=tmp_path / "split")
    assert dataset.num_frames == sum(len(ep) for ep in episodes)
    last = dataset[dataset.num_frames - 1]
    np.testing.assert_array_equal(last[schema.GRID].numpy(), episodes[-1].grid[-1])


@pytest.mark.parametrize("size", [(8, 8), (11, 11), (17, 17)], ids=["8x8", "11x11", "17x17"])
def test_hf_features_match_lerobots_own(size):
    from lerobot.datasets.feature_utils import get_hf_features_from_features

    features = schema.episode_features(*size)
    ours = hf_features(features)
    as_tuples = {key: {**value, "shape": tuple(value["shape"])} for key, value in features.items()}
    theirs = get_hf_features_from_features(as_tuples)
    assert ours == theirs
    assert ours.arrow_schema == theirs.arrow_schema


def test_dataset_stats_equal_numpy_over_every_frame(written):
    root, episodes = written
    stats = json.loads((root / "meta/stats.json").read_text())
    columns = {
        schema.GRID: np.concatenate([ep.grid for ep in episodes]).reshape(-1, 3),
        schema.ENV_STATE: np.concatenate([ep.env_state for ep in episodes]),
        schema.ACTION: np.concatenate([ep.action for ep in episodes]).reshape(-1, 1),
        schema.DONE: np.concatenate([ep.done for ep in episodes]).reshape(-1, 1).astype(float),
    }
    for key, rows in columns.items():
        rows = rows.astype(np.float64)
        np.testing.assert_allclose(stats[key]["mean"], rows.mean(axis=0), err_msg=key)
        np.testing.assert_allclose(stats[key]["std"], rows.std(axis=0), atol=1e-9, err_msg=key)
        np.testing.assert_array_equal(stats[key]["min"], rows.min(axis=0), err_msg=key)
        for name, q in {"q01": 0.01, "q10": 0.1, "q50": 0.5, "q90": 0.9, "q99": 0.99}.items():
            expected = np.quantile(rows, q, axis=0)
            np.testing.assert_allclose(stats[key][name], expected, err_msg=f"{key} {name}")


def test_bytes_do_not_depend_on_how_episodes_are_batched(tmp_path, make_episode, monkeypatch):
    monkeypatch.setattr(v3_writer, "WRITE_BATCH_EPISODES", 3)
    episodes = [make_episode(2 + i % 4, seed=i) for i in range(8)]
    contents = []
    for name, batches in {"ones": [[ep] for ep in episodes], "all": [episodes]}.items():
        writer = V3Writer(tmp_path / name, schema.episode_features(11, 11))
        for batch in batches:
            writer.add(batch)
        writer.finalize()
        folder = tmp_path / name
        contents.append({p.relative_to(folder): p.read_bytes() for p in folder.rglob("*.*")})
    assert contents[0] == contents[1]


def test_an_episode_batch_writes_the_same_bytes_as_its_episodes(tmp_path, make_episode, monkeypatch):
    from pomdp_datasets.episode import EpisodeBatch

    monkeypatch.setattr(v3_writer, "WRITE_BATCH_EPISODES", 3)
    episodes = [make_episode(1 + i % 5, seed=i, task=f"go {i % 2}") for i in range(10)]
    batch = EpisodeBatch.from_episodes(episodes)
    assert len(batch) == 10 and batch.frames == sum(len(ep) for ep in episodes)
    for got, want in zip(batch.take(2, 7).episodes(), episodes[2:7], strict=True):
        assert got.seed == want.seed and got.task == want.task
        for name in ("grid", "env_state", "action", "done"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    assert EpisodeBatch.concat([batch.take(0, 4), batch.take(4, 10)]).episodes()[9].seed == 9
    contents = []
    for name, parts in {"list": [episodes], "batches": [batch.take(0, 4), batch.take(4, 10)]}.items():
        writer = V3Writer(tmp_path / name, schema.episode_features(11, 11))
        for part in parts:
            writer.add(part)
        writer.finalize()
        contents.append(
            {p.relative_to(tmp_path / name): p.read_bytes() for p in (tmp_path / name).rglob("*.*")}
        )
    assert contents[0] == contents[1]


def _stored_episode_stats(root) -> list[dict[str, dict[str, np.ndarray]]]:
    """meta/episodes' ``stats/KEY/STAT`` columns, read as LeRobot's dataset_tools reads them."""
    table = pd.read_parquet(root / "meta/episodes/chunk-000/file-000.parquet")
    per_episode = []
    for _, row in table.iterrows():
        episode: dict[str, dict[str, np.ndarray]] = {}
        for column in (c for c in table.columns if c.startswith("stats/")):
            _, key, stat = column.split("/")
            episode.setdefault(key, {})[stat] = np.asarray(row[column], dtype=np.float64)
        per_episode.append(episode)
    return per_episode


def test_episode_stats_are_laid_out_as_lerobots_and_aggregate_with_its_code(written):
    root, episodes = written
    features = json.loads((root / "meta/info.json").read_text())["features"]
    ours = _stored_episode_stats(root)
    start = 0
    for e, episode in enumerate(episodes):
        frames = {
            schema.GRID: episode.grid,
            schema.ENV_STATE: episode.env_state,
            schema.ACTION: episode.action,
            schema.DONE: episode.done,
            "frame_index": np.arange(len(episode)),
            "index": np.arange(start, start + len(episode)),
        }
        start += len(episode)
        if len(episode) < 2:  # LeRobot then reduces the first axis only: (7, 7, 3) for one frame's grid
            continue
        theirs = compute_episode_stats(frames, features)
        for key, their_stats in theirs.items():
            assert set(ours[e][key]) == set(their_stats), key
            for stat, value in their_stats.items():
                assert ours[e][key][stat].shape == np.shape(value), (key, stat)
                if not stat.startswith("q"):  # LeRobot's quantiles are 5,000-bin estimates; ours exact
                    # LeRobot accumulates in float32 (its std from E[x^2] - E[x]^2)
                    np.testing.assert_allclose(ours[e][key][stat], value, rtol=1e-4, err_msg=f"{key} {stat}")
    aggregated = aggregate_stats(ours)
    dataset_stats = json.loads((root / "meta/stats.json").read_text())
    for key in features:
        for stat in ("min", "max", "mean", "std", "count"):
            np.testing.assert_allclose(
                aggregated[key][stat], dataset_stats[key][stat], err_msg=f"{key} {stat}"
            )
        for stat in QUANTILES:
            assert np.all(aggregated[key]["min"] <= aggregated[key][stat] + 1e-9), (key, stat)
            assert np.all(aggregated[key][stat] <= aggregated[key]["max"] + 1e-9), (key, stat)
