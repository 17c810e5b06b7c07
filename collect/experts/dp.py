"""The optimal full-state expert: shortest paths over MiniGrid's exact dynamics, planned once per layout.

The full state is the agent's pose plus what can change: which key is where (on the floor or carried) and
the door's state. States that share those form a *layer* of (cell, direction) states, solved all at once
by one backward breadth-first search (``gridbfs.solve_layer``), so ``act`` is a table lookup that is right
from any state of the layer, not only on the planned path.

The action model is MiniGrid 3.2's ``step``: forward enters an empty cell, an open door or a goal (goal:
success) and is blocked by walls, closed or locked doors and objects; pickup takes the key in front;
toggle opens a closed door, or a locked one while carrying its key, and closes an open one. Memory maps
pickup to toggle (so nothing can be picked up) and ends the episode on entering the cell next to either
choice object, so the failure cell counts as a wall.

Actions that cannot shorten a solution are left out of the search, by coupling arguments: dropping the key
(an agent that still carries it can copy the other's every move, using ``done`` where the other bumps into
the dropped key, until the other picks it up again), closing a door (likewise), and ``done``.

Layers are cached by layout (walls, door, goal and key cells): a Memory task has a handful of layouts, so
its episodes soon plan nothing; the carried-key DoorKey layers depend only on the walls and the door, so a
DoorKey episode mostly solves just the layer of its key's cell.

Every other deterministic MiniGrid task goes to the generic full-state planner (``fullstate``: A* over
the whole state, the task's end read from its env class), which plans once per episode and replans when
the env leaves its plan.
"""

import gymnasium
from minigrid.core.world_object import Door, Goal, Key, Wall
from minigrid.envs import DoorKeyEnv, MemoryEnv

from collect.envs.registry import get_task
from collect.experts.fullstate import FullStatePlanner
from collect.experts.fullstate.instructions import LEVELS, SEQUENCE_LEVELS
from collect.experts.fullstate.planner import SEQUENCE_EXPANSIONS
from collect.experts.fullstate.sequences import ONLY_THE_WINNABLE
from collect.experts.gridbfs import FORWARD, PICKUP, TOGGLE, UNREACHABLE, Layer, facing, solve_layer
from pomdp_datasets.errors import BadInputError

NONE = type(None)
CARRIED = -1
OPEN, CLOSED, LOCKED = 0, 1, 2  # MiniGrid's door state encoding
CACHE_SIZE = 4096
_DOORKEY_TYPES = frozenset({NONE, Wall, Door, Goal})
LAYER_FAMILIES = frozenset({"memory", "doorkey"})  # the layer solver's fast path; the rest: fullstate


def _family(task: str) -> str | None:
    """The task's family, ``None`` for a MiniGrid id the task table does not list (yet)."""
    try:
        return get_task(task).family
    except BadInputError:
        # Bridge until the task table lists every MiniGrid id: serve a gymnasium id as it is.
        if task.startswith("MiniGrid-") and task in gymnasium.registry:
            return None
        raise


_LEVEL_FAMILIES = frozenset(f"babyai-{level.lower()}" for level in LEVELS | SEQUENCE_LEVELS)
# BabyAI levels measured in benchmarks/babyai_check.py (MiniGrid 3.2.0, seeds from 0 within a 20-60 s budget
# a level) on which the planner failed a seed: its record there and why. Naming one with --expert dp is one
# line.
_USE_BOT = "; use --expert bot"
_NO_EXPERT = "; no expert serves it"
_TOO_LARGE = f"the search passed its cap of {SEQUENCE_EXPANSIONS:,} states"
DP_REFUSED: dict[str, str] = {
    "BabyAI-BossLevel-v0": f"it planned 33 of 41 seeds (on the others {_TOO_LARGE})" + _USE_BOT,
    "BabyAI-BossLevelNoUnlock-v0": f"it planned 38 of 45 seeds (on the others {_TOO_LARGE})" + _USE_BOT,
    "BabyAI-GoToSeq-v0": f"it planned 34 of 41 seeds (on the others {_TOO_LARGE})" + _USE_BOT,
    "BabyAI-GoToSeqS5R2-v0": f"it planned 998 of 1000 seeds (on seeds 172 and 236 {_TOO_LARGE})" + _USE_BOT,
    "BabyAI-MiniBossLevel-v0": f"it planned 64 of 70 seeds (on the others {_TOO_LARGE})" + _NO_EXPERT,
    "BabyAI-MoveTwoAcrossS8N9-v0": f"it planned 1 of 8 seeds (on the others {_TOO_LARGE})" + _USE_BOT,
    "BabyAI-OpenDoorsOrderN2Debug-v0": "it planned 352 of 1000 seeds" + ONLY_THE_WINNABLE,
    "BabyAI-OpenDoorsOrderN4Debug-v0": "it planned 322 of 1000 seeds" + ONLY_THE_WINNABLE,
    "BabyAI-PickupDistDebug-v0": "it planned 998 of 1000 seeds: seeds 981 and 984 no agent can win (the "
    "test oracle's search over env copies agrees)" + _NO_EXPERT,
    "BabyAI-Synth-v0": f"it planned 400 of 401 seeds (on seed 281 {_TOO_LARGE})" + _USE_BOT,
    "BabyAI-SynthLoc-v0": f"it planned 496 of 497 seeds (on seed 472 {_TOO_LARGE})" + _USE_BOT,
    "BabyAI-SynthS5R2-v0": f"it planned 615 of 622 seeds (on the others {_TOO_LARGE})" + _NO_EXPERT,
    "BabyAI-SynthSeq-v0": f"it planned 56 of 65 seeds (on the others {_TOO_LARGE})" + _USE_BOT,
}


