"""Tables and curves of the held-out-layout runs: ``python results/memory-held-out/summarize.py``.

Reads what ``run_a2d.sh``, ``run_ppo.sh`` and ``run_transfer.sh`` keep in ``runs/``: each A2D run's
``rounds.jsonl``, ``wall.json`` and ``eval-test.json`` (``pomdp eval --layouts test --json`` of its last
learner), each PPO run's ``log-seed*.csv``, ``wall.json`` and ``eval-test-seed*.json``, and the transfer
evaluations; the same A2D records from every other folder of ``runs.py`` (other belief targets, epochs,
expert handovers, loop targets and action heads), and ``run_fixed_data.sh``'s evaluations from
``runs-fixed-data/``. Writes ``table.md`` and ``curves.png`` (success against env steps: the A2D loop's
own evaluations per round and its last learner's test-layout success, PPO's training success and its
test-layout success) beside this file.
"""

import csv
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from runs import A2D_RUNS  # noqa: E402  (this folder's module: run as a script, its folder is on the path)

HERE = Path(__file__).resolve().parent
RUNS = HERE / "runs"
FIXED_DATA = HERE / "runs-fixed-data"  # BC on one run's final dataset, per belief targets and seed
TASKS = ("memory-s13-random", "memory-s17-random")


def read_json(path: Path) -> dict:
    return json.loads(path.read_text())


def curve(rounds: list[dict]) -> list[tuple[int, float]]:
    """(env steps so far, the loop's success on its own train-layout episodes) after each round."""
    return [(r["env_steps"]["total_so_far"], r["eval"]["default"]["success_rate"]) for r in rounds]


def a2d_rows(runs: Path = RUNS) -> list[dict]:
    rows = []
    for folder in sorted(p for p in runs.iterdir() if (p / "rounds.jsonl").is_file()):
        rounds = [json.loads(line) for line in (folder / "rounds.jsonl").read_text().splitlines()]
        result = read_json(folder / "eval-test.json") if (folder / "eval-test.json").is_file() else None
        config = read_json(folder / "config.json")
        rows.append(
            {
                "run": folder.name,
                "task": config["env"],
                "policy": config["policy"],
                "belief_weight": config["belief_weight"] or 2.0,
                "entries": config["policy_overrides"].get("belief_entries", "varying"),
                "epochs": config["epochs"],
                "handover": config.get("unseen_handover", "learned"),  # runs before the field: learned
                "head": config["policy_overrides"].get("head_input", "features"),
                "seen_only": config["policy_overrides"].get("belief_seen_only", False),
                "unseen_class": config["policy_overrides"].get("belief_unseen_class", False),
                "learner": learner_label(config["policy_overrides"]),
                "target": config["target"],
                "seed": config["seed"],
                "rounds": len(rounds),
                "env_steps": rounds[-1]["env_steps"]["total_so_far"],
                "wall_s": read_json(folder / "wall.json")["wall_s"],
                "curve": curve(rounds),
                "result": result,
            }
        )
    return rows


def best_window(records: list[dict], episodes: int = 500) -> float:
    """PPO's best training success over consecutive updates that together finished at least ``episodes``
    episodes (one update alone can hold a single one)."""
    done = [(int(r["episodes"]), float(r["success_rate"] or 0)) for r in records]
    best = 0.0
    for first in range(len(done)):
        n = wins = 0.0
        for count, rate in done[first:]:
            n, wins = n + count, wins + count * rate
            if n >= episodes:
                best = max(best, wins / n)
                break
    return best


