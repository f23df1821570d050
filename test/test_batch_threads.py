"""The batch functions' threads (issue 13, ``vehicle_longdyn/batch_threads.py``): every job runs
once and its result lands at its index, the workers are kept between batches and end when idle,
an exception other than ``Exception`` stops the batch, and a forked child makes workers of its
own. The oracle is the serial list of the jobs' results and the threads' identities."""

import sys
import threading
import time
import traceback

import pytest

from vehicle_longdyn import batch_threads as bt


def workers_alive():
    return [t for t in threading.enumerate() if t.name.startswith('vehicle_longdyn_')]


@pytest.mark.parametrize('n_threads', [1, 2, 3, 8])
def test_every_job_runs_once_and_lands_at_its_index(n_threads):
    ran = []
    lock = threading.Lock()

    def job(i):
        with lock:
            ran.append(i)
        time.sleep(0.001 * (i % 3))
        return i * i

    assert bt.run_jobs(job, 20, n_threads) == [i * i for i in range(20)]
    assert sorted(ran) == list(range(20))
    assert bt.run_jobs(job, 0, n_threads) == []


def test_the_workers_are_kept_between_batches_and_the_caller_is_one_of_the_threads():
    seen = set()
    lock = threading.Lock()

    def ident(i):          # each thread's first job waits for the other two: 3 threads run
        with lock:
            seen.add(threading.get_ident())
        deadline = time.monotonic() + 10.0
        while len(seen) < 3 and time.monotonic() < deadline:
            time.sleep(0.001)
        return threading.get_ident()

    first = set(bt.run_jobs(ident, 12, 3))
    assert threading.get_ident() in first and len(first) == 3
    idle, made = bt.idle_workers(), bt._MADE[0]
    assert idle >= 2
    kept = {t.ident for t in workers_alive()}
    assert first - {threading.get_ident()} <= kept
    seen.clear()
    again = set(bt.run_jobs(ident, 12, 3))
    # two of the kept workers (whichever idle ones take the batch's tasks), no new thread
    assert threading.get_ident() in again and len(again) == 3
    assert again - {threading.get_ident()} <= kept
    assert bt.idle_workers() == idle and bt._MADE[0] == made


def test_a_batch_s_results_are_not_kept_by_its_workers():
    """Once the caller drops a batch's results nothing else refers to them (an idle worker
    that kept its last task kept the batch's results, and their output blocks from being
    recycled: 240-280 page faults per run in the next batch)."""
    import weakref

    class Item:
        pass

    made = []

    def job(i):
        item = Item()
        made.append(weakref.ref(item))
        time.sleep(0.002)
        return item

    out = bt.run_jobs(job, 8, 3)
    assert len(made) == 8 and all(r() is not None for r in made)
    del out
    assert [r() for r in made] == [None] * 8


def every_idle_worker_takes_a_task(new: int) -> int:
    """A batch in which every idle worker and ``new`` new ones take one task each (each
    thread's first job waits for all of them), so each waits the current IDLE_S next; returns
    the threads that ran it (the caller one of them)."""
    settled()
    n = bt.idle_workers() + new + 1
    seen = set()
    lock = threading.Lock()

    def job(i):
        with lock:
            seen.add(threading.get_ident())
        deadline = time.monotonic() + 10.0
        while len(seen) < n and time.monotonic() < deadline:
            time.sleep(0.001)
        return i

    assert bt.run_jobs(job, 2 * n, n) == list(range(2 * n))
    assert len(seen) == n
    return n


def all_workers_end(timeout=10.0) -> str:
    """'' once no worker is alive or counted idle; else what is left."""
    deadline = time.monotonic() + timeout
    while (bt.idle_workers() or workers_alive()) and time.monotonic() < deadline:
        time.sleep(0.02)
    if bt.idle_workers() == 0 and workers_alive() == []:
        return ''
    frames = sys._current_frames()
    stacks = [''.join(traceback.format_stack(frames[t.ident])) for t in workers_alive()
              if t.ident in frames]
    return (f'after {timeout:g} s: {bt.idle_workers()} idle, alive {workers_alive()}, '
            f'{bt._TASKS.qsize()} tasks queued, IDLE_S {bt.IDLE_S}, where they wait:\n'
            + '\n'.join(stacks))


