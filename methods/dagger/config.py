"""What a ``pomdp dagger`` run is: the :class:`DaggerConfig` (the CLI is generated from its fields)."""

import math
from dataclasses import dataclass, field
from typing import ClassVar

from collect.envs import canonical_task, check_start
from collect.envs.layouts import check_eligible
from collect.experts.dp import DPExpert
from policies.train.config import ENCODERS, TrainConfig
from pomdp_datasets.errors import BadInputError, check_number, check_whole
from pomdp_datasets.layouts import DEFAULT_TEST_SHARE, SPLITS, check_split, in_split
from pomdp_datasets.limits import check_episodes
from pomdp_datasets.paths import check_output_folder
from pomdp_datasets.refs import check_name, check_reserved_name


@dataclass(frozen=True)
class DaggerConfig:
    """One DAgger run (:mod:`methods.dagger.loop`)."""

    CHOICES: ClassVar[dict] = {"policy": ENCODERS, "layouts": SPLITS}

    env: str = "babyai-gotoobjmaze-s4"
    """Task name or MiniGrid / BabyAI id, any task the ``dp`` expert serves (``pomdp tasks`` lists them)."""
    start: str = "default"
    """Start of every episode."""
    name: str | None = None
    """Dataset name (default: ENV-dagger): round ``k`` publishes version ``r{k+1}``."""
    out: str = "outputs/dagger"
    """Folder for the rounds' learners, ``rounds.jsonl`` and the policy to deploy (``OUT/final/``)."""
    rounds: int = 4
    """Rounds (roll out, label, aggregate, train)."""
    episodes: int = 1000
    """Episodes rolled out and labelled per round."""
    betas: tuple[float, ...] = (1.0, 0.0)
    """Round k's chance per step that the expert acts instead of the learner (the last one repeats). Round
    0 has no learner: its beta must be 1 (the expert's own demonstrations). ``1, 0``: Ross et al.'s
    "beta = 1 only in the first round"."""
    rollout_cap: float = 3.0
    """Cut a rolled-out episode after this multiple of the expert's shortest solution from its reset; 0:
    run it to the env's step limit, which on the mazes is ~100 times the solution (a lost learner's loops)."""
    sample: bool = False
    """Sample the learner's actions from its softmax in the rollouts (else greedy, as it is deployed)."""
    eval_episodes: int = 200
    """Episodes of the run's layouts each round's learner is judged on, greedy and to the env's step limit,
    on seeds of the loop's own (never ``pomdp eval``'s): the number to choose settings on; 0: none."""
    seed: int = 0
    """Root seed: round ``k``'s rollouts, its training and the learner's draws derive theirs."""
    policy: str = "lstm"
    """Learner encoder."""
    epochs: int = 10
    """Behaviour-cloning epochs of each round's learner, on all the rounds' data so far."""
    batch_size: int | None = None
    """Training batch (default: the policy's)."""
    lr: float | None = None
    """Learning rate (default: the policy config's optimizer_lr)."""
    belief_weight: float | None = None
    """Weight of the belief loss; 0: plain behaviour cloning (default: ``pomdp train``'s)."""
    policy_overrides: dict = field(default_factory=dict)
    """Policy config fields, as ``pomdp train --policy-arg``."""
    layouts: str = "train"
    """Which of the task's layouts the rollouts start from (``train``, ``test`` or ``all``); judge the
    final policy on ``test`` with ``pomdp eval --layouts test``."""
    test_share: float = DEFAULT_TEST_SHARE
    """The share of the task's layouts the split puts in ``test``."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "env", canonical_task(self.env))
        DPExpert(self.env)  # refuses a task dp cannot serve, in one line
        check_start(self.env, self.start)
        check_reserved_name(check_name(self.dataset_name))
        check_split(self.layouts, self.test_share)
        if self.layouts != "all":
            check_eligible(self.env, self.start, self.in_layouts, f"in the {self.layouts} split")
        for key in ("rounds", "epochs"):
            check_whole(f"dagger {key}", getattr(self, key), 1)
        check_episodes("dagger episodes", self.episodes)
        if self.eval_episodes != 0:
            check_episodes("dagger eval_episodes", self.eval_episodes)
        if not self.betas or not all(
            isinstance(b, int | float) and not isinstance(b, bool) and math.isfinite(b) and 0 <= b <= 1
            for b in self.betas
        ):
            raise BadInputError(f"bad dagger betas {self.betas!r}; give one or more values in [0, 1]")
        if self.betas[0] != 1:
            raise BadInputError(
                f"bad dagger betas {self.betas!r}: round 0 has no learner yet, so its beta must be 1"
            )
        if self.rollout_cap != 0:
            check_number("dagger rollout_cap (0 or at least 1)", self.rollout_cap, 1)
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or not 0 <= self.seed < 2**32:
            raise BadInputError(f"bad dagger seed {self.seed!r}; it must be a whole number in [0, 2^32)")
        check_output_folder("out", self.out)
        from policies.train.data import check_policy_options  # torch: only once a config is built

        check_policy_options(self.learner_config("validation@r1", "validation"))

    @property
    def dataset_name(self) -> str:
        return self.name or f"{self.env}-dagger"

    def beta(self, k: int) -> float:
        return float(self.betas[min(k, len(self.betas) - 1)])

    def in_layouts(self, layout: str) -> bool:
        """Whether the run may start an episode from ``layout``."""
        return in_split(layout, self.layouts, self.test_share)

    def learner_config(self, dataset: str, out: str) -> TrainConfig:
        """Behaviour cloning of a round's learner on ``dataset`` (every round's episodes so far)."""
        return TrainConfig(
            policy=self.policy,
            dataset=dataset,
            epochs=self.epochs,
            batch_size=self.batch_size,
            lr=self.lr,
            belief_weight=self.belief_weight,
            seed=self.seed,
            out=out,
            eval_every=0,
            save_every=0,
            policy_overrides=dict(self.policy_overrides),
        )
