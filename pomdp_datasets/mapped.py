"""Train on a version without holding it in memory: its decoded columns, cached on disk, memory-mapped.

The in-memory loader (:meth:`~pomdp_datasets.loader.EpisodeTensors.from_folder`) decodes every Parquet
file into anonymous memory (553 bytes a frame for Memory S11), so the version must fit in RAM. Here the
version is decoded once into a **column cache**: one uncompressed ``.npy`` file per feature, the
feature's declared dtype, rows in ``index`` order, opened with ``np.load(mmap_mode="r")``. The samplers
gather from those maps as from tensors; the kernel pages in what a batch touches and drops clean pages
under pressure, so a training process's anonymous memory does not grow with the version, and a version
larger than RAM trains.

Where: ``$POMDP_CACHE`` when set, else ``STORE/.cache/`` (:func:`cache_root`); one folder per data
hash, ``columns-<64 hex>-f1``, so a version with other data never reuses it, and two versions with the
same data (other Parquet settings) share one.

Checks, on every open (:func:`load_mapped`):

- the version's files against its manifest, as the in-memory loader checks them (no link, every file's
  sha256, the manifest's own hash and fields), hashed as streams, in constant memory;
- the data hash, recomputed over the cached columns themselves (exactly the bytes the batches read) and
  the version's tasks: a cache that does not give the version's data hash (edited, truncated, from
  another format) is removed and built again;
- the episode bounds, derived again from the cached ``index``, ``episode_index`` and ``frame_index``.

Building decodes the Parquet files in row batches (constant memory), hashes the values as it writes them
and keeps the cache only if they give the manifest's data hash. It writes into ``.building-HOST.PID.ID``,
fsyncs and renames the folder into place in one step, so a folder with a cache's name is always whole;
what a killed build leaves, the next build on this host removes. Room for every file is reserved
(``posix_fallocate``) before any byte is written, so a full disk stops the build at once with one line
(:class:`~pomdp_datasets.errors.WriteFailed`) and nothing is kept. A cache takes the sum of the features'
item sizes a frame (574 bytes for Memory S11, ~3.9x its Parquet files).

Deleting a cache is safe at any time (:func:`clear_cache`, ``pomdp datasets cache clear``): a training
that has it open keeps reading the files it mapped (Linux frees them once unmapped), and the next
training builds it again.
"""

import contextlib
import hashlib
import json
import os
import re
import shutil
import socket
import uuid
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import torch

from pomdp_datasets.data_hash import DataHasher
from pomdp_datasets.errors import PomdpError, WriteFailed, is_disk_full, write_failure
from pomdp_datasets.integrity import check_no_links, manifest_problems
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.manifest import IntegrityError, Manifest, dataset_files
from pomdp_datasets.processes import process_alive
from pomdp_datasets.v3_writer import INFO_PATH, TASKS_PATH, array_to_numpy
from pomdp_datasets.verify import file_problems, read_tasks

CACHE_ENV = "POMDP_CACHE"
CACHE_FORMAT = 1
CACHE_FILE = "cache.json"
BUILDING = ".building-"
DISCARDED = ".discarded-"
CHUNK_ROWS = 1 << 14  # rows decoded, hashed and checked at a time: ~10 MB, whatever the version's size
_META = (INFO_PATH, TASKS_PATH)


