"""PPO on the frame-stack policy, CleanRL style (``ppo.py``), importable: ``main(Args(...))``.

The actor *is* a :class:`~policies.framestack.FramestackPolicy`: its encoder and MLP head give the logits,
so a BC checkpoint (``init``) starts PPO and the result saves back as a policy folder that ``from_pretrained``
and ``eval`` load. The critic is a separate encoder + MLP on the same frame stack by default (``critic``):
a value head on the actor's features would send the untrained critic's large early gradients into the
BC encoder and wreck the behaviour it starts from. ``critic="shared"`` puts the value head on the actor's
encoder features instead (CleanRL's Atari layout), for comparison.

Vector envs reset in the same step (``AutoresetMode.SAME_STEP``): the observation returned with
``done`` is the next episode's first, so the frame stack is masked with ``(1 - done)`` before it is
pushed, and GAE reads ``dones[t + 1]`` as CleanRL does. Truncation is treated as termination (as CleanRL).
:class:`Rollouts` runs the envs and :func:`run_updates` the iterations; GAE and the clipped update are in
:mod:`methods.ppo.update` (GAIL uses all four).
"""

import contextlib
import functools
import json
import math
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import FilterObservation
from lerobot.policies.factory import make_policy_config
from lerobot.utils.feature_utils import dataset_to_policy_features
from torch import Tensor, nn

from collect.envs import TASKS, check_start, make_env, task_names
from eval.agents import PolicyAgent
from eval.metrics import EvalResult
from eval.rollout import evaluate
from methods.ppo.update import gae, ppo_update
from policies.common.batch import VIEW_SHAPE
from policies.common.blocks import MLPHead, StepEncoder
from policies.framestack import FramestackPolicy
from policies.loading import load_policy
from pomdp_datasets.errors import BadInputError, bad_choice, check_number, check_whole
from pomdp_datasets.limits import MAX_EPISODES, check_seed
from pomdp_datasets.paths import check_output_folder
from pomdp_datasets.schema import ACTION, NUM_ACTIONS, episode_features

CRITICS = ("separate", "shared")
LOG_FIELDS = (
    "update", "env_steps", "episodes", "success_rate", "mean_return", "mean_length", "policy_loss",
    "value_loss", "entropy", "approx_kl", "old_approx_kl", "clipfrac", "explained_variance", "lr", "sps",
)  # fmt: skip


@dataclass
class Args:
    """One PPO run (one seed)."""

    CHOICES: ClassVar[dict] = {"critic": CRITICS}

    env: str = "memory-s7"
    """Task name (``pomdp tasks`` lists them) or a registered gymnasium id with MiniGrid's obs dict."""
    start: str = "midpoint"
    """Named start of the task (ignored for a gymnasium id)."""
    init: str | None = None
    """Frame-stack policy folder (``save_pretrained``, e.g. from pomdp train) the actor starts from, or
    none for a fresh actor."""
    seed: int = 0
    """Seeds torch, the envs' resets and the fresh weights."""
    total_timesteps: int = 200_000
    """Env steps over all envs."""
    num_envs: int = 16
    """Envs stepped together (one process, ``SyncVectorEnv``)."""
    num_steps: int = 128
    """Steps per env per rollout."""
    learning_rate: float = 2.5e-4
    """Adam learning rate."""
    anneal_lr: bool = True
    """Decay the learning rate linearly to 0 over the run."""
    gamma: float = 0.99
    """Discount."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    num_minibatches: int = 4
    """Minibatches per epoch."""
    update_epochs: int = 4
    """Epochs over each rollout."""
    norm_adv: bool = True
    """Normalize advantages per minibatch."""
    clip_coef: float = 0.2
    """Surrogate clip range."""
    clip_vloss: bool = True
    """Clip the value loss as in the PPO paper."""
    ent_coef: float = 0.01
    """Entropy bonus."""
    vf_coef: float = 0.5
    """Value-loss weight."""
    max_grad_norm: float = 0.5
    """Gradient-norm clip."""
    target_kl: float | None = None
    """Stop an update's epochs once approx KL passes this (default: never)."""
    critic: str = "separate"
    """The critic: ``separate`` (its own encoder) or ``shared`` (a value head on the actor's features)."""
    policy_overrides: dict = field(default_factory=dict)
    """A policy config field of a fresh actor (and of a separate critic), e.g. feature_dim=32 (the keys are
    listed below)."""
    eval_episodes: int = 100
    """Greedy evaluation episodes after training, as pomdp eval runs them (tasks only); 0: none."""
    out: str | None = None
    """Folder for ``log.jsonl``/``.csv``, ``policy/``, ``critic.pt``, ``result.json`` (default: no files)."""
    threads: int = 1
    """Torch CPU threads."""
    quiet: bool = False
    """No per-update line on stdout."""

    def __post_init__(self) -> None:
        if self.env in TASKS:
            check_start(self.env, self.start)
        elif self.env not in gym.registry:
            raise bad_choice("env", self.env, task_names())
        if self.critic not in CRITICS:
            raise BadInputError(f"unknown critic {self.critic!r}; valid choices: {', '.join(CRITICS)}")
        for name in ("total_timesteps", "num_envs", "num_steps", "num_minibatches", "update_epochs"):
            check_whole(name, getattr(self, name), 1)
        check_seed("seed", self.seed)
        check_whole("eval_episodes", self.eval_episodes, 0, MAX_EPISODES)
        check_whole("threads", self.threads, 1)
        check_number("learning_rate", self.learning_rate, 0, open_low=True)
        for name in ("gamma", "gae_lambda"):
            check_number(name, getattr(self, name), 0, 1)
        for name in ("clip_coef", "max_grad_norm"):
            check_number(name, getattr(self, name), 0, open_low=True)
        for name in ("ent_coef", "vf_coef"):
            check_number(name, getattr(self, name), 0)
        if self.target_kl is not None:
            check_number("target_kl", self.target_kl, 0, open_low=True)
        check_output_folder("out", self.out)
        if (self.num_envs * self.num_steps) % self.num_minibatches:
            raise BadInputError(
                f"num_envs * num_steps ({self.num_envs * self.num_steps}) must divide into "
                f"num_minibatches={self.num_minibatches}"
            )


