"""Which layouts an evaluation may start from, the seeds that give them, and what it says about them.

``pomdp eval --layouts test`` keeps the episodes whose layout is on the ``test`` side of the split
(:mod:`pomdp_datasets.layouts`); ``--held-out-from REF ...`` keeps those whose layout none of the
versions holds. Either way the seeds are the first ``--episodes`` of eval's own stream
(:func:`pomdp_datasets.seeds.eval_seeds`) that qualify. Every evaluation then reports how many distinct
layouts it ran and how many of them the policy's training data held: the version its
``train_config.json`` (written beside its model card) names, read from the store.
"""

import dataclasses
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from collect.envs.layouts import TooFewLayouts, count_layouts, draw_seeds, reset_layouts
from pomdp_datasets.errors import PomdpError
from pomdp_datasets.layouts import DEFAULT_TEST_SHARE, in_split, version_layouts
from pomdp_datasets.resolve import resolve_dataset
from pomdp_datasets.seeds import eval_seeds
from pomdp_datasets.store import LocalStore

TRAIN_RUN_FILE = "train_config.json"  # a policy folder's run description, dataset ref and hash in it


@dataclass(frozen=True)
class LayoutFilter:
    """The layouts an evaluation may start from.

    Attributes:
        split: ``train``, ``test`` or ``all``.
        test_share: The split's test share.
        held_out_from: Refs of versions whose layouts are excluded.
        held_out: The layouts those versions hold.
    """

    split: str = "all"
    test_share: float = DEFAULT_TEST_SHARE
    held_out_from: tuple[str, ...] = ()
    held_out: frozenset[str] = frozenset()

    @property
    def active(self) -> bool:
        return self.split != "all" or bool(self.held_out_from)

    def eligible(self, layout: str) -> bool:
        return in_split(layout, self.split, self.test_share) and layout not in self.held_out

    def describe(self) -> str:
        """``test layouts (test share 0.2)``, ``layouts none of A, B holds``, or both; ``every layout``."""
        parts = []
        if self.split != "all":
            parts.append(f"{self.split} layouts (test share {self.test_share:g})")
        if self.held_out_from:
            parts.append(f"layouts none of {', '.join(self.held_out_from)} holds")
        return " and ".join(parts) or "every layout"


def load_filter(
    split: str, test_share: float, held_out_from: Sequence[str], store: LocalStore
) -> LayoutFilter:
    """The filter, with the layouts of each ``held_out_from`` version read from ``store`` (a Hub ref is
    pulled into it first).

    Raises:
        BadInputError: A ref that does not resolve.
        PomdpError: A version that records no layouts (written before layouts were).
    """
    held: set[str] = set()
    refs = []
    for ref in held_out_from:
        manifest, root = resolve_dataset(ref, store)
        layouts = version_layouts(root)
        if not layouts:
            raise PomdpError(f"{manifest.ref} records no layouts (written before they were); re-collect it")
        held.update(layouts)
        refs.append(manifest.ref)
    return LayoutFilter(split, test_share, tuple(refs), frozenset(held))


@dataclass(frozen=True)
class EpisodeDraw:
    """The reset seeds an evaluation runs and their layouts.

    Attributes:
        seeds: One per episode, in eval's stream order.
        layouts: The layout of each; None until :meth:`named` when no filter drew them (so a long
            evaluation's workers start at once).
        skipped: Seeds of the stream passed over because their layout was not eligible.
        eligible_layouts: How many of the task's layouts the filter allows (by enumeration); None when
            no filter was applied.
    """

    seeds: tuple[int, ...]
    layouts: tuple[str, ...] | None
    skipped: int = 0
    eligible_layouts: int | None = None

    def named(self, task: str, start: str) -> "EpisodeDraw":
        """This draw with its layouts, found by resetting to each seed if they are not known yet."""
        if self.layouts is not None:
            return self
        return dataclasses.replace(self, layouts=tuple(reset_layouts(task, start, self.seeds)))


def draw_episodes(task: str, start: str, episodes: int, seed: int, layouts: LayoutFilter) -> EpisodeDraw:
    """The first ``episodes`` seeds of ``eval_seeds(seed, ...)`` whose layout ``layouts`` allows.

    Raises:
        TooFewLayouts: No layout of the task qualifies, or too few seeds of the stream do; one line with
            the counts.
    """
    if not layouts.active:  # the layouts are named after the episodes ran (``named``), not before
        return EpisodeDraw(tuple(eval_seeds(seed, episodes)), None)
    eligible = check_some_eligible(task, start, layouts)
    stream = functools.partial(eval_seeds, seed)
    draw = draw_seeds(task, start, stream, episodes, layouts.eligible, what=describe_for_error(layouts))
    return EpisodeDraw(draw.seeds, draw.layouts, draw.skipped, eligible)


