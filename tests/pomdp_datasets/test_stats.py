"""Statistics equal numpy's over the same frames, also when most columns never change (walls)."""

import numpy as np
import pytest

from pomdp_datasets import stats


@pytest.mark.parametrize(
    "constant_share", [0.0, 0.9, 1.0], ids=["all-varying", "mostly-constant", "constant"]
)
@pytest.mark.parametrize("shape", [(369,), (7, 7, 3), (1,)], ids=["state", "grid", "scalar"])
def test_episode_and_dataset_stats_match_numpy(shape, constant_share):
    rng = np.random.default_rng(0)
    lengths = np.array([3, 1, 7, 5])
    values = rng.integers(0, 12, (int(lengths.sum()), *shape), dtype=np.uint8)
    fixed = rng.random(shape[-1]) < constant_share
    values[..., fixed] = 4
    rows = values.reshape(values.shape[0], -1, shape[-1])
    per_episode = stats.episode_stats(values, lengths)
    bounds = np.r_[0, np.cumsum(lengths)]
    for e in range(len(lengths)):
        frames = rows[bounds[e] : bounds[e + 1]].reshape(-1, shape[-1]).astype(np.float64)
        np.testing.assert_array_equal(per_episode["min"][e], frames.min(axis=0))
        np.testing.assert_array_equal(per_episode["max"][e], frames.max(axis=0))
        np.testing.assert_allclose(per_episode["mean"][e], frames.mean(axis=0))
        np.testing.assert_allclose(per_episode["std"][e], frames.std(axis=0), atol=1e-9)
        for name, q in stats.QUANTILES.items():
            np.testing.assert_allclose(per_episode[name][e], np.quantile(frames, q, axis=0), err_msg=name)
    accumulated = stats.DatasetStats()
    accumulated.update(values[:6])
    accumulated.update(values[6:])
    result = accumulated.result()
    everything = rows.reshape(-1, shape[-1]).astype(np.float64)
    np.testing.assert_allclose(result["mean"], everything.mean(axis=0))
    np.testing.assert_allclose(result["std"], everything.std(axis=0), atol=1e-9)
    np.testing.assert_array_equal(result["min"], everything.min(axis=0))
    np.testing.assert_array_equal(result["max"], everything.max(axis=0))
    assert result["count"] == [values.shape[0]]
    for name, q in stats.QUANTILES.items():
        np.testing.assert_allclose(result[name], np.quantile(everything, q, axis=0), err_msg=name)


@pytest.mark.parametrize("columns", [3, 369], ids=["narrow", "wide"])
def test_varying_columns_finds_columns_that_change_late_or_early(columns):
    rng = np.random.default_rng(1)
    rows = np.full((500, columns), 7, dtype=np.uint8)
    late, early, everywhere = 0, columns // 2, columns - 1
    rows[499, late] = 8  # changes only in the last row, past any sample of the first rows
    rows[1, early] = 6
    rows[:, everywhere] = rng.integers(0, 3, 500)
    expected = np.flatnonzero((rows != rows[0]).any(axis=0))
    np.testing.assert_array_equal(stats.varying_columns(rows), expected)
    assert set(expected) == {late, early, everywhere}


@pytest.mark.parametrize("dtype", [np.int64, np.float32, bool], ids=["int64", "float32", "bool"])
def test_episode_quantiles_of_other_dtypes_match_numpy(dtype):
    rng = np.random.default_rng(2)
    lengths = np.array([1, 6, 2, 9])
    values = (rng.random(int(lengths.sum())) * 50).astype(dtype)
    per_episode = stats.episode_stats(values, lengths)
    bounds = np.r_[0, np.cumsum(lengths)]
    assert list(per_episode) == ["min", "max", "mean", "std", "count", *stats.QUANTILES]
    for e in range(len(lengths)):
        frames = values[bounds[e] : bounds[e + 1]].astype(np.float64)
        for name, q in stats.QUANTILES.items():
            np.testing.assert_allclose(per_episode[name][e], [np.quantile(frames, q)], err_msg=name)
