"""Tables and curves of the A2D runs: ``python results/a2d/plot.py [RUNS_DIR] [OUT_DIR]``.

Reads the records the run scripts keep in ``RUNS_DIR`` (default ``results/a2d/runs``): every
``*/rounds.jsonl`` (``pomdp a2d`` runs, with ``wall.json`` where timed), every ``*/eval-*.json`` (``pomdp
eval --json`` of a run's last learner) and ``*/*/eval-*.json`` (the encoders trained on a final dataset);
writes ``rounds.csv``, ``final.csv`` and ``curves.png`` (learner success vs. environment steps, per start)
to OUT_DIR (default ``results/a2d``).
"""

import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STARTS = ("default", "aisle")


def rounds(runs: Path) -> list[dict]:
    rows = []
    for path in sorted(runs.glob("*/rounds.jsonl")):
        for line in path.read_text().splitlines():
            r = json.loads(line)
            row = {
                "run": path.parent.name,
                "round": r["round"],
                "dataset": r["dataset"],
                "parent": r["parent"],
                "temperature": r["temperature"],
                "expert_mean_length": round(r["collected"]["mean_length"], 3),
                "env_steps_round": r["env_steps"]["collect"]
                + r["env_steps"]["eval"]
                + r["env_steps"]["update"],
                "env_steps_total": r["env_steps"]["total_so_far"],
                **{f"seconds_{k}": v for k, v in r["seconds"].items()},
            }
            for start in STARTS:
                m = r["eval"].get(start)
                if m:
                    row[f"{start}_success"] = m["success_rate"]
                    row[f"{start}_ci_low"] = round(m["success_ci95"][0], 4)
                    row[f"{start}_ci_high"] = round(m["success_ci95"][1], 4)
                    row[f"{start}_saw_cue"] = m["saw_cue_rate"]
            rows.append(row)
    return rows


def trained_on(folder: Path) -> str:
    """The dataset a kept policy was trained on: its train_config.json, or the run's last round."""
    config = folder / "train_config.json"
    if config.is_file():
        return json.loads(config.read_text())["dataset"]["ref"]
    return json.loads((folder / "rounds.jsonl").read_text().splitlines()[-1])["dataset"]


def finals(runs: Path) -> list[dict]:
    rows = []
    folders = sorted({p.parent for p in [*runs.glob("*/eval-*.json"), *runs.glob("*/*/eval-*.json")]})
    for folder in folders:
        for start in STARTS:
            path = folder / f"eval-{start}.json"
            if not path.is_file():
                continue
            r = json.loads(path.read_text())
            rows.append(
                {
                    "policy": str(folder.relative_to(runs)),
                    "dataset": trained_on(folder),
                    "start": start,
                    "episodes": r["episodes"],
                    "success": r["success_rate"],
                    "ci_low": round(r["success_ci95"][0], 4),
                    "ci_high": round(r["success_ci95"][1], 4),
                    "saw_cue": r["saw_cue_rate"],
                    "wrong": r["wrong_rate"],
                    "mean_length": round(r["mean_length"], 3),
                    "env_steps": sum(e["length"] for e in r["records"]),
                }
            )
    return rows


def summaries(runs: Path, per_round: list[dict]) -> list[dict]:
    """One row per run: rounds, its last learner (the loop's evaluation and pomdp eval's), steps, time."""
    rows = []
    for name in dict.fromkeys(r["run"] for r in per_round):
        mine = [r for r in per_round if r["run"] == name]
        last = mine[-1]
        reached = next(
            (r["round"] + 1 for r in mine if all(r.get(f"{s}_success", 0) >= 0.95 for s in STARTS)), None
        )
        row = {
            "run": name,
            "rounds": len(mine),
            "rounds_to_95_both": reached,
            **{f"loop_{s}_success": last.get(f"{s}_success") for s in STARTS},
            "env_steps_total": last["env_steps_total"],
            "seconds_rounds": round(
                sum(v for r in mine for k, v in r.items() if k.startswith("seconds_")), 1
            ),
        }
        wall = runs / name / "wall.json"
        if wall.is_file():
            row["wall_s"] = json.loads(wall.read_text())["wall_s"]
        for start in STARTS:
            path = runs / name / f"eval-{start}.json"
            if path.is_file():
                result = json.loads(path.read_text())
                row[f"eval500_{start}_success"] = result["success_rate"]
                row[f"eval500_{start}_ci_low"] = round(result["success_ci95"][0], 4)
        rows.append(row)
    return rows


def write_csv(rows: list[dict], path: Path) -> None:
    if not rows:
        return
    keys = list(dict.fromkeys(k for row in rows for k in row))
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, keys)
        writer.writeheader()
        writer.writerows(rows)


def plot(rows: list[dict], path: Path) -> None:
    fig, axes = plt.subplots(1, len(STARTS), figsize=(11, 4), sharey=True)
    for ax, start in zip(axes, STARTS, strict=True):
        for run in dict.fromkeys(r["run"] for r in rows):
            pts = [r for r in rows if r["run"] == run and f"{start}_success" in r]
            if not pts:
                continue
            x = [r["env_steps_total"] for r in pts]
            y = [r[f"{start}_success"] for r in pts]
            low = [r[f"{start}_ci_low"] for r in pts]
            high = [r[f"{start}_ci_high"] for r in pts]
            (line,) = ax.plot(x, y, marker="o", label=run)
            ax.fill_between(x, low, high, color=line.get_color(), alpha=0.15)
        ax.axhline(0.95, color="grey", linestyle="--", linewidth=1)
        ax.axhline(0.5, color="grey", linestyle=":", linewidth=1)
        ax.set_title(f"MemoryS11, start {start}: learner after each A2D round")
        ax.set_xlabel("environment steps (collection + evaluation + reward updates)")
        ax.set_ylim(0, 1.02)
    axes[0].set_ylabel("success (greedy, 200 episodes, 95% CI)")
    axes[-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> None:
    runs = Path(sys.argv[1] if len(sys.argv) > 1 else "results/a2d/runs")
    out = Path(sys.argv[2] if len(sys.argv) > 2 else "results/a2d")
    out.mkdir(parents=True, exist_ok=True)
    per_round = rounds(runs)
    write_csv(per_round, out / "rounds.csv")
    write_csv(summaries(runs, per_round), out / "runs.csv")
    write_csv(finals(runs), out / "final.csv")
    if per_round:
        plot(per_round, out / "curves.png")


if __name__ == "__main__":
    main()
