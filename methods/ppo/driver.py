"""The update loop PPO and GAIL share: per iteration, anneal the learning rate, collect a rollout, learn
from it (each method's own ``learn``), log the row.
"""

import contextlib
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np
import torch

from methods.ppo.rollouts import Rollouts
from methods.ppo.run_log import RunLog

if TYPE_CHECKING:
    from methods.ppo.ppo import ActorCritic, Args


@contextlib.contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """``torch.set_num_threads(threads)`` for the block; the process's own setting again after it."""
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def anneal_lr(optimizer: torch.optim.Optimizer, args: "Args", update: int, num_updates: int) -> None:
    """CleanRL's linear learning-rate decay, where ``args.anneal_lr`` asks for it."""
    if args.anneal_lr:
        optimizer.param_groups[0]["lr"] = (1.0 - (update - 1.0) / num_updates) * args.learning_rate


def episode_stats(finished: Sequence[tuple[float, int, bool]]) -> dict:
    """Count, success rate, mean env return and mean length of the episodes an update finished."""
    return {
        "episodes": len(finished),
        "success_rate": float(np.mean([f[2] for f in finished])) if finished else None,
        "mean_return": float(np.mean([f[0] for f in finished])) if finished else None,
        "mean_length": float(np.mean([f[1] for f in finished])) if finished else None,
    }


def run_updates(
    args: "Args",
    agent: "ActorCritic",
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
