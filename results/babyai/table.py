"""The tables of results/babyai/ from the records run.sh keeps in runs/EPISODES/LEVEL/ (the datasets'
manifests, the per-epoch training logs, the evaluations). Prints Markdown. Uses only the run folders' own
files and ``eval.curves.with_train_time``.

    python results/babyai/table.py [EPISODES ...]    # default: every runs/ folder

First every learner's test success at every size, then one table a size with the lengths, training
seconds and failures.
"""

import json
import statistics
import sys
from pathlib import Path

from eval.curves import TRAIN_TIME, with_train_time

RUNS = Path(__file__).parent / "runs"
LEARNERS = ("dp-belief", "dp-bc", "bot-belief", "bot-bc")


def load(folder: Path, name: str) -> dict:
    return json.loads((folder / name).read_text())


def train_seconds(folder: Path, learner: str) -> float:
    lines = (folder / f"log-{learner}.jsonl").read_text().splitlines()
    return with_train_time([json.loads(line) for line in lines])[-1][TRAIN_TIME]


def length_ratio(learner: dict, expert: dict) -> str:
    """Mean of learner length / the dp expert's length over the episodes both solved (same seeds)."""
    expert_lengths = {r["seed"]: r["length"] for r in expert["records"] if r["success"]}
    ratios = [r["length"] / expert_lengths[r["seed"]] for r in learner["records"] if r["success"]]
    return f"{statistics.fmean(ratios):.2f}" if ratios else "—"


def timeouts(result: dict) -> str:
    """Failed episodes: ran out of steps / ended otherwise (each episode's own limit)."""
    failed = [r for r in result["records"] if not r["success"]]
    out = sum(r["length"] >= r["max_steps"] for r in failed)
    return f"{out} / {len(failed) - out}"


def row(folder: Path) -> tuple[str, str]:
    dp = load(folder, "eval-dp.json")
    bot = load(folder, "eval-bot.json") if (folder / "eval-bot.json").exists() else None
    data = {e: load(folder, f"dataset-{e}.json") for e in ("dp", "bot")}
    cells = [
        folder.name,
        f"{dp['success_rate']:.1%} / " + (f"{bot['success_rate']:.1%}" if bot else "—"),
        " / ".join(f"{d['frames'] / d['episodes']:.1f}" for d in (data["dp"], data["bot"])),
    ]
    fails = [folder.name]
    for learner in LEARNERS:
        if not (folder / f"eval-{learner}.json").exists():
            cells += ["—", "—", "—"]
            fails.append("—")
            continue
        result = load(folder, f"eval-{learner}.json")
        cells += [
            f"{result['success_rate']:.1%}",
            length_ratio(result, dp),
            f"{train_seconds(folder, learner):.0f}",
        ]
        fails.append(timeouts(result))
    return "| " + " | ".join(cells) + " |", "| " + " | ".join(fails) + " |"


def level_folders(size: str) -> list[Path]:
    """The levels run at this size (both experts' datasets recorded)."""
    return sorted(p for p in (RUNS / size).iterdir() if (p / "dataset-bot.json").exists())


def success(folder: Path, learner: str) -> str:
    file = folder / f"eval-{learner}.json"
    return f"{load(folder, file.name)['success_rate']:.1%}" if file.exists() else "—"


def summary(sizes: list[str]) -> None:
    """One row a level: every learner's test success at every size (a dash: not run), , and how many
    test episodes and distinct test layouts they were."""
    levels = sorted({folder.name for size in sizes for folder in level_folders(size)})
    heads = ["level", "test episodes (layouts)"]
    heads += [f"{learner} {int(size) // 1000}k" for size in sizes for learner in LEARNERS]
    print("## Test success at a glance\n")
    print("| " + " | ".join(heads) + " |")
    print("|" + "---|" * len(heads))
    for level in levels:
        first = next(RUNS / size / level for size in sizes if (RUNS / size / level / "eval-dp.json").exists())
        test = load(first, "eval-dp.json")
        episodes = f"{test['episodes']} ({test['layouts']['evaluated']})"
        cells = [success(RUNS / size / level, learner) for size in sizes for learner in LEARNERS]
        print("| " + " | ".join([level, str(episodes), *cells]) + " |")
    print()


def main() -> None:
    sizes = sys.argv[1:] or sorted((p.name for p in RUNS.iterdir() if p.is_dir()), key=int)
    summary(sizes)
    for size in sizes:
        folders = level_folders(size)
        heads = ["level", "expert success dp / bot", "demo length dp / bot"]
        for learner in LEARNERS:
            heads += [f"{learner} success", f"{learner} length / dp", f"{learner} train s"]
        rows = [row(folder) for folder in folders]
        print(f"## {int(size):,} demonstrations a level\n")
        print("| " + " | ".join(heads) + " |")
        print("|" + "---|" * len(heads))
        print("\n".join(r for r, _ in rows))
        print("\nFailed test episodes: ran out of steps / ended otherwise (wrong object or door)\n")
        print("| level | " + " | ".join(LEARNERS) + " |")
        print("|" + "---|" * (len(LEARNERS) + 1))
        print("\n".join(f for _, f in rows) + "\n")


if __name__ == "__main__":
    main()
