"""Load a dataset version into memory once, as flat tensors the samplers gather from.

``LeRobotDataset.__getitem__`` decodes one row at a time (~330 windows/s here); training instead reads the
Parquet files once with pyarrow into contiguous tensors, one row per frame in ``index`` order, and the
samplers in :mod:`pomdp_datasets.sampling` build batches by index arithmetic on them.

The bytes that are parsed are the bytes that are hashed: with a manifest beside ``meta/``, the folder is
checked as ``pomdp datasets verify`` checks it (:mod:`pomdp_datasets.verify`), on the bytes in memory: no
symbolic link in it, every file it lists read, hashed and compared before anything is decoded, the
manifest's fields against their hash and ``meta/info.json``, then the decoded columns (every feature)
against the data hash, so a corrupted or edited version is never trained on.
"""

import hashlib
import json
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch
from torch import Tensor

from pomdp_datasets import schema
from pomdp_datasets.data_hash import DataHasher
from pomdp_datasets.errors import PomdpError
from pomdp_datasets.integrity import check_no_links, manifest_problems
from pomdp_datasets.manifest import (
    MANIFEST_FILE,
    IntegrityError,
    Manifest,
    dataset_files,
    read_manifest,
)
from pomdp_datasets.refs import DatasetRef
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_writer import INFO_PATH, TASKS_PATH, array_to_numpy, column_to_numpy
from pomdp_datasets.verify import DECODE_ERRORS, data_hash_problems, file_problems, read_tasks

COLUMNS = (
    schema.GRID,
    schema.DIRECTION,
    schema.ACTION,
    "timestamp",
    "episode_index",
    "frame_index",
    "index",
    "task_index",
)
OPTIONAL_COLUMNS = (schema.ENV_STATE,)


