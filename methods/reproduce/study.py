"""``reproduce encoders``: the study's encoder comparison, from one dataset version, on one budget.

Collect (or reuse, when a version with exactly these manifest parameters exists) the DP expert's dataset,
train all four encoders on it with the same epochs and seeds, evaluate on held-out seeds every few epochs,
and write ``curves*.png``, ``curves.csv``, ``table.md``, ``summary.json`` and each run's log into ``out``.

An epoch is the trainer's: every frame once (as the last frame of a window) for ``single`` and
``framestack``, every episode once (whole, padded, masked) for ``lstm`` and ``transformer``.
"""

import functools
import json
import multiprocessing as mp
import os
import shlex
import shutil
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import ClassVar

from tqdm import tqdm

from collect.collector import CollectRequest, collect, episode_seeds
from collect.experts import make_expert
from eval.curves import (
    Run,
    curves_for,
    final_value,
    first_reaching,
    group_runs,
    load_run,
    seed_stats,
    write_curves_csv,
)
from eval.plots import plot_curves
from eval.training import RolloutEvaluator
from methods.sweep import run_all
from policies.train.config import ENCODERS, TrainConfig
from policies.train.loop import train
from pomdp_datasets.cliutil import setup_process
from pomdp_datasets.errors import BadInputError, bad_choice, check_number
from pomdp_datasets.limits import check_seed, check_workers
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.paths import check_output_folder
from pomdp_datasets.processes import watch_parent
from pomdp_datasets.ray_session import check_ray
from pomdp_datasets.store import LocalStore

# task -> the start the study used and the default sizes (what fits this 2-core box; see the README).
TASKS = {
    "doorkey-8x8": {"start": "default", "episodes": 500, "epochs": 20, "eval_every": 2},
    "memory-s11": {"start": "left_room", "episodes": 500, "epochs": 50, "eval_every": 5},
}
THRESHOLDS = (0.95, 1.0)
SEQUENCE_ENCODERS = ("lstm", "transformer")
OUTPUT_ROOT = Path("outputs/reproduce")  # what a study writes unless told: never into the source tree
STUDY_SUFFIX = "-study"  # a study's datasets have names of their own
RUN_FILES = ("log.jsonl", "log.csv", "train_config.json")


@dataclass(frozen=True)
class EncoderStudy:
    """One ``reproduce encoders`` experiment.

    Attributes:
        task: ``doorkey-8x8`` or ``memory-s11``.
        seeds: Training seeds ``0 .. seeds-1`` for every encoder.
        episodes: DP episodes in the dataset (default: the task's).
        epochs: Epochs per run, the same for every encoder (default: the task's).
        eval_every: Evaluate every this many epochs and after the last (default: the task's).
        eval_episodes: Held-out episodes per evaluation.
        collect_seed: Root seed of the dataset's episodes.
        out: Results folder (default: ``outputs/reproduce/encoders-TASK``; never the committed
            ``results/`` unless named: a small run must not overwrite the study's files).
        runs_root: Where the run folders (checkpoints included) go (default:
            ``outputs/reproduce/runs/OUT-NAME``).
        encoders: The encoders to train, in order.
        policy_args: Policy config overrides for every encoder, e.g. feature_dim=16.
        workers: Env processes for the evaluations.
        lr: AdamW learning rate of every encoder (default: the policies' optimizer_lr, 0.001).
        episode_batch: Whole episodes per batch for ``lstm`` and ``transformer``: the study's 32.
        jobs: Training runs at once, each in its own process with one torch thread (1 = in this process).
        belief_weight: Weight of the belief loss of every run; 0 (the default here) = the study's plain
            behaviour cloning.
        ray: Run each training run as a Ray task (one CPU, one torch thread): on the cluster at this
            address, or, with the flag alone, on a Ray of ``jobs`` CPUs started here. The same runs; on
            several machines the store and the folders must be on a filesystem every node shares.
    """

    CHOICES: ClassVar[dict] = {"task": tuple(TASKS), "encoders": ENCODERS}

    task: str
    seeds: int = 3
    episodes: int | None = None
    epochs: int | None = None
    eval_every: int | None = None
    eval_episodes: int = 100
    collect_seed: int = 0
    out: str | None = None
    runs_root: str | None = None
    encoders: tuple[str, ...] = ENCODERS
    policy_args: dict = field(default_factory=dict)
    workers: int = 1
    lr: float | None = None
    episode_batch: int | None = 32
    jobs: int = 1
    belief_weight: float = 0.0
    ray: str | None = None

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise bad_choice("task", self.task, tuple(TASKS))
        for name in ("seeds", "episodes", "epochs", "eval_every", "eval_episodes", "episode_batch", "jobs"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or value < 1):
                raise BadInputError(f"bad {name} {value!r}; it must be a whole number >= 1")
        for encoder in self.encoders:
            if encoder not in ENCODERS:
                raise bad_choice("encoder", encoder, ENCODERS)
        if not 0 <= self.belief_weight < float("inf"):
            raise BadInputError(f"bad belief_weight {self.belief_weight!r}; it must be >= 0 (0 = plain BC)")
        check_workers("workers", self.workers)
        check_ray(self.ray)
        check_seed("collect_seed", self.collect_seed)
        if self.lr is not None:
            check_number("lr", self.lr, 0, open_low=True)
        check_output_folder("out", self.out)
        check_output_folder("runs_root", self.runs_root)

    def resolved(self) -> "EncoderStudy":
        """This study with every None filled from the task's defaults."""
        defaults = TASKS[self.task]
        filled = {
            k: defaults[k] if getattr(self, k) is None else getattr(self, k) for k in defaults if k != "start"
        }
        out = self.out or str(OUTPUT_ROOT / f"encoders-{self.task}")
        runs_root = self.runs_root or str(OUTPUT_ROOT / "runs" / Path(out).name)
        return EncoderStudy(**{**asdict(self), **filled, "out": out, "runs_root": runs_root})

    @property
    def start(self) -> str:
        return TASKS[self.task]["start"]


