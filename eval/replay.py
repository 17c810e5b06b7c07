"""Replay a dataset's episodes in their env: which full-grid cells the agent saw at each step.

A cell counts as seen at a step when it is in the agent's observed view then (inside the 7x7 view and not
occluded, MiniGrid's ``gen_obs_grid``), before that step's action. Every replayed view is checked against
the stored one, so a replay that drifts from the data (another env version) is an error, not a wrong count.
"""

from dataclasses import dataclass

import numpy as np

from collect.replay import check_replayable, replay_steps
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.manifest import Manifest


@dataclass(frozen=True)
class EpisodeReplay:
    """What one replayed episode showed.

    Attributes:
        visible: (T, n_cells) bool: each asked cell in the observed view at each step.
        decision: On Memory, the first step in the column between the two choice objects, where the agent
            turns toward one of them; None elsewhere, or where the episode never gets there.
    """

    visible: np.ndarray
    decision: int | None

    @property
    def seen(self) -> np.ndarray:
        """(T, n_cells) bool: each cell seen at this step or before."""
        return np.logical_or.accumulate(self.visible, axis=0)


def replay_episodes(
    manifest: Manifest, tensors: EpisodeTensors, cells: list[tuple[int, int]]
) -> list[EpisodeReplay]:
    """Replay every episode of a version from its reset seed with its stored actions.

    Args:
        manifest: The version's manifest (env, start, reset seeds).
        tensors: Its frames.
        cells: Full-grid ``(x, y)`` cells to track.

    Raises:
        ReplayMismatch: If a replayed view differs from the stored one (:mod:`collect.replay`).
        BadInputError: A version whose actions are labels, not the actions taken (``pomdp dagger``).
    """
    from collect.envs import make_env

    check_replayable(manifest)
    env = make_env(manifest.env, manifest.start)
    replays = []
    for i, seed in enumerate(manifest.episode_seeds):
        start, length = int(tensors.starts[i]), int(tensors.lengths[i])
        frames = slice(start, start + length)
        visible = np.zeros((length, len(cells)), dtype=bool)
        decision = None
        steps = replay_steps(
            env,
            seed,
            tensors.action[frames].numpy(),
            tensors.grid[frames].numpy(),
            tensors.direction[frames].numpy(),
            f"{manifest.ref} episode {i} (seed {seed})",
        )
        for step in steps:
            if step.t == length:
                break
            base, t = step.env, step.t
            decision_x = getattr(base, "success_pos", (None,))[0]
            _, vis = base.gen_obs_grid()
            for j, cell in enumerate(cells):
                rel = base.relative_coords(*cell)
                visible[t, j] = rel is not None and bool(vis[rel[0], rel[1]])
            if decision is None and decision_x is not None and int(base.agent_pos[0]) == decision_x:
                decision = t
        replays.append(EpisodeReplay(visible, decision))
    return replays
