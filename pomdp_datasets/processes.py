"""The rules for worker processes: how they start, and that they never outlive the process that started them.

Starting. Forking a process that runs other threads (torch's intra-op pool, a progress bar's monitor, a
pool's manager) can deadlock the child on a lock one of them held, and Python 3.12 warns about it. So a
worker pool forks when the calling process is single-threaded (cheap: nothing is imported again) and
otherwise starts its workers from a fork server, a clean single-threaded process started once per process
(safe at any time). In practice numpy's and pyarrow's own thread pools are running once they are imported,
so the commands' workers come from the fork server: its start (it imports the main module once) made a
3,000-episode `collect --workers 2` 1-3 s slower here, with the same bytes.

Ending. A worker blocked on writing its result would wait forever once its parent is killed (SIGKILL
cannot be caught, and a scheduler's SIGTERM reaches only the parent). ``PR_SET_PDEATHSIG`` cannot help:
a fork server's children have the fork server as their parent. So every worker runs
:func:`watch_parent`: a thread that waits on a pidfd of the process that started the pool and ends the
worker the moment that process ends, however it ended.
"""

import multiprocessing as mp
import os
import select
import threading
from collections.abc import Callable
from multiprocessing.context import BaseContext

# Exit status of a worker that ended because its parent did (128 + SIGTERM, as if it had been sent one).
ORPHANED_EXIT = 143
POLL_SECONDS = 0.5  # only where pidfds are missing (Linux < 5.3, or not Linux)


def thread_count() -> int:
    """Threads of this process as the OS counts them (native ones, e.g. torch's, included)."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:  # no procfs: Python's own threads are all that can be counted
        return threading.active_count()


def worker_context() -> BaseContext:
    """``fork`` while this process has one thread, else ``forkserver`` (module docstring)."""
    return mp.get_context("fork" if thread_count() == 1 else "forkserver")


def watch_parent(parent_pid: int) -> None:
    """In a worker: end this process as soon as ``parent_pid`` has ended (at once if it already has).

    Use as a pool's ``initializer`` with ``initargs=(os.getpid(),)`` taken in the parent. The watching
    thread is a daemon and the exit is ``os._exit``: nothing of the worker's is left to clean up, and a
    worker blocked in a pipe write ends too.
    """
    try:
        pidfd = os.pidfd_open(parent_pid)
    except ProcessLookupError:
        os._exit(ORPHANED_EXIT)
    except (AttributeError, OSError):
        pidfd = None
    threading.Thread(target=_wait_then_exit, args=(parent_pid, pidfd), daemon=True).start()


def _wait_then_exit(parent_pid: int, pidfd: int | None) -> None:
    if pidfd is not None:
        select.select([pidfd], [], [])  # a pidfd turns readable when its process ends
    else:
        while process_alive(parent_pid):
            threading.Event().wait(POLL_SECONDS)
    os._exit(ORPHANED_EXIT)


def process_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user's counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class WatchedCall:
    """``fn()``; in another process than the one that built this, after :func:`watch_parent` of that one.

    For factories a library calls in its workers (and perhaps once in the parent, as gymnasium's
    ``AsyncVectorEnv`` does to read the spaces). Picklable when ``fn`` is.
    """

    def __init__(self, fn: Callable):
        self.fn, self.parent_pid = fn, os.getpid()

    def __call__(self):
        if os.getpid() != self.parent_pid:
            watch_parent(self.parent_pid)
        return self.fn()