def dataset_request(study: EncoderStudy) -> CollectRequest:
    """The DP collection the study trains on, under the study's own name (``TASK-dp-START-study``): a
    plain ``collect`` of the task keeps its ``NAME`` (= latest) to itself."""
    return CollectRequest(
        env=study.task,
        start=study.start,
        expert="dp",
        episodes=study.episodes,
        seed=study.collect_seed,
        name=study_dataset_name(study.task, study.start),
    )


def study_dataset_name(task: str, start: str) -> str:
    """The name a study's DP data is stored under."""
    return f"{task}-dp-{start}{STUDY_SUFFIX}"


def find_dataset(request: CollectRequest, store: LocalStore) -> Manifest | None:
    """The newest version whose manifest has exactly the request's parameters, or None."""
    if request.base_name not in store.names():
        return None
    params = make_expert(request.expert, request.env, **request.expert_params).params()
    seeds = episode_seeds(request.seed, request.episodes)
    for version in reversed(store.versions(request.base_name)):
        m = store.manifest(f"{request.base_name}@{version}")
        same = (m.env, m.start, m.expert, m.expert_params, m.seed, m.episodes, m.episode_seeds, m.parent) == (
            request.env,
            request.start,
            request.expert,
            params,
            request.seed,
            request.episodes,
            seeds,
            None,
        )
        if same and not store.verify(m.ref):
            return m
    return None


def dataset_for(study: EncoderStudy, store: LocalStore, progress: bool) -> tuple[Manifest, bool]:
    """Reuse the matching version or collect it; returns ``(manifest, reused)``."""
    request = dataset_request(study)
    found = find_dataset(request, store)
    if found is not None:
        return found, True
    return collect(request, store, progress=progress, command=collect_command(request)), False


def reproduce_command(study: EncoderStudy) -> list[str]:
    """The ``pomdp reproduce encoders`` command line of a resolved study, every size spelled out."""
    words = ["pomdp", "reproduce", "encoders", "--task", study.task, "--seeds", str(study.seeds)]
    if tuple(study.encoders) != ENCODERS:
        words += ["--encoders", *study.encoders]
    flags = ("episodes", "epochs", "eval_every", "eval_episodes", "collect_seed", "lr", "episode_batch")
    for flag in flags:
        value = getattr(study, flag)
        if value is not None:
            words += [f"--{flag.replace('_', '-')}", str(value)]
    if study.belief_weight:
        words += ["--belief-weight", f"{study.belief_weight:g}"]
    for key, value in study.policy_args.items():
        words += ["--policy-arg", f"{key}={json.dumps(value)}"]
    return words + ["--out", study.out]


