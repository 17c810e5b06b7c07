"""The gymnasium env that ``lerobot-eval`` steps: one of our tasks from one start, in LeRobot's terms.

Importing this module registers :data:`GYM_ID` with gymnasium; ``gymnasium.make(GYM_ID, task=..., start=...,
max_episode_steps=...)`` builds :class:`LeRobotMiniGridEnv`.
"""

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from collect.envs import make_env
from collect.envs.registry import NAMESPACE
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.limits import MAX_EPISODES
from pomdp_datasets.seeds import eval_seeds

GYM_ID = f"{NAMESPACE}/LeRobotMiniGrid-v0"
GRID_KEY, DIRECTION_KEY = "grid", "direction"  # lerobot-eval hands them on as observation.<key>


class LeRobotMiniGridEnv(gym.Wrapper):
    """
    ## Description

    A task of `collect.envs` (``make_env(task, start)``) with the observation and info LeRobot's
    ``lerobot-eval`` reads. The observation is ``{"grid": (7, 7, 3) uint8, "direction": (1,) int64}``:
    MiniGrid's ``image`` renamed, its ``direction`` as a one-element ``Box`` (``preprocess_observation``
    would turn a scalar of each env into one row of B values), and no ``mission`` (a string, which LeRobot
    cannot batch; it is the ``task_description`` instead). ``lerobot-eval`` turns both keys into float
    ``observation.grid`` (B, 7, 7, 3) and ``observation.direction`` (B, 1).

    Seeds. ``reset(seed=s)`` resets MiniGrid with ``s`` itself, as ``eval.rollout`` does with an explicit
    seed, unless ``pomdp_eval_seed`` is set: then ``s`` is an episode index and the env resets with
    ``eval_seeds(pomdp_eval_seed, s + 1)[s]``, the seed of episode ``s`` of ``pomdp eval --seed
    pomdp_eval_seed`` (so ``lerobot-eval --seed=0 --eval.n_episodes=N`` runs its first N episodes).

    ## Action Space

    MiniGrid's ``Discrete(7)``; an action may also come as a one-element array, as ``lerobot-eval``'s
    (B, 1) actions reach each env.

    ## Rewards

    The task's own (MiniGrid's ``1 - 0.9 * step_count / max_steps`` on success, else 0).

    ## Termination

    The task's own; ``info["is_success"]`` is True on the step that ends an episode with a positive
    reward (what ``pomdp eval`` counts as success), False on every other step and after ``reset``.

    ## Registered Configurations

    One id, :data:`GYM_ID`, taking ``task``, ``start``, ``render_mode``, ``max_steps`` (the task's own
    when None) and ``pomdp_eval_seed`` as keyword arguments.
    """

    def __init__(
        self,
        task: str,
        start: str = "default",
        render_mode: str | None = None,
        max_steps: int | None = None,
        pomdp_eval_seed: int | None = None,
    ):
        kwargs = {} if max_steps is None else {"max_steps": max_steps}
        super().__init__(make_env(task, start, render_mode=render_mode, disable_env_checker=True, **kwargs))
        self.task, self.start, self.pomdp_eval_seed = task, start, pomdp_eval_seed
        image = self.env.observation_space["image"]
        self.observation_space = spaces.Dict(
            {
                GRID_KEY: spaces.Box(0, 255, image.shape, np.uint8),
                DIRECTION_KEY: spaces.Box(0, 3, (1,), np.int64),
            }
        )

    @property
    def task_description(self) -> str:
        """MiniGrid's mission string, which ``lerobot-eval`` hands the policy as its ``task``."""
        return self.env.unwrapped.mission

    def reset_seed(self, seed: int | None) -> int | None:
        """The MiniGrid reset seed for ``lerobot-eval``'s ``seed`` (see the class docstring).

        Raises:
            BadInputError: With ``pomdp_eval_seed``, a seed that is not an episode index ``pomdp eval`` can
                reach (``0 .. MAX_EPISODES - 1``).
        """
        if seed is None or self.pomdp_eval_seed is None:
            return seed
        if not 0 <= seed < MAX_EPISODES:
            raise BadInputError(
                f"bad reset seed {seed!r}; with pomdp_eval_seed it is an episode index of pomdp eval, "
                f"in 0..{MAX_EPISODES - 1:,} (lerobot-eval's --seed plus the episode)"
            )
        return eval_seeds(self.pomdp_eval_seed, seed + 1)[seed]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=self.reset_seed(seed), options=options)
        return self._observation(obs), {**info, "is_success": False}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(int(np.asarray(action).item()))
        success = bool(terminated and reward > 0)
        return self._observation(obs), reward, terminated, truncated, {**info, "is_success": success}

    def _observation(self, obs: dict) -> dict[str, np.ndarray]:
        return {
            GRID_KEY: np.asarray(obs["image"], np.uint8),
            DIRECTION_KEY: np.array([obs["direction"]], np.int64),
        }


if GYM_ID not in gym.registry:
    gym.register(id=GYM_ID, entry_point=f"{__name__}:LeRobotMiniGridEnv")