# Env factory.


def make_training_envs(env: str, start: str, num_envs: int) -> SyncVectorEnv:
    """``num_envs`` copies of a task (or gymnasium id), auto-reset in the step that ends an episode."""

    def thunk() -> gym.Env:
        made = make_env(env, start) if env in TASKS else gym.make(env)
        return FilterObservation(made, ["image", "direction"])  # the mission string only slows batching

    return SyncVectorEnv([thunk] * num_envs, autoreset_mode=AutoresetMode.SAME_STEP)


class FrameStack:
    """The last ``k`` views of each env, oldest first; an env's frames are cleared when its episode ends.

    The layout is :class:`~policies.common.history.FrameBuffer`'s (absent frames lead and are flagged),
    so the actor reads the stacks exactly as ``FramestackPolicy.select_action`` would.
    """

    def __init__(self, num_envs: int, k: int):
        self.grid = torch.zeros(num_envs, k, *VIEW_SHAPE, dtype=torch.uint8)  # (N, K, 7, 7, 3)
        self.direction = torch.zeros(num_envs, k, dtype=torch.long)  # (N, K)
        self.valid = torch.zeros(num_envs, k, dtype=torch.bool)  # (N, K)

    def push(self, image: np.ndarray, direction: np.ndarray, done: Tensor | None = None) -> dict[str, Tensor]:
        """Append each env's new view; where ``done`` (N,) is 1 the view starts a new episode."""
        if done is not None:
            keep = 1 - done.long()  # (N,): (1 - done) masking of the previous episode's frames
            self.grid *= keep.view(-1, 1, 1, 1, 1).to(torch.uint8)
            self.direction *= keep.view(-1, 1)
            self.valid &= keep.view(-1, 1).bool()
        self.grid = torch.cat([self.grid[:, 1:], torch.as_tensor(image, dtype=torch.uint8)[:, None]], 1)
        self.direction = torch.cat([self.direction[:, 1:], torch.as_tensor(direction).long()[:, None]], 1)
        self.valid = torch.cat([self.valid[:, 1:], self.valid.new_ones(self.valid.shape[0], 1)], 1)
        return {"grid": self.grid, "direction": self.direction, "valid": self.valid}


# Actor-critic.


def layer_init(layer: nn.Linear, std: float = math.sqrt(2), bias: float = 0.0) -> nn.Linear:
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias)
    return layer