def collect_command(request: CollectRequest) -> list[str]:
    """The ``collect`` command line equivalent to ``request``."""
    flags = {"env": request.env, "expert": request.expert, "start": request.start}
    flags.update(episodes=request.episodes, seed=request.seed)
    if request.name is not None:
        flags.update(name=request.name)
    return ["collect", *_flags(flags)]


def _flags(values: dict) -> list[str]:
    """``{"eval_every": 5}`` -> ``["--eval-every", "5"]``."""
    return [word for key, value in values.items() for word in (f"--{key.replace('_', '-')}", str(value))]


def train_config(study: EncoderStudy, dataset: str, encoder: str, seed: int) -> TrainConfig:
    """The run of ``encoder`` with ``seed``; every encoder gets the same epochs and evaluations."""
    return TrainConfig(
        policy=encoder,
        dataset=dataset,
        epochs=study.epochs,
        seed=seed,
        out=str(Path(study.runs_root) / f"{encoder}-s{seed}"),
        eval_every=study.eval_every,
        eval_episodes=study.eval_episodes,
        save_every=0,
        workers=study.workers,
        policy_overrides=dict(study.policy_args),
        lr=study.lr,
        belief_weight=study.belief_weight,
        batch_size=study.episode_batch if encoder in SEQUENCE_ENCODERS else None,
    )


def train_command(config: TrainConfig) -> list[str]:
    """The ``pomdp train`` command line of ``config``."""
    flags = {"policy": config.policy, "dataset": config.dataset, "epochs": config.epochs}
    flags.update(seed=config.seed, out=config.out, eval_every=config.eval_every)
    words = ["pomdp", "train", *_flags({**flags, "eval_episodes": config.eval_episodes, "save_every": 0})]
    for flag, value in (("--lr", config.lr), ("--batch-size", config.batch_size)):
        if value is not None:
            words += [flag, str(value)]
    if config.belief_weight is not None:
        words += ["--belief-weight", f"{config.belief_weight:g}"]
    for key, value in config.policy_overrides.items():
        words += ["--policy-arg", f"{key}={json.dumps(value)}"]
    return words


def _finished(config: TrainConfig, content_hash: str) -> bool:
    """A run folder that already holds this exact run, finished (so a rerun resumes the study)."""
    path = Path(config.out) / "final" / "train_config.json"
    if not path.is_file():
        return False
    saved = json.loads(path.read_text())
    # None means "the default", which the saved config holds resolved.
    mine = {k: v for k, v in config.to_dict().items() if v is not None or k not in ("batch_size", "lr")}
    theirs = {k: saved["train"].get(k) for k in mine}
    return saved["dataset"]["content_hash"] == content_hash and theirs == mine


def train_with_eval(config: TrainConfig, store: LocalStore, progress: bool) -> None:
    """One study run: ``pomdp train`` as its recorded command gives it, held-out evaluations included."""
    train(config, store, progress=progress, command=train_command(config), evaluator=RolloutEvaluator())


def _train_in_child(config: TrainConfig, store_root: str) -> str:
    """A spawned worker's entry: set up its own process as a command would, then one run."""
    import torch

    setup_process()
    torch.set_num_threads(1)
    train_with_eval(config, LocalStore(store_root), progress=False)
    return config.out


