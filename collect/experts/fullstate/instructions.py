"""BabyAI levels: the end of an episode read from the level's instruction (``env.instrs``) and its verifier.

``RoomGridLevel.step`` is MiniGrid's step, then ``instrs.verify(action)`` (minigrid 3.2's
``envs/babyai/core/verifier.py``, without "done actions"). The planner serves one action instruction:

* go to (``GoToInstr``): any step after which the cell in front is one of the described objects' cells
  wins. Those cells are fixed at reset (the verifier moves them only on a drop, to where the objects are,
  and a described object cannot move before it is faced, which already wins);
* pick up (``PickupInstr``): a pickup with empty hands that takes a described object wins; in strict mode
  a pickup that leaves anything else in the hands loses;
* open (``OpenInstr``): a toggle that opens a described door wins (a door that was not open before: the
  model never closes doors); in strict mode a toggle facing any other door loses.

The levels of :data:`SEQUENCE_LEVELS` make put next or sequences (``and``, ``then``, ``after``), whose
objects other parts may move first: their rule is an ``Instruction`` (``sequences.py``), a search over the
full state and the instruction's progress.
"""

from minigrid.envs.babyai.core.verifier import GoToInstr, OpenInstr, PickupInstr

from collect.experts.fullstate.goals import (
    UNREACHABLE,
    Rule,
    carrying_extra,
    cell_of,
    facing_sources,
    object_actions,
)
from collect.experts.fullstate.model import (
    DONE,
    FAILURE,
    GONE,
    LOCKED,
    NOTHING,
    OPEN,
    PICKUP,
    SUCCESS,
    TOGGLE,
)
from collect.experts.fullstate.sequences import Instruction
from pomdp_datasets.errors import BadInputError

# The BabyAI level classes whose generator makes one go-to, pick-up or open instruction on every seed
# (read from minigrid 3.2's envs/babyai/*.py; tests/collect/test_babyai_planner.py samples each).
LEVELS = frozenset(
    {
        "GoToRedBallGrey",
        "GoToRedBall",
        "GoToRedBallNoDists",
        "GoToObj",
        "GoToLocal",
        "GoTo",
        "GoToImpUnlock",
        "GoToRedBlueBall",
        "GoToDoor",
        "GoToObjDoor",
        "Open",
        "OpenRedDoor",
        "OpenDoor",
        "Pickup",
        "UnblockPickup",
        "PickupLoc",
        "PickupDist",
        "PickupAbove",
        "Unlock",
        "UnlockLocal",
        "KeyInBox",
        "UnlockPickup",
        "BlockedUnlockPickup",
        "UnlockToUnlock",
        "ActionObjDoor",
        "FindObjS5",
        "KeyCorridor",
        "OneRoomS8",
    }
)


# The level classes that make put next or sequences (the rest of minigrid 3.2's BabyAI classes).
SEQUENCE_LEVELS = frozenset(
    {
        "PutNextLocal",
        "PutNext",
        "MoveTwoAcross",
        "GoToSeq",
        "OpenTwoDoors",
        "OpenDoorsOrder",
        "Synth",
        "SynthLoc",
        "SynthSeq",
        "MiniBossLevel",
        "BossLevel",
        "BossLevelNoUnlock",
    }
)


def _indices(layout, objs) -> set[int]:
    return {i for i, o in enumerate(layout.objects) if any(o is t for t in objs)}


def goto_rule(u, layout) -> Rule:
    cells = {int(y) * u.width + int(x) for x, y in u.instrs.desc.obj_poss}
    front = layout.front

    def judge(action, state, nxt, base):
        return SUCCESS if front[nxt[0]] in cells else base

    # Facing a described cell has already won: its poses end at cost 0. ``done`` (a step that changes
    # nothing) wins at once from a start that faces one.
    sources = [(pose, 0, DONE) for pose, _, _ in facing_sources(layout, sorted(cells), DONE)]
    return Rule(object_actions(layout) + (DONE,), judge, sources, hands=0)


def pickup_rule(u, layout) -> Rule:
    instr = u.instrs
    targets = _indices(layout, instr.desc.obj_set)

    def judge(action, state, nxt, base):
        if action != PICKUP or nxt[1] == NOTHING:
            return base
        if state[1] == NOTHING and nxt[1] in targets:
            return SUCCESS
        return FAILURE if instr.strict else base

    def extra(state):
        if all(state[2][t] == GONE for t in targets):
            return UNREACHABLE
        return carrying_extra(state)

    cells = [cell_of(u, layout.objects[t]) for t in sorted(targets)]
    return Rule(object_actions(layout), judge, facing_sources(layout, cells, PICKUP), extra, hands=1)


def open_rule(u, layout) -> Rule:
    instr = u.instrs
    targets = {i for i, d in enumerate(layout.doors) if any(d is t for t in instr.desc.obj_set)}
    door_at, front = layout.door_at, layout.front
    openers = {i: {k for k, o in enumerate(layout.opens) if i in o} for i in targets}

    def judge(action, state, nxt, base):
        if action != TOGGLE:
            return base
        door = door_at[front[state[0]]]
        if door < 0:
            return base
        if door in targets and state[3][door] != OPEN and nxt[3][door] == OPEN:
            return SUCCESS
        return FAILURE if instr.strict else base

    def extra(state):
        owed = [
            0 if state[3][i] != LOCKED or state[1] in openers[i] else 1 + carrying_extra(state)
            for i in targets
        ]
        return min(owed)

    cells = [cell_of(u, layout.doors[i]) for i in sorted(targets)]
    return Rule(object_actions(layout), judge, facing_sources(layout, cells, TOGGLE), extra)


RULES = {GoToInstr: goto_rule, PickupInstr: pickup_rule, OpenInstr: open_rule}


def instruction_rule(u, layout) -> Rule | Instruction:
    """The rule of a BabyAI level's instruction: a ``Rule`` for one go to, pick up or open instruction, an
    ``Instruction`` for put next and sequences.

    Raises:
        BadInputError: The level is in neither :data:`LEVELS` nor :data:`SEQUENCE_LEVELS`, or its
            instruction is not one the planner serves.
    """
    level = type(u).__name__
    rule = RULES.get(type(u.instrs))
    if (level in LEVELS or level in SEQUENCE_LEVELS) and rule is not None:
        return rule(u, layout)  # one go to, pick up or open instruction (on these levels' seeds too)
    if level in SEQUENCE_LEVELS:
        return Instruction(u, layout)
    raise BadInputError(
        f"the full-state planner does not serve BabyAI level {level} ({u.mission!r}): it serves the "
        f"classes {', '.join(sorted(LEVELS | SEQUENCE_LEVELS))}"
    )
