"""Several seeds of one PPO config and their summary: ``run_seeds`` and ``summarize``.

Measures (per seed, then mean and spread over seeds):

- ``final_success``: training-episode success (the sampling policy) over the last ``FINAL_FRACTION`` of
  the updates, episodes pooled.
- ``best_success``: the highest success of the curve smoothed over ``SMOOTH`` updates (episodes pooled),
  over windows of at least ``MIN_EPISODES`` episodes (early windows of a few long random episodes are noise).
- ``eval_success``: greedy success of the final policy (``eval.rollout.evaluate``), when evaluated.
"""

import json
import statistics
from dataclasses import asdict, replace
from pathlib import Path

from methods.sweep import run_all
from pomdp_datasets.errors import check_whole
from pomdp_datasets.limits import check_seed

from .ppo import Args, main

FINAL_FRACTION = 0.1
SMOOTH = 5
MIN_EPISODES = 50


MAX_SEEDS = 1000


def check_seed_range(first: int, count: int) -> None:
    """``--first-seed`` and ``--seeds``: seeds ``first..first+count-1``, each a valid root seed."""
    check_whole("--seeds", count, 1, MAX_SEEDS)
    check_seed("--first-seed", first)
    check_seed("--first-seed + --seeds - 1", first + count - 1)


def read_log(run: Path | str) -> list[dict]:
    """The per-update rows of one seed's ``log.jsonl``."""
    return [json.loads(line) for line in (Path(run) / "log.jsonl").read_text().splitlines() if line]


def pooled(rows: list[dict], key: str) -> float | None:
    """Episode-weighted mean of a per-update rate over ``rows``; None without episodes."""
    episodes = sum(r["episodes"] for r in rows if r[key] is not None)
    if not episodes:
        return None
    return sum(r[key] * r["episodes"] for r in rows if r[key] is not None) / episodes


def seed_summary(rows: list[dict], result: dict | None = None) -> dict:
    """Final and best success/return of one seed's log, and its greedy eval when ``result`` holds one."""
    tail = rows[-max(1, round(len(rows) * FINAL_FRACTION)) :]
    windows = [rows[max(0, i - SMOOTH + 1) : i + 1] for i in range(len(rows))]
    smoothed = [
        pooled(w, "success_rate") if sum(r["episodes"] for r in w) >= MIN_EPISODES else None for w in windows
    ]
    best = max(((s, i) for i, s in enumerate(smoothed) if s is not None), default=(None, None))
    evaluated = (result or {}).get("eval") or {}
    return {
        "env_steps": rows[-1]["env_steps"],
        "final_success": pooled(tail, "success_rate"),
        "final_return": pooled(tail, "mean_return"),
        "best_success": best[0],
        "best_success_steps": None if best[1] is None else rows[best[1]]["env_steps"],
        "final_value_loss": rows[-1]["value_loss"],
        "max_value_loss": max(r["value_loss"] for r in rows),
        "eval_success": evaluated.get("success_rate"),
        "eval_return": evaluated.get("mean_reward"),
    }


def spread(values: list[float | None]) -> dict:
    """Mean, sample standard deviation, min and max of the values that are not None."""
    present = [v for v in values if v is not None]
    if not present:
        return {"mean": None, "std": None, "min": None, "max": None, "n": 0}
    std = statistics.stdev(present) if len(present) > 1 else 0.0
    return {
        "mean": statistics.fmean(present),
        "std": std,
        "min": min(present),
        "max": max(present),
        "n": len(present),
    }


def summarize(folder: Path | str) -> dict:
    """Summarize the ``seed*/`` runs of a folder into ``summary.json`` and return it."""
    folder = Path(folder)
    runs = sorted(folder.glob("seed*/log.jsonl"), key=lambda p: int(p.parent.name.removeprefix("seed")))
    per_seed = {}
    for log in runs:
        result_path = log.parent / "result.json"
        result = json.loads(result_path.read_text()) if result_path.is_file() else None
        per_seed[log.parent.name] = seed_summary(read_log(log.parent), result)
    metrics = next(iter(per_seed.values()), {}).keys()
    summary = {
        "folder": str(folder),
        "seeds": list(per_seed),
        "per_seed": per_seed,
        "aggregate": {key: spread([s[key] for s in per_seed.values()]) for key in metrics},
    }
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def run_seeds(args: Args, seeds: int, out: Path | str, first_seed: int = 0, ray: str | None = None) -> dict:
    """Run ``args`` for ``seeds`` seeds from ``first_seed`` into ``out/seed<N>/``, then summarize: one
    after another here, or one Ray task each on ``ray`` (:func:`methods.sweep.run_all`).

    A seed whose ``result.json`` holds the same args is kept, not rerun: an interrupted study resumes.
    """
    out = Path(out)
    runs = []
    for seed in range(first_seed, first_seed + seeds):
        run = replace(args, seed=seed, out=str(out / f"seed{seed}"))
        done = out / f"seed{seed}" / "result.json"
        if done.is_file() and json.loads(done.read_text())["args"] == asdict(run):
            print(f"{done.parent}: already done with these args, kept")
            continue
        runs.append(run)
    needs = [args.init] if args.init is not None else []
    run_all(main, runs, ray=ray, threads=args.threads, needs=needs)
    return summarize(out)
