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
the item's failure); any other exception (a ``KeyboardInterrupt`` in the calling thread)
stops the batch: no job starts after it, the running ones end, and it is raised.
"""

import os
import queue
import threading

IDLE_S = 30.0
"""A worker without a batch for this long ends."""

_LOCK = threading.Lock()
_IDLE = []          # the task queues of the idle workers (each worker's thread waits on its own)
_MADE = [0]         # workers started so far (their names)


def run_jobs(job, n_jobs: int, n_threads: int) -> list:
    """``[job(i) for i in range(n_jobs)]`` on ``n_threads`` threads (the calling thread one of
    them), in order of ``i``."""
    results = [None] * n_jobs
    state = {'next': 0, 'stop': False}
    guard = threading.Lock()
    raised = []

    def work():
        while True:
            with guard:
                i = state['next']
                if state['stop'] or i >= n_jobs:
                    return
                state['next'] = i + 1
            results[i] = job(i)

    def task():            # on a worker
        try:
            work()
        except BaseException as exc:   # noqa: BLE001 - raised by the caller below
            with guard:
                state['stop'] = True
            raised.append(exc)

    done = threading.Semaphore(0)
    workers = _take(max(0, min(n_threads, n_jobs) - 1))
    for tasks in workers:
        tasks.put((task, done))
    try:
        work()
    except BaseException:
        with guard:
            state['stop'] = True
        raise
    finally:
        for _ in workers:
            done.acquire()
    if raised:
        raise raised[0]
    return results


def _take(n: int) -> list:
    with _LOCK:
        taken = [_IDLE.pop() for _ in range(min(n, len(_IDLE)))]
        first = _MADE[0]
        _MADE[0] += n - len(taken)
    for k in range(n - len(taken)):
        tasks = queue.SimpleQueue()
        threading.Thread(target=_worker, args=(tasks,), name=f'vehicle_longdyn_{first + k}',
                         daemon=True).start()
        taken.append(tasks)
    return taken


def _worker(tasks) -> None:
    while True:
        try:
            task, done = tasks.get(timeout=IDLE_S)
        except queue.Empty:
            with _LOCK:
                if tasks in _IDLE:      # idle for IDLE_S: ends
                    _IDLE.remove(tasks)
                    return
            continue                    # taken just now: its task is on the way
        try:
            task()
        finally:
            # the batch's closure (its results) not kept while idle: a worker that held its
            # last batch kept that batch's output blocks from being recycled
            task = None
            with _LOCK:                 # idle again before the batch learns it is done
                _IDLE.append(tasks)
            done.release()
            done = None


def idle_workers() -> int:
    """The number of idle workers now."""
    with _LOCK:
        return len(_IDLE)


def _after_fork_in_child() -> None:
    # the child has none of the parent's workers (only the forking thread lives on), and a
    # lock another thread held at the fork would stay held
    global _LOCK
    _LOCK = threading.Lock()
    _IDLE.clear()


if hasattr(os, 'register_at_fork'):
    os.register_at_fork(after_in_child=_after_fork_in_child)
