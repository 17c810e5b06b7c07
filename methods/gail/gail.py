"""GAIL on frame-stack histories, CleanRL style, importable: ``main(Args(...))``.

The generator is PPO's :class:`~methods.ppo.ppo.ActorCritic` started from a BC frame-stack policy (``init``);
it never sees the env's reward. Its reward is a discriminator's: a small MLP on the *embedding* of a
history (the last ``n_obs_steps`` views, laid out as :class:`~methods.ppo.rollouts.FrameStack` lays them out)
by a frozen copy of the BC policy's encoder (``encoder_lr > 0`` tunes that copy slowly), plus the action
taken. ``D`` is the probability that a (history, action) pair is the expert's; the reward is
``-log(1 - D)`` (clipped), as in Ho & Ermon (2016).

A discriminator that wins outright gives the generator no signal, so it can be limited: ``disc_every``
and ``disc_updates_per_iter`` slow it, and ``disc_max_accuracy`` skips an iteration's updates while its
accuracy on the fresh rollout (against as many expert pairs) is already above that threshold.

PPO's ``Args``, env factory and agent (:mod:`methods.ppo.ppo`), its rollouts (:mod:`methods.ppo.rollouts`),
GAE and update (:mod:`methods.ppo.update`), iterations (:mod:`methods.ppo.driver`) and run folder
(:mod:`methods.ppo.run_log`) are GAIL's too; only the rewards differ (the discriminator's, not the env's).
"""

import copy
import functools
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from collect.envs import is_task
from eval.agents import PolicyAgent
from eval.metrics import EvalResult
from eval.rollout import eval_seeds, evaluate, rollout
from methods.ppo import ppo
from methods.ppo.actor import load_actor
from methods.ppo.driver import run_updates, torch_threads
from methods.ppo.ppo import ActorCritic, make_learner, make_training_envs
from methods.ppo.rollouts import Rollouts, returns_to_go, start_rollouts
from methods.ppo.run_log import RunLog, greedy_summary, run_result, save_run, write_result
from methods.ppo.update import ppo_update
from policies.common.blocks import StepEncoder
from pomdp_datasets.errors import BadInputError, check_number, check_whole
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.schema import NUM_ACTIONS
from pomdp_datasets.store import LocalStore

LOG_FIELDS = (
    "update", "env_steps", "episodes", "success_rate", "mean_return", "mean_length", "gail_reward",
    "disc_loss", "disc_accuracy", "disc_expert_prob", "disc_agent_prob", "disc_updated", "disc_skipped",
    "policy_loss", "value_loss", "entropy", "approx_kl", "old_approx_kl", "clipfrac", "sps",
)  # fmt: skip
DISC_STATS = ("disc_loss", "disc_accuracy", "disc_expert_prob", "disc_agent_prob")
REWARD_FORMS = ("gail", "logit")
LEFT_MARGIN = 2  # cells west of the start x that count an episode as "exploring left" (back to the cue)


