"""BabyAI instructions of more than one clause (``and``, ``then``, ``after``), and put next: the search over
the full state and the instruction's progress.

A level's instruction is a tree: clauses (``clauses.py``) at the leaves, ``AndInstr`` over two clauses,
``BeforeInstr`` ("a, then b") and ``AfterInstr`` ("a after you b") over clauses or ``and``s. Its progress
is which clauses have succeeded (a bit each), so a search state is ``(state, progress)``. A step is judged
as ``RoomGridLevel.step`` asks the tree (minigrid 3.2's ``verifier.py``, without done actions):

* ``and`` asks each clause that has not succeeded and wins once both have; a clause's failure (strict
  mode) does not end it;
* ``then`` asks ``a`` until it succeeds, then ``b`` (on that same step too: both may end at once);
  a failure of the part asked ends the episode; in strict mode ``b`` is also asked while ``a`` is not
  done, and its success then loses. ``after`` is the same with the parts swapped.

A part first asked at the step the other ends is *fresh* (``clauses.py``). The bound on a state is the
bound of the parts still to be done now: the max over an ``and``'s clauses, the first part's of a
sequence until it is done (the second's is not added: objects the first part moves can bring it down to
nothing). Where the first part ends, the bound can jump up; it is admissible, not consistent, so the
search reopens states (``search.best_first``).
"""

from dataclasses import dataclass

from minigrid.envs.babyai.core.verifier import AfterInstr, AndInstr, BeforeInstr

from collect.experts.fullstate.clauses import CLAUSES, FacingDistances
from collect.experts.fullstate.goals import UNREACHABLE, object_actions
from collect.experts.fullstate.model import CONTINUE, FAILURE, SUCCESS, Layout, matches, read_state, step
from collect.experts.fullstate.search import best_first, relaxed_free
from pomdp_datasets.errors import BadInputError

AND, THEN, AFTER = "and", "then", "after"
# Why an expert that wins only some seeds of OpenDoorsOrder*Debug still wins all it can (bot.py, dp.py
# say it in their refusals): the strict "then" above asks b at the toggle that opens a.
ONLY_THE_WINNABLE = (
    ", every one that can be won (the others are two-door sequences no agent can win: the strict verifier "
    "fails the toggle that opens the first door, judging it against the second too)"
)


@dataclass(frozen=True)
class Part:
    """A node of the instruction tree: a clause (``clause``, its ``bits`` one bit) or two parts."""

    instr: object
    bits: int
    clause: object = None
    kind: str | None = None
    a: "Part | None" = None
    b: "Part | None" = None
    strict: bool = False


def _done(part: Part, progress: int) -> bool:
    if part.kind is None:
        return bool(progress & part.bits)
    if part.kind == AND:
        return progress & part.bits == part.bits
    return _done(part.b if part.kind == THEN else part.a, progress)


def _ask(part, action, state, nxt, progress, fresh) -> tuple[int, int]:
    """``part``'s verdict on one step and the progress after it (as its verifier's ``verify``)."""
    if part.kind is None:
        verdict = part.clause.judge(action, state, nxt, fresh)
        return verdict, progress | part.bits if verdict == SUCCESS else progress
    if part.kind == AND:
        for child in (part.a, part.b):
            if not progress & child.bits:
                progress = _ask(child, action, state, nxt, progress, fresh)[1]
        return (SUCCESS if progress & part.bits == part.bits else CONTINUE), progress
    first, second = (part.a, part.b) if part.kind == THEN else (part.b, part.a)
    if _done(first, progress):
        return _ask(second, action, state, nxt, progress, fresh)
    verdict, progress = _ask(first, action, state, nxt, progress, fresh)
    if verdict == FAILURE:
        return FAILURE, progress
    if verdict == SUCCESS:
        return _ask(second, action, state, nxt, progress, fresh or not part.strict)
    if part.strict:
        verdict, progress = _ask(second, action, state, nxt, progress, fresh)
        return (FAILURE if verdict == SUCCESS else CONTINUE), progress
    return CONTINUE, progress


def _bound(part: Part, state: tuple, progress: int) -> int:
    if part.kind is None:
        return 0 if progress & part.bits else part.clause.bound(state)
    if part.kind == AND:
        return max(_bound(part.a, state, progress), _bound(part.b, state, progress))
    first, second = (part.a, part.b) if part.kind == THEN else (part.b, part.a)
    return _bound(second if _done(first, progress) else first, state, progress)


def _read(part: Part, progress: int) -> int:
    """The progress the env's verifier objects hold (their ``a_done`` / ``b_done``)."""
    if part.kind is None:
        return progress
    for child, flag in ((part.a, part.instr.a_done), (part.b, part.instr.b_done)):
        progress = _read(child, progress)
        if flag == "success":
            progress |= child.bits
    return progress


class Instruction:
    """A level's instruction tree over ``layout``: judge a step, bound what is left, plan.

    Raises:
        BadInputError: A part of the instruction is not one of the four clauses or three connectives.
    """

    blocked = ()

    def __init__(self, u, layout: Layout):
        self.layout = layout
        self.distances = FacingDistances(layout, relaxed_free(layout))
        self._bits = 0
        self.root = self._part(u.instrs)
        self.actions = object_actions(layout, drop_goal=bool(layout.objects))

    def _part(self, instr) -> Part:
        clause = CLAUSES.get(type(instr))
        if clause is not None:
            bit, self._bits = 1 << self._bits, self._bits + 1
            return Part(instr, bit, clause(instr, self.layout, self.distances))
        kind = {AndInstr: AND, BeforeInstr: THEN, AfterInstr: AFTER}.get(type(instr))
        if kind is None:
            raise BadInputError(
                f"the full-state planner does not serve BabyAI instructions {type(instr).__name__}"
            )
        a, b = self._part(instr.instr_a), self._part(instr.instr_b)
        return Part(instr, a.bits | b.bits, None, kind, a, b, bool(instr.strict))

    def read(self, u) -> tuple:
        """The env's current search state: full state and progress."""
        return read_state(self.layout, u), _read(self.root, 0)

    def matches(self, u, state: tuple) -> bool:
        return matches(self.layout, u, state[0]) and _read(self.root, 0) == state[1]

    def bound(self, state: tuple) -> int:
        return _bound(self.root, *state)

    def plan(self, start: tuple, limit: int, max_expanded=None):
        """A shortest successful action sequence from ``start`` (as ``search.shortest_plan``)."""
        layout, root, actions = self.layout, self.root, self.actions

        def expand(s, g, fcur, frontier):
            state, progress = s
            best, ng = frontier.best, g + 1
            for a in actions:
                nxt, base = step(layout, state, a)
                if base == FAILURE:
                    continue
                verdict, after = _ask(root, a, state, nxt, progress, False)
                if verdict == SUCCESS:
                    if ng <= limit:
                        frontier.end(s, a, ng)
                    continue
                if verdict == FAILURE or (nxt is state and after == progress):
                    continue
                child = (nxt, after)
                known = best.get(child)
                if known is not None and known <= ng:
                    continue
                h = _bound(root, nxt, after)
                if h < UNREACHABLE and ng + h <= limit:
                    frontier.push(max(ng + h, fcur), ng, child, (s, a))

        return best_first(start, self.bound(start), expand, limit, max_expanded)
