"""The DAgger table (``table.md``) from the records in ``runs/`` (and ``../babyai/runs/1000/``).

.venv/bin/python results/dagger/table.py > results/dagger/table.md
"""

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
BABYAI = HERE.parent / "babyai" / "runs" / "1000"


def _rate(path: Path) -> str:
    if not path.is_file():
        return "—"
    return f"{json.loads(path.read_text())['success_rate']:.1%}"


def _rounds(level: Path) -> list[dict]:
    file = level / "rounds.jsonl"
    return [json.loads(line) for line in file.read_text().splitlines()] if file.is_file() else []


def main() -> None:
    levels = sorted(p for p in (HERE / "runs").iterdir() if p.is_dir())
    rounds = max((len(_rounds(level)) for level in levels), default=0)
    head = ["level", "dp 1k (babyai/)"]
    head += [f"DAgger round {k} ({k + 1}k episodes)" for k in range(rounds)]
    head += [f"dp {rounds}k alone", "bot 1k (babyai/)"]
    print("## Test success (500 test-layout episodes each; LSTM, the default recipe)\n")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for level in levels:
        row = [level.name, _rate(BABYAI / level.name / "eval-dp-belief.json")]
        row += [_rate(level / f"eval-round-{k}.json") for k in range(rounds)]
        row += [_rate(level / "eval-dp-only.json"), _rate(BABYAI / level.name / "eval-bot-belief.json")]
        print("| " + " | ".join(row) + " |")
    print("\n## The rounds' rollouts (train layouts; the round's mixture acting, dp labelling)\n")
    print(
        "| level | round | beta | rollout success | mean length | learner's action = label | frames in the "
        "version | train s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for level in levels:
        for r in _rounds(level):
            rolled = r["rollouts"]
            agreed = rolled["learner_agreed_with_label"]
            print(
                f"| {level.name} | {r['round']} | {r['beta']} | {rolled['success_rate']:.1%} | "
                f"{rolled['mean_length']:.1f} | {'—' if agreed is None else f'{agreed:.1%}'} | "
                f"{r['frames_total']:,} | {r['seconds']['train']:.0f} |"
            )


if __name__ == "__main__":
    main()