@dataclass
class Args(ppo.Args):
    """One GAIL run (one seed); PPO's fields as in :class:`methods.ppo.ppo.Args` (``init`` required)."""

    CHOICES: ClassVar[dict] = {**ppo.Args.CHOICES, "reward_form": REWARD_FORMS}

    total_timesteps: int = 100_000
    """Env steps over all envs."""
    expert: str | None = None
    """Expert dataset ``NAME[@rN]`` (same task and start as ``env``/``start``; default: ``ENV-dp-START``)."""
    store: str | None = None
    """Local store folder holding ``expert`` (default: ``$POMDP_STORE``, else the user's default store)."""
    disc_hidden_dim: int = 64
    """Hidden width of the discriminator's MLP."""
    disc_lr: float = 3e-4
    """Adam learning rate of the discriminator."""
    disc_use_action: bool = True
    """Feed the action (one-hot) to the discriminator beside the history embedding."""
    encoder_lr: float = 0.0
    """Learning rate of the embedding encoder (a copy of the BC encoder); 0 = frozen."""
    disc_batch_size: int = 256
    """Expert and agent pairs (each) per discriminator step."""
    disc_updates_per_iter: int = 4
    """Discriminator gradient steps per PPO iteration (limit: fewer)."""
    disc_every: int = 1
    """Update the discriminator only every this many iterations (limit: more)."""
    disc_max_accuracy: float | None = None
    """Skip an iteration's discriminator updates while its accuracy is above this (default: never skip)."""
    reward_form: str = "gail"
    """``gail``: ``-log(1 - D)`` (> 0 always: favours long episodes); ``logit``: ``log D - log(1 - D)``."""
    reward_clip: float = 10.0
    """Clip of the reward's magnitude."""
    eval_margin: int = LEFT_MARGIN
    """An eval episode "explores left" once its x is this many cells west of its start x."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.expert is None:
            self.expert = f"{self.env}-dp-{self.start}"
        if self.init is None:
            raise BadInputError("GAIL needs --init: the BC frame-stack policy whose encoder embeds histories")
        for name, least in (
            ("disc_updates_per_iter", 0),
            ("disc_every", 1),
            ("disc_batch_size", 1),
            ("disc_hidden_dim", 1),
            ("eval_margin", 0),
        ):
            check_whole(name, getattr(self, name), least)
        check_number("disc_lr", self.disc_lr, 0, open_low=True)
        check_number("encoder_lr", self.encoder_lr, 0)
        check_number("reward_clip", self.reward_clip, 0, open_low=True)
        if self.reward_form not in REWARD_FORMS:
            raise BadInputError(f"unknown reward_form {self.reward_form!r}; valid: {', '.join(REWARD_FORMS)}")
        if self.disc_max_accuracy is not None and not 0.0 < self.disc_max_accuracy <= 1.0:
            raise BadInputError(f"bad disc_max_accuracy {self.disc_max_accuracy!r}; it must be in (0, 1]")


# Expert histories.


def expert_stacks(data: EpisodeTensors, k: int) -> tuple[dict[str, Tensor], Tensor]:
    """Every expert frame's stack of its last ``k`` views in FrameStack's layout, and its action.

    Frames before the episode's first are zeros with ``valid`` False, leading, as the agent's stacks are,
    so the discriminator cannot tell the two apart by padding alone.
    """
    query = torch.arange(data.num_frames)[:, None] + torch.arange(1 - k, 1)  # (N, K)
    first = data.episode_start[:, None]
    valid = query >= first  # (N, K)
    index = torch.maximum(query, first)
    grid = data.grid[index] * valid[..., None, None, None].to(torch.uint8)  # (N, K, 7, 7, 3)
    return {"grid": grid, "direction": data.direction[index] * valid, "valid": valid}, data.action


# Discriminator.


class Discriminator(nn.Module):
    """Logit that a (history, action) pair is the expert's, on a history embedding by ``encoder``."""

    def __init__(self, encoder: StepEncoder, hidden_dim: int, use_action: bool, train_encoder: bool):
        super().__init__()
        self.encoder = encoder.requires_grad_(train_encoder)
        self.use_action = use_action
        in_dim = encoder.out_dim + (NUM_ACTIONS if use_action else 0)
        self.net = nn.Sequential(
            nn.Linear(in_dim, hidden_dim), nn.Tanh(), nn.Linear(hidden_dim, hidden_dim), nn.Tanh(),
            nn.Linear(hidden_dim, 1),
        )  # fmt: skip

    def embed(self, obs: dict[str, Tensor]) -> Tensor:
        # (B, K, 7, 7, 3) -> (B, 1, K, 7, 7, 3) -> (B, 1, D) -> (B, D)
        grid, direction, valid = obs["grid"].long(), obs["direction"], obs["valid"]
        return self.encoder(grid[:, None], direction[:, None], valid[:, None])[:, 0]

    def forward(self, obs: dict[str, Tensor], action: Tensor) -> Tensor:
        x = self.embed(obs)
        if self.use_action:
            x = torch.cat([x, F.one_hot(action.long(), NUM_ACTIONS).float()], -1)  # (B, D + 7)
        return self.net(x).squeeze(-1)  # (B,)

    def reward(self, obs: dict[str, Tensor], action: Tensor, clip: float, form: str = "gail") -> Tensor:
        """``-log(1 - D)`` = softplus(logit) (``gail``) or the logit itself, clipped: high where expert-like.

        ``gail`` is positive on every step, so it pays to keep an episode going (survival bias); the logit
        is positive only where the pair looks more expert than not.
        """
        with torch.no_grad():
            logit = self(obs, action)
            return (F.softplus(logit) if form == "gail" else logit).clamp(-clip, clip)


