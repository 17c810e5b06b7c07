"""The per-epoch log of a run: ``log.jsonl`` (one JSON object per epoch) and the same rows in ``log.csv``."""

import csv
import json
from pathlib import Path

JSONL = "log.jsonl"
CSV = "log.csv"
# The CSV's columns, in order; a row leaves a column empty where it has no value (no eval that epoch, no
# belief loss). The belief head's accuracy per target is in the JSONL only (``belief_target_accuracy``).
COLUMNS = (
    "epoch",
    "step",
    "loss",
    "accuracy",
    "belief_loss",
    "belief_accuracy",
    "samples",
    "frames",
    "samples_per_s",
    "wall_time",
    "eval_success_rate",
    "eval_mean_reward",
    "eval_mean_length",
    "eval_episodes",
    "train_seeds_success_rate",
    "train_seeds_mean_reward",
    "train_seeds_mean_length",
    "train_seeds_episodes",
)


class TrainingLog:
    """Appends one record per epoch; on resume, drops the epochs after the checkpoint first.

    Args:
        out: The run's folder.
    """

    def __init__(self, out: Path):
        self.jsonl = Path(out) / JSONL
        self.csv = Path(out) / CSV
        self.records: list[dict] = []

    def start(self, after_epoch: int) -> None:
        """Keep the records of epochs ``<= after_epoch`` (none for a fresh run), rewrite both files."""
        kept = []
        if after_epoch > 0 and self.jsonl.is_file():
            for line in self.jsonl.read_text().splitlines():
                if line.strip() and json.loads(line)["epoch"] <= after_epoch:
                    kept.append(json.loads(line))
        self.records = kept
        self.jsonl.parent.mkdir(parents=True, exist_ok=True)
        self.jsonl.write_text("".join(json.dumps(r) + "\n" for r in kept))
        self._write_csv()

    def append(self, record: dict) -> None:
        """Add one epoch's record to both files."""
        self.records.append(record)
        with open(self.jsonl, "a") as handle:
            handle.write(json.dumps(record) + "\n")
        self._write_csv()

    def _write_csv(self) -> None:
        # Rewritten whole each epoch (a few hundred rows at most): always a valid file, resume included.
        with open(self.csv, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=COLUMNS, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(self.records)


def read_log(out: Path) -> list[dict]:
    """The records of ``OUT/log.jsonl``."""
    lines = (Path(out) / JSONL).read_text().splitlines()
    return [json.loads(line) for line in lines if line.strip()]
