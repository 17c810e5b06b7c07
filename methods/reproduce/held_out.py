"""``reproduce held-out``: ``pomdp a2d --layouts train`` with its defaults, then its deployed policy on
layouts the run never saw.

For each seed, one A2D run on the task's ``train`` layouts (its collections, evaluations and reward
updates never start from a ``test`` layout), into a store of its own (so no run's versions become another
workflow's "latest"), then ``OUT/final/`` evaluated on ``test_episodes`` episodes of ``test`` layouts with
the run's seed as the evaluation seed: what ``pomdp a2d --layouts train --seed S`` and ``pomdp eval
--layouts test --seed S`` give, run by run. ``OUT`` gets ``table.md``, ``summary.json`` and each run's
records (``runs/RUN/``: rounds, final pass, config, test evaluation); the run folders, policies and stores
go to ``runs_root``. Run again, the study takes up its runs where they stopped (``pomdp a2d --resume``) and
re-evaluates the finished ones.
"""

import functools
import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import ClassVar

from collect.envs import get_task
from eval.config import EvalConfig
from eval.run import run_evaluation
from methods.a2d.config import A2DConfig
from methods.a2d.final import FINAL
from methods.a2d.loop import run_a2d
from methods.a2d.resume import CONFIG_FILE, FINAL_FILE, ROUNDS_FILE, check_same_settings
from methods.sweep import run_all
from policies.train.config import ENCODERS
from pomdp_datasets.errors import BadInputError, bad_choice, check_whole
from pomdp_datasets.limits import check_episodes, check_seed
from pomdp_datasets.paths import check_output_folder
from pomdp_datasets.ray_session import check_ray
from pomdp_datasets.store import LocalStore

TASKS = ("memory-s13-random", "memory-s17-random")


@dataclass(frozen=True)
class HeldOutStudy:
    """One ``reproduce held-out`` experiment (module docstring)."""

    CHOICES: ClassVar[dict] = {"task": TASKS, "policy": ENCODERS}

    task: str
    """Random-length Memory task: its layouts vary, so a split leaves layouts no run sees."""
    seeds: int = 3
    """Runs, with root seeds first_seed .. first_seed + seeds - 1."""
    first_seed: int = 100
    """The first run's root seed (100: seeds no earlier result used)."""
    policy: str = "lstm"
    """The learner's encoder."""
    test_episodes: int = 500
    """Test-layout episodes each deployed policy is evaluated on."""
    out: str | None = None
    """Results folder (table.md, summary.json, runs/; default: outputs/reproduce/held-out-TASK-POLICY)."""
    runs_root: str | None = None
    """Where the A2D runs and their stores go (default: OUT/work)."""
    a2d_args: dict = field(default_factory=dict)
    """A2D settings that differ from pomdp a2d's defaults, e.g. rounds=1 (for a small check; the table
    is the defaults')."""
    ray: str | None = None
    """Run each seed's run as a Ray task (one CPU): on the cluster at this address, or, with the flag alone,
    on a Ray started here on every core. The same rows; on several machines the folders must be on a
    filesystem every node shares."""

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise bad_choice("task", self.task, TASKS)
        if self.policy not in ENCODERS:
            raise bad_choice("policy", self.policy, ENCODERS)
        check_whole("seeds", self.seeds, 1)
        check_seed("first_seed", self.first_seed)
        check_episodes("test_episodes", self.test_episodes)
        check_output_folder("out", self.out)
        check_output_folder("runs_root", self.runs_root)
        check_ray(self.ray)
        self.run_config(self.first_seed)  # the A2D settings fail here, before anything runs

    @property
    def out_folder(self) -> Path:
        return Path(self.out or f"outputs/reproduce/held-out-{self.task}-{self.policy}")

    @property
    def runs_folder(self) -> Path:
        return Path(self.runs_root) if self.runs_root else self.out_folder / "work"

    def run_name(self, seed: int) -> str:
        return f"{self.task}-{self.policy}-s{seed}"

    def run_config(self, seed: int) -> A2DConfig:
        """Seed ``seed``'s A2D run: ``pomdp a2d``'s defaults but for the task, layouts and learner."""
        fixed = {"env", "layouts", "policy", "seed", "out"}
        if fixed & set(self.a2d_args):
            raise BadInputError(f"a2d_args may not set {', '.join(sorted(fixed & set(self.a2d_args)))}")
        try:
            return A2DConfig(
                env=self.task,
                layouts="train",
                policy=self.policy,
                seed=seed,
                out=str(self.runs_folder / self.run_name(seed)),
                **self.a2d_args,
            )
        except TypeError as err:
            raise BadInputError(f"bad a2d_args {self.a2d_args!r}: {err}") from None


