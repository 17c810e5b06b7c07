"""``train``: behaviour cloning of one encoder on one dataset version, with logs, evals and checkpoints.

Reproducible: the weights' initialization is seeded by ``seed``, every epoch's order by ``(seed, epoch)``
(the samplers), and a checkpoint holds all the rest (weights, AdamW's moments and step counts, the global
RNGs), so a resumed run continues the same curve to the same weights as a run that was never stopped
(tested bit for bit on CPU).

Launched with several processes (``accelerate launch``), the same loop runs data-parallel: see
:mod:`.distributed`. Only the main process then writes logs, checkpoints and ``final/`` and evaluates.
"""

import contextlib
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path

import torch
from lerobot.policies.factory import get_policy_class
from torch.nn.utils import clip_grad_norm_
from tqdm import tqdm

from policies.common.configuration_belief import targets_fingerprint
from policies.common.configuration_mission import vocabulary_fingerprint
from policies.common.policy import PomdpPolicy
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.manifest import package_version
from pomdp_datasets.schema import ACTION
from pomdp_datasets.store import LocalStore

from . import distributed, run_folder
from .card import render_model_card
from .checkpoint import (
    FINAL,
    Progress,
    export_final,
    prune_checkpoints,
    save_checkpoint,
)
from .config import TrainConfig, default_out
from .data import (
    TrainingData,
    build_policy_config,
    describe_sampler,
    load_training_data,
    make_sampler,
    resolved_batch_size,
)
from .distributed import EpochStats, batch_targets
from .evaluation import PolicyEvaluator, evaluate_isolated, held_out_seeds
from .run_folder import RUN_FILE
from .training_log import TrainingLog


@dataclass(frozen=True)
class TrainResult:
    """What a run produced.

    Attributes:
        out: The run's folder.
        final: ``out/final``, the ``save_pretrained`` folder with its card.
        history: The log's records, one per epoch.
        metrics: The final metrics (the last record).
        policy: The trained policy, in train mode.
        main_process: False on the other ranks of a multi-process run, which write nothing (their
            ``history`` holds this session's epochs, without evaluations).
    """

    out: Path
    final: Path
    history: list[dict]
    metrics: dict
    policy: PomdpPolicy
    main_process: bool = True


def describe_run(
    config: TrainConfig, data: TrainingData, sampler_text: str, command: Sequence[str], processes: int = 1
) -> dict:
    """The run description written to ``train_config.json`` (the run's folder and ``final/``)."""
    manifest = data.manifest
    return {
        "train": config.to_dict(),
        "policy_type": config.policy_type,
        "processes": processes,
        "dataset": {**manifest.identity(), "source": data.source},
        "sampler": sampler_text,
        "loader": data.loader,
        "eval_seed_root": manifest.seed,
        "package_version": package_version(),
        "torch_version": torch.__version__,
        "lerobot_version": metadata.version("lerobot"),
        "command": list(command),
    }


def train_step(
    policy: PomdpPolicy,
    optimizer: torch.optim.Optimizer,
    batch: dict[str, torch.Tensor],
    params: list[torch.nn.Parameter],
    clip: float,
) -> dict[str, float]:
    """One behaviour-cloning step, as lerobot-train's ``update_policy`` does it (without AMP).

    Returns:
        The policy's ``{"ce_loss", "accuracy"}`` of the batch, before the update.
    """
    loss, info = policy.forward(batch)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if clip:
        clip_grad_norm_(params, clip)
    optimizer.step()
    return info


def _run_epoch(
    policy, optimizer, sampler, epoch: int, params, clip: float, bar: tqdm, accelerator=None
) -> tuple[EpochStats, float]:
    """Train one epoch (1-based); returns its sums (over every rank) and its seconds."""
    start = time.perf_counter()
    if accelerator is not None:
        stats = distributed.run_epoch(accelerator, policy, optimizer, sampler, epoch, params, clip, bar)
        return stats, time.perf_counter() - start
    stats = EpochStats()
    for batch in sampler.batches(epoch - 1):
        info = train_step(policy, optimizer, batch, params, clip)
        n = batch_targets(batch)
        stats.add(info, n)
        stats.targets += n
        stats.samples += batch[ACTION].shape[0]
        bar.update(1)
        rate = stats.samples / (time.perf_counter() - start)
        bar.set_postfix(loss=f"{info['ce_loss']:.4f}", samples_s=f"{rate:.0f}", refresh=False)
    return stats, time.perf_counter() - start


