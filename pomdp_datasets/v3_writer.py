"""Write episodes in LeRobot's v3 dataset layout with pyarrow.

LeRobot's own writer (``add_frame``/``save_episode``) manages ~230 frames/s here, far below the
environment's ~8.6k steps/s, so the collector writes the same files directly: whole batches of
episodes per Parquet write, statistics computed with vectorized numpy. ``LeRobotDataset(repo_id,
root=...)`` loads the result (tested).

Layout under ``root``::

    meta/info.json  meta/stats.json  meta/tasks.parquet  meta/episodes/chunk-000/file-000.parquet
    data/chunk-000/file-000.parquet  (more files once one passes ``data_files_size_in_mb``)

Data file ``k`` and meta/episodes file ``k`` hold the same episodes: both are complete when the writer
moves on, which is what makes a long write resumable (``journal_dir``, :mod:`.write_journal`).
Resuming never reads back an unfinished Parquet file (it has no footer yet): the episodes written since
the last complete file are kept beside it, each write batch in its own fsynced file, and are written
again on resume.
"""

import contextlib
import json
from collections.abc import Sequence
from pathlib import Path

import datasets
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pomdp_datasets import schema, stats
from pomdp_datasets.data_hash import DataHasher
from pomdp_datasets.episode import Episode, EpisodeBatch
from pomdp_datasets.layouts import LAYOUT_COLUMN, layout_id
from pomdp_datasets.write_journal import WriteJournal, file_entries, load_batch

DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
CHUNKS_SIZE = 1000
DATA_FILES_SIZE_IN_MB = 100
# Episodes are buffered and written this many at a time (one Parquet row group each), so the bytes on
# disk depend only on the episodes, never on how a caller happened to batch them. Small enough that the
# last, partial batch (written when the collection has ended) takes little time.
WRITE_BATCH_EPISODES = 256
# meta/episodes: per-episode stats of every feature dimension, ~12 KB of float64 an episode on Memory
# S11, which makes it larger than the frames. Encoding them costs more than anything else the writer does:
# zstd over dictionary pages stores ~0.15 KB an episode at ~3.6 us a collected frame, lz4 without
# dictionaries ~0.5 KB at ~1.6 us (measured, 2-core box). Parquet's own min/max page statistics are of no
# use to a reader of these files (none filters on them) and are not written.
EPISODES_PARQUET_OPTIONS = {"compression": "lz4", "use_dictionary": False, "write_statistics": False}
VIDEO_FILES_SIZE_IN_MB = 200
# The bytes this writer makes of given episodes: raised whenever they change (compression, row groups,
# meta/episodes columns), so a content hash can be told apart from the data (pomdp_datasets.data_hash).
# 1: per-episode quantiles in meta/episodes. Manifests without it were written before it was recorded.
WRITER_FORMAT = 1


def hf_features(features: dict[str, dict]) -> datasets.Features:
    """The ``datasets.Features`` LeRobot derives from ``features`` (its ``get_hf_features_from_features``).

    Built here rather than imported: LeRobot's module pulls in torch, which costs seconds per
    collection process. A test checks that both agree for every task's features.
    """
    arrays = {2: datasets.Array2D, 3: datasets.Array3D, 4: datasets.Array4D, 5: datasets.Array5D}
    hf = {}
    for key, feature in features.items():
        shape = tuple(feature["shape"])
        if shape == (1,):
            hf[key] = datasets.Value(dtype=feature["dtype"])
        elif len(shape) == 1:
            hf[key] = datasets.Sequence(length=shape[0], feature=datasets.Value(dtype=feature["dtype"]))
        elif len(shape) in arrays:
            hf[key] = arrays[len(shape)](shape=shape, dtype=feature["dtype"])
        else:
            raise ValueError(f"feature {key!r} has an unsupported shape {shape}")
    return datasets.Features(hf)


def _nested_lists(flat: np.ndarray, shape: Sequence[int]) -> pa.Array:
    """A (N, *shape) array as Arrow nested lists, the storage of a ``datasets`` ArrayND column."""
    array: pa.Array = pa.array(flat.reshape(-1))
    for size in reversed(shape):
        offsets = np.arange(0, len(array) + 1, size, dtype=np.int32)
        array = pa.ListArray.from_arrays(pa.array(offsets), array)
    return array


