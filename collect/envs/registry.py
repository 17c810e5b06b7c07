"""The task table (env x start), built from gymnasium's registry, and ``make_env``; importing it registers
our start variants with gymnasium.

Every ``MiniGrid-*`` and ``BabyAI-*`` id is a task, named by :func:`~collect.envs.minigrid_ids.short_name`;
a task is looked up by that name or by its id. The ids the toolkit cannot serve stay out of the table, with
their reason (:data:`REFUSED`), so naming one says why in one line.
"""

import contextlib
import difflib
import io
import warnings
from dataclasses import dataclass, field

import gymnasium

from collect.envs.memory_starts import MEMORY_STARTS
from collect.envs.minigrid_ids import (
    SUITES,
    babyai_specs,
    env_class,
    family,
    minigrid_specs,
    refusal,
    short_name,
    suite,
)
from pomdp_datasets.errors import BadInputError, bad_choice

NAMESPACE = "PomdpIL"
MEMORY_START_ENTRY_POINT = "collect.envs.memory_starts:MemoryStartEnv"
NEAREST = 3  # how many names a bad --env suggests


@dataclass(frozen=True)
class TaskSpec:
    """One task: a MiniGrid env and the starts it offers.

    Attributes:
        name: Our name, e.g. ``"memory-s11"`` (the id's short name).
        env_id: MiniGrid's gymnasium id, e.g. ``"MiniGrid-MemoryS11-v0"`` (the ``default`` start).
        starts: The starts this task offers; ``"default"`` first. Only Memory has others.
        family: ``"memory"``, ``"doorkey"`` or the env class's name in lower case without ``Env``
            (``babyai-`` and the level's class for a BabyAI level).
        size: The registration's ``size`` (the grid's side), or None where it takes none.
        env_kwargs: The gymnasium registration's kwargs (e.g. ``size``, ``random_length``).
        suite: ``"minigrid"`` or ``"babyai"``.
    """

    name: str
    env_id: str
    starts: tuple[str, ...]
    family: str
    size: int | None
    env_kwargs: dict = field(default_factory=dict, hash=False)
    suite: str = "minigrid"

    def gym_id(self, start: str = "default") -> str:
        """The gymnasium id of this task with ``start``: MiniGrid's own id for ``default``.

        Raises:
            BadInputError: The task has no such start.
        """
        _check_start(self, start)
        if start == "default":
            return self.env_id
        return f"{NAMESPACE}/{self.env_id.removesuffix('-v0')}-{start}-v0"


def _build_table() -> tuple[dict[str, TaskSpec], dict[str, str]]:
    tasks, refused = {}, {}
    for spec in minigrid_specs() + babyai_specs():
        why = refusal(spec)
        if why is not None:
            refused[spec.id] = why
            continue
        kind = family(env_class(spec), spec.id)
        starts = MEMORY_STARTS if kind == "memory" else ("default",)
        name = short_name(spec.id)
        size = spec.kwargs.get("size", spec.kwargs.get("room_size"))
        tasks[name] = TaskSpec(name, spec.id, starts, kind, size, dict(spec.kwargs), suite(spec.id))
    return tasks, refused


TASKS, REFUSED = _build_table()
_LOOKUP: dict[str, TaskSpec] = {
    key.lower(): spec for spec in TASKS.values() for key in (spec.name, spec.env_id)
}
_REFUSED_LOOKUP: dict[str, str] = {
    key.lower(): env_id for env_id in REFUSED for key in (env_id, short_name(env_id))
}
ALL_STARTS: tuple[str, ...] = tuple(dict.fromkeys(s for spec in TASKS.values() for s in spec.starts))


def task_names(suite: str | None = None) -> list[str]:
    """The task names, in table order (MiniGrid's ids, then BabyAI's); only ``suite``'s where given.

    Raises:
        BadInputError: An unknown suite.
    """
    if suite is not None and suite not in SUITES:
        raise bad_choice("suite", suite, SUITES)
    return [name for name, spec in TASKS.items() if suite in (None, spec.suite)]


def is_task(name: object) -> bool:
    """Whether ``name`` names a served task (by our name or MiniGrid's id)."""
    return isinstance(name, str) and name.lower() in _LOOKUP


