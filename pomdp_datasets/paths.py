"""Checks of the paths a run will write, made when its config is built, before any work."""

import os
from pathlib import Path

from pomdp_datasets.errors import BadInputError


def _nearest_existing(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path(".")


def check_output_folder(option: str, path: str | Path | None) -> None:
    """A folder a run creates or writes into: not a file, and writable where it (or its first existing
    parent) is.

    Raises:
        BadInputError: Naming the option, the path and what is wrong with it.
    """
    if path is None:
        return
    if str(path) == "":
        raise BadInputError(f"bad {option} '': give a folder")
    folder = Path(path).expanduser()
    if folder.exists() and not folder.is_dir():
        raise BadInputError(f"bad {option} {str(path)!r}: it is a file, not a folder")
    existing = _nearest_existing(folder.absolute())
    if not existing.is_dir():
        raise BadInputError(f"bad {option} {str(path)!r}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise BadInputError(f"bad {option} {str(path)!r}: {existing} is not writable")


def check_output_file(option: str, path: str | Path | None) -> None:
    """A file a run writes at its end: its folder exists and is writable, and it is not a folder.

    Raises:
        BadInputError: Naming the option, the path and what is wrong with it.
    """
    if path is None:
        return
    if str(path) == "":
        raise BadInputError(f"bad {option} '': give a file name")
    target = Path(path).expanduser()
    if target.is_dir():
        raise BadInputError(f"bad {option} {str(path)!r}: it is a folder, not a file")
    folder = target.absolute().parent
    if not folder.is_dir():
        raise BadInputError(f"bad {option} {str(path)!r}: its folder does not exist")
    if not os.access(folder, os.W_OK | os.X_OK) or (target.exists() and not os.access(target, os.W_OK)):
        raise BadInputError(f"bad {option} {str(path)!r}: it is not writable")
