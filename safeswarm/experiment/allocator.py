"""Keep freed memory in a study worker instead of handing it back to the operating system.

A mission allocates and frees many large temporaries: the synthetic ocean's (time, feature,
axis) arrays of 10-30 MB, the hourly products, the simulators' records. glibc's malloc
serves blocks above its mmap threshold (128 kB at first, raised dynamically up to 32 MiB)
with fresh ``mmap`` pages and returns the top of its heap once more than the trim
threshold lies free there. Every such block is then touched again as new pages, one page
fault per 4 KiB. On the development machine (a virtual machine) faulting 20 MB in once
took up to 240 ms, and a 7-day hindcast of a 6 x 5 degree box faulted 32 500-38 000 pages
per call: 1.19-2.22 s a call where it took 1.06-1.12 s with freed memory kept (README,
"Workers keep freed memory").

:func:`keep_freed_memory` sets ``mallopt(M_MMAP_THRESHOLD, 32 MiB)`` (blocks up to glibc's
largest threshold come from the heap) and ``mallopt(M_TRIM_THRESHOLD, 1 GiB)`` (the heap
keeps up to 1 GiB of freed memory), so that a worker faults its memory in once and reuses
it. The values computed do not change, only where their memory comes from; a worker's
resident set stays near its peak between missions instead of falling after each.
:class:`~safeswarm.experiment.executors.ProcessExecutor` calls it in every worker, the
Dask executor before each task, the ``safeswarm`` command in its own process. A library
caller's process is left as it is (call the function to opt in). The settings reach the
main thread's heap fully; a thread with a malloc arena of its own (Dask runs tasks in
worker threads) keeps its heaps mapped apart and still returns some of them: in
``tests/test_allocator.py`` a Dask worker faulted about a third as often, a process-pool
worker not at all.
"""

from __future__ import annotations

import ctypes
import sys

__all__ = ["MMAP_THRESHOLD", "TRIM_THRESHOLD", "keep_freed_memory"]

#: glibc's ``mallopt`` parameters (malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: Blocks up to this size [bytes] come from the heap: glibc's largest mmap threshold on
#: 64-bit systems (``DEFAULT_MMAP_THRESHOLD_MAX``); larger ones are always mapped afresh.
MMAP_THRESHOLD = 32 * 2**20
#: Freed memory [bytes] the heap keeps at its top before returning it.
TRIM_THRESHOLD = 2**30


def keep_freed_memory() -> bool:
    """Make this process's malloc keep freed memory for reuse (glibc; see the module).

    Calls ``mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)`` and ``mallopt(M_TRIM_THRESHOLD,
    TRIM_THRESHOLD)``. Idempotent and cheap (microseconds), so it may be called before every
    task.

    Returns
    -------
    bool
        True if both settings took effect; False where the C library has no ``mallopt``
        (macOS, Windows) or refused a setting (musl's ``mallopt`` does nothing and returns
        0). Nothing else changes then: memory behaves as the C library's defaults make it.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    mapped = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    trimmed = mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
    return mapped and trimmed
