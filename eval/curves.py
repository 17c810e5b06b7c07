"""Learning curves: read ``pomdp train`` run folders, group them by encoder, aggregate over seeds.

A curve is the mean of one logged metric over the seeds of one encoder, at the epochs every seed logged
it, with two spreads: min–max (what the plots shade) and the population std (also in the CSV). Wall time is
aggregated the same way, so a "vs wall time" plot puts the mean over seeds at the mean seconds.
"""

import csv
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from policies.loading import read_run_description
from policies.train.training_log import JSONL, read_log
from pomdp_datasets.errors import BadInputError

RUN_FILE = "train_config.json"
SUCCESS = "eval_success_rate"
# Seconds spent training (evaluations excluded), derived per epoch from the log's samples and samples/s:
# ``wall_time`` also counts the evaluations, which a failing policy makes slow (it runs to max_steps).
TRAIN_TIME = "train_time"
LOSS = "loss"
WALL = "wall_time"
# Metrics a curve CSV holds, in order.
CURVE_METRICS = (SUCCESS, LOSS, "accuracy", "eval_mean_length")
CURVE_COLUMNS = (
    "encoder", "metric", "epoch", "seeds", "mean", "std", "min", "max", "wall_time_mean", "train_time_mean"
)  # fmt: skip


@dataclass(frozen=True)
class Run:
    """One ``pomdp train`` run folder.

    Attributes:
        path: The folder.
        encoder: ``single``, ``framestack``, ``lstm`` or ``transformer`` (from ``train_config.json``).
        seed: The run's seed.
        dataset: The exact dataset ref it trained on.
        content_hash: That version's content hash.
        records: Its per-epoch log records.
    """

    path: Path
    encoder: str
    seed: int
    dataset: str
    content_hash: str
    records: list[dict]


@dataclass(frozen=True)
class Curve:
    """One metric of one encoder, aggregated over seeds at each epoch all of them logged it."""

    encoder: str
    metric: str
    epochs: list[int]
    seeds: int
    mean: list[float]
    std: list[float]
    low: list[float]
    high: list[float]
    wall_time: list[float]
    train_time: list[float]


def with_train_time(records: list[dict]) -> list[dict]:
    """The records with ``train_time``: cumulative seconds of the epochs' training steps alone."""
    out, total, samples = [], 0.0, 0
    for record in records:
        done = record.get("samples", 0) - samples
        if record.get("samples_per_s"):
            total += done / record["samples_per_s"]
        samples = record.get("samples", samples)
        out.append({**record, TRAIN_TIME: total})
    return out


def load_run(folder: Path | str) -> Run:
    """Read a run folder's log and its ``train_config.json`` (beside the log, else in ``final/``).

    Raises:
        BadInputError: A folder without ``log.jsonl`` or without a run description.
    """
    folder = Path(folder)
    if not (folder / JSONL).is_file():
        raise BadInputError(f"{folder} is not a `pomdp train` run folder: no {JSONL}")
    config_path = next((p for p in (folder / RUN_FILE, folder / "final" / RUN_FILE) if p.is_file()), None)
    if config_path is None:
        raise BadInputError(f"{folder} has no {RUN_FILE}; cannot tell its encoder")
    run = read_run_description(config_path)
    try:
        return Run(
            path=folder,
            encoder=run["policy_type"].removeprefix("pomdp_"),
            seed=int(run["train"]["seed"]),
            dataset=run["dataset"]["ref"],
            content_hash=run["dataset"]["content_hash"],
            records=with_train_time(read_log(folder)),
        )
    except (KeyError, TypeError, ValueError) as err:  # ValueError: a log line that is not JSON
        raise BadInputError(f"{folder} holds a damaged run ({type(err).__name__}: {err})") from err


def group_runs(runs: Iterable[Run]) -> dict[str, list[Run]]:
    """Runs by encoder, each group sorted by seed, encoders in first-seen order."""
    groups: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        groups[run.encoder].append(run)
    return {name: sorted(group, key=lambda r: r.seed) for name, group in groups.items()}


def _stats(values: Sequence[float]) -> tuple[float, float, float, float]:
    mean = sum(values) / len(values)
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / len(values))
    return mean, std, min(values), max(values)


def aggregate(runs: Sequence[Run], metric: str) -> Curve:
    """Mean, std and min–max of ``metric`` over ``runs`` at every epoch where each run logged it.

    Raises:
        BadInputError: No runs, or runs of more than one encoder.
    """
    if not runs:
        raise BadInputError("no runs to aggregate")
    encoders = {run.encoder for run in runs}
    if len(encoders) != 1:
        raise BadInputError(f"runs of several encoders {sorted(encoders)}; group them first")
    by_run = [{r["epoch"]: r for r in run.records if r.get(metric) is not None} for run in runs]
    epochs = sorted(set.intersection(*(set(table) for table in by_run)))
    columns: dict[str, list[float]] = defaultdict(list)
    for epoch in epochs:
        mean, std, low, high = _stats([table[epoch][metric] for table in by_run])
        for key, value in zip(("mean", "std", "low", "high"), (mean, std, low, high), strict=True):
            columns[key].append(value)
        columns["wall"].append(_stats([table[epoch][WALL] for table in by_run])[0])
        columns["train"].append(_stats([table[epoch].get(TRAIN_TIME, 0.0) for table in by_run])[0])
    return Curve(
        encoder=runs[0].encoder,
        metric=metric,
        epochs=epochs,
        seeds=len(runs),
        mean=columns["mean"],
        std=columns["std"],
        low=columns["low"],
        high=columns["high"],
        wall_time=columns["wall"],
        train_time=columns["train"],
    )


def curves_for(groups: dict[str, list[Run]], metrics: Sequence[str] = CURVE_METRICS) -> list[Curve]:
    """Every (encoder, metric) curve that has at least one epoch."""
    curves = (aggregate(runs, metric) for runs in groups.values() for metric in metrics)
    return [curve for curve in curves if curve.epochs]


def write_curves_csv(curves: Iterable[Curve], path: Path | str) -> Path:
    """One row per (encoder, metric, epoch): seeds, mean, std, min, max and the mean wall time."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CURVE_COLUMNS)
        for c in curves:
            for i, epoch in enumerate(c.epochs):
                row = (c.mean[i], c.std[i], c.low[i], c.high[i], c.wall_time[i], c.train_time[i])
                writer.writerow([c.encoder, c.metric, epoch, c.seeds, *(f"{v:.6g}" for v in row)])
    return path


def first_reaching(run: Run, threshold: float, metric: str = SUCCESS) -> tuple[int, float, float] | None:
    """``(epoch, wall_time, train_time)`` of the first evaluation with ``metric >= threshold``, or None."""
    for record in run.records:
        value = record.get(metric)
        if value is not None and value >= threshold:
            return record["epoch"], record[WALL], record.get(TRAIN_TIME, float("nan"))
    return None


def final_value(run: Run, metric: str = SUCCESS) -> float | None:
    """The last logged value of ``metric`` (the last evaluation), or None."""
    values = [r[metric] for r in run.records if r.get(metric) is not None]
    return values[-1] if values else None


def seed_stats(values: list[float]) -> dict:
    """Count, mean, population std, min and max of per-seed values (``{"n": 0}`` when empty)."""
    if not values:
        return {"n": 0}
    mean = sum(values) / len(values)
    std = (sum((v - mean) ** 2 for v in values) / len(values)) ** 0.5
    return {"n": len(values), "mean": mean, "std": std, "min": min(values), "max": max(values)}
