"""Feature statistics in LeRobot's layout: per episode and over a whole dataset, computed as it is written.

LeRobot reduces every axis but the last: a (7, 7, 3) grid gets per-channel statistics of shape (3,),
a scalar feature shape (1,), a flat state vector one entry per dimension. Quantiles (``q01`` ... ``q99``,
per episode too, as LeRobot's writer adds them to ``meta/episodes``) use numpy's default (linear)
definition over every frame, exactly, where LeRobot's ``compute_episode_stats`` approximates them from
5,000-bin histograms; uint8 features get them from per-dimension histograms of their 256 values, so the
full-state vectors need not be kept or sorted.
"""

import numpy as np

QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
HISTOGRAM_BINS = 4096  # integer columns in 0..HISTOGRAM_BINS-1 get per-episode quantiles from histograms
_SQUARES_U8 = np.arange(256, dtype=np.uint32) ** 2


def as_rows(values: np.ndarray) -> np.ndarray:
    """(N, ...) per-frame values -> (N * prod(middle axes), last axis) rows, as LeRobot reduces them."""
    if values.ndim == 1:
        return values.reshape(-1, 1)
    return values.reshape(-1, values.shape[-1])


def _squares(rows: np.ndarray) -> np.ndarray:
    if rows.dtype == np.uint8:
        return _SQUARES_U8[rows]
    if rows.dtype.kind in "iu":
        return rows.astype(np.int64) ** 2
    return rows.astype(np.float64) ** 2


def episode_stats(
    values: np.ndarray, lengths: np.ndarray, varying: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """Statistics of each episode's frames for one feature, all episodes at once.

    Args:
        values: (N, ...) values of N frames, episodes back to back.
        lengths: (E,) frames per episode, summing to N.
        varying: ``varying_columns(as_rows(values))`` when the caller has it already.

    Returns:
        ``min``, ``max``, ``mean``, ``std`` as (E, D) float64, ``count`` as (E, 1) int64 frame counts,
        then the quantiles ``q01`` ... ``q99`` as (E, D) float64.
    """
    rows_per_frame = int(np.prod(values.shape[1:-1])) if values.ndim > 2 else 1
    rows = as_rows(values)
    if rows.dtype == bool:
        rows = rows.view(np.uint8)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]) * rows_per_frame
    sizes = (lengths * rows_per_frame).reshape(-1, 1)
    # Most full-state dimensions (walls, floor) never change: reduce only the ones that do.
    varying = varying_columns(rows) if varying is None else varying
    constant = rows[0].astype(np.float64)
    result = {name: np.repeat(constant[None, :], len(lengths), axis=0) for name in ("min", "max", "mean")}
    result["std"] = np.zeros((len(lengths), rows.shape[1]))
    result["count"] = lengths.astype(np.int64).reshape(-1, 1)
    result.update({name: result["min"].copy() for name in QUANTILES})
    if varying.size:
        part = rows[:, varying] if varying.size < rows.shape[1] else rows
        # Integer sums are exact and several times faster than float64 ones on uint8 data.
        accumulate = np.int64 if part.dtype.kind in "iu" else np.float64
        mean = np.add.reduceat(part, starts, axis=0, dtype=accumulate) / sizes
        mean_sq = np.add.reduceat(_squares(part), starts, axis=0, dtype=accumulate) / sizes
        result["min"][:, varying] = np.minimum.reduceat(part, starts, axis=0)
        result["max"][:, varying] = np.maximum.reduceat(part, starts, axis=0)
        result["mean"][:, varying] = mean
        result["std"][:, varying] = np.sqrt(np.maximum(mean_sq - mean * mean, 0.0))
        quantiles = _episode_quantiles(part, sizes[:, 0], list(QUANTILES.values()))
        for name, per_episode in zip(QUANTILES, quantiles, strict=True):
            result[name][:, varying] = per_episode
    return result


