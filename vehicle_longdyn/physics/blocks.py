"""The output blocks of long runs and a run's other large arrays, recycled once no array refers
to them (issue 13).

A run's output rows are one channel-major float64 block (``(N_OUT, rows)``, 23 MB for UDDS at
100 Hz), and every field of its :class:`~vehicle_longdyn.physics.records.SimResult` is a view of
it. Memory fresh from the operating system costs a page fault per page and the kernel's
zeroing of it before the run can write a row: measured on the project's 2-core VM in batches of
10 ``drive_cycle`` runs of FASTSim's Fusion on UDDS, each batch's results dropped before the
next (glibc had handed the freed blocks back to the system), ~1,250 page faults per run and
15.0 ms of thread CPU, 11.7 ms with this module (``bench_batch``, alternating processes); in
``simulate_many`` on 2 threads (whose arenas glibc trims) 1.2x the CPU of a run on 1 thread,
1.0x with it. :func:`output_block` hands out a block whose memory an earlier run's block had,
once no array refers to that block any more, so a program that drops its results (one batch
after another, a sweep) pays the fresh memory once.

What it keeps: blocks no result uses, at most :data:`MAX_KEPT_BYTES` of them, each for at most
:data:`MAX_IDLE_S` after it was last handed out (checked on every call). A block a result
still uses is never handed out again: a block is free when the pool's own list is its only
reference (every view of it, every result field, refers to it). Blocks of at least
:data:`HUGE_MIN_BYTES` start on a 2 MiB boundary so that transparent huge pages back all of
them (numpy asks for them on arrays that large): a dozen faults for a UDDS block instead of
~500.

The smaller arrays of a run come from here too, from :data:`MIN_BYTES` on: a drive's
control-rate columns (its pedals and its record, ten arrays of 13,691 samples on UDDS, one
block per run) and its temporaries (the target samples, the trace report's columns). From
malloc they were 1.2 MB per run that the results kept at the top of glibc's heap (or of a
worker thread's arena), given back to the system when a batch's results were dropped and
faulted in again by the next batch: 232 page faults per ``drive_cycle`` on 1 thread and 265
on 2 (``bench_batch``, Fusion UDDS), each a trip through the kernel's fault path under the
process's memory-map lock, and on 2 threads every trim of an arena (``MADV_DONTNEED``) a TLB
shootdown of the other core.
"""

import os
import sys
import threading
import time

import numpy as np

HUGE_PAGE = 2 << 20
"""Bytes: large blocks start on this boundary."""
MIN_BYTES = 64 << 10
"""Smaller blocks are plain ``np.empty`` (numpy's own cache and malloc's free lists serve
them: glibc trims its heap only when more than its trim threshold, 128 KiB or more, is free
at the top)."""
HUGE_MIN_BYTES = 4 << 20
"""Blocks of at least this many bytes start on a :data:`HUGE_PAGE` boundary (numpy asks for
transparent huge pages from this size on)."""
MAX_KEPT_BYTES = 256 << 20
"""At most this much memory of blocks is kept for reuse (free or not): the blocks' own bytes,
not the address space before and after a block that its alignment leaves untouched."""
MAX_IDLE_S = 30.0
"""A kept block not handed out for this long is let go."""
MAX_SLACK = 1.25
"""A free block is reused for a run needing at least 1 / MAX_SLACK of the size it was made for."""

_RECYCLE = getattr(sys, '_is_gil_enabled', lambda: True)()
"""Whether blocks are recycled: a block is free when its reference count says so, which a
free-threaded Python (no GIL) does not count exactly; there every block is new memory."""
_LOCK = threading.Lock()
# [owner, start, last handed out, size]: ``owner`` the array that owns the memory (every view
# of it refers to it, numpy collapses a view of a view to its owner), the block's first
# element at ``owner[start]`` (a 2 MiB boundary for a large block), ``size`` the element count
# it was made for; oldest first (by last hand-out: the idle ones are the head)
_KEPT = []
_BYTES = [0]        # the kept blocks' own bytes (8 x their sizes)


def output_block(channels: int, rows: int) -> np.ndarray:
    """An uninitialised C-contiguous float64 block ``(channels, rows)``, like ``np.empty``.

    Blocks of :data:`MIN_BYTES` or more come from a kept block no array refers to any more
    (its old contents left in place: the caller writes every element it hands out), else from
    new memory, starting on a 2 MiB boundary from :data:`HUGE_MIN_BYTES` on.
    """
    n = channels * rows
    now = time.monotonic()
    with _LOCK:
        _trim(now)
        if n * 8 < MIN_BYTES or not _RECYCLE:
            return np.empty((channels, rows))
        entry = _take(n, now)
        if entry is None:
            if n * 8 < HUGE_MIN_BYTES:
                entry = [np.empty(n), 0, now, n]
            else:
                owner = np.empty(n + HUGE_PAGE // 8)
                entry = [owner, (-owner.ctypes.data % HUGE_PAGE) // 8, now, n]
            _BYTES[0] += 8 * n      # before the append, no call between (see _trim)
            _KEPT.append(entry)
            _trim(now)
        owner, start, _, _ = entry
        return owner[start:start + n].reshape(channels, rows)


def kept_bytes() -> int:
    """The memory of the blocks kept now (free or in use), bytes."""
    with _LOCK:
        return _BYTES[0]


def release() -> None:
    """Forget every kept block (the ones in use live on with their results)."""
    with _LOCK:
        _KEPT.clear()
        _BYTES[0] = 0


def _after_fork_in_child() -> None:
    # a fork copies the lock as it was: held, if another thread was in output_block; the
    # child starts with a lock of its own and no kept blocks (its results keep theirs)
    global _LOCK
    _LOCK = threading.Lock()
    _KEPT.clear()
    _BYTES[0] = 0


if hasattr(os, 'register_at_fork'):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def _take(n: int, now: float):
    # a free block: its list entry is the owner's only reference (getrefcount counts its own
    # argument; exact with the GIL's reference counts, which _RECYCLE requires)
    for i, entry in enumerate(_KEPT):
        if n <= entry[3] <= MAX_SLACK * n and sys.getrefcount(entry[0]) == 2:
            del _KEPT[i]
            entry[2] = now
            _KEPT.append(entry)
            return entry
    return None


def _trim(now: float) -> None:
    # the oldest first: while too much is kept, and every block idle for too long (a head of
    # the list); otherwise one test of the head per call (the sums and the scan over every
    # entry this was: a hand-out with 22 blocks kept 6.9 -> 3.4 us, under the lock and the GIL)
    # The running total changes next to the list, with no call between them that an interrupt
    # (a KeyboardInterrupt raised by a signal handler after a call returns) could land after:
    # before, ``_BYTES[0] -= 8 * _KEPT.pop(0)[3]`` skipped the subtraction when it landed just
    # after the pop, a drift that never healed and, once over MAX_KEPT_BYTES, emptied the pool
    # on every call.
    while _KEPT and (_BYTES[0] > MAX_KEPT_BYTES or now - _KEPT[0][2] > MAX_IDLE_S):
        _BYTES[0] -= 8 * _KEPT[0][3]
        del _KEPT[0]
