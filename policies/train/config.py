"""What a ``pomdp train`` run is: the :class:`TrainConfig` and the names it accepts."""

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import ClassVar

from policies.devices import check_device
from pomdp_datasets.errors import BadInputError, bad_choice, check_whole
from pomdp_datasets.limits import check_seed, check_workers
from pomdp_datasets.paths import check_output_folder

ENCODERS = ("single", "framestack", "lstm", "transformer")
LOADERS = ("mapped", "memory")
DEFAULT_OUT_ROOT = Path("outputs/train")
# Items per batch when none is given: windows for the frame-based encoders, whole episodes otherwise.
DEFAULT_WINDOW_BATCH = 256
DEFAULT_EPISODE_BATCH = 8
# Fields a resumed run may change: they decide how long it runs and what it measures on the way, not
# the weights of the epochs it shares with the first run.
RESUMABLE_CHANGES = (
    "epochs",
    "eval_every",
    "eval_episodes",
    "eval_train_seeds",
    "save_every",
    "keep_last",
    "workers",
    "loader",
)


def policy_type(encoder: str) -> str:
    """LeRobot's registered type of an encoder: ``framestack`` -> ``pomdp_framestack``.

    Raises:
        BadInputError: If ``encoder`` is not one of :data:`ENCODERS` (``pomdp_`` prefix allowed).
    """
    name = encoder.removeprefix("pomdp_")
    if name not in ENCODERS:
        raise bad_choice("policy", encoder, ENCODERS)
    return f"pomdp_{name}"


@dataclass
class TrainConfig:
    """One behaviour-cloning run of an encoder on a dataset version."""

    CHOICES: ClassVar[dict] = {"policy": ENCODERS, "loader": LOADERS}

    policy: str
    """Encoder to train."""
    dataset: str
    """Dataset version: NAME@rN, NAME (the latest) or hub:ORG/REPO@rN (pulled and verified first)."""
    epochs: int = 20
    """Passes over the data (every window, or every episode, once each)."""
    batch_size: int | None = None
    """Windows (single, framestack) or whole episodes (lstm, transformer) per step (default: 256 windows,
    or 8 episodes)."""
    lr: float | None = None
    """AdamW learning rate (default: the policy config's optimizer_lr, 0.001)."""
    belief_weight: float | None = None
    """Weight of the belief loss, which decodes the privileged full state (the policy field belief.weight;
    its default is 2); 0: plain behaviour cloning."""
    seed: int = 0
    """Seeds the weights' initialization, the epochs' shuffles and the torch RNG."""
    out: str | None = None
    """Run folder (default: outputs/train/DATASET-VERSION-POLICY-sSEED)."""
    eval_every: int = 5
    """Evaluate every this many epochs and after the last one; 0: never."""
    eval_episodes: int = 50
    """Episodes per evaluation, on seeds distinct from the dataset's."""
    eval_train_seeds: bool = False
    """Also evaluate on the dataset's own episode seeds (the first ``eval_episodes`` of them)."""
    save_every: int = 5
    """Checkpoint every this many epochs (and always after the last one); 0: the last only."""
    keep_last: int = 3
    """Checkpoints kept: after each save, all but the newest this many are deleted (final/ stays)."""
    workers: int = 1
    """Env processes for the evaluations."""
    device: str = "cpu"
    """Torch device of the weights and the dataset's frames."""
    loader: str = "mapped"
    """How the frames are read: mapped (decoded once into a cache on disk, $POMDP_CACHE or STORE/.cache,
    and memory-mapped, so memory does not grow with the version; its data hash is checked on every run)
    or memory (decoded into RAM on every run). Both give the same batches."""
    policy_overrides: dict = field(default_factory=dict)
    """A policy config field to set, e.g. feature_dim=64 or belief.objects=relations (the keys and their
    defaults are listed below)."""

    def __post_init__(self) -> None:
        self.policy = policy_type(self.policy).removeprefix("pomdp_")
        lows = (("epochs", 1), ("eval_every", 0), ("eval_episodes", 1), ("save_every", 0), ("keep_last", 1))
        for name, low in lows:
            check_whole(name, getattr(self, name), low)
        check_seed("seed", self.seed)
        check_device("device", self.device)
        check_output_folder("out", self.out)
        check_workers("workers", self.workers)
        if self.loader not in LOADERS:
            raise bad_choice("loader", self.loader, LOADERS)
        if self.batch_size is not None:
            check_whole("batch_size", self.batch_size, 1)
        if self.lr is not None and not self.lr > 0:
            raise BadInputError(f"bad lr {self.lr!r}; it must be > 0")
        if self.belief_weight is not None and not 0 <= self.belief_weight < float("inf"):
            raise BadInputError(f"bad belief_weight {self.belief_weight!r}; it must be >= 0 (0 = plain BC)")
        nested = nest_overrides(self.policy_overrides)
        belief = nested.get("belief", {})
        for name, flag, override in (
            ("lr", "optimizer_lr", nested.get("optimizer_lr")),
            ("belief_weight", "belief.weight", belief.get("weight") if isinstance(belief, dict) else None),
        ):
            given = getattr(self, name)
            if given is not None and override is not None and given != override:
                raise BadInputError(
                    f"{name} {given!r} and policy override {flag}={override!r} disagree; give one of them"
                )

    def policy_fields(self) -> dict:
        """The policy config fields the run sets (:func:`nest_overrides` of ``policy_overrides``), its
        learning rate and belief weight among them where given."""
        nested = nest_overrides(self.policy_overrides)
        if self.lr is not None:
            nested["optimizer_lr"] = self.lr
        if self.belief_weight is not None:
            nested.setdefault("belief", {})["weight"] = self.belief_weight
        return nested

    @property
    def policy_type(self) -> str:
        """LeRobot's type name, ``pomdp_<policy>``."""
        return f"pomdp_{self.policy}"

    def to_dict(self) -> dict:
        """Plain JSON types, as ``train_config.json`` keeps them under ``"train"``."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "TrainConfig":
        """Inverse of :meth:`to_dict`; unknown keys are ignored."""
        known = set(cls.__dataclass_fields__)
        return cls(**{key: value for key, value in data.items() if key in known})


def nest_overrides(overrides: dict) -> dict:
    """Policy config fields as a config takes them: a dotted key names a sub-config's field
    (``belief.weight=0`` -> ``{"belief": {"weight": 0}}``), beside or merged into a ``belief={...}`` dict.

    Raises:
        BadInputError: A dotted key under a field that is not a sub-config, or a key set twice.
    """
    nested: dict = {}
    for key, value in overrides.items():
        head, dot, rest = key.partition(".")
        if not dot:
            if isinstance(value, dict) and isinstance(nested.get(head), dict):
                value = {**value, **nested[head]}
            elif head in nested:
                raise BadInputError(f"policy field {head!r} is given twice; give it once")
            nested[head] = value
            continue
        part = nested.setdefault(head, {})
        if not isinstance(part, dict) or rest in part or not rest:
            raise BadInputError(
                f"bad policy field {key!r}: give {head}.FIELD once, for a sub-config such as belief"
            )
        part[rest] = value
    return nested


def default_out(dataset_name: str, version: str, encoder: str, seed: int) -> Path:
    """``outputs/train/<name>-<version>-<encoder>-s<seed>`` (a Hub repo's ``/`` becomes ``--``)."""
    return DEFAULT_OUT_ROOT / f"{dataset_name.replace('/', '--')}-{version}-{encoder}-s{seed}"