def fresh_actor(overrides: dict, seed: int) -> FramestackPolicy:
    """An untrained frame-stack policy, last layer scaled down (CleanRL: std 0.01) to start near uniform."""
    features = dataset_to_policy_features(episode_features(8, 8))  # the env state is dropped by the policy
    inputs = {key: ft for key, ft in features.items() if key != ACTION}
    try:
        config = make_policy_config(
            "pomdp_framestack", input_features=inputs, output_features={ACTION: features[ACTION]},
            device="cpu", **overrides,
        )  # fmt: skip
    except (TypeError, ValueError) as err:
        raise BadInputError(f"bad policy option for pomdp_framestack: {err}") from err
    torch.manual_seed(seed)
    actor = FramestackPolicy(config)
    layer_init(actor.head.net[-1], std=0.01)
    return actor


def load_actor(path: str) -> FramestackPolicy:
    """A saved frame-stack policy, to fine-tune.

    Raises:
        BadInputError: A missing folder or a policy of another type.
    """
    actor = load_policy(path, device="cpu")
    if not isinstance(actor, FramestackPolicy):
        raise BadInputError(
            f"--init {path!r} is a {actor.config.type} policy; PPO fine-tunes pomdp_framestack"
        )
    return actor


class ActorCritic(nn.Module):
    """The frame-stack actor plus a critic; every method takes stacks ``grid`` (B, K, 7, 7, 3) etc."""

    def __init__(self, actor: FramestackPolicy, critic: str = "separate"):
        super().__init__()
        self.actor = actor
        config = actor.config
        self.critic_encoder = (
            StepEncoder.from_config(config, n_frames=config.n_obs_steps) if critic == "separate" else None
        )
        value = MLPHead(actor.encoder.out_dim, config.head_hidden_dim, 1)
        layer_init(value.net[0])
        layer_init(value.net[-1], std=1.0)
        self.value = value

    def _encode(self, encoder: StepEncoder, obs: dict[str, Tensor]) -> Tensor:
        # (B, K, 7, 7, 3) -> (B, 1, K, 7, 7, 3) -> (B, 1, D) -> (B, D): one "time step" per stack.
        grid, direction, valid = obs["grid"].long(), obs["direction"], obs["valid"]
        return encoder(grid[:, None], direction[:, None], valid[:, None])[:, 0]

    def get_value(self, obs: dict[str, Tensor]) -> Tensor:
        return self.value(self._encode(self.critic_encoder or self.actor.encoder, obs)).squeeze(-1)  # (B,)

    def get_action_and_value(self, obs: dict[str, Tensor], action: Tensor | None = None):
        """Sample (or score ``action``): action, log-prob, entropy, value, each (B,)."""
        features = self._encode(self.actor.encoder, obs)
        logits = self.actor.action_logits(features)  # (B, D) -> (B, 7)
        dist = torch.distributions.Categorical(logits=logits)
        if action is None:
            action = dist.sample()
        critic_features = features if self.critic_encoder is None else self._encode(self.critic_encoder, obs)
        value = self.value(critic_features).squeeze(-1)
        return action, dist.log_prob(action), dist.entropy(), value


# Rollouts.


class Rollouts:
    """The vector envs' running episodes, and the buffers of one rollout of ``t_len`` steps per env.

    Attributes:
        obs: (T, N, k, ...) frame stacks the actions were chosen from (``grid``, ``direction``, ``valid``).
        actions, logprobs, values, rewards: (T, N) per step; ``rewards`` are the env's.
        dones: (T, N), 1 where the step's observation began a new episode.
        next_obs, next_done: The stacks and done flags after the last step (for bootstrapping).
        steps: Env steps taken so far, all envs together.
    """

    def __init__(self, envs, t_len: int, k: int, seeds: list[int]):
        n = envs.num_envs
        self.envs, self.t_len, self.steps = envs, t_len, 0
        self.obs = {
            "grid": torch.zeros(t_len, n, k, *VIEW_SHAPE, dtype=torch.uint8),
            "direction": torch.zeros(t_len, n, k, dtype=torch.long),
            "valid": torch.zeros(t_len, n, k, dtype=torch.bool),
        }
        self.actions, self.logprobs, self.rewards, self.dones, self.values = (
            torch.zeros(t_len, n) for _ in range(5)
        )
        self.stack = FrameStack(n, k)
        obs, _ = envs.reset(seed=seeds)
        self.next_obs = self.stack.push(obs["image"], obs["direction"])
        self.next_done = torch.zeros(n)
        self._return, self._length = np.zeros(n), np.zeros(n, np.int64)

    def collect(self, agent: ActorCritic) -> list[tuple[float, int, bool]]:
        """Step every env ``t_len`` times with ``agent``; returns (return, length, success) of each episode
        that ended."""
        n, finished = self.envs.num_envs, []
        for step in range(self.t_len):
            self.steps += n
            for key in self.obs:
                self.obs[key][step] = self.next_obs[key]
            self.dones[step] = self.next_done
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(self.next_obs)
            self.values[step], self.actions[step], self.logprobs[step] = value, action, logprob

            obs, reward, terminated, truncated, _ = self.envs.step(action.numpy())
            done = np.logical_or(terminated, truncated)
            self._return += reward
            self._length += 1
            for i in np.flatnonzero(done):
                success = bool(terminated[i] and reward[i] > 0)
                finished.append((self._return[i], int(self._length[i]), success))
            self._return[done], self._length[done] = 0.0, 0
            self.rewards[step] = torch.as_tensor(reward, dtype=torch.float32)
            self.next_done = torch.as_tensor(done, dtype=torch.float32)
            self.next_obs = self.stack.push(obs["image"], obs["direction"], self.next_done)
        return finished

    def flat(self) -> dict:
        """The rollout flattened to (T * N, ...): ``obs``, ``actions``, ``logprobs``, ``values``; add
        ``advantages`` and ``returns`` for :func:`~methods.ppo.update.ppo_update`."""
        return {
            "obs": {key: value.flatten(0, 1) for key, value in self.obs.items()},
            "actions": self.actions.flatten().long(),
            "logprobs": self.logprobs.flatten(),
            "values": self.values.flatten(),
        }


