"""A run folder: how a run starts or resumes in it, one run at a time, and a stop that says how to go on.

Two ``pomdp train --resume`` on one folder would both restore the same checkpoint and append the same
epochs to one log, so the main process holds ``OUT/.train.lock`` (:func:`pomdp_datasets.locks.exclusive`)
from before it looks at the folder until the run ends; a second run is refused at once.
"""

import contextlib
import shutil
from collections.abc import Iterator
from pathlib import Path

from pomdp_datasets.cliutil import Terminated
from pomdp_datasets.errors import BadInputError, InterruptedByUser, PomdpError, WriteFailed, write_failure
from pomdp_datasets.locks import LockHeld, exclusive

from .checkpoint import CHECKPOINTS, Progress, latest_checkpoint, read_checkpoint, restore_checkpoint
from .config import RESUMABLE_CHANGES
from .training_log import CSV, JSONL

LOCK_FILE = ".train.lock"
RUN_FILE = "train_config.json"


@contextlib.contextmanager
def hold(out: Path) -> Iterator[None]:
    """Hold the run folder ``out`` (made if missing; removed again if the run leaves it empty).

    Raises:
        BadInputError: If another run holds it.
    """
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise BadInputError(write_failure(err, out)) from err
    try:
        with contextlib.ExitStack() as stack:
            try:
                stack.enter_context(exclusive(out / LOCK_FILE))
            except LockHeld:
                raise BadInputError(
                    f"{out} is being trained by another process right now; wait for it to end, or give "
                    "another --out"
                ) from None
            yield
    finally:
        if created:
            with contextlib.suppress(OSError):
                out.rmdir()  # only if empty: a run refused before it wrote anything


@contextlib.contextmanager
def stop_hint(out: Path, fresh: bool) -> Iterator[None]:
    """Ctrl-C, SIGTERM or a failed write (a full disk) -> one line naming the checkpoint ``--resume``
    continues from; a fresh run stopped before its first checkpoint removes what it wrote."""
    try:
        yield
    except KeyboardInterrupt as err:
        how = "terminated" if isinstance(err, Terminated) else "interrupted"
        raise InterruptedByUser(f"{how}; {_how_to_go_on(out, fresh)}") from None
    except (WriteFailed, OSError) as err:
        what = str(err) if isinstance(err, WriteFailed) else write_failure(err, out)
        raise PomdpError(f"{what}; {_how_to_go_on(out, fresh)}") from err


def _how_to_go_on(out: Path, fresh: bool) -> str:
    for leftover in (out / CHECKPOINTS).glob(".*"):  # a checkpoint cut short, or one half-deleted
        shutil.rmtree(leftover, ignore_errors=True)
    checkpoint = latest_checkpoint(out)
    if checkpoint is not None:
        epoch = int(checkpoint.name.split("-")[-1])
        return (
            f"{checkpoint} is kept: run the same command again with --resume to continue from epoch {epoch}"
        )
    if not fresh:
        return f"no checkpoint is left in {out}"
    for name in (JSONL, CSV, RUN_FILE):
        with contextlib.suppress(OSError):
            (out / name).unlink()
    with contextlib.suppress(OSError):
        (out / CHECKPOINTS).rmdir()
    return f"no checkpoint was written yet, so nothing was kept in {out}: run the same command again"


def check_resumable(saved: dict, run: dict, checkpoint: Path) -> None:
    """A resume must train the same policy the same way on the same bytes; only its length may change.

    Raises:
        BadInputError: Naming what differs from the checkpoint's run.
    """
    if saved["dataset"]["content_hash"] != run["dataset"]["content_hash"]:
        raise BadInputError(
            f"{checkpoint} was trained on {saved['dataset']['ref']} ({saved['dataset']['content_hash']}), "
            f"not on {run['dataset']['ref']} ({run['dataset']['content_hash']}); use another --out"
        )
    skip = {*RESUMABLE_CHANGES, "out", "device", "dataset"}
    # A run saved before a field existed trained with what that field's absence meant.
    before = {"belief_weight": 0.0}
    differ = [
        f"{key} {saved['train'].get(key, before.get(key))!r} -> {value!r}"
        for key, value in run["train"].items()
        if key not in skip and saved["train"].get(key, before.get(key)) != value
    ]
    if differ:
        raise BadInputError(f"cannot resume {checkpoint} with other settings: {'; '.join(differ)}")


def open_run(out: Path, resume: bool, epochs: int, run: dict, policy, optimizer) -> Progress:
    """Start a fresh run folder, or restore its latest checkpoint; returns where the run stands.

    Raises:
        BadInputError: A folder that already holds a run (fresh), or nothing / something else to resume.
    """
    if not resume:
        if (out / JSONL).exists() or (out / CHECKPOINTS).exists():
            raise BadInputError(
                f"{out} already holds a run; pass --resume to continue it, or pick another --out"
            )
        return Progress()
    folder = latest_checkpoint(out)
    if folder is None:
        raise BadInputError(f"nothing to resume: no checkpoint in {out / CHECKPOINTS}")
    checkpoint = read_checkpoint(folder)
    check_resumable(checkpoint.run, run, folder)  # before touching the policy: a clear message first
    if checkpoint.progress.epoch > epochs:
        raise BadInputError(f"{folder} is past --epochs {epochs}; ask for more epochs")
    restore_checkpoint(checkpoint, policy, optimizer)
    return checkpoint.progress
