"""Keep freed memory in the process, so that the engine's arrays are not paged in again and again.

A run allocates and frees hundreds of NumPy arrays of tens of kilobytes to a
few megabytes. With glibc's default settings the freed top of the heap is
handed back to the system as soon as 128 kB or so lie free there, and
arrays above the (moving) mmap threshold are mapped and unmapped one by
one; the next stage's arrays then fault every page in afresh. On the
samples that was a sixth of the trust checks' time, in page faults
(``benchmarks/quality.py``; docs/decisions.md).

:func:`keep_freed_memory` is called by the programs (the command line, the
desktop application, a batch worker), never on import: it changes the whole
process, which a library must not do behind its caller's back.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

#: Allocations below this many bytes come from the heap, not a mapping of their own: glibc's own
#: ceiling for its moving threshold, which any explicit setting freezes. 4 MB made the arrays of a
#: large run (two_head at SS = VS = 40) mapped and unmapped one by one again, 5-10 % slower.
MMAP_THRESHOLD = 32 * 1024 * 1024
#: Free memory at the top of the heap is returned to the system only beyond this many bytes.
TRIM_THRESHOLD = 128 * 1024 * 1024

# glibc's mallopt parameter numbers (malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def keep_freed_memory() -> bool:
    """Ask the C allocator to keep freed memory for reuse (glibc only).

    Sets ``M_MMAP_THRESHOLD`` to :data:`MMAP_THRESHOLD` and
    ``M_TRIM_THRESHOLD`` to :data:`TRIM_THRESHOLD`: the process then holds
    on to up to 128 MB of freed heap instead of paging it in again. Calling
    it again changes nothing.

    Returns
    -------
    bool
        Whether the allocator took both settings; False on systems without
        glibc's ``mallopt`` (macOS, Windows, musl), where nothing changes.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
