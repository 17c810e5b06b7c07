"""A2D's learner rollouts: its greedy evaluations on the loop's own seeds, and the handover episodes that
update the expert's reward (the module docstring of :mod:`methods.a2d.loop`)."""

import functools
from collections.abc import Callable, Sequence

from collect.envs import make_env
from collect.envs.layouts import layout_seeds
from collect.experts.learnable_env import LearnedReward, Trajectory
from eval.metrics import EvalResult
from eval.ray_rollouts import ray_rollout
from eval.rollout import rollout
from methods.a2d.config import A2DConfig
from methods.a2d.mixture import LearnerRollouts
from pomdp_datasets.seeds import a2d_eval_seeds, a2d_mixture_seed, a2d_update_seeds


def _rollouts(
    agent: LearnerRollouts, config: A2DConfig, start: str, seeds: list[int], ray: str | None = None
):
    """Run ``agent`` on ``seeds`` from ``start``, recording its trajectories: in this process, or as Ray
    tasks on ``ray`` (an agent whose draws are one stream over the rollout must stay here)."""
    probe = make_env(config.env, start)
    max_steps = int(probe.unwrapped.max_steps)
    agent.prepare(config.env, probe.observation_space, probe.action_space, max_steps, True)
    if ray is not None:
        records = ray_rollout(agent, config.env, start, seeds, ray, config.workers, recording=True)
        return records, max_steps
    return rollout(agent, config.env, start, seeds, observer=agent.observe), max_steps


def _loop_seeds(config: A2DConfig, start: str, stream: Callable[[int], list[int]]) -> list[int]:
    """The loop's rollout seeds of ``stream`` from ``start``: its first ``update_episodes`` or
    ``eval_episodes`` (the larger), only those of the run's layouts."""
    episodes = max(config.update_episodes, config.eval_episodes)
    eligible = None if config.layouts == "all" else config.in_layouts
    return layout_seeds(config.env, start, stream, episodes, eligible)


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
    (:func:`pomdp_datasets.seeds.a2d_eval_seeds`: never ``pomdp eval``'s); as Ray tasks with
    ``config.ray`` (greedy: each episode's actions follow from its own history, so the same numbers).

    Returns:
        Metrics per start, and the learner's trajectories from the collection start (if evaluated).
    """
    metrics, trajectories = {}, []
    if config.ray is not None:  # the file is on this machine only; the table itself goes to the tasks
        expert_params = expert_params | {"reward": reward.to_dict()}
    for start in config.eval_starts:
        seeds = _loop_seeds(config, start, functools.partial(a2d_eval_seeds, config.seed, k))
        seeds = seeds[: config.eval_episodes]
        agent = LearnerRollouts(policy, config.env, expert_params, handover=False)
        records, max_steps = _rollouts(agent, config, start, seeds, config.ray)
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