class RunLog:
    """A run folder's ``args.json`` and per-update ``log.jsonl`` (and ``log.csv`` of ``csv_fields``);
    nothing when ``out`` is None."""

    def __init__(self, out: Path | None, args, csv_fields: Sequence[str] = ()):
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


def anneal_lr(optimizer: torch.optim.Optimizer, args: Args, update: int, num_updates: int) -> None:
    """CleanRL's linear learning-rate decay, where ``args.anneal_lr`` asks for it."""
    if args.anneal_lr:
        optimizer.param_groups[0]["lr"] = (1.0 - (update - 1.0) / num_updates) * args.learning_rate


def returns_to_go(
    agent: ActorCritic, rollouts: Rollouts, rewards: Tensor, args: Args
) -> tuple[Tensor, Tensor]:
    """GAE ``advantages`` and ``returns`` of the last rollout under ``rewards`` (T, N), flattened."""
    with torch.no_grad():
        next_value = agent.get_value(rollouts.next_obs)
        advantages, returns = gae(
            rewards, rollouts.values, rollouts.dones, next_value, rollouts.next_done, args
        )
    return advantages.flatten(), returns.flatten()


def episode_stats(finished: Sequence[tuple[float, int, bool]]) -> dict:
    """Count, success rate, mean env return and mean length of the episodes an update finished."""
    return {
        "episodes": len(finished),
        "success_rate": float(np.mean([f[2] for f in finished])) if finished else None,
        "mean_return": float(np.mean([f[0] for f in finished])) if finished else None,
        "mean_length": float(np.mean([f[1] for f in finished])) if finished else None,
    }


def explained_variance(returns: Tensor, values: Tensor) -> float | None:
    """``1 - Var(returns - values) / Var(returns)``; None where the returns do not vary."""
    var_y = returns.var().item()
    explained = math.nan if var_y == 0 else 1 - (returns - values).var().item() / var_y
    return None if math.isnan(explained) else explained


def greedy_summary(ev: EvalResult) -> dict:
    """The result file's entry for a greedy ``eval.rollout.evaluate``."""
    keys = ("episodes", "success_rate", "mean_reward", "mean_length", "saw_cue_rate")
    return {k: getattr(ev, k) for k in keys} | {"success_ci95": list(ev.success_ci95)}


# Loop (GAIL runs it too, with its own iteration).


def make_learner(actor: FramestackPolicy, args: Args) -> tuple[ActorCritic, torch.optim.Optimizer]:
    """The actor-critic on ``actor`` (put in training mode) and its Adam."""
    agent = ActorCritic(actor.train(), args.critic)
    return agent, torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)


def start_rollouts(envs: SyncVectorEnv, args: Args, k: int, rng: np.random.Generator) -> Rollouts:
    """The envs reset on seeds drawn from ``rng``, with ``k``-frame stacks."""
    return Rollouts(envs, args.num_steps, k, [int(s) for s in rng.integers(0, 2**31, args.num_envs)])


