"""A2D rounds: collect with the adapted expert, train the learner, evaluate it, learn the reward, repeat.

Round ``k`` (``k = 0, 1, ...``):

1. *collect* version ``r{k+1}`` of the dataset with the ``a2d`` expert on the learned reward ``R_k``
   (``R_0``: all zero, so every look ties: at temperature 0 round 0's expert is the DP expert, at the
   default temperature 1 it first looks at random, the exploration). Its manifest's ``parent`` is the previous
   version and ``extra["a2d"]`` names the round, the reward's sha256, and the policy that ``R_k`` was
   learned from (``adapted_to``: its folder, the version it was trained on, its success);
2. *train* the learner by behaviour cloning on that version alone (``policies.train.train``), with the
   belief loss unless ``belief_weight=0``;
3. *evaluate* it on every evaluation start (greedy), on seeds of the loop's own that ``pomdp eval`` never
   uses (:mod:`pomdp_datasets.seeds`);
4. *update* the reward: ``R_{k+1}`` = ``R_k`` moved toward the credits (``learnable_env``) of the learner's
   own episodes: its evaluation episodes (alone, greedy) and *handover* episodes, in which the round's
   expert looks (with its temperature) and the learner, having watched, acts from the handover on (A2D's
   mixture rollouts ``pi_beta`` with ``beta = 1`` during the look and ``0`` after), optionally with a
   per-step mixture ``beta`` after the handover and the learner's actions sampled from its softmax.

The loop stops after ``rounds`` rounds or once every evaluation start reaches ``target``. Every
environment step it takes (collection, evaluation, update rollouts) is counted in the round records.
Then (``final_pass``) the policy to deploy is trained by behaviour cloning on the last round's version
with the policy's own belief defaults, evaluated on the last round's evaluation seeds, and written to
``OUT/final/`` (a ``save_pretrained`` folder with its card; its training run in ``OUT/final-bc/``, its
record in ``OUT/final.json``).
"""

import functools
import json
import os
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from collect.collector import CollectRequest, collect, episode_seeds
from collect.envs import get_task, make_env
from collect.envs.layouts import draw_seeds, initial_state
from collect.experts.a2d import load_reward
from collect.experts.learnable_env import LearnedReward, Trajectory
from eval.metrics import EvalResult
from eval.rollout import rollout
from methods.a2d.config import A2DConfig
from methods.a2d.mixture import LearnerRollouts
from policies.loading import load_policy
from policies.train import TrainResult, train
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.layouts import layout_id
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.seeds import a2d_eval_seeds, a2d_mixture_seed, a2d_round_seed, a2d_update_seeds
from pomdp_datasets.store import LocalStore

ROUNDS_FILE = "rounds.jsonl"
FINAL_FILE = "final.json"
FINAL = "final"  # OUT/final/: the policy to deploy


