"""Keep a process's freed memory for its next flight instead of handing it back to the kernel.

A flight allocates its arrays afresh: the truth record (rows x 32 doubles, about 7 MB), the sensor
columns, the noise plans, the estimator's log. glibc's malloc serves every block above its mmap
threshold (128 kB at first, raised by itself up to 32 MB as such blocks are freed) with a fresh
mmap, and gives the top of the heap back once more than M_TRIM_THRESHOLD of it is free. So each
flight of a campaign touched about 18 MB of pages it had never touched: some 4,600 page faults, each
a kernel entry and a page zeroed (`perf` showed clear_page and the fault path at 5-6 % of a
campaign flight, about 14 ms of system time a flight).

`keep_freed_memory()` asks glibc (mallopt(3)) to serve blocks of up to 32 MB from the heap and to
trim the heap only when 1 GiB of it is free. A worker's second and later flights then reuse the
pages of the first. It changes where arrays live, never what is in them: numpy's and numba's
arrays are written before they are read, and the results are the same bits (tests/test_heap.py).
Elsewhere than glibc it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import sys

M_TRIM_THRESHOLD = -1  # mallopt(3)'s parameter numbers (glibc malloc.h)
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024  # glibc's largest on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX)
TRIM_THRESHOLD_BYTES = 1 << 30


@functools.cache
def keep_freed_memory() -> bool:
    """Once per process: True when glibc took both settings, False where there is no glibc or it
    refused one (then malloc behaves as before)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl has no mallopt
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    took_mmap = mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
    took_trim = mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1
    return took_mmap and took_trim
