"""The one rule for starting worker processes: fork only while this process has a single thread.

Forking a process that runs other threads (torch's intra-op pool, a progress bar's monitor, a pool's
manager) can deadlock the child on a lock one of them held, and Python 3.12 warns about it. So a worker
pool forks when the calling process is single-threaded (cheap: nothing is imported again) and otherwise
starts its workers from a fork server, a clean single-threaded process started once per process (safe at
any time). In practice numpy's and pyarrow's own thread pools are running once they are imported, so the
commands' workers come from the fork server: its start (it imports the main module once) made a
3,000-episode `collect --workers 2` 1-3 s slower here, with the same bytes.
"""

import multiprocessing as mp
import os
import threading
from multiprocessing.context import BaseContext


def thread_count() -> int:
    """Threads of this process as the OS counts them (native ones, e.g. torch's, included)."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:  # no procfs: Python's own threads are all that can be counted
        return threading.active_count()


def worker_context() -> BaseContext:
    """``fork`` while this process has one thread, else ``forkserver`` (module docstring)."""
    return mp.get_context("fork" if thread_count() == 1 else "forkserver")