def choose_seeds(
    task: str,
    start: str,
    seed: int,
    episodes: int,
    key_top_share: float | None,
    keep: Callable[[str], bool] | None = None,
) -> list[int]:
    """Reset seeds for a round: ``episode_seeds(seed, ...)`` in order, keeping ``round(share * episodes)``
    whose top choice object is the key and the rest whose is the ball (all of them when ``share`` is None),
    among those whose layout ``keep`` accepts (every one when None).
    """
    if key_top_share is None:
        return episode_seeds(seed, episodes)
    env = make_env(task, start)
    u = env.unwrapped
    wanted = {"Key": round(key_top_share * episodes)}
    wanted["Ball"] = episodes - wanted["Key"]
    chosen: list[int] = []
    for s in episode_seeds(seed, 8 * episodes + 64):
        env.reset(seed=s)
        if keep is not None and not keep(layout_id(initial_state(u))):
            continue
        top = type(u.grid.get(u.success_pos[0], u.height // 2 - 2)).__name__
        if wanted.get(top, 0) > 0:
            wanted[top] -= 1
            chosen.append(s)
            if len(chosen) == episodes:
                return chosen
    raise RuntimeError(f"could not draw {episodes} episodes with key_top_share={key_top_share}")


def reward_summary(reward: LearnedReward) -> dict:
    """Mean ``R`` of the visited states by the cue's age ``m`` (0: never seen)."""
    by_age: dict[int, list[float]] = {}
    for s, v in reward.values.items():
        by_age.setdefault(s % (reward.memory_cap + 1), []).append(v)
    return {
        "states": len(reward.values),
        "mean_by_age": {str(m): round(float(np.mean(v)), 4) for m, v in sorted(by_age.items())},
    }


def _rollouts(agent: LearnerRollouts, config: A2DConfig, start: str, seeds: list[int]):
    """Run ``agent`` on ``seeds`` from ``start`` in this process, recording its trajectories."""
    probe = make_env(config.env, start)
    max_steps = int(probe.unwrapped.max_steps)
    agent.prepare(config.env, probe.observation_space, probe.action_space, max_steps, True)
    return rollout(agent, config.env, start, seeds, observer=agent.observe), max_steps


def _loop_seeds(config: A2DConfig, start: str, stream: Callable[[int], list[int]]) -> list[int]:
    """The loop's rollout seeds of ``stream`` from ``start``: its first ``update_episodes`` or
    ``eval_episodes`` (the larger), only those of the run's layouts."""
    episodes = max(config.update_episodes, config.eval_episodes)
    if config.layouts == "all":
        return stream(episodes)
    return list(draw_seeds(config.env, start, stream, episodes, config.in_layouts).seeds)


def update_reward(
    policy,
    config: A2DConfig,
    reward: LearnedReward,
    expert_params: dict,
    k: int,
    own: Sequence[Trajectory] = (),
) -> tuple[LearnedReward, dict]:
    """``R_{k+1}``: ``R_k`` updated on the learner's handover episodes under round ``k``'s expert and on
    ``own`` (the learner's episodes alone), in one update.

    Returns:
        The new table (``R_k`` is left as it was) and the rollouts' statistics.
    """
    new = LearnedReward.from_dict({**reward.to_dict(), "alpha": config.alpha})
    if config.update_episodes == 0:
        new.update(own)
        return new, {"episodes": 0, "steps": 0}
    params = dict(expert_params)
    if config.update_temperature is not None:
        params["temperature"] = config.update_temperature
    agent = LearnerRollouts(
        policy,
        config.env,
        params,
        handover=True,
        beta=config.update_beta,
        sample=config.update_sample,
        seed=a2d_mixture_seed(config.seed, k),
    )
    seeds = _loop_seeds(config, config.start, functools.partial(a2d_update_seeds, config.seed, k))
    records, _ = _rollouts(agent, config, config.start, seeds[: config.update_episodes])
    new.update([*agent.trajectories(records, new.wrong_reward), *own])
    return new, {
        "episodes": len(records),
        "steps": sum(r.length for r in records),
        "temperature": params["temperature"],
        "success_rate": sum(r.success for r in records) / len(records),
        "saw_cue_rate": sum(bool(r.saw_cue) for r in records) / len(records),
    }


def evaluate_learner(
    policy, config: A2DConfig, reward: LearnedReward, expert_params: dict, k: int
) -> tuple[dict, list[Trajectory]]:
    """Round ``k``'s learner alone, greedy, on every eval start, on the loop's own evaluation seeds
    (:func:`pomdp_datasets.seeds.a2d_eval_seeds`: never ``pomdp eval``'s).

    Returns:
        Metrics per start, and the learner's trajectories from the collection start (if evaluated).
    """
    metrics, trajectories = {}, []
    for start in config.eval_starts:
        seeds = _loop_seeds(config, start, functools.partial(a2d_eval_seeds, config.seed, k))
        seeds = seeds[: config.eval_episodes]
        agent = LearnerRollouts(policy, config.env, expert_params, handover=False)
        records, max_steps = _rollouts(agent, config, start, seeds)
        result = EvalResult.from_records(
            records, agent=agent.name, task=config.env, start=start, seed=config.seed, max_steps=max_steps
        )
        metrics[start] = {
            "success_rate": result.success_rate,
            "success_ci95": list(result.success_ci95),
            "saw_cue_rate": result.saw_cue_rate,
            "wrong_rate": result.wrong_rate,
            "mean_length": result.mean_length,
            "episodes": result.episodes,
            "steps": sum(r.length for r in records),
        }
        if start == config.start:
            trajectories = agent.trajectories(records, reward.wrong_reward)
    return metrics, trajectories


def describe_round(record: dict) -> str:
    """One line: the round, its dataset, the learner's success per start, the env steps so far."""
    evals = ", ".join(
        f"{start} {m['success_rate']:.1%} (saw cue {m['saw_cue_rate']:.0%})"
        for start, m in record["eval"].items()
    )
    return (
        f"round {record['round']}: {record['dataset']} ({record['collected']['episodes']} episodes, "
        f"mean length {record['collected']['mean_length']:.2f}); learner {evals}; "
        f"env steps {record['env_steps']['total_so_far']}"
    )


def run_a2d(
    config: A2DConfig,
    store: LocalStore,
    progress: bool = False,
    echo: Callable[[str], None] | None = None,
    command: Sequence[str] = ("pomdp", "a2d"),
) -> list[dict]:
    """Run the rounds (module docstring); returns one record per round (also in ``out/rounds.jsonl``).

    Args:
        config: The run.
        store: Where the versions are published (and the learner's datasets are read from).
        progress: Show the collectors' and trainers' progress bars.
        echo: Called with a one-line summary after each round.
        command: The command line recorded in the manifests and training runs (the round is appended).

    Raises:
        BadInputError: A bad configuration, or an ``out`` folder that already holds a run.
    """
    out = _open_run(config)
    reward = _initial_reward(config)
    versions = store.versions(config.dataset_name) if config.dataset_name in store.names() else []
    parent = f"{config.dataset_name}@{versions[-1]}" if versions else None
    adapted_to = None
    records: list[dict] = []
    total_steps = 0
    for k in range(config.rounds):
        round_command = [*command, f"(round {k})"]
        record, reward, adapted_to = _run_round(
            config, store, k, reward, parent, adapted_to, total_steps, out, progress, round_command
        )
        total_steps = record["env_steps"]["total_so_far"]
        records.append(record)
        _log_round(out, k, record, reward, echo)
        parent = record["dataset"]
        if all(m["success_rate"] >= config.target for m in record["eval"].values()):
            break
    if config.final_pass:
        final = _final_pass(config, store, records[-1], out, progress, [*command, "(final)"])
        if echo is not None:
            echo(describe_final(final))
    return records


def describe_final(final: dict) -> str:
    """One line: the deployed policy, what it was trained on, its success per start."""
    evals = ", ".join(f"{start} {m['success_rate']:.1%}" for start, m in final["eval"].items())
    return f"final: {final['policy']} (behaviour cloning on {final['dataset']}): {evals}"


def _final_pass(
    config: A2DConfig, store: LocalStore, last: dict, out: Path, progress: bool, command: Sequence[str]
) -> dict:
    """Train the policy to deploy on the last round's version (:meth:`A2DConfig.final_config`), copy its
    ``final/`` to ``OUT/final/`` whole (written beside it, then renamed), evaluate it on the last round's
    evaluation seeds, and record it in ``OUT/final.json``."""
    began = time.perf_counter()
    k = last["round"]
    learner = config.final_config(last["dataset"], str(out / "final-bc"))
    result = train(learner, store, progress=progress, command=command)
    staged = out / f".{FINAL}.partial"
    shutil.rmtree(staged, ignore_errors=True)
    shutil.copytree(result.final, staged)
    os.replace(staged, out / FINAL)
    policy = load_policy(out / FINAL)
    reward_file = out / f"round-{k}" / "reward.json"
    reward = LearnedReward.from_dict(json.loads(reward_file.read_text()))
    params = _round_params(config, k, reward_file)
    metrics, _ = evaluate_learner(policy, config, reward, params, k)
    final = {
        "policy": str(out / FINAL),
        "dataset": last["dataset"],
        "training_run": str(out / "final-bc"),
        "epochs": learner.epochs,
        "train_loss": result.metrics.get("loss"),
        "eval": metrics,
        "seconds": round(time.perf_counter() - began, 1),
    }
    (out / FINAL_FILE).write_text(json.dumps(final, indent=2) + "\n")
    return final


def _open_run(config: A2DConfig) -> Path:
    """The run's ``out`` folder, made, with its ``config.json``.

    Raises:
        BadInputError: If it already holds a run.
    """
    out = Path(config.out)
    if (out / ROUNDS_FILE).exists():
        raise BadInputError(f"{out} already holds an a2d run ({ROUNDS_FILE}); pick another --out")
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(asdict(config), indent=2) + "\n")
    return out


def _initial_reward(config: A2DConfig) -> LearnedReward:
    """``R_0``: ``initial_reward`` (or all zero) with the run's gamma, alpha and wrong-terminal reward."""
    spec = get_task(config.env)
    reward = load_reward(config.initial_reward, spec.size, config.memory_cap)
    settings = {"gamma": config.gamma, "alpha": config.alpha, "wrong_reward": config.wrong_reward}
    return LearnedReward.from_dict({**reward.to_dict(), **settings})


def _run_round(
    config: A2DConfig,
    store: LocalStore,
    k: int,
    reward: LearnedReward,
    parent: str | None,
    adapted_to: dict | None,
    steps_before: int,
    out: Path,
    progress: bool,
    command: Sequence[str],
) -> tuple[dict, LearnedReward, dict]:
    """Round ``k``: collect on ``reward``, train, evaluate, update the reward.

    Returns:
        The round's record, ``R_{k+1}``, and what the next round's expert is adapted to.
    """
    began = time.perf_counter()
    folder = out / f"round-{k}"
    folder.mkdir(exist_ok=True)
    expert_params = _expert_params(config, k, reward, folder)
    request = _round_request(config, k, expert_params, reward, parent, adapted_to)
    manifest = collect(request, store, progress=progress, command=command)
    collected = time.perf_counter()
    result = _train_learner(config, store, manifest.ref, folder, progress, command)
    trained = time.perf_counter()
    policy = load_policy(result.final)
    metrics, own = evaluate_learner(policy, config, reward, expert_params, k)
    reward, update = update_reward(policy, config, reward, expert_params, k, own)
    seconds = {
        "collect": round(collected - began, 1),
        "train": round(trained - collected, 1),
        "eval_update": round(time.perf_counter() - trained, 1),
    }
    record = _round_record(config, k, manifest, result, metrics, update, reward, seconds, steps_before)
    adapted = {
        "policy": str(result.final),
        "trained_on": manifest.ref,
        "content_hash": manifest.content_hash,
        "success": {start: m["success_rate"] for start, m in metrics.items()},
    }
    return record, reward, adapted


def _expert_params(config: A2DConfig, k: int, reward: LearnedReward, folder: Path) -> dict:
    """Round ``k``'s a2d expert parameters, its reward written to ``folder/reward.json``."""
    reward_file = folder / "reward.json"
    reward_file.write_text(reward.to_json())
    return _round_params(config, k, reward_file)


def _round_params(config: A2DConfig, k: int, reward_file: Path) -> dict:
    """Round ``k``'s a2d expert parameters, on the reward in ``reward_file``."""
    return {
        "reward": str(reward_file.resolve()),
        "look_steps": config.look_steps,
        "chooser": config.chooser,
        "unseen_handover": config.unseen_handover,
        "temperature": config.temperature(k),
        "seed": config.seed,
    }


def _log_round(
    out: Path, k: int, record: dict, reward: LearnedReward, echo: Callable[[str], None] | None
) -> None:
    """Append the round's record to ``rounds.jsonl``, echo it, and write ``R_{k+1}`` for round ``k + 1``."""
    with (out / ROUNDS_FILE).open("a") as f:
        f.write(json.dumps(record) + "\n")
    if echo is not None:
        echo(describe_round(record))
    (out / f"round-{k + 1}").mkdir(exist_ok=True)
    (out / f"round-{k + 1}" / "reward.json").write_text(reward.to_json())


def _round_request(
    config: A2DConfig,
    k: int,
    expert_params: dict,
    reward: LearnedReward,
    parent: str | None,
    adapted_to: dict | None,
) -> CollectRequest:
    """Round ``k``'s collection: the a2d expert on ``reward``, its provenance in ``extra["a2d"]``."""
    seed = a2d_round_seed(config.seed, k)
    keep = None if config.layouts == "all" else config.in_layouts
    seeds = choose_seeds(config.env, config.start, seed, config.episodes, config.key_top_share, keep)
    drawn_by_collect = config.layouts != "all" and config.key_top_share is None
    return CollectRequest(
        env=config.env,
        start=config.start,
        expert="a2d",
        episodes=config.episodes,
        seed=seed,
        reset_seeds=None if drawn_by_collect else tuple(seeds),
        layouts=config.layouts,
        test_share=config.test_share,
        name=config.dataset_name,
        workers=config.workers,
        expert_params=expert_params,
        parent=parent,
        extra={
            "a2d": {
                "round": k,
                "adapted_to": adapted_to,
                "reward_sha256": reward.fingerprint(),
                "reward_summary": reward_summary(reward),
                "key_top_share": config.key_top_share,
            }
        },
    )


def _train_learner(
    config: A2DConfig, store: LocalStore, ref: str, folder: Path, progress: bool, command: Sequence[str]
) -> TrainResult:
    """Behaviour cloning of the round's learner on version ``ref`` (:meth:`A2DConfig.learner_config`)."""
    learner = config.learner_config(ref, str(folder / "policy"))
    return train(learner, store, progress=progress, command=command)


def _round_record(
    config: A2DConfig,
    k: int,
    manifest: Manifest,
    result: TrainResult,
    metrics: dict,
    update: dict,
    reward: LearnedReward,
    seconds: dict,
    steps_before: int,
) -> dict:
    """One line of ``rounds.jsonl``: what was collected, trained, evaluated and learned, steps and time."""
    eval_steps = sum(m["steps"] for m in metrics.values())
    steps = manifest.frames + eval_steps + update["steps"]
    return {
        "round": k,
        "dataset": manifest.ref,
        "parent": manifest.parent,
        "temperature": config.temperature(k),
        "collected": {
            "episodes": manifest.episodes,
            "frames": manifest.frames,
            "expert_success": manifest.success_rate,
            "mean_length": manifest.mean_length,
        },
        "policy": str(result.final),
        "train_loss": result.metrics.get("loss"),
        "eval": metrics,
        "update": update,
        "reward_after": reward_summary(reward),
        "env_steps": {
            "collect": manifest.frames,
            "eval": eval_steps,
            "update": update["steps"],
            "total_so_far": steps_before + steps,
        },
        "seconds": seconds,
    }