def train_all(
    configs: Sequence[TrainConfig], store: LocalStore, jobs: int, progress: bool, ray: str | None = None
) -> None:
    """Run ``configs``: in this process one after another, ``jobs`` at a time in fresh processes, or one
    Ray task each on ``ray`` (:func:`methods.sweep.run_all`; a local Ray of ``jobs`` CPUs).

    The processes are spawned, not forked (torch's thread pools do not survive a fork), and each gets one
    torch thread, so ``jobs`` runs share the cores instead of contending for them.
    """
    if ray is not None:
        work = functools.partial(_train_in_child, store_root=str(store.root))
        run_all(work, configs, ray=ray, cpus=jobs, needs=[str(store.root)])
        return
    if jobs == 1 or len(configs) <= 1:
        for config in configs:
            train_with_eval(config, store, progress=progress)
        return
    work = functools.partial(_train_in_child, store_root=str(store.root))
    with ProcessPoolExecutor(
        min(jobs, len(configs)),
        mp_context=mp.get_context("spawn"),
        initializer=watch_parent,
        initargs=(os.getpid(),),
    ) as pool:
        runs = [pool.submit(work, config) for config in configs]
        for run in tqdm(
            as_completed(runs), total=len(runs), unit="run", desc="training runs", disable=not progress
        ):
            run.result()  # a failed run stops the study with its error


def run_study(
    study: EncoderStudy,
    store: LocalStore | None = None,
    progress: bool = False,
    command: Sequence[str] | None = None,
    extra_analysis=None,
) -> dict:
    """Run (or finish) the study and write its results; returns the summary.

    Args:
        study: The experiment.
        store: Where the dataset is found or collected; the default store when None.
        progress: Show collection and training progress bars.
        command: The command line to record.
        extra_analysis: ``f(manifest, store) -> dict`` merged into the summary (Memory's cue window).
    """
    study, store = study.resolved(), store or LocalStore()
    started = time.perf_counter()
    manifest, reused = dataset_for(study, store, progress)
    commands = [shlex.join(reproduce_command(study)), shlex.join(collect_command(dataset_request(study)))]
    # Seed-major, so an interrupted study already has every encoder for its first seeds.
    configs = [
        train_config(study, manifest.ref, encoder, seed)
        for seed in range(study.seeds)
        for encoder in study.encoders
    ]
    commands += [shlex.join(train_command(config)) for config in configs]
    pending = [config for config in configs if not _finished(config, manifest.content_hash)]
    for config in pending:
        if Path(config.out).exists():
            shutil.rmtree(config.out)  # an unfinished or different earlier try of this run
    train_all(pending, store, study.jobs, progress, study.ray)
    runs = [load_run(config.out) for config in configs]
    summary = summarize(study, manifest, reused, runs, commands, command)
    # This call's seconds (near 0 when every run was already done) and the runs' own, summed.
    summary["invocation_wall_time_s"] = time.perf_counter() - started
    summary["runs_wall_time_s_total"] = sum(run.records[-1]["wall_time"] for run in runs)
    if extra_analysis is not None:
        summary.update(extra_analysis(manifest, store))
    write_results(study, summary, runs)
    return summary


def summarize(
    study: EncoderStudy,
    manifest: Manifest,
    reused: bool,
    runs: list[Run],
    commands: list[str],
    command: Sequence[str] | None,
) -> dict:
    """The study's numbers: per encoder, time to each threshold and the final success over seeds."""
    encoders = {}
    for encoder, group in group_runs(runs).items():
        row = {"seeds": [r.seed for r in group], "runs": [str(r.path) for r in group]}
        for threshold in THRESHOLDS:
            hits = [first_reaching(r, threshold) for r in group]
            reached = [h for h in hits if h is not None]
            row[f"to_{threshold:g}"] = {
                "reached": len(reached),
                "per_seed_epoch": [h[0] if h else None for h in hits],
                "epochs": seed_stats([h[0] for h in reached]),
                "wall_time_s": seed_stats([h[1] for h in reached]),
                "train_time_s": seed_stats([h[2] for h in reached]),
            }
        row["final_success"] = seed_stats([v for r in group if (v := final_value(r)) is not None])
        row["final_loss"] = seed_stats([r.records[-1]["loss"] for r in group])
        row["best_success"] = seed_stats(
            [
                max(x["eval_success_rate"] for x in r.records if x.get("eval_success_rate") is not None)
                for r in group
            ]
        )
        row["wall_time_s"] = seed_stats([r.records[-1]["wall_time"] for r in group])
        row["train_time_s"] = seed_stats([r.records[-1]["train_time"] for r in group])
        encoders[encoder] = row
    return {
        "study": asdict(study),
        "dataset": {
            **manifest.identity(),
            "mean_length": manifest.mean_length,
            "expert_success_rate": manifest.success_rate,
            "reused": reused,
        },
        "epoch": "single/framestack: every frame once (as a window's last frame), 256 per batch; "
        "lstm/transformer: every episode once (whole, padded, masked), 32 per batch",
        "belief_weight": study.belief_weight,
        "spread": "mean ± population std over seeds; plots shade min–max",
        "encoders": encoders,
        "commands": commands,
        "command": list(command) if command is not None else None,
    }


