"""Which rule an env gets: by its class, walking ``type(env).__mro__`` to the first class served here.

An env is refused if its ``step`` is not that class's own (a subclass that changes ``step`` has rules we
have not read). MiniGrid's tasks get their rule from ``goals.py``, BabyAI's levels (``RoomGridLevel``)
from their instruction (``instructions.py``).
"""

from collections.abc import Callable

from minigrid.envs import (
    BlockedUnlockPickupEnv,
    CrossingEnv,
    DistShiftEnv,
    DoorKeyEnv,
    DynamicObstaclesEnv,
    EmptyEnv,
    FetchEnv,
    FourRoomsEnv,
    GoToDoorEnv,
    GoToObjectEnv,
    KeyCorridorEnv,
    LavaGapEnv,
    LockedRoomEnv,
    MemoryEnv,
    MultiRoomEnv,
    PlaygroundEnv,
    PutNearEnv,
    RedBlueDoorEnv,
    UnlockEnv,
    UnlockPickupEnv,
)
from minigrid.envs.babyai.core.roomgrid_level import RoomGridLevel
from minigrid.envs.obstructedmaze import ObstructedMazeEnv

from collect.experts.fullstate.goals import (
    Rule,
    fetch_rule,
    goal_rule,
    goto_rule,
    memory_rule,
    pickup_rule,
    putnear_rule,
    red_blue_rule,
    unlock_rule,
)
from collect.experts.fullstate.instructions import instruction_rule
from collect.experts.fullstate.model import Layout
from pomdp_datasets.errors import BadInputError

WFC_CLASS = "minigrid.envs.wfc.wfcenv.WFCEnv"  # matched by name: importing it needs minigrid[wfc]
REFUSED = {
    DynamicObstaclesEnv: "its obstacles move at random (not deterministic)",
    PlaygroundEnv: "it has no goal",
}


RULES: dict[type, Callable] = {
    RoomGridLevel: instruction_rule,
    EmptyEnv: goal_rule,
    FourRoomsEnv: goal_rule,
    DoorKeyEnv: goal_rule,
    CrossingEnv: goal_rule,
    LavaGapEnv: goal_rule,
    DistShiftEnv: goal_rule,
    MultiRoomEnv: goal_rule,
    LockedRoomEnv: goal_rule,
    MemoryEnv: memory_rule,
    UnlockEnv: unlock_rule,
    UnlockPickupEnv: pickup_rule,
    BlockedUnlockPickupEnv: pickup_rule,
    KeyCorridorEnv: pickup_rule,
    ObstructedMazeEnv: pickup_rule,
    FetchEnv: fetch_rule,
    GoToObjectEnv: goto_rule,
    GoToDoorEnv: goto_rule,
    PutNearEnv: putnear_rule,
    RedBlueDoorEnv: red_blue_rule,
}


def served_class(u) -> type:
    """The class in ``type(u).__mro__`` whose rule applies.

    Raises:
        BadInputError: No served class, a refused one, or a subclass that overrides ``step``.
    """
    for cls in type(u).__mro__:
        if cls in REFUSED:
            raise BadInputError(f"the full-state planner refuses {type(u).__name__}: {REFUSED[cls]}")
        if cls in RULES or f"{cls.__module__}.{cls.__qualname__}" == WFC_CLASS:
            if type(u).step is not cls.step:
                raise BadInputError(f"{type(u).__name__} overrides step() of {cls.__name__}: not served")
            return cls
    served = ", ".join(sorted(c.__name__ for c in RULES)) + ", WFCEnv"
    raise BadInputError(f"the full-state planner does not serve {type(u).__name__}; served classes: {served}")


def make_rule(u, layout: Layout) -> Rule:
    """The rule of ``u``'s task (unwrapped env, just reset or mid-episode).

    Raises:
        BadInputError: The env's class is not served (see ``served_class``).
    """
    return RULES.get(served_class(u), goal_rule)(u, layout)