def disc_batch(expert_obs, expert_act, agent_obs, agent_act, size: int, gen: torch.Generator):
    """``size`` random expert pairs and ``size`` random agent pairs (with replacement)."""
    e = torch.randint(0, expert_act.shape[0], (size,), generator=gen)
    a = torch.randint(0, agent_act.shape[0], (size,), generator=gen)
    return (
        {key: value[e] for key, value in expert_obs.items()}, expert_act[e],
        {key: value[a] for key, value in agent_obs.items()}, agent_act[a],
    )  # fmt: skip


def disc_loss(disc: Discriminator, expert_obs, expert_act, agent_obs, agent_act) -> tuple[Tensor, dict]:
    """Binary cross-entropy (expert = 1, agent = 0) and accuracy / mean probabilities, for logging."""
    e_logit, a_logit = disc(expert_obs, expert_act), disc(agent_obs, agent_act)
    loss = F.binary_cross_entropy_with_logits(e_logit, torch.ones_like(e_logit)) + (
        F.binary_cross_entropy_with_logits(a_logit, torch.zeros_like(a_logit))
    )
    with torch.no_grad():
        acc = 0.5 * ((e_logit > 0).float().mean() + (a_logit < 0).float().mean())
        stats = {
            "disc_loss": loss.item(),
            "disc_accuracy": acc.item(),
            "disc_expert_prob": torch.sigmoid(e_logit).mean().item(),
            "disc_agent_prob": torch.sigmoid(a_logit).mean().item(),
        }
    return loss, stats


def update_discriminator(disc, optimizer, expert, agent, args: Args, gen: torch.Generator) -> dict:
    """One iteration's discriminator training, honouring ``disc_max_accuracy``: stats plus ``updated``."""
    with torch.no_grad():
        _, stats = disc_loss(disc, *disc_batch(*expert, *agent, args.disc_batch_size, gen))
    stats["updated"] = 0
    if args.disc_max_accuracy is not None and stats["disc_accuracy"] > args.disc_max_accuracy:
        return stats  # already winning: leave the generator a signal to climb
    for _ in range(args.disc_updates_per_iter):
        loss, stats_now = disc_loss(disc, *disc_batch(*expert, *agent, args.disc_batch_size, gen))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        stats |= stats_now
        stats["updated"] += 1
    return stats


def make_discriminator(actor, args: Args) -> tuple[Discriminator, torch.optim.Optimizer]:
    """A discriminator on a copy of ``actor``'s encoder (tuned at ``encoder_lr`` when > 0), and its Adam."""
    disc = Discriminator(
        copy.deepcopy(actor.encoder), args.disc_hidden_dim, args.disc_use_action, args.encoder_lr > 0
    )
    groups = [{"params": disc.net.parameters(), "lr": args.disc_lr}]
    if args.encoder_lr > 0:
        groups.append({"params": disc.encoder.parameters(), "lr": args.encoder_lr})
    return disc, torch.optim.Adam(groups)


@dataclass
class DiscriminatorTraining:
    """The discriminator, its optimizer, the expert pairs and the batch generator of one run; ``skipped``
    counts the iterations whose updates ``disc_max_accuracy`` skipped."""

    disc: Discriminator
    optimizer: torch.optim.Optimizer
    expert: tuple[dict[str, Tensor], Tensor]
    gen: torch.Generator
    skipped: int = 0

    def step(self, update: int, agent: tuple[dict[str, Tensor], Tensor], args: Args) -> dict:
        """Iteration ``update``'s training on the ``agent`` pairs, every ``disc_every`` iterations."""
        if (update - 1) % args.disc_every:
            return {"updated": 0}
        stats = update_discriminator(self.disc, self.optimizer, self.expert, agent, args, self.gen)
        self.skipped += stats["updated"] == 0
        return stats


# Generator: PPO's update on the discriminator's reward.


