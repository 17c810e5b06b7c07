"""What a deleted version leaves: a small ``NAME/rN.deleted`` file, so that its number is never given to
other bytes (a ``NAME@rN`` means one content, in every store and model card, even after a delete)."""

import json
from pathlib import Path

from pomdp_datasets.manifest import write_file_synced
from pomdp_datasets.refs import VERSION_PATTERN

SUFFIX = ".deleted"


def retired_numbers(dataset_folder: Path) -> list[int]:
    """The version numbers deleted from the dataset in ``dataset_folder`` (``STORE/NAME``)."""
    if not dataset_folder.is_dir():
        return []
    numbers = []
    for path in dataset_folder.glob(f"r*{SUFFIX}"):
        match = VERSION_PATTERN.match(path.name.removesuffix(SUFFIX))
        if match:
            numbers.append(int(match.group(1)))
    return numbers


def write_tombstone(version_folder: Path, record: dict) -> Path:
    """Record, beside ``STORE/NAME/rN``, that rN was deleted (``record``: what it held), durably."""
    path = version_folder.with_name(version_folder.name + SUFFIX)
    write_file_synced(path, (json.dumps(record, indent=2, sort_keys=True) + "\n").encode())
    return path