def ppo_rows() -> list[dict]:
    rows = []
    for folder in sorted(RUNS.glob("ppo-*")):
        for log in sorted(folder.glob("log-seed*.csv")):
            seed = log.stem.removeprefix("log-")
            with log.open() as f:
                records = list(csv.DictReader(f))
            curve = [(int(r["env_steps"]), float(r["success_rate"])) for r in records if r["success_rate"]]
            result_file = folder / f"eval-test-{seed}.json"
            rows.append(
                {
                    "run": f"{folder.name}-{seed}",
                    "task": folder.name.removeprefix("ppo-"),
                    "env_steps": curve[-1][0],
                    "wall_s": read_json(folder / "wall.json")["wall_s"],
                    "curve": curve,
                    "smoothed": smoothed(records),
                    "best_train_success": best_window(records),
                    "result": read_json(result_file) if result_file.is_file() else None,
                }
            )
    return rows


HEAD_LABELS = {
    "belief": ", action head reads the belief",
    "belief_relations": ", action head reads the belief and its same-type probabilities",
}


def learner_label(overrides: dict) -> str:
    """What a learner's policy overrides change beyond its belief targets: its head and how its belief
    is asked for (empty for the defaults)."""
    seen_only, unseen_class = overrides.get("belief_seen_only"), overrides.get("belief_unseen_class")
    return (
        HEAD_LABELS.get(overrides.get("head_input", "features"), "")
        + (", belief asked once seen" if seen_only else "")
        + (", else as not seen yet" if unseen_class else "")
    )


def success(result: dict | None) -> str:
    if result is None:
        return "not evaluated"
    low, high = result["success_ci95"]
    layouts = result.get("layouts") or {}
    held = layouts.get("in_training_data")
    seen = "" if held is None else f"; {layouts['evaluated']} layouts, {held} in training data"
    return f"{result['success_rate']:.1%} [{low:.1%}, {high:.1%}]{seen}"


