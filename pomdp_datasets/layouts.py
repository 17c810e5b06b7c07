"""Layouts as data: an episode's layout is a digest of its initial full state, and a task's layouts split
into ``train`` and ``test`` by that digest alone.

The initial full state (:mod:`pomdp_datasets.env_state`: the whole grid's encoding, agent x, y and
direction, the carried object) fixes everything an episode's start holds — for Memory the hallway length,
the start column, the cue and the order of the choice objects. Two episodes with the same digest started
from the same layout, whatever their reset seeds. The split needs no table: a layout is ``test`` when the
first 32 bits of its digest fall below ``test_share`` of their range, so every dataset, collection and
evaluation of any version agrees on it.
"""

import hashlib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from pomdp_datasets.errors import BadInputError, bad_choice

LAYOUT_COLUMN = "layout"  # the per-episode column of meta/episodes
EPISODES_GLOB = "meta/episodes/chunk-*/file-*.parquet"
DIGEST_CHARS = 16  # 64 bits: no two of a few million layouts collide by chance
DEFAULT_TEST_SHARE = 0.2
SPLITS = ("train", "test", "all")


def layout_id(initial_state: np.ndarray) -> str:
    """The layout of an episode: the first ``DIGEST_CHARS`` hex digits of sha256 of its initial full state.

    Raises:
        ValueError: ``initial_state`` is not a 1-D uint8 vector.
    """
    state = np.asarray(initial_state)
    if state.ndim != 1 or state.dtype != np.uint8:
        raise ValueError(f"an initial full state is a 1-D uint8 vector; got {state.dtype} {state.shape}")
    return hashlib.sha256(np.ascontiguousarray(state).tobytes()).hexdigest()[:DIGEST_CHARS]


def check_split(split: str, test_share: float = DEFAULT_TEST_SHARE) -> None:
    """``split`` is ``train``, ``test`` or ``all`` and ``test_share`` a share strictly between 0 and 1.

    Raises:
        BadInputError: Naming the bad value and the choices.
    """
    if split not in SPLITS:
        raise bad_choice("--layouts", split, SPLITS)
    is_real = isinstance(test_share, int | float) and not isinstance(test_share, bool)
    if not is_real or not 0 < test_share < 1:
        raise BadInputError(f"bad --test-share {test_share!r}; it must be a number strictly between 0 and 1")


def layout_split(layout: str, test_share: float = DEFAULT_TEST_SHARE) -> str:
    """``"test"`` or ``"train"``: which side of the split ``layout`` (a :func:`layout_id`) is on."""
    return "test" if int(layout[:8], 16) < test_share * 2**32 else "train"


def in_split(layout: str, split: str, test_share: float = DEFAULT_TEST_SHARE) -> bool:
    """Whether ``layout`` belongs to ``split`` (``all`` holds every layout)."""
    return split == "all" or layout_split(layout, test_share) == split


def layouts_summary(count: int | None, split: dict | None = None) -> str:
    """A version's layouts in one line: its distinct count (a manifest's ``layouts``) and, for a
    collection told ``--layouts``, the split it drew from (its ``extra["layout_split"]``)."""
    if count is None:
        return "not recorded (a version written before layouts were)"
    line = f"{count} distinct initial states (layout ids in meta/episodes, column '{LAYOUT_COLUMN}')"
    if split:
        skipped = split.get("skipped_seeds")
        line += f"; only {split['split']} layouts (test share {split['test_share']:g}"
        line += f", {skipped:,} reset seeds skipped)" if skipped is not None else ")"
    return line


def version_layouts(root: Path | str) -> list[str]:
    """The layout of each episode of the dataset at ``root``, in episode order; ``[]`` for a version
    written before layouts were recorded (its meta/episodes has no ``layout`` column)."""
    files = sorted(Path(root).glob(EPISODES_GLOB))
    if not files or any(LAYOUT_COLUMN not in pq.read_schema(f).names for f in files):
        return []
    # Two columns only: the per-episode statistics beside them are most of each file's bytes.
    tables = [pq.read_table(f, columns=["episode_index", LAYOUT_COLUMN]) for f in files]
    pairs = []
    for table in tables:
        episodes, layouts = table.column("episode_index").to_pylist(), table.column(LAYOUT_COLUMN).to_pylist()
        pairs.extend(zip(episodes, layouts, strict=True))
    return [layout for _, layout in sorted(pairs)]


__all__ = [
    "LAYOUT_COLUMN",
    "DEFAULT_TEST_SHARE",
    "DIGEST_CHARS",
    "SPLITS",
    "check_split",
    "in_split",
    "layout_id",
    "layouts_summary",
    "layout_split",
    "version_layouts",
]
