"""Animated GIFs of evaluation episodes: the full grid beside the agent's 7x7 view.

Frames are laid out as :mod:`pomdp_datasets.view` lays out a stored episode's (``pomdp datasets view``),
which draws the same pixels from the data alone.
"""

from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np

from collect.envs import make_env, step_limit
from eval.agents import Agent
from eval.metrics import EpisodeRecord
from eval.rollout import rollout
from pomdp_datasets.view import FRAME_MS, LAST_FRAME_MS, gif_bytes, side_by_side, write_atomic


def render_frame(env: gym.Env) -> np.ndarray:
    """The env's full render (``render_mode="rgb_array"``, view highlighted) beside the agent's view."""
    u = env.unwrapped
    return side_by_side(env.render(), u.get_pov_render(u.tile_size))


def render_gif(
    agent: Agent, task: str, start: str, seeds: Sequence[int], path: str | Path
) -> list[EpisodeRecord]:
    """Play one episode per seed with ``agent`` (one env, this process) and save them as one GIF.

    The episodes go through the same rollout as :func:`eval.rollout.evaluate`, so a seed gives the same
    episode here as there.

    Args:
        agent: The agent; it must be able to act in ``task`` (``prepare`` is called here).
        task: Task name.
        start: Named start.
        seeds: Reset seeds, one episode each.
        path: Where the GIF goes.

    Returns:
        The episodes' records.
    """
    probe = make_env(task, start)
    agent.prepare(task, probe.observation_space, probe.action_space, step_limit(task, start), full_state=True)
    frames: list[np.ndarray] = []
    durations: list[int] = []

    def observe(envs: Sequence[gym.Env], fresh: np.ndarray) -> None:
        if fresh[0]:
            frames.append(render_frame(envs[0]))
            durations.append(FRAME_MS)

    records = []
    for seed in seeds:
        records += rollout(
            agent, task, start, [seed], batch_size=1, render_mode="rgb_array", observer=observe
        )
        durations[-1] = LAST_FRAME_MS
    write_atomic(Path(path), gif_bytes(frames, durations))
    return records
