"""A PPO or GAIL run's folder: ``args.json``, the per-update log, the saved weights and ``result.json``.

Nothing is written when the run has no ``out`` folder.
"""

import json
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from eval.metrics import EvalResult
from policies.framestack import FramestackPolicy

if TYPE_CHECKING:
    from methods.ppo.ppo import Args


class RunLog:
    """A run folder's ``args.json`` and per-update ``log.jsonl`` (and ``log.csv`` of ``csv_fields``);
    nothing when ``out`` is None."""

    def __init__(self, out: Path | None, args: "Args", csv_fields: Sequence[str] = ()):
        self.out, self.csv_fields = out, tuple(csv_fields)
        self._jsonl = self._csv = None
        if out is None:
            return
        out.mkdir(parents=True, exist_ok=True)
        (out / "args.json").write_text(json.dumps(asdict(args), indent=2) + "\n")
        self._jsonl = (out / "log.jsonl").open("w")
        if self.csv_fields:
            self._csv = (out / "log.csv").open("w")
            self._csv.write(",".join(self.csv_fields) + "\n")

    def write(self, row: dict) -> None:
        if self._jsonl is not None:
            self._jsonl.write(json.dumps(row) + "\n")
            self._jsonl.flush()
        if self._csv is not None:
            fields = self.csv_fields
            self._csv.write(",".join("" if row[f] is None else f"{row[f]:.6g}" for f in fields) + "\n")
            self._csv.flush()

    def close(self) -> None:
        for f in (self._jsonl, self._csv):
            if f is not None:
                f.close()


def run_result(args: "Args", row: dict, start_time: float) -> dict:
    """The result so far: args, last logged row, wall time since ``start_time``; ``eval`` still None."""
    return {"args": asdict(args), "last": row, "wall_s": round(time.time() - start_time, 1), "eval": None}


def greedy_summary(ev: EvalResult) -> dict:
    """The result file's entry for a greedy ``eval.rollout.evaluate``."""
    keys = ("episodes", "success_rate", "mean_reward", "mean_length", "saw_cue_rate")
    return {k: getattr(ev, k) for k in keys} | {"success_ci95": list(ev.success_ci95)}


def save_run(actor: FramestackPolicy, log: RunLog, out: Path | None, files: dict[str, object]) -> None:
    """Put ``actor`` in eval mode; with ``out``: close the log, save ``policy/`` and ``torch.save`` each of
    ``files`` (name -> object)."""
    actor.eval()
    if out is None:
        return
    log.close()
    actor.save_pretrained(out / "policy")
    for name, obj in files.items():
        torch.save(obj, out / name)


def write_result(out: Path | None, result: dict) -> None:
    """``result.json`` in ``out``, where there is one."""
    if out is not None:
        (out / "result.json").write_text(json.dumps(result, indent=2) + "\n")
