"""The DAgger table (``table.md``) from the records in ``runs/`` (and ``../babyai/runs/1000/``).

.venv/bin/python results/dagger/table.py > results/dagger/table.md
"""

import json
import re
from pathlib import Path

HERE = Path(__file__).resolve().parent
BABYAI = HERE.parent / "babyai" / "runs" / "1000"


def _load(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _rate(path: Path) -> str:
    result = _load(path)
    return "—" if result is None else f"{result['success_rate']:.1%}"


def _length_ratio(path: Path, expert: Path) -> str:
    """Mean of the learner's length over the dp expert's, on the test episodes both solved (same seeds)."""
    learner, dp = _load(path), _load(expert)
    if learner is None or dp is None:
        return "—"
    solved = {r["seed"]: r["length"] for r in dp["records"] if r["success"]}
    ratios = [
        r["length"] / solved[r["seed"]] for r in learner["records"] if r["success"] and r["seed"] in solved
    ]
    return f"{sum(ratios) / len(ratios):.2f}" if ratios else "—"


def _reference(level: Path) -> Path:
    """The level's records in ``../babyai/`` (seed 0), for a row of any seed (``LEVEL-seedS``)."""
    return BABYAI / re.sub(r"-seed\d+$", "", level.name)


def _rounds(level: Path) -> list[dict]:
    file = level / "rounds.jsonl"
    return [json.loads(line) for line in file.read_text().splitlines()] if file.is_file() else []


def _success_table(levels: list[Path], rounds: int) -> None:
    head = ["level", "dp 1k (babyai/)"]
    head += [f"DAgger round {k} ({k + 1}k episodes)" for k in range(rounds)]
    head += [f"dp {rounds}k alone", "bot 1k (babyai/)", "bot 1k, plain BC (babyai/)"]
    print("## Test success (500 test-layout episodes each; LSTM, the default recipe)\n")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for level in levels:
        row = [level.name, _rate(_reference(level) / "eval-dp-belief.json")]
        row += [_rate(level / f"eval-round-{k}.json") for k in range(rounds)]
        row += [_rate(level / "eval-dp-only.json")]
        row += [_rate(_reference(level) / f"eval-bot-{loss}.json") for loss in ("belief", "bc")]
        print("| " + " | ".join(row) + " |")


def _length_table(levels: list[Path], rounds: int) -> None:
    print("\n## Length over dp's on the test episodes both solved\n")
    print(f"| level | DAgger round {rounds - 1} | dp {rounds}k alone | bot 1k (babyai/) |")
    print("|---|---|---|---|")
    for level in levels:
        dp = _reference(level) / "eval-dp.json"
        cells = [
            _length_ratio(level / f"eval-round-{rounds - 1}.json", dp),
            _length_ratio(level / "eval-dp-only.json", dp),
            _length_ratio(_reference(level) / "eval-bot-belief.json", dp),
        ]
        print(f"| {level.name} | " + " | ".join(cells) + " |")


def _rounds_table(levels: list[Path]) -> None:
    print(
        "\n## The rounds (train layouts: the round's mixture rolling out, dp labelling; then the learner)\n"
    )
    print(
        "| level | round | beta | rollout success (cut at 3x dp's length) | learner's action = label | "
        "frames in the version | the round's learner on 200 train-layout episodes | train s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for level in levels:
        for r in _rounds(level):
            rolled, judged = r["rollouts"], r.get("eval")
            agreed = rolled["learner_agreed_with_label"]
            learner = "—" if judged is None else f"{judged['success_rate']:.1%}"
            print(
                f"| {level.name} | {r['round']} | {r['beta']} | {rolled['success_rate']:.1%} | "
                f"{'—' if agreed is None else f'{agreed:.1%}'} | {r['frames_total']:,} | "
                f"{learner} | {r['seconds']['train']:.0f} |"
            )


def main() -> None:
    levels = sorted(p for p in (HERE / "runs").iterdir() if p.is_dir())
    rounds = max((len(_rounds(level)) for level in levels), default=0)
    _success_table(levels, rounds)
    _length_table(levels, rounds)
    _rounds_table(levels)


if __name__ == "__main__":
    main()
