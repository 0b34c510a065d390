"""Keep freed memory in the process instead of handing it back to the kernel (glibc only).

Why (issue 14): a stacked forward allocates and frees blocks of megabytes (a stack of six
64-channel 64x64 maps in the model's 85 channels is 8.4 MB, its activations a few MB
each). glibc serves blocks above its mmap threshold with a fresh ``mmap`` and returns them
with ``munmap`` when freed (the threshold adapts, but trimming hands the top of the heap
back too), so the next forward touches new pages: 2,952 minor page faults for one
``forward_heatmaps`` of six fresh maps, each a kernel entry and a page of zeros. Measured
here (one torch thread, 2-core VM, quiet window, interleaved, ms per map at batch 6):
channel mapping of the six maps 0.255 -> 0.096, ``forward_heatmaps`` 5.53 -> 4.81, page
faults 2,952 -> 0, with the threshold fixed above those blocks and trimming off.

The cost is memory: the heap keeps its high-water mark (the service's localizer process
holds what its largest stack needed) instead of shrinking between requests.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging

__all__ = ["MMAP_THRESHOLD_BYTES", "keep_freed_memory"]

_log = logging.getLogger(__name__)

# glibc's mallopt parameters (malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
# glibc's largest mmap threshold on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX, 4 MiB x sizeof
# long); a stack of max_batch 6 maps of 96x96 cells in 85 channels is 18.8 MB, below it.
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
# Free memory at the top of the heap is handed back only past this (1 GiB: in practice never).
_TRIM_THRESHOLD_BYTES = 1024 * 1024 * 1024


def keep_freed_memory() -> bool:
    """Fixes glibc's mmap threshold at ``MMAP_THRESHOLD_BYTES`` and stops heap trimming
    for this process; False (and a log line) where the C library is not glibc."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):  # no libc found, or no mallopt (not glibc)
        _log.info("no mallopt in this C library: freed memory goes back to the kernel")
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    ok = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
    ok = mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD_BYTES) == 1 and ok
    if not ok:
        _log.info("mallopt refused the thresholds: freed memory goes back to the kernel")
    return ok