def check_some_eligible(task: str, start: str, layouts: LayoutFilter) -> int:
    """How many of the task's layouts (by enumeration) ``layouts`` allows.

    Raises:
        TooFewLayouts: When it allows none; the line says how many layouts the task has, how many the split
            keeps and that the held-out versions hold all of those.
    """
    counted = count_layouts(task, start)
    every = counted.layouts
    in_split_ = [layout for layout in every if in_split(layout, layouts.split, layouts.test_share)]
    eligible = sum(layout not in layouts.held_out for layout in in_split_)
    if eligible:
        return eligible
    line = f"{task} from {start} has {counted.describe()}"
    if layouts.split != "all":
        line += f", {len(in_split_)} of them in the {layouts.split} split (test share {layouts.test_share:g})"
    if not in_split_:
        raise TooFewLayouts(f"{line}: there is no episode to evaluate on")
    held = " and ".join(layouts.held_out_from)
    those = "those" if layouts.split != "all" else "them"
    raise TooFewLayouts(
        f"{line}; {held} {'hold' if len(layouts.held_out_from) > 1 else 'holds'} all {len(in_split_)} of "
        f"{those}: no unseen layout exists, so there is no held-out episode to evaluate on"
    )


def describe_for_error(layouts: LayoutFilter) -> str:
    parts = []
    if layouts.split != "all":
        parts.append(f"in the {layouts.split} split")
    if layouts.held_out_from:
        parts.append(f"outside {', '.join(layouts.held_out_from)} ({len(layouts.held_out)} layouts)")
    return " and ".join(parts)


@dataclass(frozen=True)
class TrainingLayouts:
    """The layouts of the version a policy was trained on.

    Attributes:
        ref: The version's ref, or None when the policy records none (an expert, random, or PPO).
        layouts: Its layouts, or None when they are unknown (see ``note``).
        note: Why they are unknown, if they are.
    """

    ref: str | None
    layouts: frozenset[str] | None
    note: str | None = None


def training_layouts(policy: str, store: LocalStore) -> TrainingLayouts:
    """The training data's layouts of the policy folder ``policy``, from the version its run description
    names, if ``store`` holds that version with the recorded content hash."""
    run_file = Path(policy) / TRAIN_RUN_FILE
    if not run_file.is_file():
        return TrainingLayouts(None, None, "no training data recorded (not a behaviour-cloned policy)")
    from policies.loading import read_run_description  # torch and lerobot: only for a policy folder

    dataset = read_run_description(run_file).get("dataset") or {}
    ref, content_hash = dataset.get("ref"), dataset.get("content_hash")
    if ref is None:
        return TrainingLayouts(None, None, "no training data recorded")
    try:
        manifest = store.manifest(ref)
    except (PomdpError, OSError):
        return TrainingLayouts(ref, None, f"{ref} is not in the store {store.root}")
    if content_hash is not None and manifest.content_hash != content_hash:
        return TrainingLayouts(ref, None, f"the store's {ref} is not the version trained on (content hash)")
    layouts = version_layouts(store.path(ref))
    if not layouts:
        return TrainingLayouts(ref, None, f"{ref} records no layouts (written before they were)")
    return TrainingLayouts(ref, frozenset(layouts))


def layout_report(draw: EpisodeDraw, layouts: LayoutFilter, training: TrainingLayouts) -> dict:
    """What an evaluation says about its layouts (``EvalResult.layouts``; plain JSON types)."""
    evaluated = set(draw.layouts)
    in_training = None if training.layouts is None else len(evaluated & training.layouts)
    return {
        "evaluated": len(evaluated),
        "in_training_data": in_training,
        "training_data": training.ref,
        "training_data_note": training.note,
        "drawn_from": layouts.describe(),
        "eligible_layouts": draw.eligible_layouts,
        "skipped_seeds": draw.skipped,
    }


__all__ = [
    "EpisodeDraw",
    "LayoutFilter",
    "TrainingLayouts",
    "draw_episodes",
    "layout_report",
    "load_filter",
    "training_layouts",
]
