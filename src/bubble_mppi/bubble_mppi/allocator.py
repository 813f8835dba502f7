"""Keep freed memory in the process: glibc malloc settings for batch tools (the replay).

Every control step allocates and frees some 30 MB of tensors. With glibc's defaults,
blocks that large are mapped fresh and returned to the system on free, so the next step
page-faults them in again: about 55 000 of the replay's 144 000 page faults on the sample
pivoting bag, and 10-20 % of its time. These settings serve large blocks from the heap and
keep its top: the process holds its peak memory instead of giving it back between steps.
Used by one-shot tools only; the long-running nodes keep the defaults, so that their
memory can shrink.
"""

import ctypes
import ctypes.util

# mallopt parameters (malloc.h)
M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3
KEEP_BYTES = 1 << 30  # blocks up to 1 GiB from the heap; trim only beyond 1 GiB free


def keep_freed_memory():
    """Apply the settings where the C library is glibc; return whether they were applied."""
    name = ctypes.util.find_library('c')
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False  # not glibc (musl, macOS): its allocator keeps its own policy
    return all(mallopt(option, value) == 1 for option, value in (
        (M_MMAP_THRESHOLD, KEEP_BYTES), (M_TRIM_THRESHOLD, KEEP_BYTES),
        (M_TOP_PAD, 1 << 26)))
