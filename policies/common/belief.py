"""Belief regularization: a training-only head that decodes the privileged full state from each step's belief.

Every dataset stores the expert's full state (``observation.environment_state``) beside the learner's view.
The belief head reads what the encoder holds at a step (the LSTM state, the transformer's causal output,
the frame-stack or single-state embedding) and predicts, per *target*, the value of one entry of that
state: the full-grid cells whose object, color or state varies within the training data, and the agent's
pose and carried object where they vary. Its cross-entropy, weighted by ``belief_weight``, is added to
behaviour cloning's, so the encoder is pushed to keep what the task hides (Memory's cue) before the action
head has learned to use it (belief regularization; Gangwani et al.). Actions never read the head or the
full state: it shapes training only.
"""

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from minigrid.core.constants import OBJECT_TO_IDX
from torch import Tensor, nn

from pomdp_datasets.env_state import StateLayout, varying_entries
from pomdp_datasets.schema import GRID_CHANNELS

BELIEF_ENTRIES = ("varying", "objects")
MAX_STRUCTURE = OBJECT_TO_IDX["floor"]  # unseen, empty, wall, floor: what the objects choice leaves out
IGNORE = -100  # a value the head has no class for (unseen when the targets were found): not counted
MAX_VALUE = 256  # entries are uint8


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


def find_belief_targets(states: np.ndarray, entries: str = "varying") -> list[BeliefTarget]:
    """The belief targets of a dataset: every full-state entry whose value varies over its frames
    (``entries="varying"``), or only those of the cells that hold an object (not unseen, empty, wall or
    floor) in every frame, and the agent's (``entries="objects"``).

    ``objects`` is for layouts whose structure varies. On random-length Memory (S13Random) the hallway's
    walls and the cells the choice objects move between make 164 of 167 varying entries, so the mean
    belief loss gives the cue under 1% of its weight and the learner stays at chance (measured: 59% after
    40 epochs, the cue decoded no better than by guessing). An object that is always there and varies is
    what a memory has to hold: on Memory the cue; on S11 the same five targets as ``varying``.

    Args:
        states: (N, S) uint8 full states of the training frames.
        entries: ``varying`` or ``objects`` (:data:`BELIEF_ENTRIES`).

    Returns:
        One target per chosen entry, in index order (empty when nothing varies).

    Raises:
        ValueError: An unknown ``entries``.
    """
    if entries not in BELIEF_ENTRIES:
        raise ValueError(f"belief_entries must be one of {', '.join(BELIEF_ENTRIES)}, got {entries!r}")
    layout = StateLayout.from_size(states.shape[1])
    varying = varying_entries(states)
    if entries == "objects":
        varying = [(i, values) for i, values in varying if _holds_an_object(states, layout, i)]
    return [BeliefTarget(i, layout.name(i), values) for i, values in varying]


def _holds_an_object(states: np.ndarray, layout: StateLayout, index: int) -> bool:
    """Whether entry ``index`` is the agent's, or of a cell that holds more than structure in every frame."""
    if index >= layout.grid_entries:
        return True
    cell = index - index % GRID_CHANNELS  # the cell's object channel
    return bool((states[:, cell] > MAX_STRUCTURE).all())


class BeliefHead(nn.Module):
    """A linear decoder (or a one-hidden-layer MLP) from a step's features to every target's classes.

    All targets share one output layer of ``K * C`` logits (``C`` the most classes of any target); the
    classes a target does not have are masked out, so one cross-entropy covers them all.
    """

    def __init__(self, in_dim: int, targets: list[BeliefTarget], hidden_dim: int = 0):
        super().__init__()
        if not targets:
            raise ValueError("a belief head needs at least one target")
        self.names = [t.name for t in targets]
        self.n_targets = len(targets)
        self.n_classes = max(len(t.classes) for t in targets)
        out = self.n_targets * self.n_classes
        if hidden_dim:
            self.net = nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.ReLU(), nn.Linear(hidden_dim, out))
        else:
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

    def forward(self, features: Tensor) -> Tensor:
        """Logits of every target's classes: (..., F) -> (..., K, C), impossible classes at -inf."""
        logits = self.net(features).unflatten(-1, (self.n_targets, self.n_classes))
        return logits.masked_fill(self.invalid, float("-inf"))

    def classes_of(self, state: Tensor) -> Tensor:
        """The class index of every target in full states: (..., S) int -> (..., K), IGNORE where unknown."""
        values = state.index_select(-1, self.entries).clamp(0, MAX_VALUE - 1)  # (..., K)
        rows = torch.arange(self.n_targets, device=state.device)
        return self.lookup[rows, values]

    def loss(self, features: Tensor, state: Tensor, mask: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Mean cross-entropy over targets and counted steps, and what the accuracies need.

        Args:
            features: (B, T, F) the steps' features.
            state: (B, T, S) long full states of the same steps.
            mask: (B, T) bool, the steps that count.

        Returns:
            The loss (a scalar), and per target the correct predictions (K,) and counted steps (K,).
        """
        # Every step is decoded and the uncounted ones ignored: cheaper than gathering the counted ones.
        logits = self.forward(features)  # (B, T, K, C)
        target = self.classes_of(state).masked_fill(~mask[..., None], IGNORE)  # (B, T, K)
        counted = target != IGNORE
        ce = F.cross_entropy(logits.flatten(0, 2), target.flatten(), ignore_index=IGNORE, reduction="sum")
        loss = ce / counted.sum().clamp(min=1)
        with torch.no_grad():
            correct = ((logits.argmax(-1) == target) & counted).sum((0, 1))
        return loss, correct, counted.sum((0, 1))
