"""DAgger rounds with the full-state expert as the labeller: roll out, label, aggregate, train, repeat.

Asymmetric DAgger (Ross et al., 2011; the base of Warrington et al.'s A2D): the expert sees the full
state, the learner only its view. Round ``k`` (``k = 0, 1, ...``):

1. *roll out* ``episodes`` episodes on fresh seeds of the run's layouts, the round's mixture acting: the
   expert's action with chance ``beta_k`` per step, else the previous round's learner's (round 0: the
   expert alone, its own demonstrations); the ``dp`` expert labels every frame
   (:mod:`methods.dagger.rollouts`);
2. *aggregate*: publish version ``r{k+1}`` of the dataset holding every round's episodes so far (its
   ``parent`` the previous version, ``extra["dagger"]`` the round, its beta and the learner that acted);
3. *train* the round's learner from scratch on that version (``policies.train.train``).

Where plain behaviour cloning of the expert only shows the states the expert visits, DAgger's data holds
the learner's own states, the wrong rooms and the dead ends included, each labelled with what the
expert would do there. A learner that cannot see what the expert sees is then taught, from its own
history, where the expert goes *given what it has already seen*: the expert's average over the states
that history allows, which is a search when the target is out of sight.

The last round's learner is the policy to deploy, copied whole to ``OUT/final/``. A stored episode's
actions are the expert's labels, not the actions taken, so a DAgger version cannot be replayed (the
replay-based tools refuse it in one line: ``extra["dagger"]``).
"""

import functools
import json
import os
import shutil
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from collect.envs.layouts import layout_seeds
from collect.experts.dp import DPExpert
from collect.provenance import git_commit_of_code, version_manifest
from collect.replay import LABELLED
from collect.reuse import same_request
from eval.agents import make_agent
from eval.rollout import evaluate
from methods.dagger.config import DaggerConfig
from methods.dagger.resume import FINAL, ROUNDS_FILE, RunState, open_run
from methods.dagger.rollouts import labelled_rollouts
from policies.loading import load_policy
from policies.train import train
from pomdp_datasets.episode import EpisodeBatch
from pomdp_datasets.errors import InterruptedByUser
from pomdp_datasets.layouts import version_layouts
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.progress import QuietBar
from pomdp_datasets.seeds import dagger_eval_seeds, dagger_round_seeds
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_writer import V3Writer


def describe_round(record: dict) -> str:
    """One line: the round, its version, who acted and how it went, the learner trained on it."""
    rolled, judged = record["rollouts"], record["eval"]
    learner = f"learner {record['policy']}"
    if judged is not None:
        learner += f": {judged['success_rate']:.1%} on {judged['episodes']} episodes of the run's layouts"
    return (
        f"round {record['round']}: {record['dataset']} ({record['episodes_total']} episodes); rollouts "
        f"with beta {record['beta']}: success {rolled['success_rate']:.1%}, mean length "
        f"{rolled['mean_length']:.1f}; {learner}"
    )


def run_dagger(
    config: DaggerConfig,
    store: LocalStore,
    progress: bool = False,
    echo: Callable[[str], None] | None = None,
    command: Sequence[str] = ("pomdp", "dagger"),
    resume: bool = False,
) -> list[dict]:
    """Run the rounds (module docstring); returns one record per round (also in ``OUT/rounds.jsonl``).

    Args:
        config: The run.
        store: Where the versions are published (and the learners' datasets are read from).
        progress: Show the rollouts' and trainers' progress bars.
        echo: Called with a one-line summary after each round.
        command: The command line recorded in the manifests and training runs (the round is appended).
        resume: Continue the run already in ``out`` after its last finished round (:mod:`.resume`).

    Raises:
        BadInputError: ``out`` already holds a run (without ``resume``), or one of other settings (with
            it); or the store cannot be written.
        InterruptedByUser: Ctrl-C or SIGTERM; the finished rounds stay, and the message says how to resume.
    """
    store.check_writable()
    run = open_run(config, store, resume)
    out = Path(config.out)
    try:
        for k in range(len(run.records), config.rounds):
            record = _run_round(config, store, k, run, progress, [*command, f"(round {k})"])
            run.records.append(record)
            with (out / ROUNDS_FILE).open("a") as f:
                f.write(json.dumps(record) + "\n")
            if echo is not None:
                echo(describe_round(record))
    except (KeyboardInterrupt, InterruptedByUser) as err:
        raise _stopped(config, len(run.records), err) from None
    if not (out / FINAL).exists():  # a resumed run that had finished has its copy already
        staged = out / f".{FINAL}.partial"
        shutil.rmtree(staged, ignore_errors=True)
        shutil.copytree(run.records[-1]["policy"], staged)
        os.replace(staged, out / FINAL)
    return run.records


def _stopped(config: DaggerConfig, finished: int, err: BaseException) -> InterruptedByUser:
    """What an interrupt leaves: the finished rounds, and the command that continues the run."""
    kept = f"rounds 0-{finished - 1} are kept in {config.out}" if finished else "no round had finished"
    stopped = InterruptedByUser(
        f"dagger stopped in round {finished} ({kept}); run the same command with --resume to continue "
        "from there"
    )
    # The exit code tells SIGTERM (143) from Ctrl-C (130) by what the interrupt came from.
    stopped.__context__ = err if isinstance(err, KeyboardInterrupt) else err.__context__
    return stopped


