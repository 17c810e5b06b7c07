"""Belief regularization: a training-only head that decodes the privileged full state from each step's belief.

Every dataset stores the expert's full state (``observation.environment_state``) beside the learner's view.
The belief head reads what the encoder holds at a step (the LSTM state, the transformer's causal output,
the frame-stack or single-state embedding) and predicts, per *target*, the value of one entry of that
state: the agent's pose and carried object, the cells that always hold an object, and each object's type
(or, with ``objects="relations"``, whether two objects are of the same type: Memory's turn is whether the
cue matches the upper choice object), color, state and cell, wherever they vary within the training data
(:func:`find_belief_targets`). Its cross-entropy, weighted by ``BeliefConfig.weight``, is added to
behaviour cloning's, so the encoder is pushed to keep what the task hides (Memory's cue) before the action
head has learned to use it (belief regularization; Gangwani et al.). Actions never read the full state;
with ``head_reads_belief`` (the sequence models' default) the action head reads the head's probabilities
(policies/common/policy.py), so memory reaches the action only through what the belief loss asks for.
"""

import numpy as np
import torch
import torch.nn.functional as F
from minigrid.core.constants import OBJECT_TO_IDX
from torch import Tensor, nn

from pomdp_datasets.env_state import EntryValues, StateLayout
from pomdp_datasets.schema import GRID_CHANNELS

from .configuration_belief import MAX_VALUE, BeliefTarget, check_object_facts

MAX_STRUCTURE = OBJECT_TO_IDX["floor"]  # unseen, empty, wall, floor: what the objects choice leaves out
IGNORE = -100  # a value the head has no class for (unseen when the targets were found): not counted
BELIEF_CHUNK = 2048  # states extended at a time: ~20 MB of intermediates on S11 (8192: ~100 MB), as fast
MAX_OBJECTS = 8  # objects the relations are found among; a grid's later objects are left out
PAIRS = tuple((i, j) for i in range(MAX_OBJECTS) for j in range(i + 1, MAX_OBJECTS))
ABSENT = MAX_VALUE - 1  # a relation's value where the grid lacks one of its objects
OBJECT_ENTRIES = ("type", "color", "state", "x", "y")  # what object_facts gives of each object, in order
EXTRA_ENTRIES = len(PAIRS) + len(OBJECT_ENTRIES) * MAX_OBJECTS  # with_relations' entries past the state


def find_belief_targets(
    states: np.ndarray, objects: str = "types", layout: StateLayout | None = None
) -> list[BeliefTarget]:
    """The belief targets of a dataset: the agent's entries and those of the cells that hold an object
    (not unseen, empty, wall or floor) in every frame, where they vary over the frames; then, where they
    vary, what ``objects`` names of the grid's objects: each object's type (:func:`object_types`,
    ``"types"``) or whether two are of the same type (:func:`relations`, ``"relations"``); and each
    object's color, state and cell (:func:`object_facts`).

    Walls and floors are left out because they vary with the layout wherever layouts are random, and
    then drown what a memory has to hold: on random-length Memory (S13Random) the hallway's walls and
    the cells the choice objects move between made 164 of 167 varying entries, the cue under 1% of the
    loss, and the learner stayed at chance (results/memory-held-out/). Where the layout is fixed (S11)
    the same rule keeps every entry that varies.

    The objects' facts say what a target per cell cannot once objects move with the layout. ``types``
    asks for each object's type: on random-length Memory the cue's and the upper choice object's,
    wherever the hallway ends, which a learner that sees the choice objects before the cue has to keep;
    the turn is left to the action head. ``relations`` asks whether two objects are of the same type:
    on Memory ``same_type[0,1]`` (the cue, the upper choice object) is the turn itself. The objects'
    colors, states and cells are asked for with either: where the action head reads only the belief
    (``head_reads_belief``) they are its memory of what it has done and where things are, which on
    RedBlueDoors-6x6 (whether the red door is open, the blue door's row) took the LSTM from 35% to 91%
    of train-layout episodes. With
    ``seen_only`` (:meth:`BeliefHead.known`) each is asked for only once its cell has been in view.

    Args:
        states: (N, S) uint8 full states of the training frames.
        objects: ``types`` or ``relations`` (:data:`OBJECT_FACTS`).
        layout: The dataset's recorded layout (``StateLayout.from_feature``), which names the grid's
            size and the hidden entries (a box's contents, the mission's target: targets like any agent
            entry); None: a square grid recovered from the states' length.

    Returns:
        One target per chosen entry, in index order (empty when nothing varies); a relation's or an
        object type's index counts on from the state's last entry (:func:`with_relations`).

    Raises:
        ValueError: An unknown ``objects``, or states of no known layout.
    """
    check_object_facts(objects)
    if states.ndim != 2 or not len(states):
        raise ValueError(f"states must be a non-empty (N, S) uint8 array; got {states.dtype} {states.shape}")
    layout = StateLayout.from_size(states.shape[1]) if layout is None else layout
    values, holds = (
        None,
        None,
    )  # values each entry takes; whether each grid entry's cell always holds an object
    for low in range(0, len(states), BELIEF_CHUNK):  # in chunks: the states may be memory-mapped
        part = torch.from_numpy(np.asarray(states[low : low + BELIEF_CHUNK]).astype(np.int64))
        extended = with_relations(part, layout).numpy().astype(np.uint8)
        if values is None:
            values = EntryValues(extended.shape[1])
        values.add(extended)
        cells = (extended[:, : layout.grid_entries] > MAX_STRUCTURE).all(axis=0)
        holds = cells if holds is None else holds & cells
    varying = [(i, v) for i, v in values.varying() if _holds_an_object(holds, layout, i)]
    dropped = _is_relation if objects == "types" else _is_object_type  # types or relations, never both
    varying = [(i, values) for i, values in varying if not dropped(layout, i)]
    return [BeliefTarget(i, entry_name(layout, i), values) for i, values in varying]