@dataclass(frozen=True)
class EpisodeTensors:
    """A whole dataset in memory: one row per frame, episodes contiguous and in order.

    Attributes:
        grid: (N, 7, 7, 3) uint8 egocentric views.
        direction: (N,) int64 agent directions.
        action: (N,) int64 actions.
        timestamp: (N,) float32 LeRobot timestamps (``frame_index / fps``).
        episode_index: (N,) int64 episode of each frame.
        frame_index: (N,) int64 step of each frame within its episode.
        starts: (E,) int64 index of each episode's first frame.
        lengths: (E,) int64 frames per episode.
        fps: The dataset's nominal frames per second.
        environment_state: (N, S) uint8 privileged full states, or None for a dataset without them. Only
            training reads them (belief targets); no policy input does.
        task_index: (N,) int64 task of each frame (LeRobot's ``task_index``), or None where not loaded.
        tasks: The task strings of ``meta/tasks.parquet`` (MiniGrid's missions), task index order.
    """

    grid: Tensor
    direction: Tensor
    action: Tensor
    timestamp: Tensor
    episode_index: Tensor
    frame_index: Tensor
    starts: Tensor
    lengths: Tensor
    fps: int
    environment_state: Tensor | None = None
    task_index: Tensor | None = None
    tasks: tuple[str, ...] = ()

    @property
    def num_frames(self) -> int:
        return int(self.grid.shape[0])

    @property
    def num_episodes(self) -> int:
        return int(self.starts.shape[0])

    @property
    def device(self) -> torch.device:
        return self.grid.device

    @property
    def episode_start(self) -> Tensor:
        """(N,) int64: the index of the first frame of each frame's episode."""
        return self.starts[self.episode_index]

    def to(self, device: torch.device | str) -> "EpisodeTensors":
        """A copy on ``device`` (e.g. the GPU, so batches are gathered there)."""
        tensors = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("fps", "tasks")}
        return replace(
            self, **{name: None if tensor is None else tensor.to(device) for name, tensor in tensors.items()}
        )

    @classmethod
    def from_folder(cls, folder: Path | str, verify: bool = True) -> "EpisodeTensors":
        """Load a LeRobot v3 dataset folder written by :class:`~pomdp_datasets.v3_writer.V3Writer`.

        Args:
            folder: The dataset folder (LeRobot's ``root``).
            verify: Check the folder against ``manifest.json``, when it has one: links, every file's
                bytes, the manifest's fields, the decoded data's hash.

        Returns:
            The dataset's frames as tensors.

        Raises:
            IntegrityError: If a file is a link, missing, modified or unexpected with respect to the
                manifest (the message names it), the manifest is unreadable or disagrees with its hash or
                the data's meta, or the decoded data does not match the data hash.
            PomdpError: If the folder is not a dataset, or its index columns are not one contiguous run
                of frames per episode in order.
        """
        folder = Path(folder)
        files = _read_files(folder, verify)
        info = json.loads(files.info)
        features = info["features"]
        hasher = DataHasher(features) if files.manifest is not None and files.manifest.data_hash else None
        # The data hash covers every feature: decode them all, once, where it is checked.
        columns = list(features) if hasher else _read_columns(features)
        with ThreadPoolExecutor(1) as hashing:  # hashing one file while the next decodes (GIL released)
            tables, hashed = [], []
            for raw in files.data:
                tables.append(pq.read_table(pa.BufferReader(raw), columns=columns))
                if hasher is not None:
                    hashed.append(hashing.submit(_hash_table, hasher, tables[-1], features))
            table = pa.concat_tables(tables)
            arrays = {key: _decoded(table.column(key), features[key]) for key in columns}
            if hasher is not None:
                _check_data_hash(folder, files, hasher, [future.result for future in hashed])
        return cls.from_columns(
            arrays, int(info["total_frames"]), int(info["fps"]), _tasks(files, folder), folder
        )

    @classmethod
    def from_columns(
        cls,
        arrays: dict[str, np.ndarray],
        frames: int,
        fps: int,
        tasks: Sequence[str],
        folder: Path,
        tensor: Callable[[np.ndarray, type], Tensor] | None = None,
    ) -> "EpisodeTensors":
        """The dataset over its decoded (or memory-mapped) columns, one array of ``frames`` rows per feature.

        Args:
            tensor: Makes a column a tensor of a dtype (default: over the array, cast only where needed).

        Raises:
            PomdpError: Rows that are not one contiguous run of frames per episode, in order.
        """
        tensor = tensor or _tensor
        state = arrays.get(schema.ENV_STATE)
        starts, lengths = episode_bounds(arrays, frames, folder)
        return cls(
            grid=tensor(arrays[schema.GRID], np.uint8),
            direction=tensor(arrays[schema.DIRECTION], np.int64),
            action=tensor(arrays[schema.ACTION], np.int64),
            timestamp=tensor(arrays["timestamp"], np.float32),
            episode_index=tensor(arrays["episode_index"], np.int64),
            frame_index=tensor(arrays["frame_index"], np.int64),
            starts=torch.from_numpy(starts),
            lengths=torch.from_numpy(lengths),
            fps=fps,
            environment_state=None if state is None else tensor(state, np.uint8),
            task_index=tensor(arrays["task_index"], np.int64),
            tasks=tuple(tasks),
        )

    @classmethod
    def from_store(
        cls, ref: DatasetRef | str, store: LocalStore | None = None, verify: bool = True
    ) -> "EpisodeTensors":
        """Load a published version, ``NAME@rN`` or ``NAME`` (latest), from a local store.

        Args:
            ref: The dataset reference.
            store: The store; the default store (``$POMDP_STORE``) when None.
            verify: Hash every file against the version's manifest first.

        Raises:
            BadInputError: If the reference names nothing in the store.
            IntegrityError: If the version's files do not match its manifest.
        """
        store = store if store is not None else LocalStore()
        return cls.from_folder(store.path(ref), verify=verify)