def _run_round(
    config: DaggerConfig, store: LocalStore, k: int, run: RunState, progress: bool, command: Sequence[str]
) -> dict:
    """Round ``k``: roll out with the last learner, publish every round's episodes, train; its record."""
    began = time.perf_counter()
    round_seeds = _round_seeds(config, k)
    policy = load_policy(run.learner["policy"]) if run.learner is not None else None
    with QuietBar(total=len(round_seeds), unit="ep", desc=f"dagger round {k}", disable=not progress) as bar:
        labelled = labelled_rollouts(
            config.env,
            config.start,
            round_seeds,
            policy,
            config.beta(k),
            config.sample,
            seed=config.seed * 1000 + k,
            cap=config.rollout_cap or None,
            on_finished=bar.update,
        )
    rolled = time.perf_counter()
    run.batches.append(labelled.episodes)
    run.seeds.extend(round_seeds)
    parent = run.records[-1]["dataset"] if run.records else None
    extra = _extra(config, k, run.learner)
    manifest = _publish(config, store, run.features, run.batches, run.seeds, parent, extra, command)
    published = time.perf_counter()
    learner = config.learner_config(manifest.ref, str(Path(config.out) / f"round-{k}"))
    result = train(learner, store, progress=progress, command=command)
    trained = time.perf_counter()
    record = {
        "round": k,
        "dataset": manifest.ref,
        "content_hash": manifest.content_hash,
        "beta": config.beta(k),
        "acted": run.learner,
        "rollouts": labelled.stats(),
        "episodes_total": manifest.episodes,
        "frames_total": manifest.frames,
        "policy": str(result.final),
        "train_loss": result.metrics.get("loss"),
        "eval": _evaluate(config, k, result.final, progress),
        "seconds": {
            "rollouts": round(rolled - began, 1),
            "publish": round(published - rolled, 1),
            "train": round(trained - published, 1),
            "eval": round(time.perf_counter() - trained, 1),
        },
    }
    run.learner = {
        "policy": str(result.final),
        "trained_on": manifest.ref,
        "content_hash": manifest.content_hash,
    }
    return record


def _round_seeds(
    config: DaggerConfig, k: int, stream=dagger_round_seeds, episodes: int | None = None
) -> list[int]:
    """The first ``episodes`` (the run's per round) seeds of round ``k``'s ``stream`` of the run's layouts."""
    episodes = config.episodes if episodes is None else episodes
    eligible = None if config.layouts == "all" else config.in_layouts
    seeds = functools.partial(stream, config.seed, k)
    return layout_seeds(config.env, config.start, seeds, episodes, eligible)


def _evaluate(config: DaggerConfig, k: int, policy: Path, progress: bool) -> dict | None:
    """Round ``k``'s learner alone, greedy, on ``eval_episodes`` seeds of the loop's own."""
    if config.eval_episodes == 0:
        return None
    seeds = _round_seeds(config, k, dagger_eval_seeds, config.eval_episodes)
    result = evaluate(make_agent(str(policy)), config.env, config.start, seeds=seeds, progress=progress)
    return {
        "episodes": result.episodes,
        "success_rate": result.success_rate,
        "success_ci95": list(result.success_ci95),
        "mean_length": result.mean_length,
    }


def _extra(config: DaggerConfig, k: int, learner: dict | None) -> dict:
    extra: dict = {
        LABELLED: {
            "round": k,
            "beta": config.beta(k),
            "sample": config.sample,
            "rollout_cap": config.rollout_cap,
            "acted": learner,
            "labels": "every frame's action is the dp expert's label; the actions taken are not stored",
        }
    }
    if config.layouts != "all":
        extra["layout_split"] = {
            "split": config.layouts,
            "test_share": config.test_share,
            "skipped_seeds": None,
        }
    return extra


def _publish(
    config: DaggerConfig,
    store: LocalStore,
    features: dict[str, dict],
    batches: list[EpisodeBatch],
    seeds: list[int],
    parent: str | None,
    extra: dict,
    command: Sequence[str],
) -> Manifest:
    """Every round's episodes so far as the dataset's next version."""
    with store.staging() as staged:
        with V3Writer(staged, features, robot_type="minigrid") as writer:
            for batch in batches:
                writer.add(batch)
            info = writer.finalize()
        info = {**info, "layouts": len(set(version_layouts(staged))), "data_hash": writer.data_hash}
        expert_params = {
            "labeller": DPExpert(config.env).params(),
            "betas": list(config.betas),
            "sample": config.sample,
            "rollout_cap": config.rollout_cap,
            "seed": config.seed,
        }
        git_commit = git_commit_of_code()

        def make_manifest(version: str) -> Manifest:
            return version_manifest(
                name=config.dataset_name,
                version=version,
                parent=parent,
                env=config.env,
                start=config.start,
                expert="dagger",
                expert_params=expert_params,
                seed=config.seed,
                episode_seeds=list(seeds),
                info=info,
                successes=writer.total_successes,
                git_commit=git_commit,
                command=command,
                extra=extra,
            )

        return store.publish(staged, make_manifest, reuse=same_request)