def cache_root(store_root: Path | str) -> Path:
    """Where column caches live: ``$POMDP_CACHE``, else ``STORE/.cache`` (never listed as a dataset)."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    return Path(store_root) / ".cache"


def cache_folder(root: Path, data_hash: str) -> Path:
    """The cache of the data whose hash is ``data_hash`` (``sha256:<64 hex>``) under ``root``.

    Raises:
        IntegrityError: If ``data_hash`` is not a sha256.
    """
    digest = data_hash.removeprefix("sha256:")
    if not data_hash.startswith("sha256:") or not re.fullmatch("[0-9a-f]{64}", digest):
        raise IntegrityError(f"bad data hash {data_hash!r}; expected sha256: and 64 hex digits")
    return Path(root) / f"columns-{digest}-f{CACHE_FORMAT}"


def load_mapped(folder: Path | str, manifest: Manifest, root: Path | str) -> EpisodeTensors:
    """A verified version as :class:`EpisodeTensors` over memory-mapped columns, building its cache first
    where there is none (or none that verifies).

    Args:
        folder: The version's folder (LeRobot ``root``), with ``manifest``'s ``manifest.json``.
        manifest: Its manifest, which must have a data hash.
        root: The cache root (:func:`cache_root`).

    Returns:
        The frames, as read-only tensors over the cache's files (``task_index`` and the rest included).

    Raises:
        IntegrityError: The version's files do not match its manifest, or its decoded data does not give
            the manifest's data hash (nothing is cached then).
        WriteFailed: The cache cannot be written (a full disk: the message says so); nothing is kept.
        PomdpError: Rows that are not one contiguous run of frames per episode, in order.
    """
    folder = Path(folder)
    if not manifest.data_hash:
        raise PomdpError(f"{manifest.ref} has no data hash, so it cannot be cached; load it into memory")
    meta = _checked_meta(folder, manifest)
    info = json.loads(meta[INFO_PATH])
    features, frames = info["features"], int(info["total_frames"])
    tasks = read_tasks(meta[TASKS_PATH])
    target = cache_folder(Path(root), manifest.data_hash)
    arrays = _open(target, features, frames, tasks, manifest.data_hash)
    if arrays is None:
        _discard(target)
        _build(folder, features, frames, tasks, manifest.data_hash, target)
        arrays = _open(target, features, frames, tasks, manifest.data_hash)
        if arrays is None:
            raise IntegrityError(f"{target}: the cache just built does not give {manifest.ref}'s data hash")
    return EpisodeTensors.from_columns(arrays, frames, int(info["fps"]), tasks, folder, tensor=_tensor)


def clear_cache(root: Path | str) -> tuple[int, int]:
    """Delete every column cache under ``root``, and what killed builds left; safe at any time.

    A build still running on this host is left alone. Returns ``(folders removed, bytes freed)``.
    """
    root = Path(root)
    removed = freed = 0
    if not root.is_dir():
        return 0, 0
    for path in sorted(root.iterdir()):
        if path.is_symlink() or not path.is_dir() or _live_build(path):
            continue
        if not (path.name.startswith(("columns-", BUILDING, DISCARDED))):
            continue
        freed += sum(f.stat().st_size for f in path.rglob("*") if f.is_file() and not f.is_symlink())
        shutil.rmtree(path, ignore_errors=True)
        removed += 1
    return removed, freed


def _checked_meta(folder: Path, manifest: Manifest) -> dict[str, bytes]:
    """The version's files against its manifest (streamed); the bytes of ``info.json`` and the tasks
    that were hashed, for parsing."""
    check_no_links(folder, str(folder))
    kept: dict[str, bytes] = {}

    def digest(rel: str) -> str:
        if rel in _META:
            kept[rel] = (folder / rel).read_bytes()
            return hashlib.sha256(kept[rel]).hexdigest()
        with open(folder / rel, "rb") as handle:
            return hashlib.file_digest(handle, "sha256").hexdigest()

    problems = file_problems(manifest, set(dataset_files(folder)), digest)
    if not problems:
        try:
            info = json.loads(kept[INFO_PATH])
        except (KeyError, ValueError):
            info = None
        problems.extend(manifest_problems(folder, manifest, info if isinstance(info, dict) else None))
    if not problems and TASKS_PATH not in kept:
        problems.append(f"missing: {TASKS_PATH}")
    if problems:
        raise IntegrityError(f"{folder} does not match its manifest: {'; '.join(problems)}")
    return kept


def _row_shape(feature: dict) -> tuple[int, ...]:
    """A frame's shape in the cache: () for a scalar (shape (1,)), as the in-memory loader keeps it."""
    shape = tuple(feature["shape"])
    return () if shape == (1,) else shape


def _file(folder: Path, key: str) -> Path:
    return folder / f"{key}.npy"


