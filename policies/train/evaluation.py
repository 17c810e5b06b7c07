"""The eval hook of a run: rollouts of the policy in the dataset's own env and start.

Evaluations must not change training: they run in eval mode, on a fork of the global RNGs, and leave the
policy's per-episode state cleared, so a run's weights are the same whatever its ``--eval-every``.
"""

import contextlib
import random
from collections.abc import Iterator, Sequence

import numpy as np
import torch

from policies.common.policy import PomdpPolicy
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.manifest import Manifest


def held_out_seeds(manifest: Manifest, episodes: int) -> list[int]:
    """Eval reset seeds for a dataset: ``eval_seeds(manifest.seed, ...)`` minus the dataset's own.

    ``eval_seeds`` is a stream apart from the collection's, so this is nearly always its first
    ``episodes`` seeds, the ones ``evaluate(..., seed=manifest.seed)`` uses; a chance collision with a
    training seed is skipped, never evaluated.
    """
    from eval.rollout import eval_seeds

    seen = set(manifest.episode_seeds)
    candidates = eval_seeds(manifest.seed, episodes + len(seen))
    return [s for s in candidates if s not in seen][:episodes]


def check_eval_fits(policy: PomdpPolicy, manifest: Manifest) -> None:
    """A policy with a step limit (the transformer's ``max_len``) must cover the env's ``max_steps``.

    Raises:
        BadInputError: If an evaluation episode could run past it.
    """
    limit = getattr(policy.config, "max_len", None)
    if limit is None:
        return
    from collect.envs import make_env

    max_steps = int(make_env(manifest.env, manifest.start).unwrapped.max_steps)
    if max_steps > limit:
        raise BadInputError(
            f"{manifest.env} episodes run up to {max_steps} steps, past {policy.config.type}'s "
            f"max_len={limit}; set max_len={max_steps} or evaluate less (--eval-every 0)"
        )


@contextlib.contextmanager
def _isolated(policy: PomdpPolicy) -> Iterator[None]:
    """Eval mode on forked RNGs; train mode, the same RNG states and a cleared episode state after."""
    training = policy.training
    np_state, py_state = np.random.get_state(), random.getstate()
    devices = [policy.config.device] if str(policy.config.device).startswith("cuda") else []
    try:
        with torch.random.fork_rng(devices=devices):
            yield
    finally:
        np.random.set_state(np_state)
        random.setstate(py_state)
        policy.reset()
        policy.train(training)


def evaluate_policy(
    policy: PomdpPolicy, manifest: Manifest, seeds: Sequence[int], workers: int = 1
) -> dict[str, float]:
    """Success rate, mean reward and mean length of the policy on ``seeds`` of the dataset's env/start."""
    from eval.agents import PolicyAgent
    from eval.rollout import evaluate

    with _isolated(policy):
        result = evaluate(
            PolicyAgent(policy), manifest.env, start=manifest.start, seeds=list(seeds), workers=workers
        )
    return {
        "success_rate": result.success_rate,
        "mean_reward": result.mean_reward,
        "mean_length": result.mean_length,
        "episodes": result.episodes,
    }
