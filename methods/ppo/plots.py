"""Curves and the table of a PPO study: ``python methods/ppo/plots.py RUNS_DIR OUT_DIR``.

``RUNS_DIR`` holds one folder per config (``pomdp ppo --out``), each with ``seed*/log.jsonl``. Writes
``curves.csv`` (per config and update: mean and std over seeds of success, return, value loss, explained
variance, entropy, each smoothed over ``SMOOTH`` updates), ``curves.png`` (success and return vs env steps),
``value.png`` (value loss, explained variance, entropy) and ``table.md``.
"""

import argparse
import csv
import statistics
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from methods.ppo.multi_seed import SMOOTH, pooled, read_log, summarize  # noqa: E402

CURVE_KEYS = ("success_rate", "mean_return", "value_loss", "explained_variance", "entropy")
RATES = ("success_rate", "mean_return")  # pooled over the episodes of the window; the rest plain means


def smoothed(rows: list[dict], key: str) -> list[float | None]:
    out = []
    for i in range(len(rows)):
        window = rows[max(0, i - SMOOTH + 1) : i + 1]
        if key in RATES:
            out.append(pooled(window, key))
        else:
            values = [r[key] for r in window if r[key] is not None]
            out.append(statistics.fmean(values) if values else None)
    return out


def config_curves(folder: Path) -> list[dict]:
    """One row per update: env steps, and mean/std over seeds of each smoothed curve."""
    seeds = [read_log(p.parent) for p in sorted(folder.glob("seed*/log.jsonl"))]
    length = min(len(rows) for rows in seeds)
    curves = {key: [smoothed(rows[:length], key) for rows in seeds] for key in CURVE_KEYS}
    table = []
    for i in range(length):
        row = {"config": folder.name, "env_steps": seeds[0][i]["env_steps"], "seeds": len(seeds)}
        for key in CURVE_KEYS:
            values = [c[i] for c in curves[key] if c[i] is not None]
            row[f"{key}_mean"] = statistics.fmean(values) if values else None
            row[f"{key}_std"] = statistics.stdev(values) if len(values) > 1 else 0.0 if values else None
        table.append(row)
    return table


def _plot(ax, rows: list[dict], key: str, label: str) -> None:
    points = [
        (r["env_steps"], r[f"{key}_mean"], r[f"{key}_std"]) for r in rows if r[f"{key}_mean"] is not None
    ]
    x, mean, std = (list(v) for v in zip(*points, strict=True))
    (line,) = ax.plot(x, mean, label=label)
    low = [m - s for m, s in zip(mean, std, strict=True)]
    high = [m + s for m, s in zip(mean, std, strict=True)]
    ax.fill_between(x, low, high, color=line.get_color(), alpha=0.2)


def figure(curves: dict[str, list[dict]], keys: tuple[str, ...], path: Path) -> None:
    envs = sorted({name.rsplit("-", 1)[0] for name in curves}, key=lambda e: int(e.split("-s")[-1]))
    fig, axes = plt.subplots(len(keys), len(envs), figsize=(5 * len(envs), 3 * len(keys)), squeeze=False)
    for col, env in enumerate(envs):
        for row, key in enumerate(keys):
            ax = axes[row][col]
            for name, rows in sorted(curves.items()):
                if name.rsplit("-", 1)[0] == env:
                    _plot(ax, rows, key, name.rsplit("-", 1)[1])
            ax.set_title(f"{env} from midpoint: {key}", fontsize=9)
            ax.set_xlabel("env steps")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _cell(stats: dict, digits: int = 2) -> str:
    if stats["mean"] is None:
        return "-"
    return f"{stats['mean']:.{digits}f} ± {stats['std']:.{digits}f}"


def table(summaries: dict[str, dict]) -> str:
    lines = [
        "| config | seeds | env steps | final success (train) | final return (train) | best success (train) "
        "| greedy eval success | final value loss | max value loss |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, summary in sorted(summaries.items()):
        agg = summary["aggregate"]
        best_at, steps = agg["best_success_steps"]["mean"], agg["env_steps"]
        cells = [
            name,
            str(steps["n"]),
            str(int(steps["mean"])),
            _cell(agg["final_success"]),
            _cell(agg["final_return"]),
            f"{_cell(agg['best_success'])} (at ~{int(best_at / 1000)}k)",
            _cell(agg["eval_success"]),
            _cell(agg["final_value_loss"], 3),
            _cell(agg["max_value_loss"], 3),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, help="folder of config folders (pomdp ppo --out)")
    parser.add_argument("out", type=Path, help="where curves.csv, curves.png, value.png, table.md go")
    args = parser.parse_args(argv)
    folders = sorted(p for p in args.runs.iterdir() if any(p.glob("seed*/log.jsonl")))
    if not folders:
        print(f"no runs under {args.runs}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    curves = {folder.name: config_curves(folder) for folder in folders}
    with (args.out / "curves.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(next(iter(curves.values()))[0]))
        writer.writeheader()
        for rows in curves.values():
            writer.writerows(rows)
    figure(curves, ("success_rate", "mean_return"), args.out / "curves.png")
    figure(curves, ("value_loss", "explained_variance", "entropy"), args.out / "value.png")
    summaries = {folder.name: summarize(folder) for folder in folders}
    (args.out / "table.md").write_text(table(summaries))
    print(table(summaries))
    return 0


if __name__ == "__main__":
    sys.exit(main())