def plus_minus(stats: dict, scale: float = 1.0, digits: int = 1) -> str:
    if not stats.get("n"):
        return "—"
    return f"{stats['mean'] * scale:.{digits}f} ± {stats['std'] * scale:.{digits}f}"


def seconds_cell(stats: dict) -> str:
    wall, trained = stats["wall_time_s"], stats["train_time_s"]
    return f"{wall['mean']:.0f} ({trained['mean']:.0f})" if wall.get("n") else "—"


def dataset_hashes(data: dict) -> str:
    """``content hash `...`, data hash `...``` of a run's dataset identity (no data hash: an older run)."""
    hashes = f"content hash `{data['content_hash']}`"
    return hashes + (f", data hash `{data['data_hash']}`" if data.get("data_hash") else "")


def render_table(summary: dict) -> str:
    """``table.md``: the per-encoder numbers, the dataset and the exact commands."""
    study, data = summary["study"], summary["dataset"]
    lines = [
        f"# Encoder comparison: {study['task']} ({data['start']} start)",
        "",
        f"Dataset `{data['ref']}` ({dataset_hashes(data)}): {data['episodes']} DP episodes, "
        f"{data['frames']} frames, mean length {data['mean_length']:.2f}. {study['seeds']} seeds x "
        f"{study['epochs']} epochs, {_objective(study.get('belief_weight', 0.0))}; held-out eval of "
        f"{study['eval_episodes']} episodes every "
        f"{study['eval_every']} epochs. Epoch: {summary['epoch']}. Spread: {summary['spread']}. "
        "Epochs / seconds to a threshold: mean over the seeds that reached it (k/n reached); seconds as "
        "`wall (train)`: wall clock with the evaluations, and the training steps alone.",
        "",
        "| encoder | final success | best success | epochs to 95% | s to 95% | epochs to 100% | s to 100% "
        "| final loss | run s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, row in summary["encoders"].items():
        cells = [
            name,
            plus_minus(row["final_success"], 100) + "%",
            plus_minus(row["best_success"], 100) + "%",
        ]
        for threshold in THRESHOLDS:
            hit = row[f"to_{threshold:g}"]
            n = len(row["seeds"])
            cells.append(f"{plus_minus(hit['epochs'])} ({hit['reached']}/{n})")
            cells.append(seconds_cell(hit))
        cells += [plus_minus(row["final_loss"], 1, 4), seconds_cell(row)]
        lines.append("| " + " | ".join(cells) + " |")
    if "cue_window" in summary:
        cue = summary["cue_window"]
        lines += ["", "## Why a 5-frame stack cannot solve Memory from the left room", "", cue["text"]]
    lines += [
        "",
        "## Commands",
        "",
        "The study (as run, then with every size spelled out), and what it ran:",
        "",
        "```",
    ]
    if summary.get("command"):
        lines.append(shlex.join(summary["command"]))
    lines += [*summary["commands"], "```", ""]
    return "\n".join(lines)


def _objective(belief_weight: float) -> str:
    if not belief_weight:
        return "plain behaviour cloning"
    return f"behaviour cloning + belief loss (weight {belief_weight:g})"


def write_results(study: EncoderStudy, summary: dict, runs: list[Run]) -> None:
    """Curves (PNGs + CSV), ``table.md``, ``summary.json`` and a copy of each run's log into ``out``."""
    out = Path(study.out)
    out.mkdir(parents=True, exist_ok=True)
    curves = curves_for(group_runs(runs))
    plot_curves(curves, out, title=f"{study.task} ({study.start})")
    write_curves_csv(curves, out / "curves.csv")
    for run in runs:
        target = out / "runs" / run.path.name
        target.mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:
            source = run.path / name
            if source.is_file():
                shutil.copyfile(source, target / name)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "table.md").write_text(render_table(summary))
