"""One ``pomdp eval`` run as a function: :func:`run_evaluation` of an :class:`~eval.config.EvalConfig`."""

import dataclasses

from pomdp_datasets.store import LocalStore

from .agents import make_agent
from .config import EvalConfig
from .layouts import draw_episodes, layout_report, load_filter, training_layouts
from .metrics import EvalResult
from .rollout import evaluate


def run_evaluation(config: EvalConfig, store: LocalStore, progress: bool = False) -> EvalResult:
    """Evaluate ``config.policy`` on ``config.episodes`` seeded episodes of the config's layouts, as
    ``pomdp eval`` does (same seeds, same numbers), the layouts it ran reported against the policy's
    training data.

    Raises:
        BadInputError: A policy, task or layout filter that cannot be evaluated (one line).
    """
    layouts = load_filter(config.layouts, config.test_share, config.held_out_from, store)
    draw = draw_episodes(config.env, config.start, config.episodes, config.seed, layouts)
    agent = make_agent(config.policy, seed=config.seed, device=config.device)
    result = evaluate(
        agent,
        config.env,
        config.start,
        seeds=draw.seeds,
        workers=config.workers,
        batch_size=config.batch_size,
        progress=progress,
        ray=config.ray,
    )
    named = draw.named(config.env, config.start)
    report = layout_report(named, layouts, training_layouts(config.policy, store))
    return dataclasses.replace(result, seed=config.seed, layouts=report)
