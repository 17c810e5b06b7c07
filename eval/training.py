"""The evaluator ``pomdp train`` hands to training: rollouts in the dataset's own env and start.

It implements :class:`policies.train.evaluation.PolicyEvaluator`, the hook through which training (a
lower layer) reaches the envs and rollouts without importing them.
"""

from collections.abc import Sequence

from collect.envs import make_env
from policies.common.policy import PomdpPolicy
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.manifest import Manifest

from .agents import PolicyAgent
from .rollout import evaluate


class RolloutEvaluator:
    """Greedy rollouts of the policy being trained (:func:`eval.rollout.evaluate`)."""

    def check(self, policy: PomdpPolicy, manifest: Manifest) -> None:
        """A policy with a step limit (the transformer's ``max_len``) must cover the env's ``max_steps``.

        Raises:
            BadInputError: If an evaluation episode could run past it.
        """
        limit = getattr(policy.config, "max_len", None)
        if limit is None:
            return
        max_steps = int(make_env(manifest.env, manifest.start).unwrapped.max_steps)
        if max_steps > limit:
            raise BadInputError(
                f"{manifest.env} episodes run up to {max_steps} steps, past {policy.config.type}'s "
                f"max_len={limit}; set max_len={max_steps} or evaluate less (--eval-every 0)"
            )

    def evaluate(
        self, policy: PomdpPolicy, manifest: Manifest, seeds: Sequence[int], workers: int = 1
    ) -> dict[str, float]:
        """Success rate, mean reward, mean length and episodes on ``seeds`` of the dataset's env/start."""
        result = evaluate(
            PolicyAgent(policy), manifest.env, start=manifest.start, seeds=list(seeds), workers=workers
        )
        return {
            "success_rate": result.success_rate,
            "mean_reward": result.mean_reward,
            "mean_length": result.mean_length,
            "episodes": result.episodes,
        }