def _layout(state: Tensor, layout: StateLayout | None) -> StateLayout:
    """``layout``, or the square grid's recovered from the state's length; refused where neither is known."""
    layout = StateLayout.from_size(state.shape[-1]) if layout is None else layout
    if not layout.known or layout.size != state.shape[-1]:
        raise ValueError(
            f"the belief targets need a full state of known layout, not one of {state.shape[-1]} entries "
            "(a non-square grid's layout is recorded in its dataset's features)"
        )
    return layout


def _ranked_objects(state: Tensor, layout: StateLayout | None = None) -> tuple[Tensor, Tensor]:
    """Each full state's objects counted column by column: their types and their cells (``x * height +
    y``), (..., S) int -> two (..., MAX_OBJECTS) long, -1 past the grid's last object."""
    layout = _layout(state, layout)
    kind = state[..., : layout.grid_entries : GRID_CHANNELS].long()  # (..., cells): each cell's object
    is_object = kind > MAX_STRUCTURE
    rank = torch.where(is_object, is_object.cumsum(-1) - 1, MAX_OBJECTS).clamp(max=MAX_OBJECTS)
    empty = torch.full((*rank.shape[:-1], MAX_OBJECTS + 1), -1, dtype=torch.long, device=state.device)
    cells = torch.arange(kind.shape[-1], device=state.device).expand_as(kind)
    types, where = empty.scatter(-1, rank, kind), empty.scatter(-1, rank, cells)
    return types[..., :MAX_OBJECTS], where[..., :MAX_OBJECTS]  # rank MAX_OBJECTS collects the rest


def object_types(state: Tensor, layout: StateLayout | None = None) -> Tensor:
    """The type of each full state's objects: (..., S) int -> (..., MAX_OBJECTS) long.

    The objects are those of :func:`relations`, in its order; :data:`ABSENT` where the grid has no such
    object. On random-length Memory object 1 is the upper choice object, which a learner that sees the
    choice objects before the cue has to keep until it has seen the cue. ``layout`` as
    :func:`find_belief_targets` takes it.
    """
    ranked, _ = _ranked_objects(state, layout)
    return ranked.masked_fill(ranked < 0, ABSENT)


def object_facts(state: Tensor, layout: StateLayout | None = None) -> Tensor:
    """Each of :data:`OBJECT_ENTRIES` of each full state's objects: (..., S) int -> (..., 5 *
    MAX_OBJECTS) long: every object's type, then every object's color, state (a door's open, closed or
    locked), column and row; objects in :func:`relations`' order, :data:`ABSENT` past the last.

    A fact of an object that moves with the layout has no cell of its own to be a target at: on
    RedBlueDoors-6x6 the doors' rows vary, so whether the red door is open and where the blue door is,
    what a learner has to remember once it has turned from one to the other, are ``object[0].state`` and
    ``object[1].y``.
    """
    layout = _layout(state, layout)
    _, where = _ranked_objects(state, layout)
    return _facts_at(state, where, layout)


