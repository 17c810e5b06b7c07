"""``reproduce belief``: the encoder study twice, plain behaviour cloning against BC with the belief loss.

Both arms are :class:`~methods.reproduce.study.EncoderStudy` runs on the same dataset version, seeds and
evaluations (``OUT/plain``, ``OUT/belief``, each with its own table, curves and logs); the plain arm may
train longer, since it needs to. Then every belief run's head is probed on held-out DP episodes (a version
collected from another root seed; :mod:`.belief_probe`), and ``OUT`` gets the comparison: ``table.md``,
``summary.json`` and ``curves.png`` (both arms on one figure).
"""

import json
import shlex
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from collect.collector import CollectRequest, collect
from eval.belief_probe import belief_probe, probe_rows
from eval.cue_window import task_analysis
from eval.curves import load_run
from eval.plots import plot_arms
from policies.common.configuration_belief import DEFAULT_BELIEF_WEIGHT
from policies.loading import load_policy
from policies.train.checkpoint import FINAL
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.store import LocalStore

from .study import (
    OUTPUT_ROOT,
    THRESHOLDS,
    EncoderStudy,
    dataset_hashes,
    find_dataset,
    plus_minus,
    run_study,
    seconds_cell,
    study_dataset_name,
)

ARMS = ("plain", "belief")
PROBE_SEED_OFFSET = 1000  # the held-out probe version's root seed: the study's collection seed + this


@dataclass(frozen=True)
class BeliefStudy:
    """One ``reproduce belief`` experiment.

    Attributes:
        task: ``doorkey-8x8`` or ``memory-s11``.
        belief_weight: The belief arm's weight (the plain arm's is 0).
        plain_epochs: Epochs of the plain arm (default: the belief arm's).
        probe_episodes: Held-out DP episodes the belief heads are probed on.
        base: Everything else, as for ``reproduce encoders`` (its ``out``: the results folder).
    """

    task: str
    belief_weight: float = DEFAULT_BELIEF_WEIGHT
    plain_epochs: int | None = None
    probe_episodes: int = 200
    base: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.belief_weight > 0:
            raise BadInputError(f"bad belief_weight {self.belief_weight!r}; the belief arm needs one > 0")
        for name in ("plain_epochs", "probe_episodes"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or value < 1):
                raise BadInputError(f"bad {name} {value!r}; it must be a whole number >= 1")
        self.arm("belief")  # validates the shared settings

    @property
    def out(self) -> Path:
        return Path(self.base.get("out") or OUTPUT_ROOT / f"belief-{self.task}")

    def arm(self, name: str) -> EncoderStudy:
        """The arm's encoder study, resolved (every size filled in)."""
        settings = {**self.base, "task": self.task}
        runs_root = Path(settings.pop("runs_root", None) or OUTPUT_ROOT / "runs" / self.out.name)
        study = EncoderStudy(**{**settings, "out": str(self.out / name), "runs_root": str(runs_root / name)})
        if name == "belief":
            return replace(study, belief_weight=self.belief_weight).resolved()
        study = replace(study, belief_weight=0.0).resolved()
        return replace(study, epochs=self.plain_epochs or self.arm("belief").epochs)


def probe_dataset(study: EncoderStudy, episodes: int, store: LocalStore):
    """The held-out DP version the heads are probed on: reused when it exists, else collected."""
    request = CollectRequest(
        env=study.task,
        start=study.start,
        expert="dp",
        episodes=episodes,
        seed=study.collect_seed + PROBE_SEED_OFFSET,
        name=f"{study_dataset_name(study.task, study.start)}-probe",
    )
    found = find_dataset(request, store)
    return found or collect(request, store, progress=False, command=["pomdp", "reproduce", "belief"])


