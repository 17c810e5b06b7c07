"""Errors the command line turns into one clear line and an exit code."""

import errno
import math
import shutil
from collections.abc import Iterable
from pathlib import Path


class PomdpError(Exception):
    """A failure the user should see as one line, without a traceback (exit code 1)."""

    exit_code = 1


class BadInputError(PomdpError, ValueError):
    """The user asked for something that does not exist or is malformed (exit code 2)."""

    exit_code = 2


def bad_choice(what: str, value: object, choices: Iterable[object]) -> BadInputError:
    """Build the error for a value that is not one of the valid choices.

    Args:
        what: What the value names, e.g. ``"env"`` or ``"start"``.
        value: The value given.
        choices: The valid values.

    Returns:
        A ``BadInputError`` whose message quotes the bad value and lists the choices.
    """
    listed = ", ".join(str(c) for c in choices)
    return BadInputError(f"unknown {what} {value!r}; valid choices: {listed}")


def check_whole(name: str, value: object, low: int = 0, high: int | None = None) -> None:
    """``value`` must be an int (not a bool) >= ``low`` (and <= ``high`` where given).

    Raises:
        BadInputError: ``bad NAME VALUE; it must be a whole number >= LOW`` (or ``in LOW..HIGH``).
    """
    is_int = isinstance(value, int) and not isinstance(value, bool)
    if high is None:
        if not is_int or value < low:
            raise BadInputError(f"bad {name} {value!r}; it must be a whole number >= {low}")
    elif not is_int or not low <= value <= high:
        raise BadInputError(f"bad {name} {value!r}; it must be a whole number in {low}..{high:,}")


def check_number(
    name: str, value: object, low: float, high: float = math.inf, *, open_low: bool = False
) -> None:
    """``value`` must be a finite real number in ``[low, high]`` (``(low, high]`` with ``open_low``).

    Raises:
        BadInputError: ``bad NAME VALUE; it must be a number in [LOW, HIGH]`` (NaN and infinities too).
    """
    is_real = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not is_real or value < low or value > high or (open_low and value == low):
        where = f"{'(' if open_low else '['}{low:g}, {'inf)' if high == math.inf else f'{high:g}]'}"
        raise BadInputError(f"bad {name} {value!r}; it must be a finite number in {where}")


class InterruptedByUser(PomdpError):
    """The user stopped the command (Ctrl-C); nothing half-done was kept (exit code 130)."""

    exit_code = 130


class KeptForResume(PomdpError):
    """A command failed, and the durable part of its work is kept for ``--resume`` (exit code 1): a store
    removes a resumable staging folder on any other error."""


class WriteFailed(PomdpError):
    """A write failed (a full disk, a folder that cannot be written); nothing half-written was kept."""


def is_disk_full(err: BaseException, folder: Path | str | None = None) -> bool:
    """True for a write that failed for want of space (``ENOSPC``, or a quota: ``EDQUOT``), also where a
    library (pyarrow, safetensors) re-raised it with the errno only in its text, or (given the ``folder``
    written to) where the library's error says nothing (torch) and that folder's device is full."""
    codes = (errno.ENOSPC, errno.EDQUOT)
    if isinstance(err, OSError) and err.errno in codes:
        return True
    text = str(err)
    if any(f"[Errno {code}]" in text or f"[errno {code}]" in text for code in codes):
        return True
    if "No space left on device" in text or "os error 28" in text:
        return True
    return folder is not None and _nearly_full(Path(folder))


def _nearly_full(folder: Path) -> bool:
    """Whether the device of ``folder`` (or of its nearest existing parent) has under 1 MiB free."""
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        return shutil.disk_usage(folder).free < 1 << 20
    except OSError:
        return False


def write_failure(err: BaseException, folder: Path | str, label: str = "") -> str:
    """One line for a failed write into ``folder``: ``disk full writing FOLDER`` for ``ENOSPC``, else
    ``cannot write FOLDER: REASON`` (``label`` goes before the folder's name: ``the store``)."""
    where = f"{label} {folder}" if label else str(folder)
    if is_disk_full(err, folder):
        return f"disk full writing {where} (no space left on its device)"
    reason = getattr(err, "strerror", None) or str(err) or type(err).__name__
    return f"cannot write {where}: {reason}"
