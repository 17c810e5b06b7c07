"""What every command line of the project shares: its process setup, one-line errors and exit codes."""

import argparse
import atexit
import contextlib
import json
import logging
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import NoReturn

from pomdp_datasets.allocator import keep_freed_memory
from pomdp_datasets.errors import InterruptedByUser, PomdpError

# Exit codes of a command stopped by a signal (128 + its number, as a shell reports a killed process).
INTERRUPTED_EXIT = 128 + signal.SIGINT
TERMINATED_EXIT = 128 + signal.SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM (what schedulers and ``kill`` send), raised where Ctrl-C's ``KeyboardInterrupt`` would be,
    so that the same clean stop runs: workers stopped, staging removed, nothing half-written kept."""


def _raise_terminated(signum, frame):
    raise Terminated


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr and exit code 2, no usage dump."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def setup_process() -> None:
    """What a command sets for its whole process, once, at its entry (never a library function).

    glibc keeps freed training memory (:mod:`.allocator`), and lerobot's multi-line warning about
    torchcodec not finding FFmpeg's libraries is silenced below ERROR (this project stores no video).
    """
    keep_freed_memory()
    logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """While inside: SIGTERM raises :class:`Terminated` in the main thread; the old handler after."""
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run(main: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None, prog: str) -> int:
    """Set up the process, then run a command's ``main``; a ``PomdpError`` becomes one line and its exit
    code, not a traceback. Ctrl-C exits 130 and SIGTERM 143, after the same clean stop.

    With ``argv`` None the command line is this process's own (a console script, ``python -m``): the
    process then ends here, through :func:`exit_process`. A caller that passes ``argv`` gets the code.
    """
    code = _run(main, argv, prog)
    if argv is None:
        exit_process(code)
    return code


def exit_process(code: int) -> NoReturn:
    """End the process with ``code`` once the ``atexit`` handlers have run and stdout/stderr are flushed,
    skipping the interpreter's finalization.

    Why: Arrow's I/O threads may release the Python-backed parts of a Parquet read (the ``bytes`` a file
    was read from, the schema's ``datasets`` extension types) after ``read_table`` has returned. A thread
    that takes the GIL while the interpreter finalizes is ended by ``pthread_exit`` inside a C++
    destructor, and the process aborts with "terminate called without an active exception" (exit 134):
    gdb shows ``PyExtensionType::~PyExtensionType`` / ``PyBuffer::~PyBuffer`` -> ``PyGILState_Ensure``
    -> ``PyThread_exit_thread``. A command that fails right after loading a dataset (a bad
    ``--policy-arg``) hit it in 4 of 12 runs. Without finalization no thread is ended that way.
    """
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def _run(main: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None, prog: str) -> int:
    setup_process()
    try:
        with sigterm_as_interrupt():
            return main(argv)
    except SystemExit as exit_:  # argparse's own exits (errors, --help) keep their code
        return exit_.code if isinstance(exit_.code, int) else 1
    except InterruptedByUser as err:  # a command's own account of what an interrupt left behind
        print(f"{prog}: error: {err}", file=sys.stderr)
        return TERMINATED_EXIT if isinstance(err.__context__, Terminated) else INTERRUPTED_EXIT
    except PomdpError as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt as err:
        terminated = isinstance(err, Terminated)
        print(f"{prog}: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        return TERMINATED_EXIT if terminated else INTERRUPTED_EXIT


def positive_int(text: str) -> int:
    """argparse type for counts: rejects non-integers here, leaves range checks to the library."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid whole number {text!r}") from None


def key_value(text: str) -> tuple[str, object]:
    """argparse type for ``KEY=VALUE``: VALUE read as JSON where it parses (``3``, ``true``), else text."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def add_store_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--store`` option every command that reads or writes the local store takes."""
    parser.add_argument(
        "--store",
        default=None,
        help="store folder (default $POMDP_STORE, else ~/.local/share/pomdp-il/datasets)",
    )