def run_belief_study(
    study: BeliefStudy, store: LocalStore | None = None, progress: bool = False, command: Sequence[str] = ()
) -> dict:
    """Run (or finish) both arms, probe the belief heads, write the comparison; returns its summary."""
    store = store or LocalStore()
    summaries = {name: run_study(study.arm(name), store, progress=progress) for name in ARMS}
    belief_arm = study.arm("belief")
    probe_manifest = probe_dataset(belief_arm, study.probe_episodes, store)
    tensors = EpisodeTensors.from_folder(store.path(probe_manifest.ref))
    probes = {}
    for encoder, row in summaries["belief"]["encoders"].items():
        probes[encoder] = [
            belief_probe(load_policy(Path(run) / FINAL), probe_manifest, tensors) for run in row["runs"]
        ]
    # Memory: the cue window, the bound of what a memoryless or 5-frame policy can reach on this data.
    analysis = task_analysis(study.task)
    bound = analysis(store.manifest(summaries["belief"]["dataset"]["ref"]), store) if analysis else None
    summary = {
        "study": {**asdict(study), "out": str(study.out)},
        "bound": bound["cue_window"]["text"] if bound else None,
        "arms": {name: {"out": str(study.arm(name).out), "summary": summaries[name]} for name in ARMS},
        "probe": {"dataset": probe_manifest.ref, "content_hash": probe_manifest.content_hash, "runs": probes},
        "command": list(command),
    }
    out = study.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "table.md").write_text(render_comparison(summary))
    arm_runs = {
        name: [load_run(run) for row in summaries[name]["encoders"].values() for run in row["runs"]]
        for name in ARMS
    }
    plot_arms(arm_runs, out / "curves.png", title=study.task)
    return summary


def _threshold_cells(row: dict) -> list[str]:
    cells = []
    for threshold in THRESHOLDS:
        hit = row[f"to_{threshold:g}"]
        per_seed = ", ".join("—" if e is None else str(e) for e in hit["per_seed_epoch"])
        cells += [f"{per_seed} ({hit['reached']}/{len(row['seeds'])})", seconds_cell(hit)]
    return cells


def render_comparison(summary: dict) -> str:
    """``table.md``: per encoder and arm, epochs and seconds to 95% / 100%, final success; the probes."""
    study = summary["study"]
    data = summary["arms"]["belief"]["summary"]["dataset"]
    lines = [
        f"# Belief loss against plain behaviour cloning: {study['task']} ({data['start']} start)",
        "",
        f"Dataset `{data['ref']}` ({dataset_hashes(data)}), {data['episodes']} DP episodes. "
        "Epochs to a threshold: the first evaluation at or above it, per seed (reached/seeds); seconds as "
        "`wall (train)`, the mean over the seeds that reached it: wall clock with the evaluations, and the "
        "training steps alone.",
        "",
        "| encoder | arm | epochs | final success | epochs to 95% | s to 95% | epochs to 100% | s to 100% |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for encoder in summary["arms"]["belief"]["summary"]["encoders"]:
        for arm in ARMS:
            arm_summary = summary["arms"][arm]["summary"]
            row = arm_summary["encoders"].get(encoder)
            if row is None:
                continue
            weight = arm_summary["study"]["belief_weight"]
            label = "plain BC" if arm == "plain" else f"belief (w={weight:g})"
            final = plus_minus(row["final_success"], 100) + "%"
            epochs = arm_summary["study"]["epochs"]
            lines.append(
                f"| {encoder} | {label} | {epochs} | {final} | {' | '.join(_threshold_cells(row))} |"
            )
    probe = summary["probe"]
    lines += [
        "",
        f"## What the belief heads learned (held-out `{probe['dataset']}`, mean over the seeds)",
        "",
        "Accuracy of the belief head per target (steps counted): over every step, before the agent first "
        "saw the cell, from then on, and at the decision step (Memory); `majority` is the best constant "
        "guess.",
    ]
    for encoder, runs in probe["runs"].items():
        lines += [
            "",
            f"### {encoder}",
            "",
            "| target | all steps | before seen | after seen | at the decision | majority |",
            "|---|---|---|---|---|---|",
            *probe_rows(runs),
        ]
    if summary.get("bound"):
        lines += ["", "## What bounds the memoryless encoders", "", summary["bound"]]
    lines += ["", "## Commands", "", "```"]
    if summary.get("command"):
        lines.append(shlex.join(summary["command"]))
    for arm in ARMS:
        lines.append(summary["arms"][arm]["summary"]["commands"][0])
    lines += ["```", "", "Each arm's own table, curves and per-run logs: `plain/`, `belief/`.", ""]
    return "\n".join(lines)


__all__ = ["ARMS", "BeliefStudy", "render_comparison", "run_belief_study"]
