"""Memory's cue window: how many frames before the choice the cue was last in view, per dataset episode.

It is why a 5-frame stack cannot solve Memory S11 from the start room; ``reproduce encoders`` adds it to a
Memory study's summary.
"""

import numpy as np

from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.store import LocalStore

from .curves import seed_stats
from .replay import replay_episodes
from .rollout import cue_cell


def task_cue_cell(manifest: Manifest) -> tuple[int, int]:
    """The cue cell of a Memory version's task."""
    from collect.envs import make_env

    return cue_cell(make_env(manifest.env, manifest.start).unwrapped)


def cue_window(manifest: Manifest, store: LocalStore, stack: int = 5) -> dict:
    """How far the Memory cue is behind the decision in the dataset's own episodes.

    Replays each episode's actions (:mod:`.replay`); the cue counts as seen at a step when its cell is in
    the agent's observed (unoccluded) view. The decision is the first step in the column east of the
    hallway's end, between the two objects, where the agent turns toward one of them. A ``k``-frame stack
    holds the cue at the decision only if ``k >= decision - last_seen + 1``, counting steps up to the
    decision (a look after it does not help).
    """
    tensors = EpisodeTensors.from_folder(store.path(manifest.ref))
    needed = []
    for replay in replay_episodes(manifest, tensors, [task_cue_cell(manifest)]):
        if replay.decision is None:
            continue
        sightings = np.flatnonzero(replay.visible[: replay.decision + 1, 0])
        if sightings.size:
            needed.append(replay.decision - int(sightings[-1]) + 1)
    needed = np.array(needed)
    share = float((needed <= stack).mean()) if len(needed) else float("nan")
    low, high, median = int(needed.min()), int(needed.max()), float(np.median(needed))
    text = (
        f"Replaying the {len(needed)} dataset episodes: the cue was last in the (unoccluded) view "
        f"{low - 1}-{high - 1} steps (median {median - 1:.0f}) before the decision step (between the "
        f"two objects), so a stack needs at least {low} frames (median {median:.0f}) to see it there. "
        f"A {stack}-frame stack holds the cue at the decision in {share:.0%} of them; in the others it "
        "must guess the side, as single-state does (50%)."
    )
    # A stack of k frames holds the cue at the choice in share(k) of the episodes and guesses the rest, so
    # no k-frame policy can beat share(k) + (1 - share(k)) / 2 there: success against k without training.
    by_k = {k: float((needed <= k).mean()) for k in range(1, high + 2)} if len(needed) else {}
    rows = [f"| {k} | {v:.0%} | {v + (1 - v) / 2:.0%} |" for k, v in by_k.items()]
    text += (
        "\n\n| stack k | episodes whose stack holds the cue at the choice | best success possible |\n"
        "|---|---|---|\n" + "\n".join(rows)
    )
    return {
        "cue_window": {
            "frames_needed": seed_stats([float(x) for x in needed]),
            "stack": stack,
            "share_stack_sees_cue": share,
            "share_by_stack_size": by_k,
            "text": text,
        }
    }


def task_analysis(task: str):
    """The task's extra analysis for :func:`run_study` (Memory: :func:`cue_window`), or None."""
    return cue_window if task.startswith("memory") else None