def run_held_out(
    study: HeldOutStudy, progress: bool = False, echo: Callable[[str], None] | None = None
) -> dict:
    """Run (or finish: a run whose ``final.json`` exists is only re-evaluated) every seed; returns the
    summary also written to ``OUT/summary.json``, with ``OUT/table.md``."""
    seeds = range(study.first_seed, study.first_seed + study.seeds)
    here = study.ray is None  # a Ray task's bars and round lines would be lost: its row is echoed here
    one = functools.partial(_run_one, study, progress=progress and here, echo=echo if here else None)
    rows = run_all(one, list(seeds), ray=study.ray, on_result=lambda seed, row: _echo(row, echo))
    summary = {"study": asdict(study), "runs": rows}
    out = study.out_folder
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "table.md").write_text(held_out_table(summary))
    return summary


def _echo(row: dict, echo: Callable[[str], None] | None) -> None:
    if echo is not None:
        echo(f"seed {row['seed']}: {row['test_success']:.1%} on {row['test_episodes']} test-layout episodes")


def _run_one(study: HeldOutStudy, seed: int, progress: bool, echo: Callable[[str], None] | None) -> dict:
    config = study.run_config(seed)
    run = Path(config.out)
    store = LocalStore(study.runs_folder / f"store-{study.run_name(seed)}")
    if (run / CONFIG_FILE).exists():  # a run already there is taken up only if it is this study's
        check_same_settings(config, json.loads((run / CONFIG_FILE).read_text()), run)
    if not (run / FINAL_FILE).exists():  # a stopped run continues after its last finished round
        command = ("pomdp", "reproduce", "held-out")
        run_a2d(config, store, progress=progress, echo=echo, command=command, resume=True)
    evaluation = EvalConfig(
        policy=str(run / FINAL),
        env=study.task,
        episodes=study.test_episodes,
        seed=seed,
        layouts="test",
    )
    result = run_evaluation(evaluation, store, progress=progress)
    keep = study.out_folder / "runs" / study.run_name(seed)
    keep.mkdir(parents=True, exist_ok=True)
    for name in (ROUNDS_FILE, FINAL_FILE, CONFIG_FILE):
        (keep / name).write_bytes((run / name).read_bytes())
    result.write_json(str(keep / "eval-test.json"))
    rounds = [json.loads(line) for line in (run / ROUNDS_FILE).read_text().splitlines()]
    final = json.loads((run / FINAL_FILE).read_text())
    row = {
        "seed": seed,
        "rounds": len(rounds),
        "env_steps": rounds[-1]["env_steps"]["total_so_far"],
        "dataset": final["dataset"],
        "train_layouts_success": final["eval"][config.start]["success_rate"],
        "test_success": result.success_rate,
        "test_ci95": list(result.success_ci95),
        "test_saw_cue": result.saw_cue_rate,
        "test_episodes": result.episodes,
        "test_layouts": result.layouts,
    }
    return row


def held_out_table(summary: dict) -> str:
    """The Markdown table of a summary: one row per run, then the runs at or above 95%."""
    study = summary["study"]
    layouts = get_task(study["task"]).env_id
    lines = [
        f"# {study['task']} ({layouts}), `pomdp a2d --layouts train` defaults, {study['policy']} learner",
        "",
        "| seed | rounds | env steps | OUT/final on train layouts | on test layouts (95% CI) | saw the cue |",
        "|---|---|---|---|---|---|",
    ]
    for row in summary["runs"]:
        low, high = row["test_ci95"]
        train = row["train_layouts_success"]
        lines.append(
            f"| {row['seed']} | {row['rounds']} | {row['env_steps']:,} | {train:.1%} | "
            f"**{row['test_success']:.1%}** ({low:.1%}-{high:.1%}) | {row['test_saw_cue']:.0%} |"
        )
    passed = sum(row["test_success"] >= 0.95 for row in summary["runs"])
    lines += ["", f"{passed} of {len(summary['runs'])} runs at or above 95% on {_episodes(summary)}.", ""]
    return "\n".join(lines)


def _episodes(summary: dict) -> str:
    counts: Sequence[int] = sorted({row["test_episodes"] for row in summary["runs"]})
    return f"{'/'.join(map(str, counts))} test-layout episodes"
