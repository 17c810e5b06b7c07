"""Belief regularization: a training-only head that decodes the privileged full state from each step's belief.

Every dataset stores the expert's full state (``observation.environment_state``) beside the learner's view.
The belief head reads what the encoder holds at a step (the LSTM state, the transformer's causal output,
the frame-stack or single-state embedding) and predicts, per *target*, the value of one entry of that
state: the full-grid cells whose object, color or state varies within the training data, and the agent's
pose and carried object where they vary; and, with ``belief_entries="relations"``, whether two objects of
the grid are of the same type (Memory's turn is whether the cue matches the upper choice object), and
with ``"types"``, instead, each object's type, so the action head (``head_input="belief"``) is left to
combine them.
Its cross-entropy, weighted by ``belief_weight``, is added to behaviour cloning's, so the encoder is pushed
to keep what the task hides (Memory's cue) before the action head has learned to use it (belief
regularization; Gangwani et al.). Actions never read the full state. By default they do not read the head
either (it shapes training only); with ``head_input="belief"`` the action head reads its probabilities
(policies/common/policy.py), so memory reaches the action only through what the belief loss asks for.
"""

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from minigrid.core.constants import OBJECT_TO_IDX
from torch import Tensor, nn

from pomdp_datasets.env_state import StateLayout, varying_entries
from pomdp_datasets.schema import GRID_CHANNELS

BELIEF_ENTRIES = ("varying", "objects", "relations", "types")
MAX_STRUCTURE = OBJECT_TO_IDX["floor"]  # unseen, empty, wall, floor: what the objects choice leaves out
IGNORE = -100  # a value the head has no class for (unseen when the targets were found): not counted
MAX_VALUE = 256  # entries are uint8
MAX_OBJECTS = 8  # objects the relations are found among; a grid's later objects are left out
PAIRS = tuple((i, j) for i in range(MAX_OBJECTS) for j in range(i + 1, MAX_OBJECTS))
ABSENT = MAX_VALUE - 1  # a relation's value where the grid lacks one of its objects
OBJECT_TYPE = "object["  # how the name of an object type's target starts (entry_name)


@dataclass
class BeliefTarget:
    """One entry of the full state the belief head decodes.

    Attributes:
        index: The entry of ``observation.environment_state``.
        name: What it is, e.g. ``cell(1,4).object`` or ``agent.x``.
        classes: The values it takes in the training data, sorted; the head predicts one of them.
    """

    index: int
    name: str
    classes: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not isinstance(self.index, int) or self.index < 0:
            raise ValueError(f"belief target index must be an integer >= 0, got {self.index!r}")
        values = list(self.classes)
        if len(values) < 2 or values != sorted(set(values)) or not 0 <= values[0] <= values[-1] < MAX_VALUE:
            raise ValueError(
                f"belief target {self.name!r} needs two or more distinct sorted classes in 0..255, "
                f"got {values}"
            )


def check_belief_entries(entries: str) -> None:
    """Raises ValueError, naming the choices, unless ``entries`` is one of :data:`BELIEF_ENTRIES`."""
    if entries not in BELIEF_ENTRIES:
        raise ValueError(f"belief_entries must be one of {', '.join(BELIEF_ENTRIES)}, got {entries!r}")


