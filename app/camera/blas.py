"""One BLAS thread for the calling thread while a capture renders.

The render's matrix products are small (960 x 30 x 1280); OpenBLAS splits them over
every core, and on a shared, loaded machine its threads wait for each other: the
same product took 25 ms with two threads and 5.5 ms with one (docs/camera.md).
``openblas_set_num_threads_local`` (OpenBLAS >= 0.3.27, the one numpy ships) sets
the count for the calling thread only and returns the previous count, so a render
in a worker thread neither slows nor changes anyone else's numpy. Where that
library or function is not found this does nothing.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import lru_cache

import numpy as np


@lru_cache(maxsize=1)
def _set_local() -> Callable[[int], int] | None:
    libs = os.path.dirname(np.__file__) + ".libs"
    for path in sorted(glob.glob(os.path.join(libs, "lib*openblas*.so*"))):
        try:
            lib = ctypes.CDLL(path)
            func = lib.openblas_set_num_threads_local
        except (OSError, AttributeError):
            continue
        func.argtypes = [ctypes.c_int]
        func.restype = ctypes.c_int
        return func
    return None


@contextmanager
def one_blas_thread() -> Iterator[bool]:
    """BLAS calls of this thread use one thread inside the block; yields whether it could."""
    func = _set_local()
    if func is None:
        yield False
        return
    previous = func(1)
    try:
        yield True
    finally:
        func(previous)