def table(a2d: list[dict], ppo: list[dict]) -> str:
    """One row per run: the A2D runs (the ablation's after the main ones), PPO, the transfer."""
    lines = [
        "| task | method | seed | success on 500 test-layout episodes [95% CI] | on train layouts "
        "| env steps | wall s |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in a2d:
        lines.append(
            f"| {row['task']} | A2D + BC ({row['policy']}, belief weight {row['belief_weight']:g}, "
            f"{row['entries']}, {row['epochs']} epochs a round"
            f"{', expert unseen handover ' + row['handover'] if row['handover'] != 'learned' else ''}"
            f"{', every round' if row['target'] > 1 else ''}{row['learner']}), "
            f"{row['rounds']} rounds | {row['seed']} | {success(row['result'])} | "
            f"{row['curve'][-1][1]:.1%} (loop's 200) | {row['env_steps']:,} | {row['wall_s']:.0f} |"
        )
    for row in ppo:
        lines.append(
            f"| {row['task']} | PPO from scratch (frame-stack); best training success over 500 episodes "
            f"{row['best_train_success']:.1%} | {row['run'][-1]} | {success(row['result'])} | "
            f"{row['curve'][-1][1]:.1%} (last update, all layouts) | {row['env_steps']:,} "
            f"| {row['wall_s']:.0f} |"
        )
    for path in sorted(RUNS.glob("transfer-*/eval.json")):
        result = read_json(path)
        lines.append(
            f"| {result['task']} | transfer: {path.parent.name.removeprefix('transfer-')} | - | "
            f"{success(result)} | - | - | - |"
        )
    return "\n".join(lines) + "\n"


def fixed_data_table() -> str:
    """BC on a fixed dataset: success on the test layouts per task, belief targets and training seed."""
    lines = [
        "| task | dataset | learner | belief targets | epochs | training seed "
        "| success on 500 test-layout episodes [95% CI] | saw cue |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for path in sorted(FIXED_DATA.glob("*/eval-test.json")):
        result = read_json(path)
        run = read_json(path.parent / "train_config.json")
        train, data_hash = run["train"], run["dataset"]["data_hash"].removeprefix("sha256:")[:8]
        lines.append(
            f"| {result['task']} | {result['layouts']['training_data']} (data {data_hash}…) "
            f"| {train['policy']} | {train['policy_overrides']['belief_entries']}"
            f"{learner_label(train['policy_overrides'])}"
            f" | {train['epochs']} | {train['seed']} "
            f"| {success(result)} "
            f"| {result['saw_cue_rate']:.1%} |"
        )
    return "\n".join(lines) + "\n"


def smoothed(records: list[dict], episodes: int = 200) -> list[tuple[int, float]]:
    """PPO's training success over the last ``episodes`` finished episodes, after each update."""
    points, window = [], []
    for r in records:
        window.append((int(r["episodes"]), float(r["success_rate"] or 0)))
        while sum(n for n, _ in window[1:]) >= episodes:
            window.pop(0)
        n = sum(n for n, _ in window)
        if n >= episodes:
            points.append((int(r["env_steps"]), sum(c * s for c, s in window) / n))
    return points


def plot(a2d: list[dict], ppo: list[dict]) -> None:
    """One panel per task (columns) and belief targets and expert (rows), PPO in every panel."""
    entries = sorted(
        {(r["entries"], r["handover"], r["head"], r["seen_only"], r["unseen_class"]) for r in a2d},
        key=lambda e: (e[0], e[1] != "learned", e[2] != "features", e[3], e[4]),
    )
    fig, axes = plt.subplots(
        len(entries), len(TASKS), figsize=(11, 4 * len(entries)), sharey=True, squeeze=False
    )
    for row_axes, targets in zip(axes, entries, strict=True):
        for ax, task in zip(row_axes, TASKS, strict=True):
            for row in (
                r
                for r in a2d
                if (r["task"], (r["entries"], r["handover"], r["head"], r["seen_only"], r["unseen_class"]))
                == (task, targets)
                and r["belief_weight"] == 2
            ):
                steps, rates = zip(*row["curve"], strict=True)
                style = "--" if row["epochs"] != 20 else "-"
                every = " every round" if row["target"] > 1 else ""
                label = f"A2D {row['policy']} {row['epochs']} ep{every} s{row['seed']}"
                (line,) = ax.plot(steps, rates, style, marker="o", label=label)
                if row["result"] is not None:  # its last learner on the test layouts
                    ax.plot(
                        steps[-1], row["result"]["success_rate"], marker="*", ms=12, color=line.get_color()
                    )
            for row in (r for r in ppo if r["task"] == task):
                steps, rates = zip(*row["smoothed"], strict=True)
                (line,) = ax.plot(
                    steps, rates, alpha=0.7, label=f"PPO scratch {row['run'][-5:]} (200-episode mean)"
                )
                if row["result"] is not None:
                    ax.plot(
                        steps[-1], row["result"]["success_rate"], marker="*", ms=12, color=line.get_color()
                    )
            ax.axhline(0.95, color="grey", lw=0.8, ls="--")
            ax.set_xscale("log")
            head = {"belief": ", head reads belief", "belief_relations": ", head reads belief + same type"}
            head = (
                head.get(targets[2], "")
                + (", once seen" if targets[3] else "")
                + (" else unseen" if targets[4] else "")
            )
            ax.set_title(f"{task}: targets {targets[0]}, handover {targets[1]}{head}", fontsize=8)
            ax.set_xlabel("env steps")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        row_axes[0].set_ylabel("success: dots on train layouts, stars on test layouts")
    fig.tight_layout()
    fig.savefig(HERE / "curves.png", dpi=120)


def main() -> None:
    a2d = [row for runs in A2D_RUNS if (HERE / runs).is_dir() for row in a2d_rows(HERE / runs)]
    ppo = ppo_rows()
    text = table(a2d, ppo)
    if FIXED_DATA.is_dir():
        text += "\nBehaviour cloning on a fixed dataset (`run_fixed_data.sh`):\n\n" + fixed_data_table()
    (HERE / "table.md").write_text(text)
    plot(a2d, ppo)
    print((HERE / "table.md").read_text())


if __name__ == "__main__":
    main()
