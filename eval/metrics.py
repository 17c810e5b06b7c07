"""What an evaluation measures: per-episode records and their summary, ``EvalResult`` (JSON-able)."""

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

Z_95 = 1.959963984540054  # two-sided 95% normal quantile


def study_reward(length: int, max_steps: int, success: bool) -> float:
    """The study's reward: ``1 - 0.9 * length / max_steps`` on success, 0 otherwise.

    It is MiniGrid's own ``_reward`` (``1 - 0.9 * (step_count / max_steps)``, same operation order, so the
    floats are equal) at the step that succeeds.
    """
    return 1 - 0.9 * (length / max_steps) if success else 0.0


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95% by default); ``(0, 1)`` when ``n == 0``."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # The bounds are exactly 0 and 1 at the extremes; rounding would leave 1 - 1e-16.
    low = 0.0 if successes == 0 else max(0.0, center - half)
    high = 1.0 if successes == n else min(1.0, center + half)
    return low, high


@dataclass(frozen=True)
class EpisodeRecord:
    """One evaluated episode.

    Attributes:
        seed: The env's reset seed.
        length: Steps taken.
        success: Ended on the goal (DoorKey) or the matching object's cell (Memory).
        reward: :func:`study_reward` of the episode.
        max_steps: The episode's own step limit (a BabyAI level sets it at reset from its mission); None in
            records written before it was kept.
        saw_cue: Memory: the cue object was visible (in the 7x7 view, not occluded) in an observation the
            agent acted on; None for other tasks.
        wrong: Memory: terminated on the failure cell (chose the wrong object); None for other tasks.
    """

    seed: int
    length: int
    success: bool
    reward: float
    saw_cue: bool | None = None
    wrong: bool | None = None
    max_steps: int | None = None


@dataclass(frozen=True)
class EvalResult:
    """An evaluation's summary and its episodes; ``to_dict``/``from_dict`` round-trip through JSON.

    Attributes:
        agent: What was evaluated (``dp``, ``random``, or the policy's type and path).
        task: Task name, e.g. ``memory-s11``.
        start: Named start.
        seed: Root seed of the eval seeds, or None when explicit seeds were given.
        max_steps: The env's step limit (the reward's denominator).
        episodes: Number of episodes.
        successes: Number of successful episodes.
        success_rate: ``successes / episodes``.
        success_ci95: Wilson 95% interval of the success rate.
        mean_reward: Mean :func:`study_reward`.
        mean_length: Mean episode length in steps.
        saw_cue_rate: Memory: share of episodes that saw the cue; None for other tasks.
        wrong_rate: Memory: share of episodes that chose the wrong object; None for other tasks.
        records: One :class:`EpisodeRecord` per episode, in seed order.
        layouts: What ``pomdp eval`` found about the episodes' layouts (:func:`eval.layouts.layout_report`:
            distinct layouts evaluated, how many the policy's training data held, how the seeds were
            drawn); None where not computed.
    """

    agent: str
    task: str
    start: str
    seed: int | None
    max_steps: int
    episodes: int
    successes: int
    success_rate: float
    success_ci95: tuple[float, float]
    mean_reward: float
    mean_length: float
    saw_cue_rate: float | None
    wrong_rate: float | None
    records: tuple[EpisodeRecord, ...]
    layouts: dict | None = None

    @classmethod
    def from_records(
        cls,
        records: Sequence[EpisodeRecord],
        *,
        agent: str,
        task: str,
        start: str,
        seed: int | None,
        max_steps: int,
    ) -> "EvalResult":
        """Summarize ``records`` (at least one)."""
        n = len(records)
        if n == 0:
            raise ValueError("an evaluation needs at least one episode")
        successes = sum(r.success for r in records)
        memory = records[0].saw_cue is not None
        return cls(
            agent=agent,
            task=task,
            start=start,
            seed=seed,
            max_steps=max_steps,
            episodes=n,
            successes=successes,
            success_rate=successes / n,
            success_ci95=wilson_interval(successes, n),
            mean_reward=sum(r.reward for r in records) / n,
            mean_length=sum(r.length for r in records) / n,
            saw_cue_rate=sum(bool(r.saw_cue) for r in records) / n if memory else None,
            wrong_rate=sum(bool(r.wrong) for r in records) / n if memory else None,
            records=tuple(records),
        )

    def to_dict(self) -> dict:
        """Plain JSON types (tuples become lists in JSON)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "EvalResult":
        """Inverse of :meth:`to_dict` (also of its JSON)."""
        fields = dict(data)
        fields["success_ci95"] = tuple(fields["success_ci95"])
        fields["records"] = tuple(EpisodeRecord(**r) for r in fields["records"])
        return cls(**fields)

    def write_json(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as indented JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    def summary_rows(self) -> list[tuple[str, str]]:
        """(label, value) rows for a short table."""
        low, high = self.success_ci95
        rows = [
            ("agent", self.agent),
            ("env", f"{self.task} (start {self.start})"),
            ("episodes", str(self.episodes)),
            ("success", f"{self.success_rate:.1%}  [95% CI {low:.1%}, {high:.1%}]"),
            ("mean reward", f"{self.mean_reward:.4f}"),
            ("mean length", f"{self.mean_length:.2f} steps (max {self.max_steps})"),
        ]
        if self.saw_cue_rate is not None:
            rows.append(("saw cue", f"{self.saw_cue_rate:.1%}"))
            rows.append(("chose wrong", f"{self.wrong_rate:.1%}"))
        if self.layouts is not None:
            rows.extend(layout_rows(self.layouts))
        return rows


def layout_rows(report: dict) -> list[tuple[str, str]]:
    """The summary rows of an evaluation's layout report: what was drawn, and what training held."""
    drawn = report["drawn_from"]
    if report["eligible_layouts"] is not None:
        drawn += (
            f": {report['eligible_layouts']} of the task's layouts; {report['skipped_seeds']:,} seeds skipped"
        )
    if report["in_training_data"] is not None:
        held = (
            f"{report['in_training_data']} of them in the policy's training data ({report['training_data']})"
        )
    else:
        held = f"training data unknown: {report['training_data_note']}"
    return [("drawn from", drawn), ("layouts", f"{report['evaluated']} distinct; {held}")]
