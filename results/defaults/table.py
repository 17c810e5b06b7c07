"""The table of results/defaults/ from the records run.sh keeps in runs/ (per-epoch logs, A2D rounds and
evaluations). Prints Markdown. Uses only the run folders' own files and ``eval.curves.with_train_time``."""

import json
import statistics
import sys
from pathlib import Path

from eval.curves import TRAIN_TIME, with_train_time

RUNS = Path(__file__).parent / "runs"
SEEDS = (0, 1, 2)


def log(run: str) -> list[dict]:
    return with_train_time([json.loads(line) for line in (RUNS / run / "log.jsonl").open()])


def first_at(records: list[dict], level: float) -> dict | None:
    return next((r for r in records if r.get("eval_success_rate", 0) >= level), None)


def bc_row(task: str, policy: str) -> str:
    logs = [log(f"{task}-{policy}-s{seed}") for seed in SEEDS]
    finals = [records[-1]["eval_success_rate"] for records in logs]
    reached = [first_at(records, 0.95) for records in logs]
    epochs = [r["epoch"] if r else None for r in reached]
    seconds = [r[TRAIN_TIME] if r else None for r in reached]
    median_epoch = statistics.median(e if e is not None else float("inf") for e in epochs)
    shown = ", ".join("never" if e is None else str(e) for e in epochs)
    secs = ", ".join("—" if s is None else f"{s:.1f}" for s in seconds)
    return (
        f"| {task} | {policy} | {', '.join(f'{f:.1%}' for f in finals)} | {shown} (median "
        f"{'never' if median_epoch == float('inf') else int(median_epoch)}) | {secs} | "
        f"{logs[0][-1]['epoch']} |"
    )


def a2d_row(seed: int) -> str:
    run = RUNS / f"s11-a2d-s{seed}"
    rounds = [json.loads(line) for line in (run / "rounds.jsonl").open()]
    loop = ", ".join("/".join(f"{m['success_rate']:.0%}" for m in r["eval"].values()) for r in rounds)
    final = {s: json.loads((run / f"eval-{s}.json").read_text()) for s in ("default", "aisle")}
    steps = rounds[-1]["env_steps"]["total_so_far"]
    seconds = sum(sum(r["seconds"].values()) for r in rounds)
    return (
        f"| {seed} | {len(rounds)} | {loop} | {final['default']['success_rate']:.1%} | "
        f"{final['aisle']['success_rate']:.1%} | {steps:,} | {seconds:.0f} |"
    )


def main() -> int:
    lines = [
        "| task | encoder | final success, seeds 0 / 1 / 2 | epochs to 95% | training s to 95% | epochs |",
        "|---|---|---|---|---|---|",
    ]
    lines += [bc_row("s11-left_room", p) for p in ("lstm", "transformer", "single", "framestack")]
    lines += [bc_row("doorkey-8x8", p) for p in ("lstm", "transformer", "single", "framestack")]
    lines += [
        "",
        "| A2D seed | rounds | loop learner per round (default/aisle) | OUT/final default | OUT/final aisle "
        "| env steps | s (rounds) |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [a2d_row(seed) for seed in SEEDS]
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
