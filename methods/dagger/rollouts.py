"""DAgger's labelled rollouts: a learner (or the expert) acts, the full-state expert labels every frame.

In each step of an episode the ``dp`` expert says what it would do from the env's full state, which is
the frame's action (its label); the env is then stepped with the expert's action with chance ``beta``
and with the learner's otherwise (Ross et al.'s mixture ``beta * expert + (1 - beta) * learner``). So
the frames are the states the learner's own actions lead to, each labelled by the expert: a stored
episode's actions are the labels, not the actions taken (its views follow the actions taken). Where the
learner has spent so many steps that the expert cannot succeed in the steps left, the label is the
expert's action with the step limit lifted; where no success is reachable at all, the episode is cut
there (recorded as truncated).

A learner that is lost can wander until the env's step limit (1,152 steps on BabyAI's GoToObjMazeS4,
where the expert needs ~13): ``cap`` cuts an episode after a multiple of the expert's shortest solution
from its reset, which keeps a round's data near the size of the expert's.

Episodes run in lockstep batches, the learner acting on all of a batch's envs at once; an env whose
episode has ended is parked (not stepped again) until the batch is done, as in ``eval.rollout``. The
mixture's draws and the learner's sampled actions come from one seeded stream per run, so the same
seeds give the same frames.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from collect.envs import make_env
from collect.experts import make_expert
from collect.recorder import EpisodeRecorder
from policies.common.batch import env_step_batch
from pomdp_datasets.episode import EpisodeBatch
from pomdp_datasets.schema import FPS

BATCH = 16  # envs stepped together


@dataclass(frozen=True)
class Labelled:
    """A round's rollouts: the episodes (labels as actions) and what happened in them.

    Attributes:
        episodes: The episodes, in seed order.
        successes: Episodes that reached the goal.
        learner_steps: Steps in which the learner's action was taken.
        agreed: Of those, steps in which it was the expert's label too.
    """

    episodes: EpisodeBatch
    successes: int
    learner_steps: int
    agreed: int

    def stats(self) -> dict:
        frames = int(self.episodes.lengths.sum())
        return {
            "episodes": len(self.episodes.lengths),
            "frames": frames,
            "success_rate": self.successes / len(self.episodes.lengths),
            "mean_length": frames / len(self.episodes.lengths),
            "learner_steps": self.learner_steps,
            "learner_agreed_with_label": self.agreed / self.learner_steps if self.learner_steps else None,
        }


def labelled_rollouts(
    task: str,
    start: str,
    seeds: Sequence[int],
    policy=None,
    beta: float = 1.0,
    sample: bool = False,
    seed: int = 0,
    cap: float | None = None,
    on_finished: Callable[[int], object] | None = None,
) -> Labelled:
    """One episode per seed, the expert labelling every frame (module docstring).

    Args:
        task: Task name.
        start: Named start.
        seeds: Reset seeds, one episode each.
        policy: The learner (a ``PomdpPolicy``); None: the expert acts throughout (``beta`` must be 1).
        beta: Per-step chance that the expert's action is taken.
        sample: Sample the learner's actions from its softmax (else greedy).
        seed: Seed of the mixture's draws and the learner's samples.
        cap: Cut an episode (recorded as truncated) after ``cap`` times the steps of the expert's shortest
            solution from its reset; None: run to the env's end.
        on_finished: Called with the number of episodes just ended (a progress bar's ``update``).

    Raises:
        ValueError: No learner and ``beta`` below 1, or no seeds.
    """
    if policy is None and beta != 1:
        raise ValueError(f"beta {beta} needs a learner to take the other steps")
    if not seeds:
        raise ValueError("labelled_rollouts needs at least one seed")
    mixture = _Mixture(
        policy,
        beta,
        sample,
        cap,
        np.random.default_rng(seed),
        torch.Generator().manual_seed(seed),
        float(getattr(policy.config, "fps", FPS)) if policy is not None else FPS,
    )
    size = min(BATCH, len(seeds))
    recorders = [EpisodeRecorder(make_env(task, start)) for _ in range(size)]
    experts = [make_expert("dp", task) for _ in range(size)]
    episodes, counts = [], np.zeros(3, np.int64)  # successes, learner steps, agreed
    for first in range(0, len(seeds), size):
        chunk = [int(s) for s in seeds[first : first + size]]
        episodes.extend(_run_batch(recorders[: len(chunk)], experts, chunk, mixture, counts))
        if on_finished is not None:
            on_finished(len(chunk))
    batch = EpisodeBatch.from_episodes(episodes)
    return Labelled(batch, int(counts[0]), int(counts[1]), int(counts[2]))


@dataclass(frozen=True)
class _Mixture:
    """Who acts in a round's rollouts, and the seeded streams of its draws."""

    policy: object
    beta: float
    sample: bool
    cap: float | None
    rng: np.random.Generator
    generator: torch.Generator
    fps: float


def _run_batch(recorders, experts, seeds: list[int], mixture: _Mixture, counts: np.ndarray) -> list:
    """One lockstep batch, an episode per seed; ``counts`` (successes, learner steps, agreed) grows."""
    policy, cap = mixture.policy, mixture.cap
    n = len(seeds)
    obs = [recorder.reset(seed=s)[0] for recorder, s in zip(recorders, seeds, strict=True)]
    bases = [recorder.unwrapped for recorder in recorders]
    for expert, base in zip(experts, bases, strict=False):
        expert.reset(base)
    limits = [
        math.inf if cap is None else math.ceil(cap * e.value(b)) for e, b in zip(experts, bases, strict=False)
    ]
    if policy is not None:
        policy.eval()
        policy.reset()
    active = np.ones(n, bool)
    step = 0
    while active.any():
        learner = None if policy is None else _learner_actions(mixture, obs, step)
        step += 1
        for i in np.flatnonzero(active):
            label = _label(experts[i], bases[i])
            if label is None:  # no success is reachable from here at all: the episode ends here
                recorders[i].cut()
                active[i] = False
                continue
            action = label
            if learner is not None and mixture.rng.random() >= mixture.beta:
                action = int(learner[i])
                counts[1] += 1
                counts[2] += action == label
            obs[i], reward, terminated, truncated, _ = recorders[i].step(action, label=label)
            if terminated or truncated:
                active[i] = False
                counts[0] += bool(terminated and reward > 0)
            elif step >= limits[i]:
                recorders[i].cut()
                active[i] = False
    return [recorder.pop_episode() for recorder in recorders]


def _label(expert, base) -> int | None:
    """The expert's action from the env's state; where the learner has spent so many steps that no
    success fits in the steps left, the action of a shortest solution past the step limit (what the
    learner should have done, still); None where no success is reachable at all."""
    try:
        return int(expert.act(base))
    except RuntimeError:
        pass
    try:
        return int(expert.act(base, past_limit=True))
    except RuntimeError:
        return None


@torch.no_grad()
def _learner_actions(mixture: _Mixture, obs: list[dict], step: int) -> np.ndarray:
    """The learner's action for every env of the batch (parked ones included: their actions are unused,
    and the policy keeps one history per env slot)."""
    view = {
        "image": np.stack([o["image"] for o in obs]),
        "direction": np.array([o["direction"] for o in obs], np.int64),
        "mission": [o["mission"] for o in obs],
    }
    logits = mixture.policy.select_action_logits(env_step_batch(view, step, mixture.fps, "cpu"))
    if mixture.sample:
        return torch.multinomial(logits.softmax(-1), 1, generator=mixture.generator).view(-1).numpy()
    return logits.argmax(-1).numpy()
