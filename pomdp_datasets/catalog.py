"""What ``pomdp datasets list`` shows: every version in a store, the ones that cannot be read set apart.

A version is read, not hashed, here: it must hold no symbolic link (nothing outside the store is read),
its ``manifest.json`` must parse and agree with its own hash, its folder and ``meta/info.json`` (what
LeRobot opens first), which must be there and parse. ``pomdp datasets verify`` is the full check.
"""

import json
import os
from dataclasses import dataclass
from pathlib import Path

from pomdp_datasets.errors import BadInputError
from pomdp_datasets.integrity import link_problem, manifest_problems
from pomdp_datasets.manifest import MANIFEST_FILE, IntegrityError, Manifest, read_manifest
from pomdp_datasets.refs import VERSION_PATTERN
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_writer import INFO_PATH


@dataclass(frozen=True)
class Unreadable:
    """A version folder that cannot be used: ``ref`` is ``NAME@rN``, ``why`` one clause."""

    ref: str
    why: str


@dataclass(frozen=True)
class Catalog:
    """A store's versions: ``datasets`` maps each name to its readable versions' manifests, oldest first
    (names with none are left out); ``unreadable`` holds the others, in name and version order."""

    datasets: dict[str, list[Manifest]]
    unreadable: list[Unreadable]


def version_problem(folder: Path) -> str | None:
    """Why a version folder cannot be read (manifest or ``meta/info.json`` missing or unreadable), or None."""
    read = _read_version(Path(folder))
    return read if isinstance(read, str) else None


def _read_version(folder: Path, root: Path | None = None) -> Manifest | str:
    """The version's manifest, or why the version cannot be read (``root``: its store's real path)."""
    expected = None if root is None else root / folder.parent.name / folder.name
    link = link_problem(folder, expected)
    if link is not None:
        return link
    if not (folder / MANIFEST_FILE).is_file():
        return f"no {MANIFEST_FILE}"
    try:
        manifest = read_manifest(folder)
    except IntegrityError as err:
        return f"{MANIFEST_FILE} is truncated or not a manifest ({err.__cause__})"
    if not (folder / INFO_PATH).is_file():
        return f"no {INFO_PATH}"
    try:
        info = json.loads((folder / INFO_PATH).read_bytes())
    except (OSError, ValueError) as err:
        return f"{INFO_PATH} is unreadable ({getattr(err, 'strerror', None) or err})"
    where = (folder.parent.name, folder.name) if root is not None else None
    problems = manifest_problems(folder, manifest, info if isinstance(info, dict) else None, where)
    if problems:
        return f"its manifest cannot be trusted ({'; '.join(problems)})"
    return manifest


def read_catalog(store: LocalStore) -> Catalog:
    """Every version folder of every dataset in ``store``; a store folder not there yet is empty.

    Raises:
        BadInputError: If the store path is not a folder, or cannot be read.
    """
    root = store.root
    if not root.exists():
        above = next((p for p in root.parents if p.exists()), None)
        if above is not None and not above.is_dir():
            raise BadInputError(f"store path {str(root)!r} cannot be a folder: {str(above)!r} is a file")
        return Catalog({}, [])
    if not root.is_dir():
        raise BadInputError(f"store path {str(root)!r} is a file, not a store folder")
    datasets: dict[str, list[Manifest]] = {}
    unreadable: list[Unreadable] = []
    try:
        for folder in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
            for version in _version_folders(folder):
                read = _read_version(version, Path(os.path.realpath(root)))
                if isinstance(read, str):
                    unreadable.append(Unreadable(f"{folder.name}@{version.name}", read))
                else:
                    datasets.setdefault(folder.name, []).append(read)
    except OSError as err:
        raise BadInputError(f"store path {str(root)!r} cannot be read: {err.strerror or err}") from err
    return Catalog(datasets, unreadable)


def _version_folders(dataset: Path) -> list[Path]:
    """The ``rN`` folders of a dataset folder, oldest first."""
    found = [(int(m.group(1)), p) for p in dataset.iterdir() if (m := VERSION_PATTERN.match(p.name))]
    return [p for _, p in sorted(found) if p.is_dir()]


__all__ = ["Catalog", "Unreadable", "read_catalog", "version_problem"]