def _expected(features: dict, frames: int, data_hash: str) -> dict:
    return {"format": CACHE_FORMAT, "data_hash": data_hash, "frames": frames, "features": sorted(features)}


def _open(target: Path, features: dict, frames: int, tasks: list[str], data_hash: str) -> dict | None:
    """The cache's columns, mapped, if it is whole and gives ``data_hash``; None otherwise."""
    try:
        if json.loads((target / CACHE_FILE).read_text()) != _expected(features, frames, data_hash):
            return None
        arrays = {key: np.load(_file(target, key), mmap_mode="r", allow_pickle=False) for key in features}
    except (OSError, ValueError, EOFError):
        return None
    for key, array in arrays.items():
        shape = (frames, *_row_shape(features[key]))
        if (
            array.shape != shape
            or array.dtype != np.dtype(features[key]["dtype"])
            or not array.flags.c_contiguous
        ):
            return None
    return arrays if _data_hash(arrays, features, tasks) == data_hash else None


def _data_hash(arrays: dict[str, np.ndarray], features: dict, tasks: list[str]) -> str:
    """The data hash of mapped columns, one feature per thread (sha256 releases the GIL), in chunks."""
    hasher = DataHasher(features)

    def hash_column(key: str) -> None:
        array = arrays[key]
        for start in range(0, len(array), CHUNK_ROWS * 16):
            hasher.update_column(key, array[start : start + CHUNK_ROWS * 16])

    with ThreadPoolExecutor(min(4, os.cpu_count() or 1)) as pool:
        list(pool.map(hash_column, sorted(features)))
    return hasher.hexdigest(tasks)


def _build(folder: Path, features: dict, frames: int, tasks: list[str], data_hash: str, target: Path) -> None:
    """Decode the version into a new cache at ``target`` (see the module docstring)."""
    root = target.parent
    try:
        root.mkdir(parents=True, exist_ok=True)
        _remove_dead_builds(root)
        temp = root / f"{BUILDING}{socket.gethostname()}.{os.getpid()}.{uuid.uuid4().hex}"
        temp.mkdir()
    except OSError as err:
        raise WriteFailed(write_failure(err, root, "the training cache")) from err
    try:
        _write_columns(folder, features, frames, tasks, data_hash, temp)
        try:
            os.rename(temp, target)
        except OSError:
            if not (target / CACHE_FILE).is_file():
                raise
            # Another process built the same cache meanwhile: its copy stays (and is checked), ours goes.
        _fsync_dir(root)
    except OSError as err:
        if is_disk_full(err, temp):
            raise WriteFailed(
                f"disk full writing the training cache in {root} (it needs {_size(features, frames)} bytes "
                f"for {frames} frames): free space, or set ${CACHE_ENV} to a folder on a larger disk"
            ) from err
        raise WriteFailed(write_failure(err, temp, "the training cache")) from err
    finally:
        shutil.rmtree(temp, ignore_errors=True)


def _size(features: dict, frames: int) -> int:
    return sum(
        frames * np.dtype(f["dtype"]).itemsize * int(np.prod(_row_shape(f))) for f in features.values()
    )