def _episode_quantiles(rows: np.ndarray, sizes: np.ndarray, qs: list[float]) -> np.ndarray:
    """``np.quantile`` (linear) of each episode's rows, column by column: (len(qs), E, D).

    Args:
        rows: (R, D) rows, episodes back to back.
        sizes: (E,) rows per episode, each at least 1, summing to R.
    """
    episodes, columns = len(sizes), rows.shape[1]
    segment = np.repeat(np.arange(episodes, dtype=np.int64), sizes)
    low, high, t = _positions(sizes, qs)  # (Q, E) each
    if rows.dtype.kind in "ub" or (
        rows.dtype.kind == "i" and rows.min() >= 0 and rows.max() < HISTOGRAM_BINS
    ):
        # Small non-negative integers (grid codes, positions, actions, directions): histograms, no sort.
        bins = int(rows.max()) + 1
        codes = segment * bins
        histograms = np.stack(
            [np.bincount(codes + rows[:, c], minlength=episodes * bins) for c in range(columns)], axis=0
        )  # (D, E * bins): column c's histogram of episode e at [c, e * bins : (e + 1) * bins]
        kth = _kth_smallest(histograms.reshape(columns * episodes, bins))
        shape = (columns, len(qs), episodes)
        row = np.broadcast_to(np.arange(columns * episodes).reshape(columns, 1, episodes), shape)
        values = [kth(row, np.broadcast_to(index, shape)) for index in (low, high)]
        return _lerp(*values, t).transpose(1, 2, 0)  # (D, Q, E) -> (Q, E, D)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    result = np.empty((len(qs), episodes, columns))
    for c in range(columns):
        ordered = rows[np.lexsort((rows[:, c], segment)), c].astype(np.float64)
        result[:, :, c] = _lerp(ordered[starts + low], ordered[starts + high], t)
    return result