def gail_iteration(
    update: int,
    args: Args,
    agent: ActorCritic,
    optimizer: torch.optim.Optimizer,
    rollouts: Rollouts,
    training: DiscriminatorTraining,
) -> dict:
    """The discriminator's training on the last rollout, then PPO's update on its rewards (the env's
    rewards are logged only, never learned from); the row's fields."""
    batch = rollouts.flat()
    b_obs, b_actions = batch["obs"], batch["actions"]
    disc_stats = training.step(update, (b_obs, b_actions), args)
    rewards = training.disc.reward(b_obs, b_actions, args.reward_clip, args.reward_form)
    rewards = rewards.view(args.num_steps, args.num_envs)
    advantages, returns = returns_to_go(agent, rollouts, rewards, args)
    batch.update(advantages=advantages, returns=returns)
    ppo_stats = ppo_update(agent, optimizer, args, batch)
    return {
        "gail_reward": rewards.mean().item(),
        **{key: disc_stats.get(key) for key in DISC_STATS},  # None in an iteration without the disc
        "disc_updated": disc_stats["updated"],
        "disc_skipped": training.skipped,
        **ppo_stats,
    }


def _progress_line(row: dict, num_updates: int) -> str:
    sr = "-" if row["success_rate"] is None else f"{row['success_rate']:.2f}"
    acc = row["disc_accuracy"]
    return (
        f"update {row['update']}/{num_updates} steps {row['env_steps']} success {sr} "
        f"disc_acc {'-' if acc is None else f'{acc:.2f}'} updated {row['disc_updated']} "
        f"reward {row['gail_reward']:.3f} sps {row['sps']}"
    )


# Evaluation: how often the greedy policy goes back west, toward the cue.


def explore_left_share(agent, env: str, start: str, seeds: list[int], margin: int = LEFT_MARGIN) -> float:
    """Share of episodes whose x goes ``margin`` cells below the start x; ``agent`` already prepared."""
    state: dict = {}

    def observer(envs, stepped: np.ndarray) -> None:
        xs = np.array([int(e.unwrapped.agent_pos[0]) for e in envs])
        if "start" not in state:  # the call right after the (single) batch's reset
            state["start"], state["min"] = xs.copy(), xs.copy()
        state["min"] = np.where(stepped, np.minimum(state["min"], xs), state["min"])

    rollout(agent, env, start, seeds, batch_size=len(seeds), observer=observer)
    return float(np.mean(state["min"] <= state["start"] - margin))


def evaluate_gail(actor, args: Args) -> dict:
    """Greedy success, reward and cue-seeing of ``eval.rollout.evaluate``, plus the explore-left share."""
    agent = PolicyAgent(actor)
    ev: EvalResult = evaluate(agent, args.env, args.start, episodes=args.eval_episodes, seed=args.seed)
    result = greedy_summary(ev)
    seeds = eval_seeds(args.seed, args.eval_episodes)  # evaluate's episodes; the greedy policy replays them
    result["explore_left_share"] = explore_left_share(agent, args.env, args.start, seeds, args.eval_margin)
    return result


# Loop.


def main(args: Args) -> dict:
    """Train one seed; returns its result (args, last logged row, greedy eval), also in ``result.json``.

    It runs on ``args.threads`` torch threads and gives the process its own setting back after.
    """
    with torch_threads(args.threads):
        return _train(args)


def _train(args: Args) -> dict:
    torch.manual_seed(args.seed)
    rng, gen = np.random.default_rng(args.seed), torch.Generator().manual_seed(args.seed)
    out = Path(args.out) if args.out else None
    log = RunLog(out, args)
    actor = load_actor(args.init)
    k = actor.config.n_obs_steps
    data = EpisodeTensors.from_store(args.expert, LocalStore(args.store) if args.store else None)
    expert = expert_stacks(data, k)
    training = DiscriminatorTraining(*make_discriminator(actor, args), expert, gen)
    envs = make_training_envs(args.env, args.start, args.num_envs)
    agent, optimizer = make_learner(actor, args)
    rollouts = start_rollouts(envs, args, k, rng)
    learn = functools.partial(
        gail_iteration, args=args, agent=agent, optimizer=optimizer, rollouts=rollouts, training=training
    )
    row, start_time = run_updates(args, agent, optimizer, rollouts, log, learn, _progress_line)
    envs.close()

    result = run_result(args, row, start_time) | {"disc_skipped": training.skipped}
    save_run(actor, log, out, {"discriminator.pt": training.disc.state_dict()})
    if args.eval_episodes and is_task(args.env):
        result["eval"] = evaluate_gail(actor, args)
    write_result(out, result)
    return result
