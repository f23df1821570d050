"""The threads of the batch functions (:func:`~vehicle_longdyn.api.simulate_many`,
:func:`~vehicle_longdyn.api.drive_cycles`), kept between batches (issue 13).

A batch on ``n`` threads runs its jobs on the calling thread and ``n - 1`` worker threads,
each taking the next job until none is left. The workers are taken from the idle ones (a new
thread only when too few are idle) and go back at the batch's end; a worker without a batch
for :data:`IDLE_S` ends. Written for speed: before, every batch started a
``ThreadPoolExecutor`` and shut it down, new threads whose stacks and malloc arenas the C
library had given back to the system, started while the batch waited (the pool's start and
shutdown alone 0.67 ms CPU and 1.6 ms wall per batch of 10 jobs on the project's 2-core VM
at load 7). In batches of 10 ``drive_cycle`` runs of FASTSim's Fusion on UDDS on 2 threads
(in one process, alternating, 21 batches each, load 6): 515 -> 0 page faults per batch,
process CPU 130.6 -> 123.3 ms and 135.4 -> 125.2 ms per batch in two runs.

A job that raises ``Exception`` is the caller's to record (the batch functions return it as
the item's failure); any other exception (a ``KeyboardInterrupt`` in the calling thread, at
any point of the batch, or a thread that fails to start) stops the batch: no job starts after
it, the caller waits for the jobs running on workers, and it is raised. A second interrupt
while the caller waits for them returns at once; those jobs end in the background, and still
none starts.

Why this shape: the batch hands its workers nothing of their own. Its task goes ``n - 1``
times into one queue that every idle worker waits on, and the batch's own state (the next
job, a stop flag, how many workers are inside) is all the caller waits on. An interrupt can
land between any two calls of the caller, so no step may leave a worker taken but never sent
a task, or a task sent but not counted (before, each worker had its own queue: an interrupt
or a failed ``Thread.start`` between taking the workers and sending their tasks left them in
neither the idle list nor a batch, never ending, or ran the whole batch on in the
background). Here a task that comes too late (the batch stopped or over) only tells its
worker that it is idle again, a worker ends after :data:`IDLE_S` with the queue empty, and
the count of idle workers only changes on a worker's own thread (which no signal
interrupts). The idle workers wait for a task one at a time (:func:`_next_task`: a timed
``SimpleQueue.get`` that competes with another can wait for ever).
``concurrent.futures.ThreadPoolExecutor`` kept between batches would do the
same, but its ``shutdown`` on an interrupt waits for every queued job (or, with
``cancel_futures``, needs a future per job) and its workers never end when idle.
"""

import os
import queue
import threading
import time
from typing import Optional

IDLE_S = 30.0
"""A worker without a batch for this long ends."""

_LOCK = threading.Lock()
_TASKS = queue.SimpleQueue()    # [task, guard, state, left] of a batch per task (empty: over)
_WAITING = threading.Lock()     # held by the idle worker that waits in _TASKS.get
_IDLE = [0]         # workers alive and not in a batch (counted by the workers themselves)
_MADE = [0]         # workers started so far (their names)


def run_jobs(job, n_jobs: int, n_threads: int) -> list:
    """``[job(i) for i in range(n_jobs)]`` on ``n_threads`` threads (the calling thread one of
    them), in order of ``i``."""
    results = [None] * n_jobs
    state = {'next': 0, 'stop': False, 'inside': 0}
    guard = threading.Lock()    # entered in C: no interrupt between its acquire and the with
    left = queue.SimpleQueue()  # a token when the last worker leaves a stopped batch
    raised = []

    def work():
        while True:
            with guard:
                i = state['next']
                if state['stop'] or i >= n_jobs:
                    return
                state['next'] = i + 1
            results[i] = job(i)

    def task():            # on a worker (run by _worker, which counts it in and out)
        try:
            work()
        except BaseException as exc:   # noqa: BLE001 - raised by the caller below
            with guard:
                state['stop'] = True
            raised.append(exc)

    box = [task, guard, state, left]
    try:
        _send(box, max(0, min(n_threads, n_jobs) - 1))
        work()
    finally:
        with guard:
            state['stop'] = True        # a task still queued starts nothing
            inside = state['inside']
        if inside:
            left.get()
        box.clear()                     # nor kept by a task still queued
    if raised:
        raise raised[0]
    return results


