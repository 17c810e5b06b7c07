"""Feature statistics in LeRobot's layout: per episode (vectorized) and over a whole dataset.

LeRobot reduces every axis but the last: a (7, 7, 3) grid gets per-channel statistics of shape (3,),
a scalar feature shape (1,), a flat state vector one entry per dimension.
"""

import numpy as np

EPISODE_STATS = ("min", "max", "mean", "std", "count")
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}


def as_rows(values: np.ndarray) -> np.ndarray:
    """(N, ...) per-frame values -> (N * prod(middle axes), last axis) rows, as LeRobot reduces them."""
    if values.ndim == 1:
        return values.reshape(-1, 1)
    return values.reshape(-1, values.shape[-1])


def episode_stats(values: np.ndarray, lengths: np.ndarray) -> dict[str, np.ndarray]:
    """Statistics of each episode's frames for one feature, all episodes at once.

    Args:
        values: (N, ...) values of N frames, episodes back to back.
        lengths: (E,) frames per episode, summing to N.

    Returns:
        ``min``, ``max``, ``mean``, ``std`` as (E, D) float64 and ``count`` as (E, 1) int64 frame counts.
    """
    rows_per_frame = int(np.prod(values.shape[1:-1])) if values.ndim > 2 else 1
    rows = as_rows(values).astype(np.float64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]) * rows_per_frame
    sizes = (lengths * rows_per_frame).reshape(-1, 1)
    mean = np.add.reduceat(rows, starts, axis=0) / sizes
    mean_sq = np.add.reduceat(rows * rows, starts, axis=0) / sizes
    return {
        "min": np.minimum.reduceat(rows, starts, axis=0),
        "max": np.maximum.reduceat(rows, starts, axis=0),
        "mean": mean,
        "std": np.sqrt(np.maximum(mean_sq - mean * mean, 0.0)),
        "count": lengths.astype(np.int64).reshape(-1, 1),
    }


def dataset_stats(values: np.ndarray) -> dict[str, list]:
    """Statistics of one feature over every frame of a dataset, as ``meta/stats.json`` holds them."""
    rows = as_rows(values).astype(np.float64)
    stats = {
        "min": rows.min(axis=0),
        "max": rows.max(axis=0),
        "mean": rows.mean(axis=0),
        "std": rows.std(axis=0),
        "count": np.array([values.shape[0]]),
    }
    quantiles = np.quantile(rows, list(QUANTILES.values()), axis=0)
    stats.update({name: q for name, q in zip(QUANTILES, quantiles, strict=True)})
    return {name: stat.tolist() for name, stat in stats.items()}
