"""The task table (env x start) and ``make_env``; importing it registers our start variants with gymnasium."""

import re
from dataclasses import dataclass, field

import gymnasium
import minigrid  # noqa: F401  (registers the MiniGrid ids this table is built from)

from collect.envs.memory_starts import MEMORY_STARTS
from pomdp_datasets.errors import BadInputError, bad_choice

NAMESPACE = "PomdpIL"
MEMORY_ENTRY_POINT = "minigrid.envs:MemoryEnv"
MEMORY_ID = re.compile(r"MiniGrid-MemoryS\d+(Random)?-v0")
MEMORY_START_ENTRY_POINT = "collect.envs.memory_starts:MemoryStartEnv"


@dataclass(frozen=True)
class TaskSpec:
    """One task: a MiniGrid env and the starts it offers.

    Attributes:
        name: Our name, e.g. ``"memory-s11"``.
        env_id: MiniGrid's gymnasium id, e.g. ``"MiniGrid-MemoryS11-v0"`` (the ``default`` start).
        starts: The starts this task offers; ``"default"`` first.
        family: ``"memory"`` or ``"doorkey"``: which expert model applies.
        size: The grid's side.
        env_kwargs: The gymnasium registration's kwargs (e.g. ``size``, ``random_length``).
    """

    name: str
    env_id: str
    starts: tuple[str, ...]
    family: str
    size: int
    env_kwargs: dict = field(default_factory=dict, hash=False)

    def gym_id(self, start: str = "default") -> str:
        """The gymnasium id of this task with ``start``: MiniGrid's own id for ``default``.

        Raises:
            BadInputError: The task has no such start.
        """
        _check_start(self, start)
        if start == "default":
            return self.env_id
        return f"{NAMESPACE}/{self.env_id.removesuffix('-v0')}-{start}-v0"


def _memory_tasks() -> list[TaskSpec]:
    """One task per Memory env MiniGrid registers, ordered by size (fixed before random length)."""
    specs = []
    for spec in gymnasium.registry.values():
        if spec.entry_point != MEMORY_ENTRY_POINT or not MEMORY_ID.fullmatch(spec.id):
            continue
        size, random_length = spec.kwargs["size"], spec.kwargs.get("random_length", False)
        name = f"memory-s{size}" + ("-random" if random_length else "")
        specs.append(TaskSpec(name, spec.id, MEMORY_STARTS, "memory", size, dict(spec.kwargs)))
    return sorted(specs, key=lambda s: (s.size, s.name))


TASKS: dict[str, TaskSpec] = {
    spec.name: spec
    for spec in [TaskSpec("doorkey-8x8", "MiniGrid-DoorKey-8x8-v0", ("default",), "doorkey", 8, {"size": 8})]
    + _memory_tasks()
}
ALL_STARTS: tuple[str, ...] = tuple(dict.fromkeys(s for spec in TASKS.values() for s in spec.starts))


def task_names() -> list[str]:
    """The task names, in table order."""
    return list(TASKS)


def get_task(name: str) -> TaskSpec:
    """Look a task up by name.

    Raises:
        BadInputError: No task has that name; the message lists the valid names.
    """
    try:
        return TASKS[name]
    except (KeyError, TypeError):
        raise bad_choice("env", name, task_names()) from None


def check_start(task: str, start: str) -> None:
    """Check that ``task`` offers ``start``.

    Raises:
        BadInputError: Unknown task, or a start the task does not have; the message names the bad value,
            the task and its valid starts.
    """
    _check_start(get_task(task), start)


def _check_start(spec: TaskSpec, start: str) -> None:
    if start in spec.starts:
        return
    if start in ALL_STARTS:
        raise BadInputError(
            f"task {spec.name!r} does not have start {start!r}; valid choices: {', '.join(spec.starts)}"
        )
    raise bad_choice("start", start, spec.starts)


def make_env(task: str, start: str = "default", render_mode: str | None = None, **kwargs) -> gymnasium.Env:
    """Make the MiniGrid env of ``task`` with ``start`` applied (``gymnasium.make`` of its id).

    Args:
        task: A task name, e.g. ``"memory-s11"``.
        start: One of the task's starts; ``"default"`` is MiniGrid's own env, unchanged.
        render_mode: Passed to the env (``None``, ``"rgb_array"``, ``"human"``).
        **kwargs: Passed to ``gymnasium.make`` (env kwargs such as ``max_steps``, or ``disable_env_checker``).

    Returns:
        The env; its observations are MiniGrid's dict (``image`` (7, 7, 3), ``direction``, ``mission``).

    Raises:
        BadInputError: Unknown task or start.
    """
    return gymnasium.make(get_task(task).gym_id(start), render_mode=render_mode, **kwargs)


def _register_variants() -> None:
    for spec in TASKS.values():
        if spec.family != "memory":
            continue
        for start in spec.starts[1:]:
            env_id = spec.gym_id(start)
            if env_id not in gymnasium.registry:
                gymnasium.register(
                    id=env_id,
                    entry_point=MEMORY_START_ENTRY_POINT,
                    kwargs={**spec.env_kwargs, "start": start},
                )


_register_variants()
