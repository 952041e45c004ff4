"""Opt-in allocator tuning for processes that plan large missions.

A plan allocates and frees several arrays of megabytes. glibc hands blocks
that large out as fresh mmap()s and returns them on free, so every plan pays
a page fault per 4 KiB touched; on a virtual machine that is about half of
the planning time (measured: the paper's mission 10 ms -> 5 ms). Raising the
mmap and trim thresholds keeps freed blocks in the heap for reuse. This is a
process-wide setting, so nothing calls it on import: the console's composition
root and the benchmarks call it once.
"""

from __future__ import annotations

import ctypes
import ctypes.util

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024  # glibc's own upper bound for the dynamic threshold
_TRIM_THRESHOLD_BYTES = 256 * 1024 * 1024


def tune_allocator() -> bool:
    """Keep large freed blocks for reuse (glibc only). Returns whether it took effect."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False  # not glibc: nothing to tune
    ok_mmap = mallopt(M_MMAP_THRESHOLD, _MMAP_THRESHOLD_BYTES)
    ok_trim = mallopt(M_TRIM_THRESHOLD, _TRIM_THRESHOLD_BYTES)
    return bool(ok_mmap and ok_trim)
