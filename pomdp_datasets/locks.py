"""Exclusive locks that never wait and leave no lock file behind.

A POSIX record lock (``lockf``) on a lock file: a killed holder releases it at once, and forked workers do
not inherit it (an ``flock`` would stay held by a killed writer's workers until they notice). The holder
removes the file before it lets go, so lock files do not pile up (one per collection request, one per
run folder); a process that opened the file just before then finds, once it holds the lock, that the
path is no longer its file, and starts again on a fresh one.
"""

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from pomdp_datasets.errors import PomdpError

_HELD_HERE: set[Path] = set()  # lock files this process holds (POSIX locks are per process)


class LockHeld(PomdpError):
    """Another process (or another block of this one) holds the lock."""


@contextlib.contextmanager
def exclusive(path: Path) -> Iterator[None]:
    """Hold the lock file ``path`` (created, with its folder) while inside; removed on the way out.

    Raises:
        LockHeld: If it is held already, naming the file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # A second lockf from this process would succeed: the set says which this process holds.
    if path in _HELD_HERE:
        raise LockHeld(f"{path} is held by this process")
    handle = _acquire(path)
    _HELD_HERE.add(path)
    try:
        yield
    finally:
        _HELD_HERE.discard(path)
        with contextlib.suppress(OSError):
            path.unlink()  # while still held: whoever locks next does so on a new file
        handle.close()  # closing the file releases the lock


def _acquire(path: Path):
    while True:
        handle = open(path, "a")  # noqa: SIM115 (kept open while the lock is held)
        try:
            fcntl.lockf(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            raise LockHeld(f"{path} is held by another process") from None
        if _is_at(handle, path):
            return handle
        handle.close()  # the holder before removed it after this process opened it


def _is_at(handle, path: Path) -> bool:
    """Whether the open file is still the one at ``path``."""
    try:
        here = os.stat(path)
    except FileNotFoundError:
        return False
    mine = os.fstat(handle.fileno())
    return (here.st_dev, here.st_ino) == (mine.st_dev, mine.st_ino)
