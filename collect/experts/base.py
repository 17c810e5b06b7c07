"""The expert interface and the expert registry (``make_expert``)."""

import importlib
import inspect
from typing import Protocol, runtime_checkable

from collect.envs.registry import get_task
from pomdp_datasets.errors import bad_choice


@runtime_checkable
class Expert(Protocol):
    """A policy that may read the env's full state.

    ``reset`` is called once right after ``env.reset(seed=...)`` and plans the episode; ``act`` then gives
    the next action from the env's current state, whatever actions were taken since (a learner's, in a
    mixture). ``env`` may be the gymnasium env or its ``.unwrapped``.
    """

    name: str

    def reset(self, env) -> None: ...

    def act(self, env) -> int: ...

    def params(self) -> dict:
        """JSON-able parameters, recorded in the dataset manifest."""
        ...


# name -> "module:attribute" of a factory called as factory(task, **params); imported on first use, so an
# expert module may import this one. A new expert joins with one line here (or register_expert).
EXPERTS: dict[str, str] = {
    "dp": "collect.experts.dp:DPExpert",
    "a2d": "collect.experts.a2d:A2DExpert",
    "bot": "collect.experts.bot:BotExpert",
}


def register_expert(name: str, factory: str) -> None:
    """Add an expert: ``factory`` is ``"module:attribute"``, called as ``factory(task, **params)``."""
    EXPERTS[name] = factory


def expert_names() -> list[str]:
    """The registered expert names."""
    return list(EXPERTS)


def make_expert(name: str, task: str, **params) -> Expert:
    """Make expert ``name`` for ``task``.

    Args:
        name: An expert name (see ``expert_names()``).
        task: A task name (see ``collect.envs.task_names()``).
        **params: The expert's own parameters.

    Returns:
        The expert, ready for ``reset(env)``.

    Raises:
        BadInputError: Unknown expert, task or parameter.
    """
    if name not in EXPERTS:
        raise bad_choice("expert", name, expert_names())
    get_task(task)
    module, _, attribute = EXPERTS[name].partition(":")
    factory = getattr(importlib.import_module(module), attribute)
    accepted = [p for p in inspect.signature(factory).parameters if p != "task"]
    for key in params:
        if key not in accepted:
            raise bad_choice(f"{name} expert parameter", key, accepted)
    return factory(task, **params)