def _facts_at(state: Tensor, where: Tensor, layout: StateLayout) -> Tensor:
    """:func:`object_facts` of the objects at ``where`` (:func:`_ranked_objects`' cells)."""
    first = (where.clamp(min=0) * GRID_CHANNELS).unsqueeze(-2)  # (..., 1, MAX_OBJECTS): object channels
    channels = torch.arange(GRID_CHANNELS, device=state.device)[:, None]
    facts = (
        state.long().gather(-1, (first + channels).flatten(-2)).unflatten(-1, (GRID_CHANNELS, MAX_OBJECTS))
    )
    x, y = where.clamp(min=0).div(layout.height, rounding_mode="floor"), where.clamp(min=0) % layout.height
    facts = torch.cat([facts, x.unsqueeze(-2), y.unsqueeze(-2)], -2)
    return facts.masked_fill((where < 0).unsqueeze(-2), ABSENT).flatten(-2)


def relations(state: Tensor, layout: StateLayout | None = None) -> Tensor:
    """Whether two objects of each full state are of the same type: (..., S) int -> (..., 28) long.

    The objects are the cells that hold more than structure (not unseen, empty, wall or floor), counted
    column by column (the state's own order) up to :data:`MAX_OBJECTS`; entry ``p`` is pair
    ``PAIRS[p] = (i, j)``: 1 where objects ``i`` and ``j`` are of the same type, 0 where not, and
    :data:`ABSENT` where the grid has no object ``j``. ``layout`` as :func:`find_belief_targets` takes it.

    Raises:
        ValueError: For states of no known layout (:class:`StateLayout`).
    """
    ranked, _ = _ranked_objects(state, layout)
    return _same_type(ranked)


def _same_type(ranked: Tensor) -> Tensor:
    """:func:`relations` of the objects' types ``ranked`` (:func:`_ranked_objects`' types)."""
    first, second = _pair_sides(ranked.device)
    same = (ranked[..., first] == ranked[..., second]).long()
    return same.masked_fill(ranked[..., second] < 0, ABSENT)


def _pair_sides(device: torch.device) -> tuple[Tensor, Tensor]:
    """The first and the second object of every pair of :data:`PAIRS`: two (28,) long."""
    first, second = (torch.tensor(side, device=device) for side in zip(*PAIRS, strict=True))
    return first, second


def with_relations(state: Tensor, layout: StateLayout | None = None) -> Tensor:
    """The full state with its :func:`relations` after its last entry, then its :func:`object_facts`:
    (..., S) -> (..., S + EXTRA_ENTRIES). The objects are ranked once for both."""
    layout = _layout(state, layout)
    ranked, where = _ranked_objects(state, layout)
    return torch.cat([state.long(), _same_type(ranked), _facts_at(state, where, layout)], -1)


def entry_name(layout: StateLayout, index: int) -> str:
    """A readable name of entry ``index`` of a full state, or of what :func:`with_relations` adds past
    the state's end (``same_type[0,1]``, ``object[2].state``)."""
    if index < layout.size:
        return layout.name(index)
    extra = index - layout.size
    if not 0 <= extra < EXTRA_ENTRIES:
        raise ValueError(
            f"entry {index} is outside a full state of {layout.size}, its {len(PAIRS)} relations and "
            f"{MAX_OBJECTS} objects' {', '.join(OBJECT_ENTRIES)}"
        )
    if extra >= len(PAIRS):
        fact, number = divmod(extra - len(PAIRS), MAX_OBJECTS)
        return f"object[{number}].{OBJECT_ENTRIES[fact]}"
    return "same_type[{},{}]".format(*PAIRS[extra])


def _is_relation(layout: StateLayout, index: int) -> bool:
    return layout.size <= index < layout.size + len(PAIRS)


def _is_object_type(layout: StateLayout, index: int) -> bool:
    return layout.size + len(PAIRS) <= index < layout.size + len(PAIRS) + MAX_OBJECTS


def _holds_an_object(holds: np.ndarray, layout: StateLayout, index: int) -> bool:
    """Whether entry ``index`` is the agent's (or one :func:`with_relations` adds), or of a cell that holds
    more than structure in every frame (``holds``: (grid entries,) whether each entry's value was past
    structure in every frame)."""
    if index >= layout.grid_entries:
        return True
    return bool(holds[index - index % GRID_CHANNELS])  # the cell's object channel


