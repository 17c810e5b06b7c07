"""MiniGrid's and BabyAI's gymnasium ids as tasks: the rule that names them, their family and suite, and
why some are not served.

Every ``MiniGrid-*`` and ``BabyAI-*`` id of gymnasium's registry becomes a task, named by one rule
(:func:`short_name`), or is refused with its reason (:func:`refusal`): the toolkit serves the tasks whose
episode a plan made at reset can solve, so the env must be deterministic, have a success condition, and
build here. Every BabyAI level is served as a task; which expert serves it is the expert's to say.
"""

import re

import gymnasium
import minigrid  # noqa: F401  (registers the ids this module reads)

PREFIX = "MiniGrid-"
BABYAI_PREFIX = "BabyAI-"
SUITES = {"minigrid": PREFIX, "babyai": BABYAI_PREFIX}  # suite -> the prefix of its ids
# A hyphen goes before each size token glued to a word: MemoryS17Random -> memory-s17-random.
_SIZE_TOKEN = re.compile(r"(?<=[a-z0-9])(?=[SNR]\d|Random)")

# env class name -> why its ids are refused. Checked against minigrid 3.2.0's sources.
REFUSED_CLASSES: dict[str, str] = {
    "DynamicObstaclesEnv": "stochastic: its obstacles move at random every step; no plan made at reset holds",
    "PlaygroundEnv": "it has no goal: no action is ever rewarded and episodes end only at max_steps",
    **{
        f"WFC{name}Env": "minigrid 3.2.0's wheel ships without the WFC pattern images: its envs cannot build"
        for name in (
            "MazeSimple",
            "DungeonMazeScaled",
            "RoomsFabric",
            "ObstaclesBlackdots",
            "ObstaclesAngular",
            "ObstaclesHogs3",
        )
    },
}
FAMILIES = {"MemoryEnv": "memory", "DoorKeyEnv": "doorkey"}
SUPERSEDED = (
    "superseded by {v1}: the v0 generator can put a blocking ball on the box that holds the key, so some "
    "of its episodes cannot be solved (fixed in v1, Farama-Foundation/Minigrid#334)"
)


def suite(env_id: str) -> str:
    """``"minigrid"`` or ``"babyai"``, by the id's prefix.

    Raises:
        ValueError: Neither prefix.
    """
    for name, prefix in SUITES.items():
        if env_id.startswith(prefix):
            return name
    raise ValueError(f"{env_id!r} is neither a MiniGrid nor a BabyAI id")


def short_name(env_id: str) -> str:
    """Our name for an id: without ``MiniGrid-`` and ``-v0``, lower case, a hyphen before each size token
    (``S<n>``, ``N<n>``, ``R<n>``, ``Random``) glued to a word; a BabyAI id keeps ``babyai-`` in front.

    ``MiniGrid-MemoryS11-v0`` -> ``memory-s11``, ``MiniGrid-DoorKey-8x8-v0`` -> ``doorkey-8x8``,
    ``MiniGrid-KeyCorridorS3R1-v0`` -> ``keycorridor-s3-r1``, ``MiniGrid-ObstructedMaze-1Q-v1`` ->
    ``obstructedmaze-1q-v1``, ``BabyAI-GoToLocalS8N7-v0`` -> ``babyai-gotolocal-s8-n7``.
    """
    body = env_id.removeprefix(PREFIX).removesuffix("-v0")
    if body.startswith(BABYAI_PREFIX):
        return "babyai-" + _SIZE_TOKEN.sub("-", body.removeprefix(BABYAI_PREFIX)).lower()
    return _SIZE_TOKEN.sub("-", body).lower()


def env_class(spec: gymnasium.envs.registration.EnvSpec) -> str:
    """The class name of a registration's entry point (``minigrid.envs:DoorKeyEnv`` -> ``DoorKeyEnv``)."""
    entry = spec.entry_point
    return entry.rpartition(":")[2] if isinstance(entry, str) else entry.__name__


def refusal(spec: gymnasium.envs.registration.EnvSpec) -> str | None:
    """Why the toolkit does not serve this registration, or None: its class is refused
    (:data:`REFUSED_CLASSES`), or it is an ObstructedMaze ``-v0`` whose ``-v1`` is registered."""
    v1 = spec.id.removesuffix("-v0") + "-v1"
    if spec.id.startswith(f"{PREFIX}ObstructedMaze") and spec.id.endswith("-v0") and v1 in gymnasium.registry:
        return SUPERSEDED.format(v1=v1)
    return REFUSED_CLASSES.get(env_class(spec))


def family(class_name: str, env_id: str = PREFIX) -> str:
    """The family of an env class: ``memory``, ``doorkey`` or the class name without ``Env`` and any
    ``_variant`` suffix, lower case (``ObstructedMaze_Full_V1`` -> ``obstructedmaze``); a BabyAI level's
    family is ``babyai-`` and its class (``BabyAI-GoToLocalS8N7-v0`` -> ``babyai-gotolocal``)."""
    if env_id.startswith(BABYAI_PREFIX):
        return "babyai-" + class_name.lower()
    return FAMILIES.get(class_name, class_name.removesuffix("Env").partition("_")[0].lower())


def _natural(env_id: str) -> list:
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", env_id)]


def minigrid_specs(prefix: str = PREFIX) -> list[gymnasium.envs.registration.EnvSpec]:
    """Every ``MiniGrid-*`` registration (or those with ``prefix``), ordered by id, numbers by value (``S7``
    before ``S11``)."""
    specs = (s for s in gymnasium.registry.values() if s.id.startswith(prefix))
    return sorted(specs, key=lambda s: _natural(s.id))


def babyai_specs() -> list[gymnasium.envs.registration.EnvSpec]:
    """Every ``BabyAI-*`` registration, ordered as :func:`minigrid_specs`."""
    return minigrid_specs(BABYAI_PREFIX)


__all__ = [
    "BABYAI_PREFIX",
    "FAMILIES",
    "PREFIX",
    "REFUSED_CLASSES",
    "SUITES",
    "babyai_specs",
    "env_class",
    "family",
    "minigrid_specs",
    "refusal",
    "short_name",
    "suite",
]
