"""What pins a stored version beyond the bytes of its files: its manifest's fields, where it sits, links.

The content hash pins the files and the data hash the decoded data; these checks cover the rest:

- The manifest's own fields: their manifest hash (:func:`~pomdp_datasets.manifest.fields_hash`). A
  manifest written before manifest hashes has none: it still loads, and its fields are checked only as
  far as the folder and ``meta/info.json`` can check them (below).
- Where it sits: a store version's manifest names the dataset and version of its folder.
- Its counts: the manifest's episodes and frames are ``meta/info.json``'s, and it has a seed per episode.
- Links: a stored version is a plain folder of plain files inside its store. A symbolic link anywhere in
  it, or a version (or dataset) folder that resolves elsewhere, is refused before anything is read, so
  nothing outside the store folder is ever read or trusted.
"""

import json
import os
from pathlib import Path

from pomdp_datasets.manifest import MANIFEST_FILE, IntegrityError, Manifest, fields_hash
from pomdp_datasets.v3_writer import INFO_PATH

UNPINNED_NOTE = "its fields are not pinned: written before manifest hashes"


def manifest_problems(
    folder: Path, manifest: Manifest, info: dict | None = None, ref: tuple[str, str] | None = None
) -> list[str]:
    """The ways ``manifest`` (read from ``folder``) disagrees with itself, its folder or the data's meta.

    Args:
        folder: The dataset folder holding ``manifest.json``.
        manifest: That manifest, as read.
        info: ``meta/info.json``'s object, to check the counts against; None skips them.
        ref: ``(name, version)`` the folder stands for in its store; None where it stands for none (a
            staging folder, a Hub snapshot).

    Returns:
        One line per problem, each starting ``manifest:``; empty when it agrees.
    """
    problems = []
    raw = _raw(folder)
    stored = _stored_hash(raw)
    if stored and stored != fields_hash(raw):
        problems.append(f"manifest: its fields were edited (they do not match its manifest hash {stored})")
    if ref is not None:
        pairs = (("name", ref[0], manifest.name), ("version", ref[1], manifest.version))
        for what, expected, actual in pairs:
            if actual != expected:
                problems.append(f"manifest: {what} {actual!r}, but it is stored as {ref[0]}@{ref[1]}")
    if len(manifest.episode_seeds) != manifest.episodes:
        problems.append(
            f"manifest: {manifest.episodes} episodes but {len(manifest.episode_seeds)} episode seeds"
        )
    if info is not None:
        for what, key, value in (
            ("episodes", "total_episodes", manifest.episodes),
            ("frames", "total_frames", manifest.frames),
        ):
            if info.get(key) != value:
                problems.append(f"manifest: {value} {what}, but meta/info.json has {info.get(key)}")
    return problems


def read_info(folder: Path) -> dict | None:
    """``meta/info.json``'s object, or None where it cannot be read (``verify`` names that file)."""
    try:
        info = json.loads((Path(folder) / INFO_PATH).read_bytes())
    except (OSError, ValueError):
        return None
    return info if isinstance(info, dict) else None


def is_pinned(folder: Path) -> bool:
    """Whether the folder's manifest carries a manifest hash (written by this or later code)."""
    return bool(_stored_hash(_raw(folder)))


def _raw(folder: Path) -> dict:
    try:
        data = json.loads((Path(folder) / MANIFEST_FILE).read_bytes())
    except (OSError, ValueError) as err:
        raise IntegrityError(f"unreadable manifest {Path(folder) / MANIFEST_FILE}: {err}") from err
    if not isinstance(data, dict):
        raise IntegrityError(f"unreadable manifest {Path(folder) / MANIFEST_FILE}: not a JSON object")
    return data


def _stored_hash(raw: dict) -> str:
    value = raw.get("manifest_hash")
    return value if isinstance(value, str) else ""


def link_problem(folder: Path, expected: Path | None = None) -> str | None:
    """Why a version folder would make a reader leave it, or None: a symbolic link in it or on the way.

    Args:
        folder: The version folder.
        expected: Where it must resolve to, already resolved (its store's real path / NAME / rN); None
            checks only what is inside it.

    Returns:
        One clause naming the link and where it points, or None when the folder is plain.
    """
    folder = Path(folder)
    if expected is not None and os.path.realpath(folder) != str(expected):
        return (
            f"its folder {folder} resolves to {os.path.realpath(folder)}, outside the store folder "
            f"(a symbolic link): nothing outside the store is read"
        )
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in sorted(dirnames + filenames):
            path = Path(dirpath) / name
            if path.is_symlink():
                rel = path.relative_to(folder).as_posix()
                return (
                    f"{rel} is a symbolic link (to {os.readlink(path)}): a stored version holds only its "
                    "own files, and nothing outside the store folder is read"
                )
    return None


def check_no_links(folder: Path, what: str, expected: Path | None = None) -> None:
    """Raise ``IntegrityError`` naming ``what`` (a ref or a folder) if :func:`link_problem` finds one."""
    problem = link_problem(folder, expected)
    if problem is not None:
        raise IntegrityError(f"refused: {what}: {problem}")


__all__ = ["UNPINNED_NOTE", "check_no_links", "is_pinned", "link_problem", "manifest_problems", "read_info"]