def _send(box: list, n: int) -> None:
    # n tasks into the queue, and a new worker for each one no idle worker is there for. A
    # task of an earlier batch still queued is not counted: it starts nothing and is served at
    # once (counted as a claim on an idle worker, it started new threads batch after batch,
    # 1,476 in 20 s of the reviewer's bt_ki.py); two batches at once may share idle workers.
    with _LOCK:
        new = max(0, n - _IDLE[0])
        first = _MADE[0]
        _MADE[0] += new
        for _ in range(n):
            _TASKS.put(box)
    for k in range(new):
        threading.Thread(target=_worker, name=f'vehicle_longdyn_{first + k}',
                         daemon=True).start()


def _count_idle(change: int) -> None:
    with _LOCK:
        _IDLE[0] += change


def _next_task(idle_s: float) -> Optional[list]:
    """The next task from the queue, or None after ``idle_s`` with none.

    One idle worker at a time waits in the queue's ``get``; the others wait for
    :data:`_WAITING`. CPython's ``SimpleQueue.get(timeout=...)`` (3.11 here, 3.12 by its
    source; CPython's main has rewritten it) can block for ever when it competes with another
    getter: the waiter that a ``put`` wakes takes the GIL after its deadline, finds the item
    taken by a thread that got the GIL first (here another worker whose own wait had just
    ended, back for the task it saw queued), and waits again with the time left, now
    negative, which means no timeout. That worker then lived until the next batch's ``put``
    (2 of 15 runs of test_batch_threads.py here, with two idle workers in its interrupt
    test). A ``threading.Lock``'s timed ``acquire`` has no such flaw, and with one getter no
    item is taken from under the waiter. The last 10 ms are a look without a wait: a wait
    that short could still turn negative if the thread were preempted inside ``get``."""
    deadline = time.monotonic() + idle_s
    if not _WAITING.acquire(timeout=idle_s):
        return None
    try:
        left = deadline - time.monotonic()
        return _TASKS.get(timeout=left) if left > 0.01 else _TASKS.get_nowait()
    except queue.Empty:
        return None
    finally:
        _WAITING.release()


def _worker() -> None:
    _count_idle(1)
    while True:
        box = _next_task(IDLE_S)
        if box is None:
            with _LOCK:
                if _TASKS.empty():      # idle for IDLE_S: ends
                    _IDLE[0] -= 1
                    return
            continue                    # a task came just now
        batch = box[:]                  # empty: its batch is over
        box = None
        if batch:
            _serve(batch)
            batch = None


def _serve(batch: list) -> None:
    task, guard, state, left = batch
    batch.clear()
    with guard:
        inside = not state['stop']      # a task that comes too late starts nothing
        state['inside'] += inside
    if inside:
        _count_idle(-1)
        task()
        _count_idle(1)                  # idle again before the batch learns it is done
    # the batch's closure (its results) not kept while it learns so, nor while idle: a worker
    # that held its last batch kept that batch's output blocks from being recycled
    task = None
    with guard:
        state['inside'] -= inside
        if inside and state['stop'] and not state['inside']:
            left.put(None)              # the caller waits for it (none joins a stopped batch)


def idle_workers() -> int:
    """The number of idle workers now."""
    with _LOCK:
        return _IDLE[0]


def _after_fork_in_child() -> None:
    # the child has none of the parent's workers (only the forking thread lives on), and a
    # lock another thread held at the fork would stay held
    global _LOCK, _TASKS, _WAITING
    _LOCK = threading.Lock()
    _TASKS = queue.SimpleQueue()
    _WAITING = threading.Lock()
    _IDLE[0] = 0


if hasattr(os, 'register_at_fork'):
    os.register_at_fork(after_in_child=_after_fork_in_child)