def find_belief_targets(states: np.ndarray, entries: str = "varying") -> list[BeliefTarget]:
    """The belief targets of a dataset: every full-state entry whose value varies over its frames
    (``entries="varying"``); only those of the cells that hold an object (not unseen, empty, wall or
    floor) in every frame, and the agent's (``"objects"``); those and the :func:`relations` that vary
    (``"relations"``); or those and the :func:`object_types` that vary (``"types"``).

    ``objects`` is for layouts whose structure varies. On random-length Memory (S13Random) the hallway's
    walls and the cells the choice objects move between make 164 of 167 varying entries, so the mean
    belief loss gives the cue under 1% of its weight and the learner stays at chance (measured: 59% after
    40 epochs, the cue decoded no better than by guessing). An object that is always there and varies is
    what a memory has to hold: on Memory the cue; on S11 the same five targets as ``varying``.

    ``relations`` adds what a target per cell cannot say once objects move with the layout: on
    random-length Memory, ``same_type[0,1]`` (the cue is object 0, the upper choice object object 1) is
    the turn at the junction itself, the XOR of the cue and the choice objects' order, asked for in every
    frame of every layout alike (results/memory-held-out/).

    ``types`` asks for each object's type instead of the relations: on random-length Memory the cue's and
    the upper choice object's, wherever the hallway ends. Where it is short the learner sees the choice
    objects before the cue; what it has to keep until then is their order, which only ``types`` asks for,
    and the turn is left to the action head. With ``belief_seen_only`` (:meth:`BeliefHead.known`) each
    is asked for only once its cell has been in view (results/memory-held-out/).

    Args:
        states: (N, S) uint8 full states of the training frames.
        entries: ``varying``, ``objects``, ``relations`` or ``types`` (:data:`BELIEF_ENTRIES`).

    Returns:
        One target per chosen entry, in index order (empty when nothing varies); a relation's or an
        object type's index counts on from the state's last entry (:func:`with_relations`).

    Raises:
        ValueError: An unknown ``entries``, or ``relations``/``types`` for states that are not a square
            grid's.
    """
    check_belief_entries(entries)
    layout = StateLayout.from_size(states.shape[1])
    if entries in ("relations", "types"):
        extended = with_relations(torch.from_numpy(np.ascontiguousarray(states)).long(), entries == "types")
        states = extended.numpy().astype(np.uint8)
    varying = varying_entries(states)
    if entries != "varying":
        varying = [(i, values) for i, values in varying if _holds_an_object(states, layout, i)]
    if entries == "types":  # the objects' types instead of their relations (which keep their indices)
        varying = [(i, values) for i, values in varying if not _is_relation(layout, i)]
    return [BeliefTarget(i, entry_name(layout, i), values) for i, values in varying]


def _ranked_objects(state: Tensor) -> tuple[Tensor, Tensor]:
    """Each full state's objects counted column by column: their types and their cells (``x * side + y``),
    (..., S) int -> two (..., MAX_OBJECTS) long, -1 past the grid's last object."""
    layout = StateLayout.from_size(state.shape[-1])
    if layout.side is None:
        raise ValueError(
            f"belief_entries=relations or types needs a square grid's full state, not one of {layout.size}"
        )
    kind = state[..., : layout.grid_entries : GRID_CHANNELS].long()  # (..., cells): each cell's object
    is_object = kind > MAX_STRUCTURE
    rank = torch.where(is_object, is_object.cumsum(-1) - 1, MAX_OBJECTS).clamp(max=MAX_OBJECTS)
    empty = torch.full((*rank.shape[:-1], MAX_OBJECTS + 1), -1, dtype=torch.long, device=state.device)
    cells = torch.arange(kind.shape[-1], device=state.device).expand_as(kind)
    types, where = empty.scatter(-1, rank, kind), empty.scatter(-1, rank, cells)
    return types[..., :MAX_OBJECTS], where[..., :MAX_OBJECTS]  # rank MAX_OBJECTS collects the rest


def object_types(state: Tensor) -> Tensor:
    """The type of each full state's objects: (..., S) int -> (..., MAX_OBJECTS) long.

    The objects are those of :func:`relations`, in its order; :data:`ABSENT` where the grid has no such
    object. On random-length Memory object 1 is the upper choice object, which a learner that sees the
    choice objects before the cue has to keep until it has seen the cue.
    """
    ranked, _ = _ranked_objects(state)
    return ranked.masked_fill(ranked < 0, ABSENT)


def relations(state: Tensor) -> Tensor:
    """Whether two objects of each full state are of the same type: (..., S) int -> (..., 28) long.

    The objects are the cells that hold more than structure (not unseen, empty, wall or floor), counted
    column by column (the state's own order) up to :data:`MAX_OBJECTS`; entry ``p`` is pair
    ``PAIRS[p] = (i, j)``: 1 where objects ``i`` and ``j`` are of the same type, 0 where not, and
    :data:`ABSENT` where the grid has no object ``j``.

    Raises:
        ValueError: For states that are not a square grid's (:class:`StateLayout`).
    """
    ranked, _ = _ranked_objects(state)
    first, second = _pair_sides(state.device)
    same = (ranked[..., first] == ranked[..., second]).long()
    return same.masked_fill(ranked[..., second] < 0, ABSENT)