def train(
    config: TrainConfig,
    store: LocalStore | None = None,
    *,
    resume: bool = False,
    progress: bool = True,
    command: Sequence[str] | None = None,
    evaluator: PolicyEvaluator | None = None,
) -> TrainResult:
    """Train ``config.policy`` on ``config.dataset``; write logs, checkpoints and ``final/``.

    Args:
        config: The run.
        store: The local store to resolve the dataset in; the default store when None.
        resume: Continue from the latest checkpoint in the run's folder (same settings, more epochs
            allowed).
        progress: Show a tqdm bar with the loss and samples/s.
        command: The command line to record; ``sys.argv`` when None.
        evaluator: What evaluates the policy every ``config.eval_every`` epochs (``pomdp train`` passes
            ``eval.RolloutEvaluator()``); required when ``eval_every > 0``.

    Returns:
        The :class:`TrainResult`.

    Raises:
        BadInputError: A dataset the policy cannot read, bad settings, a folder that already holds a
            run (without ``resume``), or a resume that does not match its checkpoint.
        PomdpError: An unreadable checkpoint or a dataset that fails its integrity check.
    """
    if config.eval_every and evaluator is None:
        raise BadInputError(
            f"eval_every={config.eval_every} needs an evaluator: pass evaluator=eval.RolloutEvaluator() "
            "(what `pomdp train` does) or set eval_every=0"
        )
    setup = _set_up(config, store, sys.argv if command is None else command, evaluator)
    with contextlib.ExitStack() as stack:
        if setup.main:  # the other ranks write nothing
            stack.enter_context(run_folder.hold(setup.out))
            stack.enter_context(run_folder.stop_hint(setup.out, fresh=not resume))
        return _run(setup, resume, evaluator, progress)


def _run(setup: "_Setup", resume: bool, evaluator: PolicyEvaluator | None, progress: bool) -> TrainResult:
    """Open the run folder, train the epochs left, write ``final/``."""
    # Every rank checks the folder and restores the checkpoint (same weights, moments and step) before
    # the main process writes anything, so none sees a half-started run.
    done = run_folder.open_run(
        setup.out, resume, setup.config.epochs, setup.run, setup.policy, setup.optimizer
    )
    model, stepper = setup.policy, setup.optimizer  # what trains; the checkpoints save the unwrapped pair
    accelerator = setup.accelerator
    if accelerator is not None:
        accelerator.wait_for_everyone()
        model, stepper = accelerator.prepare(setup.policy, setup.optimizer)
    log = None
    if setup.main:
        (setup.out / RUN_FILE).write_text(json.dumps(setup.run, indent=2) + "\n")
        log = TrainingLog(setup.out)
        log.start(done.epoch)
    history = _train_epochs(setup, done, model, stepper, log, evaluator, progress)
    metrics = dict(history[-1]) if history else {}
    if setup.main:
        _export(setup, metrics)
    if accelerator is not None:
        # DDP's wrapper goes while every rank is still there: freed after the process group is gone (at
        # this function's return), it could hang a rank whose peer had already exited.
        model, stepper = accelerator.free_memory(model, stepper)
        accelerator.wait_for_everyone()  # every rank returns once final/ is written
        accelerator.end_training()
    return TrainResult(setup.out, setup.out / FINAL, list(history), metrics, setup.policy, setup.main)


@dataclass
class _Setup:
    """A run before its first epoch: the resolved config, its data, policy, optimizer and sampler."""

    config: TrainConfig
    data: TrainingData
    out: Path
    policy: PomdpPolicy
    optimizer: torch.optim.Optimizer
    grad_clip_norm: float
    sampler: object
    run: dict
    accelerator: object | None
    main: bool


def _set_up(
    config: TrainConfig, store: LocalStore | None, command: Sequence[str], evaluator: PolicyEvaluator | None
) -> _Setup:
    """Load the data, resolve the config's defaults against it, build the policy and its optimizer."""
    accelerator = distributed.make_accelerator(config.device)
    if accelerator is not None:  # each rank on its own device: cpu, or cuda:LOCAL_RANK
        config = replace(config, device=distributed.process_device(accelerator))
    processes = 1 if accelerator is None else accelerator.num_processes
    data = load_training_data(config.dataset, store, config.device, config.loader)
    manifest = data.manifest
    default = default_out(manifest.name, manifest.version, config.policy, config.seed)
    out = Path(config.out) if config.out else default
    policy_config = build_policy_config(config, data)
    batch_size = resolved_batch_size(config, policy_config)
    config = replace(
        config,
        out=str(out),
        batch_size=batch_size,
        lr=policy_config.optimizer_lr,
        belief_weight=policy_config.belief.weight,
    )
    torch.manual_seed(config.seed)
    try:
        policy = get_policy_class(config.policy_type)(policy_config)
    except ValueError as err:
        raise BadInputError(f"{config.policy_type} cannot train on {manifest.ref}: {err}") from err
    policy.to(config.device).train()
    if config.eval_every:
        evaluator.check(policy, manifest)
    preset = policy_config.get_optimizer_preset()
    optimizer = preset.build(policy.get_optim_params())
    sampler = make_sampler(policy_config, data, batch_size, config.seed)
    run = describe_run(config, data, describe_sampler(sampler), command, processes)
    run["belief_targets_sha256"] = targets_fingerprint(policy_config.belief.targets)
    run["mission_vocabulary_sha256"] = vocabulary_fingerprint(policy_config.mission.vocabulary)
    main = accelerator is None or accelerator.is_main_process
    return _Setup(
        config, data, out, policy, optimizer, preset.grad_clip_norm, sampler, run, accelerator, main
    )