def run_updates(
    args: Args,
    agent: ActorCritic,
    optimizer: torch.optim.Optimizer,
    rollouts: Rollouts,
    log: RunLog,
    learn: Callable[[int], dict],
    progress: Callable[[dict, int], str],
) -> tuple[dict, float]:
    """The iterations: anneal the learning rate, collect a rollout, ``learn(update)`` from it (the row's
    fields between the episodes' statistics and ``sps``), log the row, print ``progress(row, num_updates)``.

    Returns:
        The last row and the ``time.time()`` the iterations began at.
    """
    num_updates = max(1, args.total_timesteps // (args.num_envs * args.num_steps))
    start_time, row = time.time(), {}
    for update in range(1, num_updates + 1):
        anneal_lr(optimizer, args, update, num_updates)
        finished = rollouts.collect(agent)
        row = {
            "update": update,
            "env_steps": rollouts.steps,
            **episode_stats(finished),
            **learn(update),
            "sps": int(rollouts.steps / (time.time() - start_time)),
        }
        log.write(row)
        if not args.quiet:
            print(progress(row, num_updates), flush=True)
    return row, start_time


def run_result(args: Args, row: dict, start_time: float) -> dict:
    """The result so far: args, last logged row, wall time since ``start_time``; ``eval`` still None."""
    return {"args": asdict(args), "last": row, "wall_s": round(time.time() - start_time, 1), "eval": None}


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
    if out is not None:
        (out / "result.json").write_text(json.dumps(result, indent=2) + "\n")


@contextlib.contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """``torch.set_num_threads(threads)`` for the block; the process's own setting again after it."""
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def main(args: Args) -> dict:
    """Train one seed; returns its result (args, last logged row, greedy eval), also in ``result.json``.

    It runs on ``args.threads`` torch threads and gives the process its own setting back after.
    """
    with torch_threads(args.threads):
        return _train(args)


def _train(args: Args) -> dict:
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    out = Path(args.out) if args.out else None
    log = RunLog(out, args, LOG_FIELDS)
    envs = make_training_envs(args.env, args.start, args.num_envs)
    if envs.single_action_space.n != NUM_ACTIONS:
        raise BadInputError(
            f"{args.env} has {envs.single_action_space.n} actions; the policies have {NUM_ACTIONS}"
        )
    actor = load_actor(args.init) if args.init else fresh_actor(args.policy_overrides, args.seed)
    agent, optimizer = make_learner(actor, args)
    rollouts = start_rollouts(envs, args, actor.config.n_obs_steps, rng)
    learn = functools.partial(_ppo_iteration, args=args, agent=agent, optimizer=optimizer, rollouts=rollouts)
    row, start_time = run_updates(args, agent, optimizer, rollouts, log, learn, _progress_line)
    envs.close()

    result = run_result(args, row, start_time)
    critic = {"value": agent.value.state_dict(), "critic": args.critic}
    if agent.critic_encoder is not None:
        critic["critic_encoder"] = agent.critic_encoder.state_dict()
    save_run(actor, log, out, {"critic.pt": critic})  # before the eval, so a failing eval keeps the weights
    if args.eval_episodes and args.env in TASKS:
        try:
            ev = evaluate(
                PolicyAgent(actor), args.env, args.start, episodes=args.eval_episodes, seed=args.seed
            )
        except Exception as err:  # the weights are saved: keep the run's log and result, say what failed
            result["eval_error"] = f"{type(err).__name__}: {err}"
            print(f"warning: greedy eval failed: {result['eval_error']}", file=sys.stderr)
        else:
            result["eval"] = greedy_summary(ev)
    write_result(out, result)
    return result


def _ppo_iteration(update: int, args: Args, agent: ActorCritic, optimizer, rollouts: Rollouts) -> dict:
    """PPO's update on the last rollout's env rewards; its row fields."""
    advantages, returns = returns_to_go(agent, rollouts, rollouts.rewards, args)
    batch = {**rollouts.flat(), "advantages": advantages, "returns": returns}
    update_stats = ppo_update(agent, optimizer, args, batch)
    return {
        **update_stats,
        "explained_variance": explained_variance(batch["returns"], batch["values"]),
        "lr": optimizer.param_groups[0]["lr"],
    }


def _progress_line(row: dict, num_updates: int) -> str:
    sr = "-" if row["success_rate"] is None else f"{row['success_rate']:.2f}"
    return (
        f"update {row['update']}/{num_updates} steps {row['env_steps']} episodes {row['episodes']} "
        f"success {sr} v_loss {row['value_loss']:.4f} kl {row['approx_kl']:.4f} sps {row['sps']}"
    )