def test_a_worker_idle_for_longer_than_idle_s_ends(monkeypatch):
    monkeypatch.setattr(bt, 'IDLE_S', 0.05)
    every_idle_worker_takes_a_task(new=1)    # every idle worker and a new one
    assert not all_workers_end()
    assert bt.run_jobs(lambda i: -i, 3, 2) == [0, -1, -2]    # new workers when none is idle


def test_an_exception_that_is_not_an_exception_stops_the_batch():
    started = []

    def job(i):
        started.append(i)
        if i == 1:
            raise KeyboardInterrupt
        time.sleep(0.01)
        return i

    with pytest.raises(KeyboardInterrupt):
        bt.run_jobs(job, 50, 2)
    assert len(started) < 50                       # no job starts after it
    assert bt.run_jobs(lambda i: i + 1, 4, 2) == [1, 2, 3, 4]   # the next batch runs


def test_a_forked_child_runs_a_batch_on_workers_of_its_own():
    """A fork (here while another thread holds the module's lock) leaves the child none of the
    parent's workers: its batch starts new ones and completes (before, its jobs would have
    gone to queues no thread reads). The child reports by its exit status."""
    from conftest import forked_child_status
    bt.run_jobs(lambda i: i, 4, 2)
    assert bt.idle_workers() >= 1

    def child():
        return bt.idle_workers() == 0 and bt.run_jobs(lambda i: 2 * i, 6, 3) == [
            0, 2, 4, 6, 8, 10]

    assert forked_child_status(bt._LOCK, child) == 0


def two_idle_waits_and_a_late_task():
    """One round of the test below: what each wait returned and how long it took, and whether
    the task was queued between the two deadlines (this thread on time)."""
    done = {}

    def idle(name, idle_s):                # as _worker waits
        t = time.monotonic()
        while True:
            box = bt._next_task(idle_s)
            if box is not None or bt._TASKS.empty():
                break
        done[name] = (box, time.monotonic() - t)

    first = threading.Thread(target=idle, args=('first', 0.3), daemon=True)
    second = threading.Thread(target=idle, args=('second', 0.3), daemon=True)
    t0 = time.monotonic()
    first.start()
    time.sleep(0.1)
    t1 = time.monotonic()
    second.start()                         # its deadline about 0.1 s after the first's
    late = []                              # a batch's task once it is over
    while time.monotonic() - t0 < 0.28:
        time.sleep(0.005)
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1.0)
    try:
        while time.monotonic() - t0 < 0.35:    # the first's deadline passes
            pass
        put = time.monotonic()
        bt._TASKS.put(late)
        while time.monotonic() - t0 < 0.5:     # and the second's
            pass
    finally:
        sys.setswitchinterval(interval)
    first.join(3.0)
    second.join(3.0)
    between = t0 + 0.3 < put < t1 + 0.3
    if not between:
        while not bt._TASKS.empty():       # both ended without it
            bt._TASKS.get_nowait()
    return {name: (box is late, elapsed) for name, (box, elapsed) in done.items()}, between


def test_an_idle_wait_ends_when_another_worker_takes_the_task_at_its_deadline(monkeypatch):
    """Two idle workers' waits (the workers' own loop: a wait that ended with a task still
    queued waits again), the GIL held across both deadlines by this thread, a task that came
    too late queued between them: each wait ends, one with the task. The worker whose wait
    ended first used to take the task from under the other, which waited on with its time
    left, now negative: no timeout (CPython's SimpleQueue; before the fix this test's second
    thread was still waiting after 3 s). The oracle: what each wait returned, and that it
    ended by the GIL's release (0.5 s) and a margin. A round in which this thread was too
    late to queue the task between the deadlines is run again."""
    monkeypatch.setattr(bt, 'IDLE_S', 0.05)
    every_idle_worker_takes_a_task(new=0)     # no worker of the pool waits with the two
    assert not all_workers_end()
    rounds = []
    for _ in range(5):
        done, between = two_idle_waits_and_a_late_task()
        assert sorted(done) == ['first', 'second'], (done, bt._TASKS.qsize())
        assert all(elapsed < 1.5 for _, elapsed in done.values()), done
        rounds.append(between)
        if between:
            assert sorted(got for got, _ in done.values()) == [False, True], done
            assert bt._TASKS.empty()
            break
    assert rounds[-1], f'the task never queued between the deadlines: {rounds}'