class BeliefHead(nn.Module):
    """A linear decoder from a step's features to every target's classes.

    All targets share one output layer of ``K * C`` logits (``C`` the most classes of any target); the
    classes a target does not have are masked out, so one cross-entropy covers them all. The targets
    index the full state :func:`with_relations` (``BeliefConfig.objects`` chose them, so the head does
    not need it). ``grid``, the training data's ``(width, height)`` (``BeliefConfig.grid``), says
    which entries are the grid's; None: a square grid recovered from the state's length.
    """

    def __init__(
        self,
        in_dim: int,
        targets: list[BeliefTarget],
        grid: tuple[int, int] | None = None,
    ):
        super().__init__()
        self.grid = None if grid is None else tuple(grid)
        if not targets:
            raise ValueError("a belief head needs at least one target")
        self.names = [t.name for t in targets]
        self.n_targets = len(targets)
        out = self.width(targets)
        self.n_classes = out // self.n_targets
        self.net = nn.Linear(in_dim, out)
        lookup = torch.full((self.n_targets, MAX_VALUE), IGNORE, dtype=torch.long)
        invalid = torch.ones(self.n_targets, self.n_classes, dtype=torch.bool)
        for k, target in enumerate(targets):
            lookup[k, target.classes] = torch.arange(len(target.classes))
            invalid[k, : len(target.classes)] = False
        # Derived from the config's targets, so not saved with the weights.
        self.register_buffer("entries", torch.tensor([t.index for t in targets]), persistent=False)
        self.register_buffer("lookup", lookup, persistent=False)
        self.register_buffer("invalid", invalid, persistent=False)

    @staticmethod
    def width(targets: list[BeliefTarget]) -> int:
        """``K * C``: how many logits (and, flattened, probabilities) a head of ``targets`` gives."""
        return len(targets) * max(len(t.classes) for t in targets)

    def forward(self, features: Tensor) -> Tensor:
        """Logits of every target's classes: (..., F) -> (..., K, C), impossible classes at -inf."""
        logits = self.net(features).unflatten(-1, (self.n_targets, self.n_classes))
        return logits.masked_fill(self.invalid, float("-inf"))

    def classes_of(self, state: Tensor) -> Tensor:
        """The class index of every target in full states: (..., S) int -> (..., K), IGNORE where unknown."""
        state = with_relations(state, StateLayout.of(state.shape[-1], self.grid))
        values = state.index_select(-1, self.entries).clamp(0, MAX_VALUE - 1)  # (..., K)
        rows = torch.arange(self.n_targets, device=state.device)
        return self.lookup[rows, values]

    def known(self, state: Tensor, seen: Tensor) -> Tensor:
        """Whether each target could be known from what its episode has shown: (..., S), (..., cells) bool
        -> (..., K) bool.

        A cell's entry is known once the cell has been in view, a relation once both its objects' cells
        have, an object's type, color, state or cell once its cell has; the agent's entries always are.
        """
        layout = StateLayout.of(state.shape[-1], self.grid)
        cells = seen.shape[-1]
        on_grid = self.entries < layout.grid_entries
        known = seen[..., (self.entries // GRID_CHANNELS).clamp(max=cells - 1)] | ~on_grid
        _, object_cells = _ranked_objects(state, layout)
        object_seen = seen.gather(-1, object_cells.clamp(min=0)) & (object_cells >= 0)  # (..., 8)
        first, second = _pair_sides(state.device)
        pairs_seen = object_seen[..., first] & object_seen[..., second]
        extra = torch.cat([pairs_seen, *[object_seen] * len(OBJECT_ENTRIES)], -1)
        offset = self.entries - layout.size
        return torch.where(offset >= 0, extra[..., offset.clamp(min=0)], known)

    def targets(self, state: Tensor, mask: Tensor, seen: Tensor | None = None) -> Tensor:
        """The class :meth:`loss` asks for of every target at every step: (B, T, S), (B, T), (B, T, cells)
        -> (B, T, K) long, IGNORE where it asks for none (its arguments are :meth:`loss`'s)."""
        target = self.classes_of(state)
        counts = mask[..., None]
        if seen is not None:
            counts = counts & self.known(state, seen)
        return target.masked_fill(~counts, IGNORE)

    def loss(
        self, features: Tensor, state: Tensor, mask: Tensor, seen: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Mean cross-entropy over targets and counted steps, and what the accuracies need.

        Args:
            features: (B, T, F) the steps' features.
            state: (B, T, S) long full states of the same steps.
            mask: (B, T) bool, the steps that count.
            seen: (B, T, cells) bool, the full-grid cells each step's episode has shown so far
                (:func:`policies.common.seen.seen_so_far`): a target counts only where it is
                :meth:`known`. None:
                every target's value at every counted step.

        Returns:
            The loss (a scalar), and per target the correct predictions (K,) and counted steps (K,).
        """
        # Every step is decoded and the uncounted ones ignored: cheaper than gathering the counted ones.
        logits = self.forward(features)  # (B, T, K, C)
        target = self.targets(state, mask, seen)
        counted = target != IGNORE
        ce = F.cross_entropy(logits.flatten(0, 2), target.flatten(), ignore_index=IGNORE, reduction="sum")
        loss = ce / counted.sum().clamp(min=1)
        with torch.no_grad():
            correct = ((logits.argmax(-1) == target) & counted).sum((0, 1))
        return loss, correct, counted.sum((0, 1))
