"""Tables and curves of the A2D runs: ``python results/a2d/plot.py [RUNS_DIR] [OUT_DIR]``.

Reads every ``RUNS_DIR/*/rounds.jsonl`` (``pomdp a2d`` runs) and ``RUNS_DIR/final/*/eval-*.json``
(``pomdp eval --json`` of the encoders trained on the final dataset); writes ``rounds.csv``,
``final.csv`` and ``curves.png`` (learner success vs. environment steps, per start) to OUT_DIR.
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


def finals(runs: Path) -> list[dict]:
    rows = []
    for folder in sorted(runs.glob("final*/*")):
        for start in STARTS:
            path = folder / f"eval-{start}.json"
            if not path.is_file():
                continue
            r = json.loads(path.read_text())
            config = json.loads((folder / "final" / "train_config.json").read_text())
            rows.append(
                {
                    "policy": f"{folder.parent.name}/{folder.name}",
                    "dataset": config["dataset"]["ref"],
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
    runs = Path(sys.argv[1] if len(sys.argv) > 1 else "outputs/a2d")
    out = Path(sys.argv[2] if len(sys.argv) > 2 else "results/a2d")
    out.mkdir(parents=True, exist_ok=True)
    per_round = rounds(runs)
    write_csv(per_round, out / "rounds.csv")
    write_csv(finals(runs), out / "final.csv")
    if per_round:
        plot(per_round, out / "curves.png")


if __name__ == "__main__":
    main()
