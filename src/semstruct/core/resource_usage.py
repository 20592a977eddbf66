"""Peak memory and wall time of a block of code (the Max Mem. and ms/keyframe columns of Table 2.1), and the median time of a call.

The peak is the resident set size sampled every ``interval`` seconds by a background
thread, minus the size when the block started: it counts numpy and torch allocations alike
(``tracemalloc`` sees neither torch's allocator nor BLAS buffers). Before the block starts,
glibc's ``malloc_trim`` hands freed heap pages back to the system, so that memory freed by
earlier work does not hide the block's own allocations. Blocks shorter than the sampling
interval are measured at their end only.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import statistics
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

__all__ = ["Usage", "measure", "median_seconds"]

_PAGE = os.sysconf("SC_PAGE_SIZE")
_LIBC = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")


def _trim() -> None:
    if hasattr(_LIBC, "malloc_trim"):
        _LIBC.malloc_trim(0)


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * _PAGE


@dataclass
class Usage:
    """Filled when the ``with`` block ends: ``seconds`` of wall time, ``peak_bytes`` above the starting RSS."""

    seconds: float = 0.0
    peak_bytes: int = 0


@contextmanager
def measure(interval: float = 0.005) -> Iterator[Usage]:
    """``with measure() as usage: ...`` then read ``usage.seconds`` and ``usage.peak_bytes``."""
    usage = Usage()
    _trim()
    start_rss = _rss_bytes()
    peak = [start_rss]
    done = threading.Event()

    def sample() -> None:
        while not done.wait(interval):
            peak[0] = max(peak[0], _rss_bytes())

    thread = threading.Thread(target=sample, daemon=True)
    thread.start()
    start = time.perf_counter()
    try:
        yield usage
    finally:
        usage.seconds = time.perf_counter() - start
        done.set()
        thread.join()
        usage.peak_bytes = max(peak[0], _rss_bytes()) - start_rss


def median_seconds(fn, repeats: int = 5) -> float:
    """Median wall time of ``repeats`` calls of ``fn()`` after one untimed warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        fn()
        times.append(time.perf_counter() - tic)
    return float(statistics.median(times))
