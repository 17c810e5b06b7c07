"""The journal that makes a long :class:`~pomdp_datasets.v3_writer.V3Writer` write resumable.

Layout under the journal folder::

    journal.json             the complete data files (sha256, size) and what resuming them needs
    batches/FIRST-END.npz    each write batch of the unfinished data file (episodes FIRST..END-1)

A batch is fsynced under a temporary name and renamed, so one under its final name is whole; the zip's
CRC-32 of each array tells a damaged one (a sha256 would cost the writer more CPU than the batch's
encoding). The writer decides what to keep and write again; this module only stores and reads.
"""

import contextlib
import io
import json
import os
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pomdp_datasets.episode import FRAME_FIELDS, EpisodeBatch
from pomdp_datasets.manifest import sha256_file, write_file_synced

JOURNAL_FILE = "journal.json"
BATCHES_DIR = "batches"
JOURNAL_FORMAT = 1
_BATCH_NAME = re.compile(r"(\d{10})-(\d{10})\.npz")


class WriteJournal:
    """A writer's journal folder.

    Args:
        folder: Where the journal and the batches are kept (created on the first write).
        settings: What the bytes depend on besides the episodes, as JSON reads it back: a journal of
            other settings is not taken over.
    """

    def __init__(self, folder: Path, settings: dict):
        self.folder = Path(folder)
        self.settings = settings
        self.notes: list[str] = []  # what could not be trusted, and is written again
        self.written = False

    def write(self, tasks: list[str], completed: list[dict]) -> None:
        """Replace ``journal.json`` (synced): the settings, the task strings and the complete files."""
        journal = {"format": JOURNAL_FORMAT, "writer": self.settings, "tasks": tasks, "completed": completed}
        self.folder.mkdir(parents=True, exist_ok=True)
        replace_synced(self.folder / JOURNAL_FILE, json.dumps(journal).encode())
        self.written = True

    def read(self) -> dict | None:
        """The journal an earlier writer left, or None (nothing there, unreadable, other settings)."""
        path = self.folder / JOURNAL_FILE
        if not path.is_file():
            return None
        try:
            journal = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            self.notes.append(f"unreadable journal {path} ({err}); writing from the start")
            return None
        if not isinstance(journal, dict) or journal.get("format") != JOURNAL_FORMAT:
            self.notes.append(f"journal {path} is of another format; writing from the start")
            return None
        if journal.get("writer") != self.settings:
            self.notes.append(f"journal {path} has other writer settings; writing from the start")
            return None
        return journal

    def clear(self) -> None:
        """Forget everything: the journal file and every batch."""
        (self.folder / JOURNAL_FILE).unlink(missing_ok=True)
        self.remove_batches(lambda first, end: True)

    def verified_prefix(self, root: Path, completed: list[dict]) -> list[dict]:
        """The journal's complete files up to the first one under ``root`` whose bytes are not those it
        recorded."""
        for count, entry in enumerate(completed):
            for rel, expected in entry["files"].items():
                path = root / rel
                intact = path.is_file() and path.stat().st_size == expected["bytes"]
                if not (intact and sha256_file(path) == expected["sha256"]):
                    first = completed[count - 1]["episodes"] if count else 0
                    self.notes.append(
                        f"{rel} is missing or differs from the file its journal lists; writing the "
                        f"episodes from {first} on again"
                    )
                    return completed[:count]
        return completed

    def save_batch(self, batch: EpisodeBatch, first: int) -> int:
        """Make episodes ``first..`` of ``batch`` durable; returns the episode count after it."""
        buffer = io.BytesIO()
        arrays = {name: getattr(batch, name) for name in FRAME_FIELDS}
        np.savez(
            buffer, seeds=batch.seeds, tasks=np.array(batch.tasks, dtype=str), lengths=batch.lengths, **arrays
        )
        end = first + len(batch)
        folder = self.folder / BATCHES_DIR
        folder.mkdir(parents=True, exist_ok=True)
        # Synced before the rename, so a batch under its final name is whole. The folder is not synced
        # per batch: a batch lost with it (power cut) is only written again.
        replace_synced(folder / f"{first:010d}-{end:010d}.npz", buffer.getvalue(), sync_folder=False)
        return end

    def batch_files(self) -> list[tuple[int, int, Path]]:
        """``(first, end, path)`` of each durable batch, in episode order (a batch whose write was cut
        short is removed)."""
        folder = self.folder / BATCHES_DIR
        found = []
        for path in sorted(folder.iterdir()) if folder.is_dir() else []:
            if match := _BATCH_NAME.fullmatch(path.name):
                found.append((int(match[1]), int(match[2]), path))
            else:
                path.unlink()
        return found

    def remove_batches(self, drop: Callable[[int, int], bool]) -> None:
        """Delete the batches ``(first, end)`` for which ``drop`` is true."""
        for first, end, path in self.batch_files():
            if drop(first, end):
                path.unlink(missing_ok=True)


def file_entries(root: Path, relatives: list[str]) -> dict[str, dict]:
    """Sync complete files under ``root`` and describe them for the journal: ``{rel: {sha256, bytes}}``."""
    files = {}
    for rel in relatives:
        with open(root / rel, "rb") as handle:
            os.fsync(handle.fileno())
        files[rel] = {"sha256": sha256_file(root / rel), "bytes": (root / rel).stat().st_size}
    return files


def load_batch(data: bytes, episodes: int) -> EpisodeBatch:
    """A durable batch back from its bytes; reading every array checks its CRC-32."""
    with np.load(io.BytesIO(data)) as arrays:
        batch = EpisodeBatch(
            seeds=arrays["seeds"],
            tasks=tuple(str(task) for task in arrays["tasks"]),
            lengths=arrays["lengths"],
            **{name: arrays[name] for name in FRAME_FIELDS},
        )
    if len(batch) != episodes or batch.frames != int(batch.lengths.sum()):
        raise ValueError(f"{len(batch)} episodes of {batch.frames} frames, not {episodes} whole episodes")
    return batch


def replace_synced(path: Path, data: bytes, sync_folder: bool = True) -> None:
    """Write ``path`` whole or not at all: a synced temporary file renamed over it."""
    temporary = path.with_name(path.name + ".tmp")
    write_file_synced(temporary, data)
    os.replace(temporary, path)
    if sync_folder:
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def durable_episodes(journal_dir: Path) -> int:
    """Episodes a resumable writer has made durable in ``journal_dir``, as its file names say."""
    journal_dir = Path(journal_dir)
    batches = journal_dir / BATCHES_DIR
    ends = [int(m[2]) for p in batches.glob("*.npz") if (m := _BATCH_NAME.fullmatch(p.name))]
    with contextlib.suppress(OSError, ValueError, KeyError, IndexError, TypeError):
        ends.append(json.loads((journal_dir / JOURNAL_FILE).read_text())["completed"][-1]["episodes"])
    return max(ends, default=0)