def _pair_sides(device: torch.device) -> tuple[Tensor, Tensor]:
    """The first and the second object of every pair of :data:`PAIRS`: two (28,) long."""
    first, second = (torch.tensor(side, device=device) for side in zip(*PAIRS, strict=True))
    return first, second


def with_relations(state: Tensor, types: bool = False) -> Tensor:
    """The full state with its :func:`relations` after its last entry: (..., S) -> (..., S + 28), and
    with ``types`` its :func:`object_types` after those: (..., S + 36)."""
    extra = [relations(state), object_types(state)] if types else [relations(state)]
    return torch.cat([state.long(), *extra], -1)


def entry_name(layout: StateLayout, index: int) -> str:
    """A readable name of entry ``index`` of a full state, or of its relations past the state's end
    (``same_type[0,1]``)."""
    if index < layout.size:
        return layout.name(index)
    extra = index - layout.size
    if not 0 <= extra < len(PAIRS) + MAX_OBJECTS:
        raise ValueError(
            f"entry {index} is outside a full state of {layout.size}, its {len(PAIRS)} relations and "
            f"{MAX_OBJECTS} object types"
        )
    if extra >= len(PAIRS):
        return f"object[{extra - len(PAIRS)}].type"
    return "same_type[{},{}]".format(*PAIRS[extra])


def _is_relation(layout: StateLayout, index: int) -> bool:
    return layout.size <= index < layout.size + len(PAIRS)


def _holds_an_object(states: np.ndarray, layout: StateLayout, index: int) -> bool:
    """Whether entry ``index`` is the agent's (or a relation or an object's type), or of a cell that holds
    more than structure in every frame."""
    if index >= layout.grid_entries:
        return True
    cell = index - index % GRID_CHANNELS  # the cell's object channel
    return bool((states[:, cell] > MAX_STRUCTURE).all())


