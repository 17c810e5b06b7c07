"""Check a dataset folder against its manifest: the bytes of every file and the decoded data."""

import json
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pomdp_datasets.data_hash import DataHasher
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


def verify_folder(
    folder: Path,
    manifest: Manifest | None = None,
    *,
    every_file: bool = False,
    progress: bool = False,
    check_data: bool = True,
) -> list[str]:
    """Re-hash a dataset folder against its manifest: every file's bytes, then its decoded data.

    Args:
        folder: The dataset folder.
        manifest: Its manifest; read from ``folder`` when None.
        every_file: Report a file anywhere in the folder that the manifest does not list (a published
            version holds nothing else); False looks in ``data/`` and ``meta/`` only (a Hub snapshot
            also holds the card and ``.gitattributes``).
        progress: Show a bar, in bytes, of the hashing on stderr.
        check_data: Decode the data and check its data hash too (where the manifest has one).

    Returns:
        One problem per line (``missing``, ``modified``, ``unexpected`` file, a content hash that does
        not match its files, or a data hash that does not match the decoded data); empty when the folder
        is intact. The data hash is checked once every file is, and only where the manifest has one.

    Raises:
        IntegrityError: If ``manifest`` is None and the folder's manifest is missing or unreadable.
    """
    folder = Path(folder)
    manifest = manifest or read_manifest(folder)
    problems = []
    if content_hash(manifest.files) != manifest.content_hash:
        problems.append(f"manifest: content hash {manifest.content_hash} does not match its file list")
    present = set(folder_files(folder) if every_file else dataset_files(folder))
    total = sum(_size(folder / rel) for rel in manifest.files if rel in present)
    check_data = check_data and bool(manifest.data_hash)
    if check_data:  # the data files are read twice: hashed, then decoded
        total += sum(_size(folder / rel) for rel in manifest.files if rel in present and rel[:5] == "data/")
    with progress_bar(total, "B", f"verify {manifest.ref}", progress) as hashing:
        for rel, expected in sorted(manifest.files.items()):
            if rel not in present:
                problems.append(f"missing: {rel}")
                continue
            try:
                digest = sha256_file(folder / rel, on_read=hashing.update)
            except OSError as err:
                problems.append(f"unreadable: {rel} ({err.strerror or err})")
                continue
            if digest != expected["sha256"]:
                problems.append(f"modified: {rel} (sha256 differs from the manifest)")
        problems.extend(f"unexpected: {rel}" for rel in sorted(present - set(manifest.files)))
        if check_data and not problems:
            problems.extend(_data_problems(folder, manifest.data_hash, hashing.update))
    return problems


def _data_problems(folder: Path, expected: str, on_read) -> list[str]:
    try:
        actual = folder_data_hash(folder, on_read=on_read)
    except (OSError, ValueError, KeyError, pa.ArrowException) as err:
        return [f"data: cannot decode ({type(err).__name__}: {err})"]
    if actual != expected:
        return [f"data: data hash {expected} does not match the decoded data ({actual})"]
    return []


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
    tasks = pd.read_parquet(folder / TASKS_PATH).sort_values("task_index")
    if list(tasks["task_index"]) != list(range(len(tasks))):
        raise ValueError(f"{folder / TASKS_PATH}: task indices {list(tasks['task_index'])} are not 0..N-1")
    return hasher.hexdigest([str(task) for task in tasks.index])