def _check_level(task: str, family: str | None, refuse: bool = True) -> None:
    """Refuse a BabyAI level the planner does not serve, or (``refuse``) is measured to fail."""
    if family is None or not family.startswith("babyai-"):
        return
    env_id = get_task(task).env_id
    if family not in _LEVEL_FAMILIES:
        raise BadInputError(
            f"the dp expert does not serve {env_id}: the full-state planner has no rule for its class"
        )
    if refuse and env_id in DP_REFUSED:
        raise BadInputError(f"the dp expert does not serve {env_id}: {DP_REFUSED[env_id]}")


def _door_state(door: Door) -> int:
    return OPEN if door.is_open else (LOCKED if door.is_locked else CLOSED)


def _free_cells(types: tuple[type, ...], width: int) -> list[bool]:
    """Empty cells, with the border forced blocked so that every free cell has four neighbours."""
    free = [t is NONE for t in types]
    height = len(types) // width
    for x in range(width):
        free[x] = free[(height - 1) * width + x] = False
    for y in range(height):
        free[y * width] = free[y * width + width - 1] = False
    return free


class DPExpert:
    """Optimal expert over the full state: Memory and DoorKey by layers, every other task by A*.

    Args:
        task: A task name (or a MiniGrid gymnasium id).

    Raises:
        BadInputError: Unknown task, or a BabyAI level it is measured to fail (:data:`DP_REFUSED`).
    """

    name = "dp"

    def __init__(self, task: str, _refuse: bool = True):
        self.task = task
        self.family = _family(task)
        _check_level(task, self.family, _refuse)
        self._planner = None if self.family in LAYER_FAMILIES else FullStatePlanner()
        self._cache: dict[tuple, Layer] = {}
        self._grid = None

    @classmethod
    def measuring(cls, task: str) -> "DPExpert":
        """dp on any level it has a rule for, refused ones too: what ``benchmarks/babyai_check.py``
        measures."""
        return cls(task, _refuse=False)

    def params(self) -> dict:
        """JSON-able parameters recorded in the dataset manifest."""
        if self._planner is not None:
            return {"task": self.task, "method": "A* over the full state (shortest solution)"}
        return {"task": self.task, "method": "backward BFS over the full state (shortest solution)"}

    def reset(self, env) -> None:
        """Plan the episode that ``env`` was just reset to.

        Raises:
            BadInputError: ``env`` is not a Memory or DoorKey env, or not this task's family; or its class
                is not served by the full-state planner.
        """
        if self._planner is not None:
            return self._planner.reset(env)
        u = env.unwrapped
        self._grid = u.grid
        self._width = u.width
        if self.family == "memory" and isinstance(u, MemoryEnv):
            self._plan_memory(u)
        elif self.family == "doorkey" and isinstance(u, DoorKeyEnv):
            self._plan_doorkey(u)
        else:
            raise BadInputError(f"the dp expert for {self.task!r} cannot plan for {type(u).__name__}")

    def act(self, env, past_limit: bool = False) -> int:
        """The next action of a shortest solution from the env's current state.

        Args:
            env: The env, in the episode ``reset`` planned.
            past_limit: Ignore the step limit (``FullStatePlanner.act``): the layer solver never reads it.

        Raises:
            RuntimeError: The goal cannot be reached from this state (in the steps left, unless
                ``past_limit``).
        """
        if self._planner is not None:
            return self._planner.act(env, past_limit)
        layer, s = self._locate(env.unwrapped)
        a = layer.action[s]
        if a < 0:
            raise RuntimeError(f"dp expert: no way to the goal from state {s} of {self.task}")
        return a

    def value(self, env) -> int:
        """Steps a shortest solution takes from the env's current state (``UNREACHABLE`` if none)."""
        if self._planner is not None:
            return self._planner.value(env)
        layer, s = self._locate(env.unwrapped)
        return layer.dist[s]

    def _locate(self, u) -> tuple[Layer, int]:
        if u.grid is not self._grid:  # reset without our reset: plan now
            self.reset(u)
        x, y = u.agent_pos
        s = ((int(y) * self._width + int(x)) << 2) | int(u.agent_dir)
        if self.family == "memory":
            return self._layer, s
        if u.carrying is not None:
            loc = CARRIED
        elif u.grid.grid[self._key_cell] is self._key:
            loc = self._key_cell
        else:
            loc = self._find_key(u)
        ds = _door_state(self._door)
        layer = self._layers.get((loc, ds))
        if layer is None:
            layer = self._layers[loc, ds] = self._doorkey_layer(loc, ds)
        return layer, s

    def _remember(self, key: tuple, layer: Layer) -> None:
        if len(self._cache) >= CACHE_SIZE:
            self._cache.clear()
        self._cache[key] = layer

    # Memory.

    def _plan_memory(self, u: MemoryEnv) -> None:
        width, cells = u.width, u.grid.grid
        success = u.success_pos[1] * width + u.success_pos[0]
        failure = u.failure_pos[1] * width + u.failure_pos[0]
        types = tuple(map(type, cells))
        key = (width, types, success, failure)
        layer = self._cache.get(key)
        if layer is None:
            free = _free_cells(types, width)
            free[success] = free[failure] = False
            layer = solve_layer(width, free, [(s, 1, FORWARD) for s in facing(width, free, success)])
            self._remember(key, layer)
        self._layer = layer

    # DoorKey.

    def _plan_doorkey(self, u: DoorKeyEnv) -> None:
        width, cells = u.width, u.grid.grid
        types = tuple(map(type, cells))
        if u.carrying is None:
            self._key_cell = types.index(Key)
            self._key = cells[self._key_cell]
            types = types[: self._key_cell] + (NONE,) + types[self._key_cell + 1 :]
        else:
            self._key_cell, self._key = 0, u.carrying
        if not set(types) <= _DOORKEY_TYPES or types.count(Door) != 1 or types.count(Goal) != 1:
            raise BadInputError("the dp expert plans DoorKey layouts: walls, one door, one key, one goal")
        self._door_cell = types.index(Door)
        self._door = cells[self._door_cell]
        if not isinstance(self._key, Key) or self._key.color != self._door.color:
            raise BadInputError("the dp expert plans DoorKey layouts whose key opens the door")
        self._goal_cell = types.index(Goal)
        self._static = (width, types)
        self._free = _free_cells(types, width)
        self._layers: dict[tuple[int, int], Layer] = {}

    def _find_key(self, u: DoorKeyEnv) -> int:
        """Where the key lies now (it was dropped somewhere new)."""
        self._key_cell = tuple(map(type, u.grid.grid)).index(Key)
        self._key = u.grid.grid[self._key_cell]
        return self._key_cell

    def _doorkey_layer(self, loc: int, ds: int) -> Layer:
        """The layer with the key at cell ``loc`` (or ``CARRIED``) and the door in state ``ds``."""
        if loc == CARRIED and ds == LOCKED:
            ds = CLOSED  # the carried key opens a locked door exactly as toggle opens a closed one
        key = (self._static, loc, ds)
        layer = self._cache.get(key)
        if layer is not None:
            return layer
        width, door = self._width, self._door_cell
        free = list(self._free)
        free[door] = ds == OPEN
        if loc != CARRIED:
            free[loc] = False
        sources = [(s, 1, FORWARD) for s in facing(width, free, self._goal_cell)]
        if ds == CLOSED:
            opened = self._doorkey_layer(loc, OPEN).dist
            sources += [(s, 1 + opened[s], TOGGLE) for s in facing(width, free, door)]
        if loc != CARRIED:
            carried = self._doorkey_layer(CARRIED, ds).dist
            sources += [(s, 1 + carried[s], PICKUP) for s in facing(width, free, loc)]
        layer = solve_layer(width, free, [src for src in sources if src[1] < UNREACHABLE])
        self._remember(key, layer)
        return layer
