"""PPO's learning rule, shared by PPO fine-tuning and GAIL: generalized advantages and the clipped update.

Both follow CleanRL's ``ppo.py`` (the same losses, minibatch order and logged statistics).
"""

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn


def gae(rewards: Tensor, values: Tensor, dones: Tensor, next_value: Tensor, next_done: Tensor, args) -> tuple:
    """Generalized advantage estimates and returns of a (T, N) rollout (``args.gamma``, ``args.gae_lambda``).

    ``dones[t]`` says the observation at step t began a new episode; ``next_*`` are the step after the last.
    """
    t_len = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    lastgaelam = 0
    for t in reversed(range(t_len)):
        nextnonterminal = 1.0 - (next_done if t == t_len - 1 else dones[t + 1])
        nextvalues = next_value if t == t_len - 1 else values[t + 1]
        delta = rewards[t] + args.gamma * nextvalues * nextnonterminal - values[t]
        advantages[t] = lastgaelam = delta + args.gamma * args.gae_lambda * nextnonterminal * lastgaelam
    return advantages, advantages + values


def ppo_update(agent: nn.Module, optimizer, args, batch: dict) -> dict:
    """CleanRL's clipped-surrogate epochs over one flattened rollout; returns the last minibatch's stats.

    Args:
        agent: A :class:`methods.ppo.ppo.ActorCritic` (``get_action_and_value(obs, action)``).
        batch: ``obs`` (dict of (B, ...) tensors), ``actions``, ``logprobs``, ``advantages``, ``returns``,
            ``values``: (B,) each.
    """
    batch_size = batch["actions"].shape[0]
    clipfracs = []
    for _epoch in range(args.update_epochs):
        order = torch.randperm(batch_size)
        for mb in order.split(batch_size // args.num_minibatches):
            _, newlogprob, entropy, newvalue = agent.get_action_and_value(
                {key: value[mb] for key, value in batch["obs"].items()}, batch["actions"][mb]
            )
            logratio = newlogprob - batch["logprobs"][mb]
            ratio = logratio.exp()
            with torch.no_grad():
                old_approx_kl = (-logratio).mean()
                approx_kl = ((ratio - 1) - logratio).mean()
                clipfracs.append(((ratio - 1.0).abs() > args.clip_coef).float().mean().item())
            mb_adv = batch["advantages"][mb]
            if args.norm_adv:
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)
            pg_loss = torch.max(
                -mb_adv * ratio, -mb_adv * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)
            ).mean()
            old_value, returns = batch["values"][mb], batch["returns"][mb]
            if args.clip_vloss:
                v_clipped = old_value + torch.clamp(newvalue - old_value, -args.clip_coef, args.clip_coef)
                v_loss = 0.5 * torch.max((newvalue - returns) ** 2, (v_clipped - returns) ** 2).mean()
            else:
                v_loss = 0.5 * F.mse_loss(newvalue, returns)
            entropy_loss = entropy.mean()
            loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
            optimizer.step()
        if args.target_kl is not None and approx_kl > args.target_kl:
            break
    return {
        "policy_loss": pg_loss.item(),
        "value_loss": v_loss.item(),
        "entropy": entropy_loss.item(),
        "approx_kl": approx_kl.item(),
        "old_approx_kl": old_approx_kl.item(),
        "clipfrac": float(np.mean(clipfracs)),
    }