def _column(values: np.ndarray, field: pa.Field, shape: Sequence[int]) -> pa.Array:
    if isinstance(field.type, pa.ExtensionType):
        return pa.ExtensionArray.from_storage(field.type, _nested_lists(values, shape))
    if pa.types.is_fixed_size_list(field.type):
        return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), shape[0])
    return pa.array(values.reshape(-1), type=field.type)


class V3Writer:
    """Appends batches of episodes to a LeRobot v3 dataset folder, then writes its metadata.

    Args:
        root: The dataset folder to create (must not hold a dataset already).
        features: LeRobot ``features`` (see ``pomdp_datasets.schema.episode_features``).
        fps: Nominal frames per second for timestamps.
        robot_type: LeRobot's ``robot_type`` field.
        data_files_size_in_mb: Start a new data file once the current one passes this size.
        journal_dir: Where to keep what makes the writing resumable (see the module docstring), or None.
            A writer given the folder of an interrupted one continues from its last durable batch:
            ``total_episodes`` says how many episodes it holds already, ``resume_notes`` what it could
            not trust and writes again. The bytes end up those of a write that never stopped.
    """

    def __init__(
        self,
        root: Path,
        features: dict[str, dict],
        fps: int = schema.FPS,
        robot_type: str | None = None,
        data_files_size_in_mb: float = DATA_FILES_SIZE_IN_MB,
        journal_dir: Path | None = None,
    ):
        self.root = Path(root)
        self.features = features
        self.fps = fps
        self.robot_type = robot_type
        self.data_files_size_in_mb = data_files_size_in_mb
        self.arrow_schema = hf_features(features).arrow_schema
        self._tasks: dict[str, int] = {}
        self._episodes_writer: pq.ParquetWriter | None = None
        self._pending: list[EpisodeBatch] = []
        self._pending_episodes = 0
        self._stats = {key: stats.DatasetStats() for key in features}
        self._data = DataHasher(features)
        self.data_hash: str | None = None  # set by finalize
        self._file_index = 0
        self._file_bytes = 0
        self._writer: pq.ParquetWriter | None = None
        self._file_batch_frames: list[int] = []  # frames of each batch in the current data file
        self._completed: list[dict] = []  # the journal's entry of each complete data file
        self.journal_dir = Path(journal_dir) if journal_dir is not None else None
        self.total_episodes = 0
        self.total_frames = 0
        self.total_successes = 0
        self.durable_episodes = 0
        self._journal = WriteJournal(self.journal_dir, self._settings()) if journal_dir is not None else None
        self.resume_notes: list[str] = self._journal.notes if self._journal is not None else []
        if self._journal is not None:
            self._resume()

    def _data_file(self) -> tuple[int, int]:
        return self._file_index // CHUNKS_SIZE, self._file_index % CHUNKS_SIZE

    def _open_writer(self) -> pq.ParquetWriter:
        if self._writer is None:
            chunk, file = self._data_file()
            path = self.root / DATA_PATH.format(chunk_index=chunk, file_index=file)
            path.parent.mkdir(parents=True, exist_ok=True)
            # zstd, and dictionaries only for scalar columns: half snappy's size, and the
            # (7, 7, 3) and full-state lists write ~40% faster without dictionary pages. No page
            # statistics, as in meta/episodes.
            scalars = [
                f.name
                for f in self.arrow_schema
                if len(self.features[f.name]["shape"]) == 1 and self.features[f.name]["shape"][0] == 1
            ]
            self._writer = pq.ParquetWriter(
                path, self.arrow_schema, compression="zstd", use_dictionary=scalars, write_statistics=False
            )
        return self._writer

    def add(self, episodes: Sequence[Episode] | EpisodeBatch) -> None:
        """Append whole episodes, in order: a list of them, or an :class:`EpisodeBatch`."""
        batch = episodes if isinstance(episodes, EpisodeBatch) else EpisodeBatch.from_episodes(episodes)
        self._pending.append(batch)
        self._pending_episodes += len(batch)
        if self._pending_episodes >= WRITE_BATCH_EPISODES:
            pending = EpisodeBatch.concat(self._pending)
            first = 0
            while len(pending) - first >= WRITE_BATCH_EPISODES:
                self._write(pending.take(first, first + WRITE_BATCH_EPISODES))
                first += WRITE_BATCH_EPISODES
            self._pending = [pending.take(first, len(pending))] if first < len(pending) else []
            self._pending_episodes = len(pending) - first

    def _write(self, batch: EpisodeBatch, durable: bool = True) -> None:
        if self._journal is not None and durable:
            if not self._journal.written:  # the settings the batches are written with come first
                self._write_journal()
            self.durable_episodes = self._journal.save_batch(batch, self.total_episodes)
        lengths = batch.lengths
        n = batch.frames
        episode_index = np.repeat(np.arange(self.total_episodes, self.total_episodes + len(batch)), lengths)
        frame_index = np.arange(n) - np.repeat(batch.starts, lengths)
        task_index = np.repeat([self._task_index(task) for task in batch.tasks], lengths)
        values = {
            schema.GRID: batch.grid,
            schema.DIRECTION: batch.direction.astype(np.int64, copy=False),
            schema.ENV_STATE: batch.env_state,
            schema.ACTION: batch.action.astype(np.int64, copy=False),
            schema.REWARD: batch.reward.astype(np.float32, copy=False),
            schema.DONE: batch.done.astype(bool, copy=False),
            schema.SUCCESS: batch.success.astype(bool, copy=False),
            "timestamp": (frame_index / self.fps).astype(np.float32),
            "frame_index": frame_index,
            "episode_index": episode_index,
            "index": np.arange(self.total_frames, self.total_frames + n),
            "task_index": task_index.astype(np.int64),
        }
        columns = [
            _column(values[field.name], field, self.features[field.name]["shape"])
            for field in self.arrow_schema
        ]
        table = pa.Table.from_arrays(columns, schema=self.arrow_schema)
        self._open_writer().write_table(table)
        # Most full-state dimensions never change; both kinds of statistics skip them.
        varying = {key: stats.varying_columns(stats.as_rows(v)) for key, v in values.items()}
        self._append_episode_rows(self._episode_table(batch, values, varying))
        for key, feature_values in values.items():
            self._stats[key].update(feature_values, varying[key])
        self._data.update(values)
        self._file_bytes += table.nbytes
        self._file_batch_frames.append(n)
        self.total_episodes += len(batch)
        self.total_frames += n
        self.total_successes += int(batch.succeeded.sum())
        if self._file_bytes >= self.data_files_size_in_mb * 1024 * 1024:
            self._complete_file()

    def _task_index(self, task: str) -> int:
        return self._tasks.setdefault(task, len(self._tasks))

    def _episode_table(self, batch: EpisodeBatch, values: dict, varying: dict) -> pa.Table:
        chunk, file = self._data_file()
        lengths, episodes = batch.lengths, len(batch)
        ends = self.total_frames + np.cumsum(lengths)
        columns: dict[str, pa.Array] = {
            "episode_index": pa.array(np.arange(self.total_episodes, self.total_episodes + episodes)),
            "tasks": pa.array([[task] for task in batch.tasks], type=pa.list_(pa.string())),
            "length": pa.array(lengths),
            LAYOUT_COLUMN: pa.array([layout_id(batch.env_state[start]) for start in batch.starts]),
            "data/chunk_index": pa.array(np.full(episodes, chunk, dtype=np.int64)),
            "data/file_index": pa.array(np.full(episodes, file, dtype=np.int64)),
            "dataset_from_index": pa.array(ends - lengths),
            "dataset_to_index": pa.array(ends),
        }
        for key, feature_values in values.items():
            for stat, array in stats.episode_stats(feature_values, lengths, varying[key]).items():
                offsets = pa.array(np.arange(0, array.size + 1, array.shape[1], dtype=np.int32))
                columns[f"stats/{key}/{stat}"] = pa.ListArray.from_arrays(
                    offsets, pa.array(array.reshape(-1))
                )
        columns["meta/episodes/chunk_index"] = pa.array(np.full(episodes, chunk, dtype=np.int64))
        columns["meta/episodes/file_index"] = pa.array(np.full(episodes, file, dtype=np.int64))
        return pa.table(columns)

    def _append_episode_rows(self, table: pa.Table) -> None:
        # Written as the batches come (one row group each), so finalize has no big table left to encode.
        if self._episodes_writer is None:
            chunk, file = self._data_file()
            path = self.root / EPISODES_PATH.format(chunk_index=chunk, file_index=file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._episodes_writer = pq.ParquetWriter(path, table.schema, **EPISODES_PARQUET_OPTIONS)
        self._episodes_writer.write_table(table)

    def __enter__(self) -> "V3Writer":
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is not None:
            self.abandon()

    def abandon(self) -> None:
        """Close the open files after a failure without finishing them (a full disk may refuse even that):
        what is durable is in the journal, and a resume removes the rest."""
        for writer in (self._writer, self._episodes_writer):
            if writer is not None:
                with contextlib.suppress(OSError):
                    writer.close()
                writer.is_open = False  # else pyarrow's __del__ closes it again, and prints why it cannot
        self._writer = self._episodes_writer = None

    def _close_files(self) -> None:
        for writer in (self._writer, self._episodes_writer):
            if writer is not None:
                writer.close()
        self._writer = self._episodes_writer = None
        self._file_bytes = 0

    def _file_paths(self) -> list[str]:
        """The data and meta/episodes files of the current file index, relative to ``root``."""
        chunk, file = self._data_file()
        return [path.format(chunk_index=chunk, file_index=file) for path in (DATA_PATH, EPISODES_PATH)]

    def _complete_file(self) -> None:
        """Close the current data file and its meta/episodes file; journal them if resumable."""
        self._close_files()
        if self._journal is not None:
            self._completed.append(
                {
                    "files": file_entries(self.root, self._file_paths()),
                    "batch_frames": self._file_batch_frames,
                    "episodes": self.total_episodes,
                    "frames": self.total_frames,
                    "successes": self.total_successes,
                    "tasks": len(self._tasks),
                }
            )
            self._write_journal()
            self._journal.remove_batches(lambda first, end: end <= self.total_episodes)
        self._file_batch_frames = []
        self._file_index += 1

    def finalize(self) -> dict:
        """Close the data files and write ``meta/``; returns the ``info.json`` content.

        :attr:`data_hash` is then the data hash of every frame written.
        """
        if self._pending:
            self._write(EpisodeBatch.concat(self._pending))
            self._pending, self._pending_episodes = [], 0
        if self.total_episodes == 0:
            raise ValueError("cannot finalize a dataset with no episodes")
        self._close_files()
        tasks = pd.DataFrame(
            {"task_index": list(self._tasks.values())}, index=pd.Index(self._tasks, name="task")
        )
        tasks.to_parquet(self.root / TASKS_PATH)
        # Compact: json's C encoder (indent=None) is ~10x faster on these long lists.
        self._write_json(STATS_PATH, {key: acc.result() for key, acc in self._stats.items()}, indent=None)
        info = {
            "codebase_version": schema.CODEBASE_VERSION,
            "fps": self.fps,
            "features": self.features,
            "total_episodes": self.total_episodes,
            "total_frames": self.total_frames,
            "total_tasks": len(self._tasks),
            "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": self.data_files_size_in_mb,
            "video_files_size_in_mb": VIDEO_FILES_SIZE_IN_MB,
            "data_path": DATA_PATH,
            "video_path": None,
            "robot_type": self.robot_type,
            "splits": {"train": f"0:{self.total_episodes}"},
        }
        self._write_json(INFO_PATH, info)
        self.data_hash = self._data.hexdigest(list(self._tasks))
        return info

    def _write_json(self, relative: str, content: dict, indent: int | None = 4) -> None:
        path = self.root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(content, indent=indent) + "\n")

    # Resuming (journal_dir).

    def _settings(self) -> dict:
        """What the bytes depend on besides the episodes: a journal of other settings is not resumed."""
        settings = {
            "features": self.features,
            "fps": self.fps,
            "robot_type": self.robot_type,
            "data_files_size_in_mb": self.data_files_size_in_mb,
            "write_batch_episodes": WRITE_BATCH_EPISODES,
        }
        return json.loads(json.dumps(settings))  # as a journal reads back: lists, not tuples

    def _write_journal(self) -> None:
        self._journal.write(list(self._tasks), self._completed)

    def _resume(self) -> None:
        """Take over what an interrupted writer left in ``journal_dir``; with nothing there, start afresh.

        Files under ``root`` that the journal does not list as complete (an unfinished data file, a
        finalize cut short) are removed, then the durable batches after the last complete file are
        written again.
        """
        journal = self._journal.read()
        completed = self._journal.verified_prefix(self.root, journal["completed"]) if journal else []
        keep = {rel for entry in completed for rel in entry["files"]}
        for path in sorted(self.root.rglob("*")) if self.root.is_dir() else []:
            if path.is_file() and path.relative_to(self.root).as_posix() not in keep:
                path.unlink()
        if completed:
            self._tasks = {task: i for i, task in enumerate(journal["tasks"][: completed[-1]["tasks"]])}
        for entry in completed:
            self._restore_completed(entry)
        if journal is None:
            self._journal.clear()
        else:
            self._replay_batches()
            self._write_journal()  # the complete files kept, if the journal listed more
        self.durable_episodes = self.total_episodes

    def _restore_completed(self, entry: dict) -> None:
        """Count a complete file in as if it had just been written: its statistics batch by batch, in
        the order they were added (the float sums then come out bit for bit the same)."""
        table = pq.read_table(self.root / self._file_paths()[0])
        values = {
            key: column_to_numpy(table.column(key), self.features[key]["shape"]) for key in self.features
        }
        first = 0
        for frames in entry["batch_frames"]:
            for key, column in values.items():
                part = column[first : first + frames]
                self._stats[key].update(part, stats.varying_columns(stats.as_rows(part)))
            first += frames
        self._data.update(values)
        self._completed.append(entry)
        self.total_episodes, self.total_frames = entry["episodes"], entry["frames"]
        self.total_successes = entry["successes"]
        self._file_index += 1

    def _replay_batches(self) -> None:
        """Write the durable batches after the last complete file again, up to the first gap or damaged
        batch; that one and the later ones are removed (their episodes run again)."""
        for first, end, path in self._journal.batch_files():
            if end <= self.total_episodes:  # in a complete file already
                path.unlink()
                continue
            if first != self.total_episodes:
                break
            try:
                batch = load_batch(path.read_bytes(), end - first)
            except Exception as err:  # from zipfile, numpy or a missing array: damaged
                self.resume_notes.append(
                    f"durable batch {path.name} is damaged ({type(err).__name__}: {err}); writing the "
                    f"episodes from {first} on again"
                )
                break
            self._write(batch, durable=False)
        self._journal.remove_batches(lambda first, end: first >= self.total_episodes)


def column_to_numpy(column: pa.ChunkedArray, shape: Sequence[int]) -> np.ndarray:
    """An Arrow column of this project's layout -> (N, *shape) numpy array without per-row Python work.

    Scalars (shape ``(1,)``) come back as (N,).
    """
    return array_to_numpy(column.combine_chunks(), shape)


def array_to_numpy(array: pa.Array, shape: Sequence[int]) -> np.ndarray:
    """:func:`column_to_numpy` of one Arrow array; a view of its memory (read-only) where Arrow allows."""
    if isinstance(array, pa.ExtensionArray):
        array = array.storage
    depth = 0
    while pa.types.is_list(array.type) or pa.types.is_fixed_size_list(array.type):
        array = array.flatten()
        depth += 1
    flat = array.to_numpy(zero_copy_only=False)
    if depth == 0:
        return flat
    return flat.reshape(-1, *shape)