def _train_epochs(
    setup: _Setup,
    done: Progress,
    model,
    stepper,
    log: TrainingLog | None,
    evaluator: PolicyEvaluator | None,
    progress: bool,
) -> list[dict]:
    """The epochs after ``done``: train, log, evaluate and checkpoint; returns the log's records."""
    config, manifest, sampler = setup.config, setup.data.manifest, setup.sampler
    history: list[dict] = log.records if log is not None else []
    evaluating = config.eval_every > 0
    eval_seeds = held_out_seeds(manifest, config.eval_episodes) if evaluating else []
    on_train = evaluating and config.eval_train_seeds
    train_seeds = manifest.episode_seeds[: config.eval_episodes] if on_train else []
    params = [p for p in setup.policy.parameters() if p.requires_grad]
    started = time.perf_counter() - done.wall_time
    total = config.epochs * len(sampler)
    desc = f"{config.policy} {manifest.ref}"
    show = progress and setup.main
    with tqdm(total=total, initial=done.step, unit="step", desc=desc, disable=not show) as bar:
        for epoch in range(done.epoch + 1, config.epochs + 1):
            stats, seconds = _run_epoch(
                model, stepper, sampler, epoch, params, setup.grad_clip_norm, bar, setup.accelerator
            )
            done = replace(
                done,
                epoch=epoch,
                step=done.step + len(sampler),
                samples=done.samples + stats.samples,
                frames=done.frames + stats.targets,
            )
            record = {
                "epoch": epoch,
                "step": done.step,
                **stats.record(),
                "samples": done.samples,
                "frames": done.frames,
                "samples_per_s": stats.samples / seconds,
            }
            last = epoch == config.epochs
            if setup.main and evaluating and (epoch % config.eval_every == 0 or last):
                record.update(
                    _evaluations(evaluator, setup.policy, setup.data, eval_seeds, train_seeds, config.workers)
                )
            done = replace(done, wall_time=time.perf_counter() - started)
            record["wall_time"] = done.wall_time
            if log is None:
                history.append(record)
                continue
            log.append(record)
            if last or (config.save_every and epoch % config.save_every == 0):
                save_checkpoint(setup.out, setup.policy, setup.optimizer, done, setup.run)
                prune_checkpoints(setup.out, config.keep_last)
            bar.set_postfix(loss=f"{record['loss']:.4f}", acc=f"{record['accuracy']:.3f}", refresh=True)
    return history


def _export(setup: _Setup, metrics: dict) -> None:
    """``final/``: the ``save_pretrained`` folder, its model card and the run description."""

    def card(policy_config_json: dict) -> str:
        return render_model_card(
            data=setup.data,
            policy_class=type(setup.policy).__name__,
            policy_config=policy_config_json,
            run=setup.run,
            metrics=metrics,
            load_path=str(setup.out / FINAL),
            eval_seed_root=setup.data.manifest.seed,
        )

    export_final(setup.out, setup.policy, {**setup.run, "final_metrics": metrics}, card)


def _evaluations(
    evaluator: PolicyEvaluator,
    policy: PomdpPolicy,
    data: TrainingData,
    eval_seeds: list[int],
    train_seeds: list[int],
    workers: int,
) -> dict:
    """Eval metrics for the log: ``eval_*`` on held-out seeds, ``train_seeds_*`` on the dataset's own."""
    record = {}
    for prefix, seeds in (("eval", eval_seeds), ("train_seeds", train_seeds)):
        if seeds:
            metrics = evaluate_isolated(evaluator, policy, data.manifest, seeds, workers)
            record.update({f"{prefix}_{key}": value for key, value in metrics.items()})
    return record
