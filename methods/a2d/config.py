"""What an ``pomdp a2d`` run is: the :class:`A2DConfig` (the CLI is generated from its fields)."""

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import ClassVar

from collect.envs import canonical_task, check_start, get_task, step_limit
from collect.envs.layouts import check_eligible
from collect.experts.a2d import DEFAULT_LOOK_STEPS
from collect.experts.learnable_env import DEFAULT_MEMORY_CAP
from collect.experts.look_planner import UNSEEN_HANDOVERS
from policies.common.configuration_belief import OBJECT_FACTS
from policies.train.config import ENCODERS, TrainConfig, nest_overrides
from pomdp_datasets.errors import BadInputError, check_number, check_whole
from pomdp_datasets.layouts import DEFAULT_TEST_SHARE, SPLITS, check_split, in_split
from pomdp_datasets.limits import check_episodes, check_workers
from pomdp_datasets.paths import check_output_folder
from pomdp_datasets.ray_session import check_ray
from pomdp_datasets.refs import check_name, check_reserved_name


@dataclass(frozen=True)
class A2DConfig:
    """One A2D run (see the module docstring)."""

    CHOICES: ClassVar[dict] = {
        "chooser": ("stop", "fixed"),
        "unseen_handover": UNSEEN_HANDOVERS,
        "round_objects": OBJECT_FACTS,
        "policy": ENCODERS,
        "layouts": SPLITS,
    }

    env: str = "memory-s11"
    """Task name, a Memory task (``pomdp tasks`` lists them)."""
    start: str = "default"
    """Start the datasets are collected from."""
    name: str | None = None
    """Dataset name (default: ENV-a2d-START)."""
    out: str = "outputs/a2d"
    """Folder for the round records, reward tables and trained policies."""
    rounds: int = 3
    """Most rounds (collect, train, evaluate, update)."""
    episodes: int = 1000
    """Episodes collected per round (1,000 and 10 epochs: with the belief loss a round's learner is at 100%
    once the expert looks; results/a2d/)."""
    seed: int = 0
    """Root seed: round ``k`` collects with ``seed + k``; training, evaluation and updates derive theirs."""
    workers: int = 1
    """Collection processes (the CPUs of a local Ray with ``ray``)."""
    ray: str | None = None
    """Run the rounds' collections and evaluations as Ray tasks: on the cluster at this address (HOST:PORT,
    as ray start --head prints it, or auto), or, with the flag alone, on one Ray of --workers CPUs started
    here for the whole run. The same datasets and numbers as without it; the reward-update rollouts (one
    random stream over all their episodes) and the training stay in this process."""
    look_steps: int = DEFAULT_LOOK_STEPS
    """The expert's look horizon."""
    chooser: str = "stop"
    """The expert's chooser: ``stop`` or ``fixed``."""
    unseen_handover: str = "guess"
    """What the expert's look planner takes ending the look before the cue is seen to be worth: ``guess``
    (what a learner that has not seen the cue can get from the go expert's data) or ``learned`` (the
    learned reward there). The learned reward is the learner's own return, and a learner that looks by
    itself earns it even from where the cue is unseen; a ``learned`` expert may then hand over there, and
    its data shows the go expert taking the correct turn without the cue in view: 12 of 19 later rounds
    collected such episodes with ``learned``, none of 29 with ``guess`` (results/memory-held-out/)."""
    temperatures: tuple[float, ...] = (1.0, 0.0)
    """Look temperature of round k's expert (the last one repeats)."""
    memory_cap: int = DEFAULT_MEMORY_CAP
    """Cap of the cue's age in the information state."""
    gamma: float = 0.95
    """Discount of the reward's backward credit."""
    alpha: float = 1.0
    """Step size of the reward update."""
    wrong_reward: float = -1.0
    """Reward of the wrong terminal in the learnable env."""
    initial_reward: str | None = None
    """A reward table (JSON file) to start from instead of all zero."""
    policy: str = "lstm"
    """Learner encoder."""
    epochs: int = 40
    """Behaviour-cloning epochs per round, and of the final pass (40: results/memory-held-out/)."""
    batch_size: int | None = 32
    """Episodes per training batch of the rounds and the final pass (32: results/memory-held-out/)."""
    lr: float | None = None
    """Learning rate (default: the policy config's optimizer_lr)."""
    belief_weight: float | None = None
    """Weight of each round's belief loss; 0: plain behaviour cloning (default: ``pomdp train``'s, 2)."""
    policy_overrides: dict = field(default_factory=dict)
    """Policy config fields, as ``pomdp train --policy-arg``, for the rounds' learners and the final one."""
    round_objects: str = "relations"
    """What the rounds' learners' belief says of the objects (their belief.objects, unless
    ``policy_overrides`` sets it): ``relations`` asks for the turn itself, which makes the learner whose
    returns adapt the expert look at the cue (results/memory-held-out/)."""
    final_pass: bool = True
    """After the last round, train the policy to deploy by behaviour cloning on the last round's dataset
    with the policy's own belief defaults (belief.objects=types), into OUT/final/: on held-out layouts
    this reached >= 95% for 12 of 12 LSTM learners where the rounds' own learners reached 4 of 6."""
    eval_starts: tuple[str, ...] = ("default", "aisle")
    """Starts the learner is evaluated from (greedy) each round."""
    eval_episodes: int = 200
    """Episodes per evaluation start."""
    update_episodes: int = 500
    """Handover episodes per round for the reward update."""
    update_beta: float = 0.0
    """Per-step chance that the expert acts after the handover in the update rollouts."""
    update_sample: bool = True
    """Sample the learner's actions in the update rollouts (else greedy)."""
    update_temperature: float | None = None
    """Look temperature of the expert in the update rollouts (default: the round's own)."""
    target: float = 0.95
    """Stop once every evaluation start's success rate reaches this (above 1: run every round)."""
    key_top_share: float | None = None
    """Share of each round's episodes whose top choice object is the key (default: as the env draws, 1/2).

    An ablation, not A2D: a data-collection choice that breaks the symmetry of the task for plain
    behaviour cloning. The right turn is the XOR of two fair coins (the cue, the order of the choice
    objects), so on balanced data no single input predicts it and plain BC sits at chance for a long
    time; with the order skewed (0.75) the cue alone predicts the turn 3 times in 4 and plain BC learns
    to keep it. The belief loss removes the need: it asks for the cue directly.
    """

    layouts: str = "all"
    """Which of the task's layouts the run may start episodes from (``train``, ``test`` or ``all``): its
    collections, its own evaluations and its reward-update rollouts alike, so a ``train`` run never
    meets a ``test`` layout (:mod:`pomdp_datasets.layouts`)."""
    test_share: float = DEFAULT_TEST_SHARE
    """The share of the task's layouts the split puts in ``test``."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "env", canonical_task(self.env))
        spec = get_task(self.env)
        if spec.family != "memory":
            raise BadInputError(f"a2d runs on Memory tasks, not {self.env!r}")
        check_start(self.env, self.start)
        check_reserved_name(check_name(self.dataset_name))  # its rounds are published under it
        for start in self.eval_starts:
            check_start(self.env, start)
        check_split(self.layouts, self.test_share)
        if self.layouts != "all":
            for start in {self.start, *self.eval_starts}:
                check_eligible(self.env, start, self.in_layouts, f"in the {self.layouts} split")
        for key in ("rounds", "epochs", "memory_cap"):
            check_whole(f"a2d {key}", getattr(self, key), 1)
        check_episodes("a2d episodes", self.episodes)
        check_episodes("a2d eval_episodes", self.eval_episodes)
        check_workers("a2d workers", self.workers)
        check_ray(self.ray)
        check_whole("a2d look_steps", self.look_steps, 0)
        check_number("a2d gamma", self.gamma, 0, 1)
        check_number("a2d alpha", self.alpha, 0, open_low=True)
        check_number("a2d wrong_reward", self.wrong_reward, -math.inf)
        check_number("a2d target", self.target, 0, open_low=True)
        for name in ("lr", "update_temperature"):
            if getattr(self, name) is not None:
                check_number(f"a2d {name}", getattr(self, name), 0, open_low=name == "lr")
        if not self.temperatures or not all(math.isfinite(t) and t >= 0 for t in self.temperatures):
            raise BadInputError(f"bad a2d temperatures {self.temperatures!r}; give one or more values >= 0")
        if not 0 <= self.update_beta <= 1:
            raise BadInputError(f"bad a2d update_beta {self.update_beta!r}; it must be in [0, 1]")
        if self.key_top_share is not None and not 0 < self.key_top_share < 1:
            raise BadInputError(f"bad a2d key_top_share {self.key_top_share!r}; it must be in (0, 1)")
        if self.belief_weight is not None and not 0 <= self.belief_weight < float("inf"):
            raise BadInputError(f"bad a2d belief_weight {self.belief_weight!r}; it must be >= 0")
        if self.update_episodes < 0:
            raise BadInputError(f"bad a2d update_episodes {self.update_episodes!r}; it must be >= 0")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or not 0 <= self.seed < 2**32:
            raise BadInputError(f"bad a2d seed {self.seed!r}; it must be a whole number in [0, 2^32)")
        check_output_folder("out", self.out)
        # The learner's settings fail here, before a round collects anything.
        from policies.train.data import check_policy_options  # torch: only once a config is built

        check_policy_options(self.learner_config("validation@r1", "validation"))
        check_policy_options(self.final_config("validation@r1", "validation"))

    def in_layouts(self, layout: str) -> bool:
        """Whether the run may start an episode from ``layout``."""
        return in_split(layout, self.layouts, self.test_share)

    @property
    def dataset_name(self) -> str:
        return self.name or f"{self.env}-a2d-{self.start}"

    def temperature(self, k: int) -> float:
        return float(self.temperatures[min(k, len(self.temperatures) - 1)])

    def expert_params(self, k: int, reward_file: Path) -> dict:
        """Round ``k``'s a2d expert parameters, on the reward in ``reward_file``."""
        return {
            "reward": str(reward_file.resolve()),
            "look_steps": self.look_steps,
            "chooser": self.chooser,
            "unseen_handover": self.unseen_handover,
            "temperature": self.temperature(k),
            "seed": self.seed,
        }

    def learner_config(self, dataset: str, out: str) -> TrainConfig:
        """Behaviour cloning of a round's learner on ``dataset`` alone, no evaluations on the way: the
        final learner's settings (:meth:`final_config`) with ``round_objects`` as its belief's objects."""
        final = self.final_config(dataset, out)
        overrides = dict(final.policy_overrides)
        belief = nest_overrides(overrides).get("belief")
        belief = belief if isinstance(belief, dict) else {}  # another value is the config's to refuse
        plain = self.belief_weight == 0 or belief.get("weight") == 0
        if not plain and "objects" not in belief:
            overrides["belief.objects"] = self.round_objects
        return replace(final, policy_overrides=overrides)

    def final_config(self, dataset: str, out: str) -> TrainConfig:
        """Behaviour cloning of the policy to deploy on ``dataset``, the last round's version; a transformer
        attends to up to the task's ``max_steps`` unless ``policy_overrides`` sets its ``max_len``."""
        overrides = dict(self.policy_overrides)
        if self.policy == "transformer" and "max_len" not in overrides:
            from policies.transformer.configuration_transformer import TransformerConfig  # torch: when used

            max_steps = step_limit(self.env, self.start)
            overrides["max_len"] = max(max_steps, TransformerConfig.max_len)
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
            policy_overrides=overrides,
        )
