"""Keep glibc from handing freed activation memory back to the OS between training steps.

A training step allocates and frees the same large blocks every time (a frame-stack batch of 256 windows
embeds into a 12 MB tensor). By default glibc serves blocks past its mmap threshold with fresh
``mmap``s and trims the heap top once 128 KB of it is free, so each step page-faults its memory back in:
measured here, 10 ms of system time in a 48 ms frame-stack step (CPU, one thread), gone with the settings
below (the step then takes 38 ms). PyTorch's CPU docs suggest jemalloc/tcmalloc for the same reason; this
needs no preload. It is process-wide, so only a command's entry (``cliutil.run``) calls it, never a
library function.
"""

import ctypes
import ctypes.util
import functools

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 << 20  # glibc's maximum on 64-bit: blocks up to 32 MB come from the reused heap
TRIM_THRESHOLD = 1 << 30  # keep up to 1 GB of free heap instead of returning it after every step


@functools.cache
def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds for this process (once); False where there is no glibc."""
    name = ctypes.util.find_library("c")
    try:
        mallopt = ctypes.CDLL(name).mallopt if name else None
    except (OSError, AttributeError):
        return False
    if mallopt is None:
        return False
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))