class BeliefHead(nn.Module):
    """A linear decoder (or a one-hidden-layer MLP) from a step's features to every target's classes.

    All targets share one output layer of ``K * C`` logits (``C`` the most classes of any target); the
    classes a target does not have are masked out, so one cross-entropy covers them all. With
    ``entries="relations"`` (or ``"types"``) the targets index the full state :func:`with_relations` (with
    the object types after the relations). With ``unseen_class`` every target has one more class, the
    last (:attr:`unseen`): "not seen yet", which :meth:`loss` asks for where a target is not yet
    :meth:`known`. :meth:`same_type` compares the object types' predictions, two by two.
    """

    def __init__(
        self,
        in_dim: int,
        targets: list[BeliefTarget],
        hidden_dim: int = 0,
        entries: str = "varying",
        unseen_class: bool = False,
    ):
        super().__init__()
        if not targets:
            raise ValueError("a belief head needs at least one target")
        check_belief_entries(entries)
        self.relations = entries in ("relations", "types")
        self.types = entries == "types"
        self.names = [t.name for t in targets]
        self.n_targets = len(targets)
        out = self.width(targets, unseen_class)
        self.n_classes = out // self.n_targets
        self.unseen = self.n_classes - 1 if unseen_class else None  # the class "not seen yet"
        if hidden_dim:
            self.net = nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, out))
        else:
            self.net = nn.Linear(in_dim, out)
        lookup = torch.full((self.n_targets, MAX_VALUE), IGNORE, dtype=torch.long)
        invalid = torch.ones(self.n_targets, self.n_classes, dtype=torch.bool)
        for k, target in enumerate(targets):
            lookup[k, target.classes] = torch.arange(len(target.classes))
            invalid[k, : len(target.classes)] = False
        if self.unseen is not None:
            invalid[:, self.unseen] = False
        pairs = self.type_pairs_of(targets)
        alike = torch.zeros(len(pairs), self.n_classes, self.n_classes)
        for p, (a, b) in enumerate(pairs):
            for i, value in enumerate(targets[a].classes):
                if value != ABSENT and value in targets[b].classes:
                    alike[p, i, targets[b].classes.index(value)] = 1.0
        self.n_type_pairs = len(pairs)
        # Derived from the config's targets, so not saved with the weights.
        self.register_buffer("entries", torch.tensor([t.index for t in targets]), persistent=False)
        self.register_buffer("lookup", lookup, persistent=False)
        self.register_buffer("invalid", invalid, persistent=False)
        self.register_buffer(
            "type_pairs", torch.tensor(pairs, dtype=torch.long).view(-1, 2).T, persistent=False
        )
        self.register_buffer("alike", alike, persistent=False)

    @staticmethod
    def type_pairs_of(targets: list[BeliefTarget]) -> list[tuple[int, int]]:
        """Every two object-type targets (``object[k].type``), as indices into ``targets``: what
        :meth:`same_type` compares."""
        kinds = [k for k, t in enumerate(targets) if t.name.startswith(OBJECT_TYPE)]
        return [(a, b) for i, a in enumerate(kinds) for b in kinds[i + 1 :]]

    @staticmethod
    def width(targets: list[BeliefTarget], unseen_class: bool = False) -> int:
        """``K * C``: how many logits (and, flattened, probabilities) a head of ``targets`` gives."""
        return len(targets) * (max(len(t.classes) for t in targets) + unseen_class)

    def forward(self, features: Tensor) -> Tensor:
        """Logits of every target's classes: (..., F) -> (..., K, C), impossible classes at -inf."""
        logits = self.net(features).unflatten(-1, (self.n_targets, self.n_classes))
        return logits.masked_fill(self.invalid, float("-inf"))

    def same_type(self, probabilities: Tensor) -> Tensor:
        """For each two object-type targets, the probability that the two objects are of the same type if
        each is of the type the belief gives it, independently: (..., K, C) class probabilities ->
        (..., n_type_pairs); "not seen yet" and an absent object match nothing.

        On random-length Memory the pair of object 0 (the cue) and object 1 (the upper choice object)
        is the turn at the junction, the same function of the two beliefs in every layout.
        """
        first = probabilities[..., self.type_pairs[0], :]
        second = probabilities[..., self.type_pairs[1], :]
        return torch.einsum("...pi,pij,...pj->...p", first, self.alike, second)

    def classes_of(self, state: Tensor) -> Tensor:
        """The class index of every target in full states: (..., S) int -> (..., K), IGNORE where unknown."""
        if self.relations:
            state = with_relations(state, self.types)
        values = state.index_select(-1, self.entries).clamp(0, MAX_VALUE - 1)  # (..., K)
        rows = torch.arange(self.n_targets, device=state.device)
        return self.lookup[rows, values]

    def known(self, state: Tensor, seen: Tensor) -> Tensor:
        """Whether each target could be known from what its episode has shown: (..., S), (..., cells) bool
        -> (..., K) bool.

        A cell's entry is known once the cell has been in view, a relation once both its objects' cells
        have, an object's type once its cell has; the agent's entries always are.
        """
        layout = StateLayout.from_size(state.shape[-1])
        cells = seen.shape[-1]
        on_grid = self.entries < layout.grid_entries
        known = seen[..., (self.entries // GRID_CHANNELS).clamp(max=cells - 1)] | ~on_grid
        if self.relations:
            _, object_cells = _ranked_objects(state)
            object_seen = seen.gather(-1, object_cells.clamp(min=0)) & (object_cells >= 0)  # (..., 8)
            first, second = _pair_sides(state.device)
            extra = torch.cat([object_seen[..., first] & object_seen[..., second], object_seen], -1)
            offset = self.entries - layout.size
            known = torch.where(offset >= 0, extra[..., offset.clamp(min=0)], known)
        return known

    def targets(self, state: Tensor, mask: Tensor, seen: Tensor | None = None) -> Tensor:
        """The class :meth:`loss` asks for of every target at every step: (B, T, S), (B, T), (B, T, cells)
        -> (B, T, K) long, IGNORE where it asks for none (its arguments are :meth:`loss`'s)."""
        target = self.classes_of(state)
        counts = mask[..., None]
        if seen is not None and self.unseen is not None:
            target = target.masked_fill(~self.known(state, seen), self.unseen)
        elif seen is not None:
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
                :meth:`known`, or, with the :attr:`unseen` class, is that class where it is not. None:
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
