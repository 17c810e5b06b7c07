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

import contextlib
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from collect.collector import CollectRequest, collect, episode_seeds
from collect.envs import get_task, make_env
from collect.envs.layouts import initial_state
from collect.experts.a2d import load_reward
from collect.experts.learnable_env import LearnedReward
from methods.a2d.config import A2DConfig
from methods.a2d.final import describe_final, final_pass
from methods.a2d.learner_rollouts import evaluate_learner, update_reward
from methods.a2d.resume import FINAL_FILE, ROUNDS_FILE, RunState, open_run, published_round
from policies.loading import load_policy
from policies.train import TrainResult, train
from pomdp_datasets.errors import InterruptedByUser
from pomdp_datasets.layouts import layout_id
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.ray_session import ray_session
from pomdp_datasets.seeds import a2d_round_seed
from pomdp_datasets.store import LocalStore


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
    resume: bool = False,
) -> list[dict]:
    """Run the rounds (module docstring); returns one record per round (also in ``out/rounds.jsonl``).

    Args:
        config: The run.
        store: Where the versions are published (and the learner's datasets are read from).
        progress: Show the collectors' and trainers' progress bars.
        echo: Called with a one-line summary after each round.
        command: The command line recorded in the manifests and training runs (the round is appended).
        resume: Continue the run already in ``out`` after its last finished round (:mod:`.resume`).

    Raises:
        BadInputError: A bad configuration, an ``out`` folder that already holds a run (without
            ``resume``), or one of other settings (with it).
        InterruptedByUser: Ctrl-C or SIGTERM; what is finished stays, and the message says how to resume.
    """
    state = open_run(config, store, _initial_reward(config), resume)
    stopped: BaseException | None = None
    try:
        with _engine(config):
            _run_rounds(config, store, state, progress, echo, command)
    except (KeyboardInterrupt, InterruptedByUser) as err:
        stopped = err
    if stopped is not None:
        raise _stopped(config, state, stopped)
    return state.records


def _run_rounds(
    config: A2DConfig,
    store: LocalStore,
    state: RunState,
    progress: bool,
    echo: Callable[[str], None] | None,
    command: Sequence[str],
) -> None:
    """The rounds still to run from ``state`` (advanced in place), then the final pass if not yet made."""
    out = Path(config.out)
    while not state.done(config):
        k = len(state.records)
        round_command = [*command, f"(round {k})"]
        record, state.reward, state.adapted_to = _run_round(
            config, store, k, state, out, progress, round_command
        )
        state.records.append(record)
        _log_round(out, k, record, state.reward, echo)
        state.parent = record["dataset"]
    if config.final_pass and not (out / FINAL_FILE).exists():
        final = final_pass(config, store, state.records[-1], out, progress, [*command, "(final)"])
        if echo is not None:
            echo(describe_final(final))


def _engine(config: A2DConfig) -> contextlib.AbstractContextManager:
    """With ``ray``, one Ray session for the whole run (a local Ray starts once, not per collection and
    evaluation: the collections and evaluations inside use the session the process has)."""
    if config.ray is None:
        return contextlib.nullcontext()
    return ray_session(config.ray, config.workers)


def _stopped(config: A2DConfig, state: RunState, err: BaseException) -> InterruptedByUser:
    """What an interrupt leaves: the finished rounds, and the command that continues the run."""
    k = len(state.records)
    kept = f"rounds 0-{k - 1} are kept in {config.out}" if k else f"nothing finished is lost in {config.out}"
    where = "the final pass" if state.done(config) else f"round {k}"
    stopped = InterruptedByUser(
        f"a2d stopped in {where} ({kept}); run the same command with --resume to continue from there"
    )
    # The exit code tells SIGTERM (143) from Ctrl-C (130) by what the interrupt came from.
    stopped.__context__ = err if isinstance(err, KeyboardInterrupt) else err.__context__
    return stopped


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
    state: RunState,
    out: Path,
    progress: bool,
    command: Sequence[str],
) -> tuple[dict, LearnedReward, dict]:
    """Round ``k``: collect on ``state.reward`` (or take the version a stopped run published for it),
    train, evaluate, update the reward.

    Returns:
        The round's record, ``R_{k+1}``, and what the next round's expert is adapted to.
    """
    began = time.perf_counter()
    reward, steps_before = state.reward, state.total_steps
    folder = out / f"round-{k}"
    folder.mkdir(exist_ok=True)
    expert_params = _expert_params(config, k, reward, folder)
    manifest = published_round(config, store, k, state.parent, reward)
    if manifest is None:
        request = _round_request(config, k, expert_params, reward, state.parent, state.adapted_to)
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
    return config.expert_params(k, reward_file)


def _log_round(
    out: Path, k: int, record: dict, reward: LearnedReward, echo: Callable[[str], None] | None
) -> None:
    """Write ``R_{k+1}`` for round ``k + 1``, then append the round's record to ``rounds.jsonl`` (a
    finished round's next reward is always there), and echo it."""
    (out / f"round-{k + 1}").mkdir(exist_ok=True)
    (out / f"round-{k + 1}" / "reward.json").write_text(reward.to_json())
    with (out / ROUNDS_FILE).open("a") as f:
        f.write(json.dumps(record) + "\n")
    if echo is not None:
        echo(describe_round(record))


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
        ray=config.ray,
        # On a cluster the reward file is on this machine only: the table itself goes to the tasks (the
        # manifest records the table either way).
        expert_params=expert_params if config.ray is None else expert_params | {"reward": reward.to_dict()},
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
