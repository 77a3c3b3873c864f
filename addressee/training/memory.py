"""Freed memory kept for the next step: `trainer.keep_freed_memory`
(docs/training.md#fused-optimiser-steps-and-kept-memory).

glibc's malloc hands every block over 32 MB straight back to the kernel when it is freed (mmap, then
munmap). A training step of the 2023 model frees and asks again for several such blocks — the face
linear's gradient (342 MB in fp32), its bf16 weight copy under autocast (171 MB) and their temporaries —
so each step gets them as fresh pages, which the kernel faults in and zeroes one 4 KB page at a time:
about 170,000 page faults and half of that layer's time in a step. While a Trainer runs, `KeptMemory`
asks glibc (mallopt) to serve large blocks from its heap and to keep what is freed there, so the next
step reuses the same pages; when it stops, glibc's defaults come back and the free heap is returned to
the kernel (malloc_trim), so a process that trains many times (a sweep, the tests) does not grow. The
arithmetic is untouched: the same metrics, bit for bit.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import platform

import lightning as L

# mallopt parameters (malloc.h) and the defaults mallopt(3) gives for them; once set, glibc no longer adapts
# its mmap threshold to the program, so the restored values are the defaults, not where it had moved it
M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_MAX = -1, -2, -4
DEFAULTS = ((M_MMAP_MAX, 65536), (M_TRIM_THRESHOLD, 128 * 1024), (M_TOP_PAD, 128 * 1024))  # mallopt(3)
TOP_PAD = 64 << 20  # grow the heap 64 MB at a time: fewer brk calls for the step's first large blocks


def glibc() -> ctypes.CDLL | None:
    """The C library, where it is glibc (Linux); None elsewhere (macOS, musl): there is nothing to set."""
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return None
    return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")


def keep_freed_memory() -> bool:
    """Large blocks from glibc's heap, none given back to the kernel; True where it took effect."""
    libc = glibc()
    if libc is None:
        return False
    # M_MMAP_MAX 0: no block of its own mapping; the trim threshold at its maximum: the heap never shrinks
    settings = ((M_MMAP_MAX, 0), (M_TRIM_THRESHOLD, 2**31 - 1), (M_TOP_PAD, TOP_PAD))
    return all(libc.mallopt(parameter, value) == 1 for parameter, value in settings)


def give_back_memory() -> bool:
    """glibc's defaults again, and the heap's free memory returned to the kernel; True where it took effect."""
    libc = glibc()
    if libc is None:
        return False
    restored = all(libc.mallopt(parameter, value) == 1 for parameter, value in DEFAULTS)
    libc.malloc_trim(0)
    return restored


class KeptMemory(L.Callback):
    """`keep_freed_memory()` while the Trainer fits, validates or tests; `give_back_memory()` after each,
    and when one of them raises (Lightning then skips the teardown hooks)."""

    def setup(self, trainer: L.Trainer, pl_module: L.LightningModule, stage: str) -> None:
        keep_freed_memory()

    def teardown(self, trainer: L.Trainer, pl_module: L.LightningModule, stage: str) -> None:
        give_back_memory()

    def on_exception(self, trainer: L.Trainer, pl_module: L.LightningModule, exception: BaseException) -> None:
        give_back_memory()