class Interrupt(BaseException):
    """Raised where a signal handler's KeyboardInterrupt could land."""


def settled(timeout=10.0):
    """The workers alive once every one is idle or ended and the queued tasks served (a task
    that came too late is taken by an idle worker when it wakes, after its batch returned)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = workers_alive()
        if bt.idle_workers() == len(alive) and (bt._TASKS.empty() or not alive):
            return alive
        time.sleep(0.01)
    return workers_alive()


INTERRUPT_CASES = ([('put', nth, idle) for nth in (0, 1, 2) for idle in (0, 2)]
                   + [('start', nth, 0) for nth in (0, 1, 2)])


@pytest.mark.parametrize('at, nth, idle', INTERRUPT_CASES)
def test_an_interrupt_while_a_batch_starts_stops_it_and_leaks_no_worker(monkeypatch, at, nth,
                                                                        idle):
    """A KeyboardInterrupt (here ``Interrupt``) or a failed ``Thread.start`` between the calls
    that start a batch: no job starts after it, it is raised in the caller, and every worker
    is idle or ends (before: the workers sent a task ran the whole batch on in the background,
    the ones taken but not sent one waited forever, idle by no count). The oracle: the jobs
    that ran, the threads alive and their count of idle. It starts with ``idle`` idle
    workers of its own (none where each task needs a new thread): one left by an earlier
    test waits the IDLE_S of its time (30 s) before it ends, longer than the wait below.
    The CI run of stop 26 failed here, 'assert 1 == 0', on that or on the SimpleQueue wait
    of the test above."""
    monkeypatch.setattr(bt, 'IDLE_S', 0.2)
    every_idle_worker_takes_a_task(new=0)
    assert not all_workers_end()
    monkeypatch.setattr(bt, 'IDLE_S', 1.0)    # the idle ones live on until the batch
    if idle:         # idle workers, waiting IDLE_S, that take the batch's first tasks
        every_idle_worker_takes_a_task(new=idle)
    assert bt.idle_workers() == idle
    with monkeypatch.context() as patched:    # undone after the batch; IDLE_S stays 1.0
        calls = [0]
        if at == 'put':
            queue_cls = type(bt._TASKS)

            class Failing:
                def __init__(self, inner):
                    self.inner = inner

                def put(self, item):
                    self.inner.put(item)
                    calls[0] += 1
                    if calls[0] == nth + 1:
                        raise Interrupt       # just after a put returned, as a signal would

                def __getattr__(self, name):
                    return getattr(self.inner, name)

            assert queue_cls is not Failing
            patched.setattr(bt, '_TASKS', Failing(bt._TASKS))
        else:
            real = threading.Thread

            class Thread(real):
                def start(self):
                    calls[0] += 1
                    if calls[0] == nth + 1:
                        raise RuntimeError("can't start new thread")
                    super().start()

            patched.setattr(bt.threading, 'Thread', Thread)
        ran = []

        def job(i):
            ran.append(i)
            time.sleep(0.02)
            return i

        with pytest.raises(Interrupt if at == 'put' else RuntimeError):
            bt.run_jobs(job, 30, 4)
        n_ran = len(ran)
    time.sleep(0.2)
    assert len(ran) == n_ran and n_ran < 30        # nothing ran on after the caller raised
    alive = settled()
    assert bt.idle_workers() == len(alive)         # none taken by no batch
    assert bt.run_jobs(lambda i: i * 3, 6, 3) == [0, 3, 6, 9, 12, 15]
    alive = settled()                              # the tasks that came too late served
    assert bt.idle_workers() == len(alive) and bt._TASKS.empty()
    assert not all_workers_end()                       # and, idle for IDLE_S, every worker ends