def get_task(name: str) -> TaskSpec:
    """Look a task up by our name or MiniGrid's id (either case).

    Raises:
        BadInputError: An id the toolkit does not serve (the line says why), or no task by that name;
            either line names the nearest valid tasks.
    """
    key = name.lower() if isinstance(name, str) else None
    if key in _LOOKUP:
        return _LOOKUP[key]
    nearest = _nearest(name if key else None) or "none"
    hint = f"nearest valid: {nearest} ({len(TASKS)} tasks: pomdp tasks lists them)"
    if key in _REFUSED_LOOKUP:
        env_id = _REFUSED_LOOKUP[key]
        named = f"{name!r}" if name == env_id else f"{name!r} ({env_id})"
        raise BadInputError(f"env {named} is not served: {REFUSED[env_id]}; {hint}")
    raise BadInputError(f"unknown env {name!r}; {hint}")


def _nearest(name: str | None) -> str:
    """Up to ``NEAREST`` served tasks closest to ``name``, as ids where it is one, else as our names."""
    key = name.lower() if name else None
    candidates = list(_LOOKUP)
    nearest = difflib.get_close_matches(key or "", candidates, n=4 * NEAREST, cutoff=0.4)
    nearest += [k for k in candidates if key and key in k]
    # Answer in the same terms as asked: ours start "babyai-" in lower case, BabyAI's ids "BabyAI-".
    by_id = bool(key) and (key.startswith("minigrid-") or name.startswith(tuple(SUITES.values())))
    named = dict.fromkeys(_LOOKUP[k].env_id if by_id else _LOOKUP[k].name for k in nearest)
    return ", ".join(list(named)[:NEAREST])


def canonical_task(name: str) -> str:
    """Our name for a task named by either name (``MiniGrid-DoorKey-8x8-v0`` -> ``doorkey-8x8``).

    Raises:
        BadInputError: As :func:`get_task`.
    """
    return get_task(name).name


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


# A BabyAI instruction needs at most 8 navigations: a sequence of two "and" pairs of "put next" (2 each).
BABYAI_MOST_NAVIGATIONS = 8


def step_limit(task: str, start: str = "default") -> int:
    """The most steps an episode of ``task`` can run before it is truncated.

    A MiniGrid task's limit is fixed (``5 * size**2`` for Memory). A BabyAI level sets its own at each
    reset from its instruction (``room_size**2 * rooms`` for each navigation the instruction needs), so its
    bound is that for the most navigations an instruction can need; each episode's own limit is its env's
    ``max_steps`` after reset.

    Raises:
        BadInputError: Unknown task or start.
    """
    spec = get_task(task)
    with warnings.catch_warnings():  # gymnasium's "out of date" note on a v0 id that has a v1
        warnings.simplefilter("ignore", DeprecationWarning)
        env = make_env(spec.name, start)
    try:
        u = env.unwrapped
        if spec.suite == "babyai" and not u.fixed_max_steps:
            return BABYAI_MOST_NAVIGATIONS * u.room_size**2 * u.num_rows * u.num_cols
        return int(u.max_steps)
    finally:
        env.close()


def make_env(task: str, start: str = "default", render_mode: str | None = None, **kwargs) -> gymnasium.Env:
    """Make the MiniGrid env of ``task`` with ``start`` applied (``gymnasium.make`` of its id).

    Args:
        task: A task name or MiniGrid id, e.g. ``"memory-s11"`` or ``"MiniGrid-MemoryS11-v0"``.
        start: One of the task's starts; ``"default"`` is MiniGrid's own env, unchanged.
        render_mode: Passed to the env (``None``, ``"rgb_array"``, ``"human"``).
        **kwargs: Passed to ``gymnasium.make`` (env kwargs such as ``max_steps``, or ``disable_env_checker``).

    Returns:
        The env; its observations are MiniGrid's dict (``image`` (7, 7, 3), ``direction``, ``mission``). A
        BabyAI level comes wrapped in :class:`QuietGeneration`.

    Raises:
        BadInputError: Unknown task or start.
    """
    spec = get_task(task)
    env = gymnasium.make(spec.gym_id(start), render_mode=render_mode, **kwargs)
    return QuietGeneration(env) if spec.suite == "babyai" else env


class QuietGeneration(gymnasium.Wrapper):
    """A BabyAI level whose ``reset`` does not print: its generator prints a line to stdout each time it
    rejects a layout ("Sampling rejected: unreachable object"), which would mix into a command's output.
    Nothing else changes (same observations, same seeds)."""

    def reset(self, **kwargs):
        with contextlib.redirect_stdout(io.StringIO()):
            return self.env.reset(**kwargs)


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