def _decoded(column: pa.ChunkedArray, feature: dict) -> np.ndarray:
    """A column as a writable (N, *shape) array of the feature's dtype ((N,) for shape (1,)), copied once
    from its chunks: Arrow memory is read-only, and combining the chunks first would copy it twice."""
    parts = [array_to_numpy(chunk, feature["shape"]) for chunk in column.chunks]
    if not parts:
        return column_to_numpy(column, feature["shape"]).astype(feature["dtype"])
    out = np.empty((len(column), *parts[0].shape[1:]), np.dtype(feature["dtype"]))
    start = 0
    for part in parts:
        out[start : start + len(part)] = part
        start += len(part)
    return out


def _tasks(files: "_Files", folder: Path) -> tuple[str, ...]:
    """The task strings in task index order (LeRobot reads ``tasks.iloc[task_index]``: row order)."""
    if files.tasks is None:
        raise PomdpError(f"{folder} is not a LeRobot v3 dataset: no {TASKS_PATH}")
    return tuple(read_tasks(files.tasks))


def _tensor(array: np.ndarray, dtype: type) -> Tensor:
    """A tensor over ``array`` (writable, from :func:`_decoded`), cast only where its dtype differs."""
    return torch.from_numpy(array.astype(dtype, copy=False))


def _read_columns(features: dict) -> list[str]:
    return [*COLUMNS, *(key for key in OPTIONAL_COLUMNS if key in features)]


def read_feature(folder: Path | str, key: str) -> np.ndarray:
    """One feature of every frame of a dataset folder (any LeRobot v3 one), in ``index`` order: (N, *shape).

    No manifest check: for a folder another tool wrote (lerobot-train's dataset root).

    Raises:
        PomdpError: If the folder is not a dataset or has no such feature.
    """
    folder = Path(folder)
    files = _read_files(folder, verify=False)
    features = json.loads(files.info)["features"]
    if key not in features:
        raise PomdpError(f"{folder} has no {key!r} feature; it has {sorted(features)}")
    tables = [pq.read_table(pa.BufferReader(raw), columns=[key, "index"]) for raw in files.data]
    table = pa.concat_tables(tables).sort_by("index")
    return column_to_numpy(table.column(key), features[key]["shape"])


@dataclass(frozen=True)
class _Files:
    """The bytes a load parses: ``meta/info.json``, every data file (sorted), ``meta/tasks.parquet`` (when
    checked), and the manifest they were checked against (None: not checked)."""

    info: bytes
    data: list[bytes]
    tasks: bytes | None
    manifest: Manifest | None


def _read_files(folder: Path, verify: bool) -> _Files:
    """The bytes of ``meta/info.json`` and of every data file (sorted), checked against the manifest.

    With a manifest, the check comes first, so a link or a missing or damaged file is named as such.
    """
    manifest = None
    if verify and (folder / MANIFEST_FILE).is_file():
        check_no_links(folder, str(folder))
        manifest = read_manifest(folder)
        kept = _verified_bytes(folder, manifest, dataset_files(folder))
    else:
        kept = {rel: (folder / rel).read_bytes() for rel in dataset_files(folder) if _is_parsed(rel)}
    if INFO_PATH not in kept:
        raise PomdpError(f"{folder} is not a dataset folder: no {INFO_PATH}")
    data_files = sorted(rel for rel in kept if _is_data(rel))
    if not data_files:
        raise PomdpError(f"{folder} has no data files under data/")
    return _Files(kept[INFO_PATH], [kept[rel] for rel in data_files], kept.get(TASKS_PATH), manifest)


def _is_data(rel: str) -> bool:
    return rel.startswith("data/") and rel.endswith(".parquet")


def _is_parsed(rel: str) -> bool:
    return rel in (INFO_PATH, TASKS_PATH) or _is_data(rel)


def _verified_bytes(folder: Path, manifest: Manifest, present: list[str]) -> dict[str, bytes]:
    """info.json, tasks and data files, read once and hashed: the bytes parsed are the bytes checked; then
    the manifest's own fields (:func:`~pomdp_datasets.integrity.manifest_problems`)."""
    kept: dict[str, bytes] = {}

    def digest(rel: str) -> str:
        raw = (folder / rel).read_bytes()
        if _is_parsed(rel):
            kept[rel] = raw
        return hashlib.sha256(raw).hexdigest()

    problems = file_problems(manifest, set(present), digest)
    if not problems:
        info = json.loads(kept[INFO_PATH]) if INFO_PATH in kept else None
        problems.extend(manifest_problems(folder, manifest, info if isinstance(info, dict) else None))
    if problems:
        raise IntegrityError(f"{folder} does not match its manifest: {'; '.join(problems)}")
    return kept