def _positions(sizes: np.ndarray, qs: list[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each quantile of n sorted values lies: (Q, E) indices ``low``, ``high``, weight of ``high``."""
    position = np.asarray(qs, dtype=np.float64)[:, None] * (np.asarray(sizes)[None, :] - 1)
    low = np.floor(position).astype(np.int64)
    high = np.minimum(low + 1, np.asarray(sizes)[None, :] - 1)
    return low, high, position - low


def _kth_smallest(histogram: np.ndarray):
    """``kth(row, k)``: the k-th smallest value (0-based) counted in ``histogram[row]``, (R, B) counts of
    the values 0..B-1; ``row`` and ``k`` are integer arrays of one shape."""
    cumulative = np.cumsum(histogram, axis=1, dtype=np.int64)
    # The k-th smallest of row r is the first v with cumulative[r, v] > k. Offset each row past the
    # previous one's counts, so one searchsorted over the flat array answers every row at once.
    stride = int(cumulative[:, -1].max()) + 1
    flat = (cumulative + np.arange(len(cumulative), dtype=np.int64)[:, None] * stride).reshape(-1)
    bins = histogram.shape[1]

    def kth(row: np.ndarray, k: np.ndarray) -> np.ndarray:
        found = np.searchsorted(flat, row * stride + k, side="right") - row * bins
        return found.astype(np.float64)

    return kth


def _lerp(low: np.ndarray, high: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``low + t * (high - low)``, computed from the nearer end as ``np.quantile`` does."""
    step = high - low
    return np.where(t >= 0.5, high - step * (1 - t), low + step * t)


def varying_columns(rows: np.ndarray) -> np.ndarray:
    """Indices of the columns whose value is not the same in every row."""
    # A column that varies in the first rows varies; only the others need every row read.
    varying = (rows[:64] != rows[0]).any(axis=0)
    unsure = np.flatnonzero(~varying)
    if unsure.size and rows.shape[0] > 64:
        if 2 * unsure.size > rows.shape[1]:  # most columns: compare whole rows, no gather
            varying |= (rows[64:] != rows[0]).any(axis=0)
        else:
            varying[unsure] = (rows[64:, unsure] != rows[0, unsure]).any(axis=0)
    return np.flatnonzero(varying)


class DatasetStats:
    """Accumulates one feature's dataset statistics (``meta/stats.json``) batch by batch."""

    def __init__(self) -> None:
        self._frames = 0
        self._rows = 0
        self._sum: np.ndarray | None = None
        self._sum_sq: np.ndarray | None = None
        self._min: np.ndarray | None = None
        self._max: np.ndarray | None = None
        self._histogram: np.ndarray | None = None  # (D, 256) counts, uint8 features only
        self._kept: list[np.ndarray] = []  # raw rows of every other feature (small ones)

    def update(self, values: np.ndarray, varying: np.ndarray | None = None) -> None:
        """Add a batch of frames; ``varying`` as in :func:`episode_stats`."""
        rows = as_rows(values)
        self._frames += values.shape[0]
        self._rows += rows.shape[0]
        if rows.dtype == np.uint8:
            # Every moment and quantile of a uint8 feature follows from its histogram; columns that
            # are constant in this batch add all their rows to one bin without being counted.
            dims = rows.shape[1]
            counts = np.zeros((dims, 256), dtype=np.int64)
            counts[np.arange(dims), rows[0]] = rows.shape[0]
            if varying is None:
                varying = varying_columns(rows)
            for column in varying:  # one bincount per column: ~6x faster than one over offset codes
                counts[column] = np.bincount(rows[:, column], minlength=256)
            self._histogram = counts if self._histogram is None else self._histogram + counts
            return
        if rows.dtype == bool:
            rows = rows.view(np.uint8).astype(np.int64)
        batch_sum = rows.sum(axis=0, dtype=np.float64)
        batch_sum_sq = _squares(rows).sum(axis=0, dtype=np.float64)
        batch_min, batch_max = rows.min(axis=0), rows.max(axis=0)
        if self._sum is None:
            self._sum, self._sum_sq, self._min, self._max = batch_sum, batch_sum_sq, batch_min, batch_max
        else:
            self._sum += batch_sum
            self._sum_sq += batch_sum_sq
            self._min = np.minimum(self._min, batch_min)
            self._max = np.maximum(self._max, batch_max)
        self._kept.append(rows)

    def result(self) -> dict[str, list]:
        """The statistics so far, as lists (``min``, ``max``, ``mean``, ``std``, ``count``, ``q01``...)."""
        if self._histogram is not None:
            values = np.arange(256, dtype=np.float64)
            present = self._histogram > 0
            self._sum = self._histogram @ values
            self._sum_sq = self._histogram @ (values * values)
            self._min = present.argmax(axis=1)
            self._max = 255 - present[:, ::-1].argmax(axis=1)
        if self._sum is None:
            raise ValueError("no values were added")
        mean = self._sum / self._rows
        std = np.sqrt(np.maximum(self._sum_sq / self._rows - mean * mean, 0.0))
        if self._histogram is not None:
            quantiles = _histogram_quantiles(self._histogram, list(QUANTILES.values()))
        else:
            quantiles = np.quantile(
                np.concatenate(self._kept).astype(np.float64), list(QUANTILES.values()), axis=0
            )
        stats = {
            "min": self._min.astype(np.float64),
            "max": self._max.astype(np.float64),
            "mean": mean,
            "std": std,
            "count": np.array([self._frames]),
        }
        stats.update({name: q for name, q in zip(QUANTILES, quantiles, strict=True)})
        return {name: stat.tolist() for name, stat in stats.items()}


def _histogram_quantiles(histogram: np.ndarray, qs: list[float]) -> np.ndarray:
    """``np.quantile`` (linear) of each row's values, given (D, B) counts of the values 0..B-1: (len(qs), D).

    Every row must count at least one value.
    """
    low, high, t = _positions(histogram.sum(axis=1), qs)  # (Q, D)
    kth = _kth_smallest(histogram)
    rows = np.broadcast_to(np.arange(len(histogram)), low.shape)
    return _lerp(kth(rows, low), kth(rows, high), t)
