"""The task table (MiniGrid and BabyAI env x start), ``make_env`` and ``step_limit``.

Importing this package registers the start variants with gymnasium (``PomdpIL/...`` ids), so
``gymnasium.make`` works in this process; elsewhere use ``gymnasium.make("collect.envs:<id>")``.
"""

from collect.envs.memory_starts import MEMORY_STARTS, MemoryStartEnv
from collect.envs.registry import (
    REFUSED,
    TASKS,
    TaskSpec,
    canonical_task,
    check_start,
    get_task,
    is_task,
    make_env,
    step_limit,
    task_names,
)

__all__ = [
    "MEMORY_STARTS",
    "REFUSED",
    "TASKS",
    "MemoryStartEnv",
    "TaskSpec",
    "canonical_task",
    "check_start",
    "get_task",
    "is_task",
    "make_env",
    "step_limit",
    "task_names",
]
