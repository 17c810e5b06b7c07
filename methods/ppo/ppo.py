"""PPO on the frame-stack policy, CleanRL style (``ppo.py``), importable: ``main(Args(...))``.

The actor is a frame-stack policy (:mod:`methods.ppo.actor`): a BC checkpoint (``init``) starts PPO and the
result saves back as a policy folder. The critic is a separate encoder + MLP on the same frame stack by
default (``critic``): a value head on the actor's features would send the untrained critic's large early
gradients into the BC encoder and wreck the behaviour it starts from. ``critic="shared"`` puts the value head
on the actor's encoder features instead (CleanRL's Atari layout), for comparison.

This file is PPO's: its ``Args``, env factory, agent and loop. What GAIL runs too lives beside it: the
rollouts and their returns (:mod:`methods.ppo.rollouts`), GAE and the clipped update
(:mod:`methods.ppo.update`), the iterations (:mod:`methods.ppo.driver`) and the run folder
(:mod:`methods.ppo.run_log`).
"""

import functools
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import FilterObservation
from torch import Tensor, nn

from collect.envs import canonical_task, check_start, is_task, make_env
from eval.agents import PolicyAgent
from eval.rollout import evaluate
from methods.ppo.actor import fresh_actor, layer_init, load_actor
from methods.ppo.driver import run_updates, torch_threads
from methods.ppo.rollouts import Rollouts, returns_to_go, start_rollouts
from methods.ppo.run_log import RunLog, greedy_summary, run_result, save_run, write_result
from methods.ppo.update import ppo_update
from policies.common.blocks import MLPHead, StepEncoder
from policies.framestack import FramestackPolicy
from pomdp_datasets.errors import BadInputError, check_number, check_whole
from pomdp_datasets.limits import MAX_EPISODES, check_seed
from pomdp_datasets.paths import check_output_folder
from pomdp_datasets.schema import NUM_ACTIONS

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
        if is_task(self.env):
            self.env = canonical_task(self.env)
            check_start(self.env, self.start)
        elif self.env not in gym.registry:
            canonical_task(self.env)  # raises, naming the nearest tasks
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
    """``num_envs`` copies of a task (or gymnasium id), auto-reset in the step that ends an episode (the
    frame stacks of :mod:`methods.ppo.rollouts` mask what it returns with ``(1 - done)``)."""

    def thunk() -> gym.Env:
        made = make_env(env, start) if is_task(env) else gym.make(env)
        return FilterObservation(made, ["image", "direction"])  # the mission string only slows batching

    return SyncVectorEnv([thunk] * num_envs, autoreset_mode=AutoresetMode.SAME_STEP)


# Actor-critic.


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


def make_learner(actor: FramestackPolicy, args: Args) -> tuple[ActorCritic, torch.optim.Optimizer]:
    """The actor-critic on ``actor`` (put in training mode) and its Adam."""
    agent = ActorCritic(actor.train(), args.critic)
    return agent, torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)


# Loop.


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
    if args.eval_episodes and is_task(args.env):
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


def explained_variance(returns: Tensor, values: Tensor) -> float | None:
    """``1 - Var(returns - values) / Var(returns)``; None where the returns do not vary."""
    var_y = returns.var().item()
    explained = math.nan if var_y == 0 else 1 - (returns - values).var().item() / var_y
    return None if math.isnan(explained) else explained


def _progress_line(row: dict, num_updates: int) -> str:
    sr = "-" if row["success_rate"] is None else f"{row['success_rate']:.2f}"
    return (
        f"update {row['update']}/{num_updates} steps {row['env_steps']} episodes {row['episodes']} "
        f"success {sr} v_loss {row['value_loss']:.4f} kl {row['approx_kl']:.4f} sps {row['sps']}"
    )
