"""Check a dataset folder against its manifest: links, the bytes of every file, the manifest's own fields
(:mod:`pomdp_datasets.integrity`) and the decoded data.

Every consumer checks a version with these same steps: ``verify``, ``push``, ``export`` and ``view`` through
:func:`verify_folder`, the training loader on the bytes it holds in memory (:mod:`pomdp_datasets.loader`).
"""

import functools
import io
import json
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pomdp_datasets.data_hash import DataHasher
from pomdp_datasets.integrity import link_problem, manifest_problems, read_info
from pomdp_datasets.manifest import (
    Manifest,
    content_hash,
    dataset_files,
    folder_files,
    read_manifest,
    sha256_file,
)
from pomdp_datasets.progress import bar as progress_bar
from pomdp_datasets.v3_writer import INFO_PATH, TASKS_PATH, column_to_numpy

DECODE_ERRORS = (OSError, ValueError, KeyError, pa.ArrowException)  # what a damaged Parquet file raises


def verify_folder(
    folder: Path,
    manifest: Manifest | None = None,
    *,
    ref: tuple[str, str] | None = None,
    every_file: bool = False,
    progress: bool = False,
    check_data: bool = True,
) -> list[str]:
    """Re-hash a dataset folder against its manifest: every file's bytes, then its decoded data.

    Args:
        folder: The dataset folder.
        manifest: Its manifest; read from ``folder`` when None.
        ref: ``(name, version)`` the folder stands for in its store, which its manifest must name.
        every_file: A published version: a symbolic link anywhere in it is refused before anything is
            read, and a file anywhere in the folder that the manifest does not list is reported (it
            holds nothing else); False looks in ``data/`` and ``meta/`` only (a Hub snapshot also holds
            the card and ``.gitattributes``, and its files are links into the cache).
        progress: Show a bar, in bytes, of the hashing on stderr.
        check_data: Decode the data and check its data hash too (where the manifest has one).

    Returns:
        One problem per line (a link, a ``missing``, ``modified`` or ``unexpected`` file, a content hash
        that does not match its files, a manifest field that does not match its hash, folder or counts,
        or a data hash that does not match the decoded data); empty when the folder is intact. The
        manifest's fields and the data hash are checked once every file is, the data hash only where the
        manifest has one.

    Raises:
        IntegrityError: If ``manifest`` is None and the folder's manifest is missing or unreadable.
    """
    folder = Path(folder)
    link = link_problem(folder) if every_file else None
    if link is not None:
        return [link]
    manifest = manifest or read_manifest(folder)
    present = set(folder_files(folder) if every_file else dataset_files(folder))
    total = sum(_size(folder / rel) for rel in manifest.files if rel in present)
    check_data = check_data and bool(manifest.data_hash)
    if check_data:  # the data files are read twice: hashed, then decoded
        total += sum(_size(folder / rel) for rel in manifest.files if rel in present and rel[:5] == "data/")
    with progress_bar(total, "B", f"verify {manifest.ref}", progress) as hashing:
        digest = functools.partial(_file_digest, folder, on_read=hashing.update)
        problems = file_problems(manifest, present, digest)
        if not problems:
            problems.extend(manifest_problems(folder, manifest, read_info(folder), ref))
        if check_data and not problems:
            problems.extend(_data_problems(folder, manifest.data_hash, hashing.update))
    return problems


def file_problems(manifest: Manifest, present: set[str], digest: Callable[[str], str]) -> list[str]:
    """The files of a folder against its manifest's list: ``missing``, ``unreadable``, ``modified`` and
    ``unexpected`` ones, and a content hash that is not its list's.

    Args:
        manifest: The folder's manifest.
        present: The relative paths the folder holds.
        digest: The sha256 (hex) of a file given its relative path; an ``OSError`` makes it unreadable.
    """
    problems = []
    if content_hash(manifest.files) != manifest.content_hash:
        problems.append(f"manifest: content hash {manifest.content_hash} does not match its file list")
    for rel, expected in sorted(manifest.files.items()):
        if rel not in present:
            problems.append(f"missing: {rel}")
            continue
        try:
            actual = digest(rel)
        except OSError as err:
            problems.append(f"unreadable: {rel} ({err.strerror or err})")
            continue
        if actual != expected["sha256"]:
            problems.append(f"modified: {rel} (sha256 differs from the manifest)")
    problems.extend(f"unexpected: {rel}" for rel in sorted(present - set(manifest.files)))
    return problems


def _data_problems(folder: Path, expected: str, on_read) -> list[str]:
    try:
        actual = folder_data_hash(folder, on_read=on_read)
    except DECODE_ERRORS as err:
        return [f"data: cannot decode ({type(err).__name__}: {err})"]
    return data_hash_problems(expected, actual)


def data_hash_problems(expected: str, actual: str) -> list[str]:
    """The one line saying a version's decoded data is not what its data hash pins (empty if it is)."""
    if actual != expected:
        return [f"data: data hash {expected} does not match the decoded data ({actual})"]
    return []


def _file_digest(folder: Path, rel: str, on_read: Callable[[int], object]) -> str:
    return sha256_file(folder / rel, on_read=on_read)


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0  # a dangling link: reported as unreadable when it is hashed


def folder_data_hash(folder: Path, on_read: Callable[[int], object] | None = None) -> str:
    """The data hash of a LeRobot v3 dataset folder, decoded from its Parquet files.

    Args:
        folder: The dataset folder (LeRobot ``root``).
        on_read: Called with the size in bytes of each data file once it is hashed (a bar's update).

    Raises:
        OSError, ValueError, pyarrow.ArrowException: If a file is missing or cannot be decoded.
    """
    folder = Path(folder)
    features = json.loads((folder / INFO_PATH).read_text())["features"]
    hasher = DataHasher(features)
    for path in sorted((folder / "data").rglob("*.parquet")):
        table = pq.read_table(path, columns=list(features))
        hasher.update({key: column_to_numpy(table.column(key), features[key]["shape"]) for key in features})
        if on_read is not None:
            on_read(path.stat().st_size)
    return hasher.hexdigest(read_tasks(folder / TASKS_PATH))


def read_tasks(source: Path | bytes) -> list[str]:
    """The task strings of ``meta/tasks.parquet`` (a path, or its bytes), in task index order.

    Raises:
        ValueError: If the task indices are not 0..N-1.
    """
    where = source if isinstance(source, Path) else TASKS_PATH
    tasks = pd.read_parquet(source if isinstance(source, Path) else io.BytesIO(source))
    tasks = tasks.sort_values("task_index")
    if list(tasks["task_index"]) != list(range(len(tasks))):
        raise ValueError(f"{where}: task indices {list(tasks['task_index'])} are not 0..N-1")
    return [str(task) for task in tasks.index]
