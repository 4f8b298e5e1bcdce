"""Keep freed frame-sized buffers in the process instead of handing them back to the kernel.

Every frame makes new image-sized arrays (decoded pictures, HSV, masks, corrected copies).
glibc serves blocks that large with mmap and returns them with munmap (or trims its heap
when the top is free), so the next frame's arrays page-fault in again: on the robust
`red-obstacle` pipeline at 1280x720 that kernel work was 40 % of a run's time (17.4 s against
10.5 s for 1800 frames, `python benchmarks/detect_throughput.py`). Raising the two thresholds
lets the heap keep and reuse those blocks; memory stays flat because the same sizes come back
every frame. Elsewhere than glibc this does nothing.

The stages of upcoming frames run on worker threads (`aerovis.pipeline.workers`), and glibc
gives every new thread an arena of its own: a frame's arrays made on a worker and freed on the
loop's thread then sit in several heaps at once, and peak memory rose by about 50 MiB and
with the number of inputs (each input's workers are new threads). One arena for the process
keeps the reuse above in one heap: peak memory as without workers. The few large allocations
a frame makes do not contend for its lock in any measurable way.
"""

from __future__ import annotations

import ctypes
import ctypes.util

#: mallopt parameters (glibc's malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_M_ARENA_MAX = -8
#: Blocks up to this size come from the heap, which keeps them when they are freed.
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
#: Free memory at the top of the heap is returned to the kernel only beyond this.
TRIM_THRESHOLD_BYTES = 128 * 1024 * 1024
#: malloc arenas for all threads together.
ARENAS = 1


def keep_freed_buffers() -> bool:
    """Tell glibc's malloc to reuse large freed blocks; False where there is no glibc."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
                and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
                and mallopt(_M_ARENA_MAX, ARENAS))
