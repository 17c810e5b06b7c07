"""The table of results/minigrid-suite/ from the records run.sh keeps in runs/ (per task: the dataset's
manifest, the per-epoch training logs, the evaluations). Prints Markdown. Uses only the run folders' own
files and ``eval.curves.with_train_time``."""

import json
import statistics
from pathlib import Path

from eval.curves import TRAIN_TIME, with_train_time

RUNS = Path(__file__).parent / "runs"
LEARNERS = ("lstm", "lstm-bc", "single", "lstm-blind")


def load(task: str, name: str) -> dict:
    return json.loads((RUNS / task / name).read_text())


def train_seconds(task: str, learner: str) -> float:
    lines = (RUNS / task / f"log-{learner}.jsonl").read_text().splitlines()
    return with_train_time([json.loads(line) for line in lines])[-1][TRAIN_TIME]


def length_ratio(learner: dict, expert: dict) -> str:
    """Mean of learner length / expert length over the episodes both solved (same seeds)."""
    expert_lengths = {r["seed"]: r["length"] for r in expert["records"] if r["success"]}
    ratios = [
        r["length"] / expert_lengths[r["seed"]]
        for r in learner["records"]
        if r["success"] and r["seed"] in expert_lengths
    ]
    return f"{statistics.fmean(ratios):.2f}" if ratios else "—"


def row(task: str) -> str:
    manifest, expert = load(task, "dataset.json"), load(task, "eval-dp.json")
    cells = [
        task,
        f"{manifest['layouts']:,}",
        f"{expert['success_rate']:.1%}",
        f"{expert['mean_length']:.1f}",
    ]
    for learner in LEARNERS:
        if not (RUNS / task / f"eval-{learner}.json").exists():
            cells += ["—", "—", "—"]
            continue
        result = load(task, f"eval-{learner}.json")
        cells += [
            f"{result['success_rate']:.1%}",
            length_ratio(result, expert),
            f"{train_seconds(task, learner):.0f}",
        ]
    return "| " + " | ".join(cells) + " |"


def failures(task: str) -> str:
    """Per learner: of its failed test episodes, how many ran out of steps and how many ended otherwise
    (a wrong object picked, a wrong door, lava)."""
    cells = [task]
    for learner in LEARNERS:
        if not (RUNS / task / f"eval-{learner}.json").exists():
            cells.append("—")
            continue
        result = load(task, f"eval-{learner}.json")
        failed = [r for r in result["records"] if not r["success"]]
        timeouts = sum(r["length"] >= result["max_steps"] for r in failed)
        cells.append(f"{timeouts} / {len(failed) - timeouts}")
    return "| " + " | ".join(cells) + " |"


def main() -> None:
    heads = ["task", "layouts in data", "dp success", "dp length"]
    for learner in LEARNERS:
        heads += [f"{learner} success", f"{learner} length / dp", f"{learner} train s"]
    print("| " + " | ".join(heads) + " |")
    print("|" + "---|" * len(heads))
    tasks = sorted(p.name for p in RUNS.iterdir() if (p / "eval-dp.json").exists())
    for task in tasks:
        print(row(task))
    print("\nFailed test episodes of 500: ran out of steps / ended otherwise (wrong object, door, lava)\n")
    print("| task | " + " | ".join(LEARNERS) + " |")
    print("|" + "---|" * (len(LEARNERS) + 1))
    for task in tasks:
        print(failures(task))


if __name__ == "__main__":
    main()