def _hash_table(hasher: DataHasher, table: pa.Table, features: dict) -> None:
    """Add one data file's decoded values to the data hash, chunk by chunk (views, not copies)."""
    for key in features:
        for chunk in table.column(key).chunks:
            hasher.update_column(key, array_to_numpy(chunk, features[key]["shape"]))


def _check_data_hash(folder: Path, files: _Files, hasher: DataHasher, waits: list) -> None:
    """The decoded columns against the manifest's data hash, as ``verify`` checks the files.

    Args:
        folder: The dataset folder (for messages).
        files: What was read; its tasks and manifest.
        hasher: The data hash of every data file, once ``waits`` (the hashing of each) have returned.
        waits: Callables that return when each data file is hashed, re-raising what its hashing raised.

    Raises:
        IntegrityError: If they differ, or the data or the tasks cannot be decoded.
    """
    try:
        for wait in waits:
            wait()
        if files.tasks is None:
            raise ValueError(f"no {TASKS_PATH}")
        problems = data_hash_problems(files.manifest.data_hash, hasher.hexdigest(read_tasks(files.tasks)))
    except DECODE_ERRORS as err:
        problems = [f"data: cannot decode ({type(err).__name__}: {err})"]
    if problems:
        raise IntegrityError(f"{folder} does not match its manifest: {'; '.join(problems)}")


def episode_bounds(
    arrays: dict[str, np.ndarray], total_frames: int, folder: Path, chunk: int = 1 << 16
) -> tuple[np.ndarray, ...]:
    """Episode starts and lengths, after checking the rows are episodes in order, frames in order.

    The samplers find a frame's episode by index arithmetic, so a dataset whose rows are not laid out
    like this would give wrong windows silently; refuse it instead. Read ``chunk`` rows at a time, so
    memory-mapped columns are checked in constant memory.

    Raises:
        PomdpError: Rows that are not frames 0..N-1, episodes that are not contiguous runs 0, 1, 2, ...
            in order, or a ``frame_index`` that does not count 0, 1, ... within each episode.
    """
    index, episode, frame = arrays["index"], arrays["episode_index"], arrays["frame_index"]
    n = len(index)
    if n != total_frames:
        raise PomdpError(f"{folder}: rows are not frames 0..{total_frames - 1} in order ({n} rows read)")
    changes, previous = [], None
    for low in range(0, n, chunk):
        part = episode[low : low + chunk]
        if not np.array_equal(index[low : low + chunk], np.arange(low, low + len(part))):
            raise PomdpError(f"{folder}: rows are not frames 0..{total_frames - 1} in order ({n} rows read)")
        first = np.array([previous is None or part[0] != previous])
        changes.append(low + np.flatnonzero(np.r_[first, part[1:] != part[:-1]]))
        previous = part[-1]
    starts = np.concatenate(changes) if changes else np.zeros(0, np.int64)
    lengths = np.diff(np.r_[starts, n])
    if not np.array_equal(episode[starts], np.arange(len(starts))):
        raise PomdpError(f"{folder}: episodes are not stored as contiguous runs 0, 1, 2, ... in order")
    for low in range(0, n, chunk):
        part = np.asarray(episode[low : low + chunk])  # now known to be each row's episode number
        rows = np.arange(low, low + len(part))
        if not np.array_equal(frame[low : low + chunk], rows - starts[part]):
            raise PomdpError(f"{folder}: frame_index does not count 0, 1, ... within each episode")
    return starts.astype(np.int64), lengths.astype(np.int64)


__all__ = ["EpisodeTensors", "episode_bounds", "read_feature"]
