"""``pomdp_minigrid``: the LeRobot env config of our tasks, found by ``lerobot-eval`` as a plugin."""

import functools
from dataclasses import dataclass, field

import torch
from lerobot.configs import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.processor import ObservationProcessorStep, PolicyProcessorPipeline

from collect.envs import canonical_task, check_start, step_limit
from pomdp_datasets.errors import bad_choice, check_whole
from pomdp_datasets.limits import check_seed
from pomdp_datasets.schema import ACTION, DIRECTION, FPS, GRID, GRID_CHANNELS, VIEW_SIZE

from .env import DIRECTION_KEY, GRID_KEY, GYM_ID

ENV_TYPE = "pomdp_minigrid"
RENDER_MODES = ("rgb_array", None)


def _features() -> dict[str, PolicyFeature]:
    """The env's keys as ``dataset_to_policy_features`` types our datasets' columns."""
    return {
        GRID_KEY: PolicyFeature(type=FeatureType.STATE, shape=(VIEW_SIZE, VIEW_SIZE, GRID_CHANNELS)),
        DIRECTION_KEY: PolicyFeature(type=FeatureType.STATE, shape=(1,)),
        ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(1,)),
    }


def _features_map() -> dict[str, str]:
    return {GRID_KEY: GRID, DIRECTION_KEY: DIRECTION, ACTION: ACTION}


@functools.cache
def task_max_steps(task: str, start: str) -> int:
    """The task's own step limit (``5 * size**2`` for Memory; a BabyAI level's bound over its missions:
    :func:`~collect.envs.registry.step_limit`)."""
    return step_limit(task, start)


@dataclass
class IntegerObservationStep(ObservationProcessorStep):
    """Gives ``observation.grid`` and ``observation.direction`` back their integer dtypes.

    ``lerobot-eval``'s ``preprocess_observation`` turns every extra observation key into float32; the
    policies' batch contract (``policies/common/batch.py``) is uint8 views and int64 directions.
    """

    def observation(self, observation: dict) -> dict:
        observation = dict(observation)
        if GRID in observation:
            observation[GRID] = torch.as_tensor(observation[GRID]).round().to(torch.uint8)
        if DIRECTION in observation:
            observation[DIRECTION] = torch.as_tensor(observation[DIRECTION]).round().to(torch.int64)
        return observation

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


@EnvConfig.register_subclass(ENV_TYPE)
@dataclass
class PomdpMiniGridEnv(EnvConfig):
    """One of our tasks from one start, for ``lerobot-eval --env.type=pomdp_minigrid``.

    ``lerobot-eval`` seeds episode ``i`` (counted over all its batches) with ``--seed`` + ``i`` and hands
    that seed to the env's ``reset``; see :class:`~collect.lerobot_env.env.LeRobotMiniGridEnv` for how the
    env uses it, and ``pomdp_eval_seed`` to run ``pomdp eval``'s own episodes instead.
    """

    # The task.
    task: str = "memory-s11"
    start: str = "default"
    # Steps before truncation; None: the task's own limit (what pomdp eval uses).
    episode_length: int | None = None
    # None: MiniGrid's reset seed is lerobot-eval's. An int R: lerobot-eval's seed i is episode i of
    # `pomdp eval --seed R`.
    pomdp_eval_seed: int | None = None

    # LeRobot.
    fps: int = FPS
    # lerobot-eval records its first episodes as video: MiniGrid's full-grid picture.
    render_mode: str | None = "rgb_array"
    features: dict[str, PolicyFeature] = field(default_factory=_features)
    features_map: dict[str, str] = field(default_factory=_features_map)

    def __post_init__(self) -> None:
        self.task = canonical_task(self.task)
        check_start(self.task, self.start)
        if self.episode_length is not None:
            check_whole("--env.episode_length", self.episode_length, 1)
        if self.pomdp_eval_seed is not None:
            check_seed("--env.pomdp_eval_seed", self.pomdp_eval_seed)
        if self.render_mode not in RENDER_MODES:
            raise bad_choice("--env.render_mode", self.render_mode, RENDER_MODES)

    @property
    def package_name(self) -> str:
        """The module that registers :attr:`gym_id` (LeRobot imports it if the id is missing)."""
        return "collect.lerobot_env"

    @property
    def gym_id(self) -> str:
        return GYM_ID

    @property
    def max_steps(self) -> int:
        """The step limit: ``episode_length``, else the task's own."""
        return self.episode_length or task_max_steps(self.task, self.start)

    @property
    def gym_kwargs(self) -> dict:
        return {
            "task": self.task,
            "start": self.start,
            "render_mode": self.render_mode,
            "max_steps": self.episode_length,
            "pomdp_eval_seed": self.pomdp_eval_seed,
            # MiniGrid registers max_episode_steps=None; lerobot-eval reads the TimeLimit's limit.
            "max_episode_steps": self.max_steps,
        }

    def get_env_processors(self):
        """The env-side pipelines: integer dtypes back on the way in, nothing on the way out."""
        return PolicyProcessorPipeline(steps=[IntegerObservationStep()]), PolicyProcessorPipeline(steps=[])
