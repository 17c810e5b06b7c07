"""The belief loss's settings: one sub-config of every pomdp policy config (``config.belief``).

Plain dataclasses, no torch: the commands' flags are generated from them before anything heavy loads.
"""

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field

OBJECT_FACTS = ("types", "relations")  # what the targets say of the objects (BeliefConfig.objects)
MAX_VALUE = 256  # full-state entries are uint8
DEFAULT_BELIEF_WEIGHT = 2.0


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


def targets_fingerprint(targets: list[BeliefTarget] | None) -> str | None:
    """A sha256 of the belief targets (their index, name and classes, in order); None without targets.
    ``train_config.json`` keeps the trained policy's, so an edit of ``config.json``'s targets that still
    fits the weights' shapes is found (``policies.loading``)."""
    if not targets:
        return None
    entries = [asdict(t) if isinstance(t, BeliefTarget) else dict(t) for t in targets]
    return hashlib.sha256(json.dumps(entries, sort_keys=True).encode()).hexdigest()


def check_object_facts(objects: str) -> None:
    """Raises ValueError, naming the choices, unless ``objects`` is one of :data:`OBJECT_FACTS`."""
    if objects not in OBJECT_FACTS:
        raise ValueError(f"belief.objects must be one of {', '.join(OBJECT_FACTS)}, got {objects!r}")


@dataclass
class BeliefConfig:
    """Belief regularization: a training-only head decodes the privileged full state from each step's
    features, and its cross-entropy, times ``weight``, is added to behaviour cloning's
    (policies/common/belief.py). The defaults are the recipe measured in results/ and work with no
    option set; each field is documented where the recipe chose it.

    Args:
        weight: The belief loss's weight beside behaviour cloning's cross-entropy (2 measured best on
            Memory S11 and DoorKey-8x8: results/belief-memory-s11/). 0 is plain behaviour cloning, with
            no belief head; then every other field must stay at its default.
        objects: What the targets say of the grid's objects beyond their own cells: ``types`` (each
            object's type, objects counted column by column: where objects move with the layout, the
            belief still names them) or ``relations`` (whether two objects are of the same type: on
            Memory, the turn itself). The targets are found from the training data: the agent's entries
            and those of the cells that hold an object in every frame (walls and floors, which vary
            with random layouts, never), then these facts of the objects and, with either, each
            object's color, state (a door's open, closed or locked) and cell, where they vary.
            ``pomdp a2d``'s collecting learner asks for ``relations`` (results/memory-held-out/).
        seen_only: Ask for an entry only from the step its cells have first been in the agent's view,
            so the belief is a memory of what was seen, never a guess from the layouts the data holds.
            Needs whole episodes: only the sequence models (lstm, transformer), where it is the default
            (None: on for them, off for the others).
        head_reads_belief: The action head reads the step's own view and the belief head's class
            probabilities instead of the encoder's memory, so memory reaches the action only through the
            belief (None: on for the sequence models, off for the others).
        targets: The entries the head decodes, found from the training data when training starts
            (``pomdp train``, ``pomdp a2d``, or lerobot-train from its dataset) and saved here, so
            ``from_pretrained`` rebuilds the same head. Not set by hand.
        grid: The training data's full grid, ``[width, height]``, found with the targets from the
            dataset's recorded layout (``pomdp_datasets.env_state``), so the head reads the same entries
            of a non-square grid's state; None: a square grid recovered from the state's length (configs
            saved before layouts were recorded). Not set by hand.
    """

    weight: float = DEFAULT_BELIEF_WEIGHT
    objects: str = OBJECT_FACTS[0]
    seen_only: bool | None = None
    head_reads_belief: bool | None = None
    targets: list[BeliefTarget] | None = None
    grid: list[int] | None = None

    def __post_init__(self) -> None:
        weight = self.weight
        if isinstance(weight, bool) or not isinstance(weight, int | float) or not math.isfinite(weight):
            raise ValueError(f"belief.weight must be a number >= 0, got {weight!r}")
        if weight < 0:
            raise ValueError(f"belief.weight must be >= 0 (0 = plain behaviour cloning), got {weight!r}")
        check_object_facts(self.objects)
        for name in ("seen_only", "head_reads_belief"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, bool):
                raise ValueError(f"belief.{name} must be true or false, got {value!r}")
        if self.targets is not None:
            targets = [t if isinstance(t, BeliefTarget) else BeliefTarget(**t) for t in self.targets]
            if not targets:
                raise ValueError("belief.targets must name at least one entry, or be None")
            self.targets = targets
        if self.grid is not None:
            grid = list(self.grid)
            if len(grid) != 2 or any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in grid):
                raise ValueError(f"belief.grid must be [width, height], two whole numbers >= 1, got {grid!r}")
            self.grid = grid
        if not self.active:
            changed = [name for name in ("seen_only", "head_reads_belief") if getattr(self, name)]
            changed += ["objects"] if self.objects != OBJECT_FACTS[0] else []
            changed += ["targets"] if self.targets is not None else []
            changed += ["grid"] if self.grid is not None else []
            if changed:
                raise ValueError(
                    f"belief.weight=0 is plain behaviour cloning, with no belief head, so "
                    f"{', '.join(f'belief.{name}' for name in changed)} would do nothing; "
                    "drop it or give belief.weight > 0"
                )

    @property
    def active(self) -> bool:
        """Whether training adds the belief loss (and the policy has a belief head)."""
        return self.weight > 0

    def resolve(self, sequence_model: bool) -> None:
        """Fill the per-encoder defaults (None) in place: ``seen_only`` and ``head_reads_belief`` on for a
        sequence model with the belief loss, off otherwise.

        Raises:
            ValueError: ``seen_only`` for a model that does not train on whole episodes.
        """
        on = sequence_model and self.active
        if self.seen_only is None:
            self.seen_only = on
        if self.head_reads_belief is None:
            self.head_reads_belief = on
        if self.seen_only and not sequence_model:
            raise ValueError(
                "belief.seen_only needs whole episodes (what each step's episode has shown so far), which "
                "only lstm and transformer train on"
            )
