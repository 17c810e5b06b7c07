"""The eval hook of a run: what training asks of an evaluator, and the isolation around each call.

Training does not roll out envs itself: ``train(..., evaluator=...)`` takes any object with the two methods
of :class:`PolicyEvaluator` (``eval.RolloutEvaluator`` runs the policy in the dataset's own env and start).
Evaluations must not change training: they run in eval mode, on a fork of the global RNGs, and leave the
policy's per-episode state cleared, so a run's weights are the same whatever its ``--eval-every``.
"""

import contextlib
import random
from collections.abc import Iterator, Sequence
from typing import Protocol, runtime_checkable

import numpy as np
import torch

from policies.common.policy import PomdpPolicy
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.seeds import eval_seeds


@runtime_checkable
class PolicyEvaluator(Protocol):
    """What a run needs to evaluate its policy every ``eval_every`` epochs."""

    def check(self, policy: PomdpPolicy, manifest: Manifest) -> None:
        """Before the first epoch: raise ``BadInputError`` if ``policy`` cannot be evaluated on the
        dataset's env and start (so a run never trains for hours to fail at its first evaluation)."""
        ...

    def evaluate(
        self, policy: PomdpPolicy, manifest: Manifest, seeds: Sequence[int], workers: int
    ) -> dict[str, float]:
        """``success_rate``, ``mean_reward``, ``mean_length`` and ``episodes`` on the reset ``seeds``."""
        ...


def held_out_seeds(manifest: Manifest, episodes: int) -> list[int]:
    """Eval reset seeds for a dataset: ``eval_seeds(manifest.seed, ...)`` minus the dataset's own.

    ``eval_seeds`` is a stream apart from the collection's, so this is nearly always its first
    ``episodes`` seeds, the ones ``evaluate(..., seed=manifest.seed)`` uses; a chance collision with a
    training seed is skipped, never evaluated.
    """
    seen = set(manifest.episode_seeds)
    candidates = eval_seeds(manifest.seed, episodes + len(seen))
    return [s for s in candidates if s not in seen][:episodes]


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


def evaluate_isolated(
    evaluator: PolicyEvaluator,
    policy: PomdpPolicy,
    manifest: Manifest,
    seeds: Sequence[int],
    workers: int = 1,
) -> dict[str, float]:
    """``evaluator.evaluate`` without a trace on training (module docstring)."""
    with _isolated(policy):
        return evaluator.evaluate(policy, manifest, list(seeds), workers)