def _write_columns(folder: Path, features: dict, frames: int, tasks: list[str], data_hash: str, out: Path):
    """Every feature's values into ``out/KEY.npy``, hashed on the way; kept only if they give the hash."""
    hasher = DataHasher(features)
    written = 0
    with contextlib.ExitStack() as stack:
        handles = {key: stack.enter_context(open(_file(out, key), "wb")) for key in features}
        for key, handle in handles.items():
            _start_npy(handle, features[key], frames)
        for path in sorted(folder / rel for rel in dataset_files(folder) if _is_data(rel)):
            parquet = pq.ParquetFile(path)
            # A column of a row group at a time (the writer's row group is 256 episodes): memory stays
            # at the largest such column, whatever the version's size. On this thread: one column gains
            # nothing from Arrow's pool, whose threads each kept their own heap (private memory measured
            # under RLIMIT_DATA, 100,000 S11-shaped frames: 29-48 MB for the whole run instead of ~95).
            for group in range(parquet.metadata.num_row_groups):
                written += parquet.metadata.row_group(group).num_rows
                if written > frames:
                    raise IntegrityError(
                        f"{folder} does not match its manifest: data: more than {frames} rows"
                    )
                for key, handle in handles.items():
                    column = parquet.read_row_group(group, columns=[key], use_threads=False).column(0)
                    for chunk in column.chunks:
                        values = _values(chunk, features[key])
                        hasher.update_column(key, values)
                        handle.write(values.view(np.uint8).reshape(-1).data)
        for handle in handles.values():
            handle.flush()
            os.fsync(handle.fileno())
    found = hasher.hexdigest(tasks)
    if written != frames:
        raise IntegrityError(
            f"{folder} does not match its manifest: data: decoded {written} rows, not {frames}"
        )
    if found != data_hash:
        raise IntegrityError(
            f"{folder} does not match its manifest: data: data hash {data_hash} does not match the decoded "
            f"data ({found})"
        )
    (out / CACHE_FILE).write_text(json.dumps(_expected(features, frames, data_hash)) + "\n")
    with open(out / CACHE_FILE, "rb") as handle:
        os.fsync(handle.fileno())
    _fsync_dir(out)


def _values(chunk, feature: dict) -> np.ndarray:
    """One Arrow chunk of a column as C-contiguous (n, *row shape) values of the declared dtype."""
    values = array_to_numpy(chunk, feature["shape"])
    values = values.reshape(len(values), *_row_shape(feature))
    return np.ascontiguousarray(values.astype(feature["dtype"], copy=False))


def _start_npy(handle, feature: dict, frames: int) -> None:
    """Write the ``.npy`` header of a (frames, *shape) array and reserve the room for its values."""
    dtype = np.dtype(feature["dtype"])
    shape = (frames, *_row_shape(feature))
    header = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False, "shape": shape}
    np.lib.format.write_array_header_2_0(handle, header)
    handle.flush()
    size = handle.tell() + frames * dtype.itemsize * int(np.prod(shape[1:]))
    if size > handle.tell():
        os.posix_fallocate(handle.fileno(), 0, size)  # ENOSPC now, before any value is written


def _is_data(rel: str) -> bool:
    return rel.startswith("data/") and rel.endswith(".parquet")


def _tensor(array: np.ndarray, dtype: type) -> torch.Tensor:
    """A tensor over a mapped column (no copy); a cast copy only where the dataset's dtype differs."""
    if array.dtype != np.dtype(dtype):
        return torch.from_numpy(array.astype(dtype))
    with warnings.catch_warnings():
        # The maps are read-only on purpose (nothing writes training data): no private copy can grow.
        warnings.filterwarnings(
            "ignore", message="The given NumPy array is not writable", category=UserWarning
        )
        return torch.from_numpy(array)


def _discard(target: Path) -> None:
    """Move a cache that does not verify out of the way in one step, then delete it."""
    if not target.exists() and not target.is_symlink():
        return
    aside = target.parent / f"{DISCARDED}{uuid.uuid4().hex}"
    try:
        os.rename(target, aside)
    except OSError as err:
        raise WriteFailed(write_failure(err, target.parent, "the training cache")) from err
    shutil.rmtree(aside, ignore_errors=True)


def _live_build(path: Path) -> bool:
    """Whether ``path`` is a build that a process on this host still runs."""
    host = socket.gethostname()
    prefix = f"{BUILDING}{host}."
    if not path.name.startswith(prefix):
        return False
    pid = path.name[len(prefix) :].split(".", 1)[0]
    return pid.isdigit() and process_alive(int(pid))


def _remove_dead_builds(root: Path) -> None:
    host = socket.gethostname()
    for path in root.glob(f"{BUILDING}{host}.*"):
        if not _live_build(path):
            shutil.rmtree(path, ignore_errors=True)
    for path in root.glob(f"{DISCARDED}*"):
        shutil.rmtree(path, ignore_errors=True)


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


__all__ = ["CACHE_ENV", "cache_folder", "cache_root", "clear_cache", "load_mapped"]
