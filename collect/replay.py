"""Replay a stored episode in its env from its reset seed, checking every view against the stored one.

A dataset keeps T frames per episode, each the observation its action was chosen from; the observation
after the last action is not stored. Replaying the stored actions from the episode's reset seed gives
back those T and the final one. A replayed view or direction that differs from the stored one (another
MiniGrid version, another start, damaged data) is an error, never a silently different episode.
"""

from collections.abc import Iterator
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from minigrid.minigrid_env import MiniGridEnv

from pomdp_datasets.episode import Episode
from pomdp_datasets.errors import BadInputError, PomdpError
from pomdp_datasets.manifest import Manifest

# The manifest ``extra`` key of a version whose actions are an expert's labels of the states a learner's
# actions led to (``pomdp dagger``), not the actions taken: its episodes cannot be replayed.
LABELLED = "dagger"


class ReplayMismatch(PomdpError):
    """A replayed episode differs from the stored one."""


def check_replayable(manifest: Manifest) -> None:
    """Refuse, in one line, a version whose stored actions are not the actions taken (:data:`LABELLED`).

    Raises:
        BadInputError: ``manifest`` is such a version.
    """
    if LABELLED in manifest.extra:
        raise BadInputError(
            f"{manifest.ref} cannot be replayed: its actions are the dp expert's labels of the states a "
            "learner's actions led to (a pomdp dagger version), not the actions taken"
        )


@dataclass(frozen=True)
class ReplayStep:
    """The env at step ``t`` of a replay: before action ``t``, or after the last action when ``t == T``.

    Attributes:
        t: The step, 0 .. T.
        observation: MiniGrid's observation there (``image``, ``direction``, ``mission``).
        env: The unwrapped env, in that state until the next step is drawn from the replay.
        reward: What the action that led here returned (0.0 at ``t == 0``).
        terminated: Whether that action ended the episode (False at ``t == 0``).
        truncated: Whether that action hit the env's step limit (False at ``t == 0``).
    """

    t: int
    observation: dict
    env: MiniGridEnv
    reward: float = 0.0
    terminated: bool = False
    truncated: bool = False


@dataclass(frozen=True)
class ReplayedEpisode:
    """A whole replayed episode, as Minari lays one out: T+1 observations, T of everything else.

    Attributes:
        image: (T+1, 7, 7, 3) uint8 views; the first T equal the stored ones.
        direction: (T+1,) int64 agent directions.
        mission: The T+1 mission strings.
        reward: (T,) float32 rewards, equal to the stored ones.
        terminated: (T,) bool.
        truncated: (T,) bool; ``terminated | truncated`` equals the stored ``done``.
    """

    image: np.ndarray
    direction: np.ndarray
    mission: list[str]
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


def replay_steps(
    env: gym.Env,
    seed: int,
    actions: np.ndarray,
    grid: np.ndarray,
    direction: np.ndarray,
    where: str,
) -> Iterator[ReplayStep]:
    """Reset ``env`` to ``seed`` and take the stored actions: the state before each, and after the last.

    Args:
        env: The episode's env (``collect.envs.make_env`` of its task and start).
        seed: The episode's reset seed.
        actions: (T,) the stored actions.
        grid: (T, 7, 7, 3) the stored views, one before each action.
        direction: (T,) the stored directions.
        where: What the episode is, for errors (``"NAME@rN episode 3 (seed 42)"``).

    Yields:
        T+1 steps, ``t`` = 0 .. T; each view before an action is checked before it is yielded.

    Raises:
        ReplayMismatch: A replayed view or direction differs from the stored one, or the episode ends
            before its last stored action.
    """
    length = len(actions)
    obs, _ = env.reset(seed=int(seed))
    base = env.unwrapped
    step = ReplayStep(0, obs, base)
    for t in range(length):
        if step.terminated or step.truncated:
            raise ReplayMismatch(f"{where}: the replay ended after step {t - 1} of {length}")
        _check_view(step.observation, grid[t], direction[t], where, t)
        yield step
        obs, reward, terminated, truncated, _ = env.step(int(actions[t]))
        step = ReplayStep(t + 1, obs, base, float(reward), bool(terminated), bool(truncated))
    yield step


def _check_view(obs: dict, grid: np.ndarray, direction: int, where: str, t: int) -> None:
    if not np.array_equal(obs["image"], grid):
        raise ReplayMismatch(
            f"{where}: the replayed view at step {t} differs from the stored one "
            "(data changed, or another MiniGrid version?)"
        )
    if int(obs["direction"]) != int(direction):
        raise ReplayMismatch(
            f"{where}: the replayed direction at step {t} is {int(obs['direction'])}, "
            f"the stored one {int(direction)}"
        )


def replay_episode(env: gym.Env, episode: Episode, where: str) -> ReplayedEpisode:
    """Replay a stored episode whole: its T views checked, its final observation recovered.

    Args:
        env: The episode's env.
        episode: The stored episode.
        where: What the episode is, for errors.

    Raises:
        ReplayMismatch: A view, direction, mission, reward or end of episode differs from the stored one.
    """
    steps = list(replay_steps(env, episode.seed, episode.action, episode.grid, episode.direction, where))
    missions = [str(step.observation["mission"]) for step in steps]
    if missions[0] != episode.task:
        raise ReplayMismatch(f"{where}: the replayed mission {missions[0]!r} is not {episode.task!r}")
    replayed = ReplayedEpisode(
        image=np.stack([step.observation["image"] for step in steps]),
        direction=np.array([step.observation["direction"] for step in steps], dtype=np.int64),
        mission=missions,
        reward=np.array([step.reward for step in steps[1:]], dtype=np.float32),
        terminated=np.array([step.terminated for step in steps[1:]], dtype=bool),
        truncated=np.array([step.truncated for step in steps[1:]], dtype=bool),
    )
    if not np.array_equal(replayed.reward, np.asarray(episode.reward, dtype=np.float32)):
        raise ReplayMismatch(f"{where}: the replayed rewards differ from the stored ones")
    if not np.array_equal(replayed.terminated | replayed.truncated, np.asarray(episode.done, dtype=bool)):
        raise ReplayMismatch(f"{where}: the replay ends at another step than the stored episode")
    return replayed
