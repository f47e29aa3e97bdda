"""Give the C heap's free pages back to the operating system, so a long training holds what it uses.

glibc's malloc raises its mmap threshold each time a large mmapped block is freed (up to 32 MB on 64-bit);
blocks below the threshold then come from the heap, where freed memory stays with the process while any
live object sits above it. A training whose steps build large temporaries of varying size therefore keeps
its largest step's memory and more: AgentFormer's stage 1 on zara1 (d_model 128, 256 agent slots, 20
variety samples) held 12.3 GB resident after 15 minutes, and the kernel's OOM killer ended it beside a second
training on this 24 GB machine (docs/results/traj.md). ``malloc_trim(0)`` after each step returns the free
pages of every arena (madvise), which fixing the mmap threshold low would do too, at the price of an mmap
and fresh page faults per large tensor (zara1's epochs took ~35 % longer that way).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools


@functools.cache
def _glibc() -> ctypes.CDLL | None:
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.malloc_trim  # noqa: B018 (only glibc has it)
    except (OSError, AttributeError):
        return None
    return libc


def return_freed_memory() -> bool:
    """Return the C heap's free pages to the OS; False where the C library is not glibc (nothing done)."""
    libc = _glibc()
    if libc is None:
        return False
    libc.malloc_trim(0)
    return True
