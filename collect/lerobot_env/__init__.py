"""A LeRobot env plugin for our tasks: ``lerobot-eval --env.type=pomdp_minigrid``.

Importing this package registers the env config ``pomdp_minigrid`` with LeRobot's ``EnvConfig`` and its
gymnasium id :data:`GYM_ID`. ``lerobot-eval`` imports it given
``--env.discover_packages_path=collect.lerobot_env`` (it must be a package: LeRobot's ``load_plugin``
walks the submodules of what it imports); the policies come from ``--discover_packages_path=policies``::

    lerobot-eval --discover_packages_path=policies --env.discover_packages_path=collect.lerobot_env \\
        --env.type=pomdp_minigrid --env.task=memory-s11 --env.start=left_room \\
        --policy.path=RUN/final --eval.n_episodes=100 --eval.batch_size=10
"""

from .config import ENV_TYPE, IntegerObservationStep, PomdpMiniGridEnv, task_max_steps
from .env import GYM_ID, LeRobotMiniGridEnv

__all__ = [
    "ENV_TYPE",
    "GYM_ID",
    "IntegerObservationStep",
    "LeRobotMiniGridEnv",
    "PomdpMiniGridEnv",
    "task_max_steps",
]
