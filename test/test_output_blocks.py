"""The recycled output blocks (issue 13, ``physics/blocks.py``): a block is handed out again only
once no array refers to it, runs on recycled memory equal runs on fresh memory bit for bit, and
what is kept stays within its bounds. The oracle is numpy itself (``np.shares_memory``, the data
addresses) and the serial runs on fresh memory."""

import threading

import numpy as np
import pytest

import vehicle_longdyn as vl
from vehicle_longdyn.physics import blocks
from vehicle_longdyn.physics.kernel import N_OUT

ROWS = 136_901          # UDDS at 100 Hz: 23 MB


@pytest.fixture(autouse=True)
def empty_pool():
    blocks.release()
    yield
    blocks.release()


def address(a):
    return a.__array_interface__['data'][0]


def test_a_block_is_a_contiguous_float64_array_on_a_huge_page_boundary():
    out = blocks.output_block(N_OUT, ROWS)
    assert out.shape == (N_OUT, ROWS) and out.dtype == np.float64
    assert out.flags.c_contiguous and out.flags.writeable and out.flags.aligned
    assert address(out) % blocks.HUGE_PAGE == 0
    out[...] = 1.5                      # all of it is usable memory
    assert blocks.kept_bytes() >= out.nbytes
    before = blocks.kept_bytes()
    small = blocks.output_block(N_OUT, 100)        # below MIN_BYTES: np.empty, not kept
    assert small.nbytes < blocks.MIN_BYTES
    assert small.shape == (N_OUT, 100) and small.flags.c_contiguous
    assert blocks.kept_bytes() == before
    del out
    before = blocks.kept_bytes()
    blocks.output_block(N_OUT, 100)
    assert blocks.kept_bytes() == before


def test_a_block_below_the_huge_page_size_is_kept_and_recycled_without_the_alignment():
    """From MIN_BYTES to HUGE_MIN_BYTES (a drive's control-rate columns, its temporaries): kept
    and handed out again once nothing refers to it, its size counted as its own bytes."""
    rows = blocks.MIN_BYTES // 8 + 7
    out = blocks.output_block(1, rows)
    assert out.nbytes < blocks.HUGE_MIN_BYTES
    assert out.shape == (1, rows) and out.dtype == np.float64 and out.flags.c_contiguous
    assert blocks.kept_bytes() == out.nbytes
    out[...] = 3.0
    first = address(out)
    row = out[0, 5:]
    del out
    again = blocks.output_block(1, rows)              # the first is in use (a view of it)
    assert address(again) != first and not np.shares_memory(again, row)
    assert blocks.kept_bytes() == 2 * again.nbytes
    again[...] = -1.0
    assert np.all(row == 3.0)
    second = address(again)
    del row, again
    reused = [blocks.output_block(1, rows), blocks.output_block(1, rows)]   # both free now
    assert {address(a) for a in reused} == {first, second}
    assert blocks.kept_bytes() == 2 * reused[0].nbytes                      # no new memory


@pytest.mark.parametrize('keep', ['row', 'slice', 'memoryview', 'view of a view'])
def test_a_block_something_refers_to_is_never_handed_out_again(keep):
    out = blocks.output_block(N_OUT, ROWS)
    out[...] = 7.0
    first = address(out)
    if keep == 'row':
        kept = out[3]
    elif keep == 'slice':
        kept = out[:, 10:20]
    elif keep == 'memoryview':
        kept = memoryview(out[5])
    else:
        kept = out[2:4][1][::7]
    del out
    again = blocks.output_block(N_OUT, ROWS)
    target = np.asarray(kept)
    assert not np.shares_memory(again, target)
    again[...] = -1.0
    assert target.size > 0 and np.all(target == 7.0)
    del kept, target
    assert address(again) != first
    assert address(blocks.output_block(N_OUT, ROWS)) == first      # now it is free


def test_a_block_nothing_refers_to_is_reused_and_the_runs_differ_in_nothing():
    out = blocks.output_block(N_OUT, ROWS)
    first = address(out)
    del out
    assert address(blocks.output_block(N_OUT, ROWS)) == first         # dropped at once
    # a block much larger than the request is not used for it, nor one too small
    big = blocks.output_block(N_OUT, ROWS)
    big_at = address(big)
    del big
    smaller = blocks.output_block(N_OUT, ROWS // 2)
    assert address(smaller) != big_at
    larger = blocks.output_block(N_OUT, 2 * ROWS)
    assert address(larger) != big_at and not np.shares_memory(larger, smaller)


def test_what_is_kept_stays_within_its_bounds(monkeypatch):
    block_bytes = blocks.output_block(N_OUT, ROWS).nbytes
    blocks.release()
    monkeypatch.setattr(blocks, 'MAX_KEPT_BYTES', 3 * block_bytes + blocks.HUGE_PAGE * 3)
    live = [blocks.output_block(N_OUT, ROWS) for _ in range(6)]
    assert blocks.kept_bytes() <= blocks.MAX_KEPT_BYTES
    assert len({address(a) for a in live}) == 6          # the ones let go live on
    for a, b in zip(live, live[1:]):
        assert not np.shares_memory(a, b)
    del live
    clock = [1000.0]
    monkeypatch.setattr(blocks.time, 'monotonic', lambda: clock[0])
    blocks.release()
    blocks.output_block(N_OUT, ROWS)
    clock[0] += blocks.MAX_IDLE_S - 1.0
    blocks.output_block(N_OUT, 100)
    assert blocks.kept_bytes() > 0                       # not idle for long enough yet
    clock[0] += blocks.MAX_IDLE_S + 1.0                  # idle for longer than allowed
    blocks.output_block(N_OUT, 100)                        # any call lets the idle ones go
    assert blocks.kept_bytes() == 0


def test_threads_never_share_a_block_in_use():
    errors = []
    rows = (blocks.MIN_BYTES // 8) // N_OUT + 1000

    def work(tag):
        for _ in range(40):
            out = blocks.output_block(N_OUT, rows)
            out[...] = tag
            for _ in range(3):
                np.sqrt(out[:, :5000])          # something else runs meanwhile
            if not np.all(out == tag):
                errors.append(tag)
            del out

    threads = [threading.Thread(target=work, args=(float(k),)) for k in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []


def poison_free_blocks(rows, channels=N_OUT):
    """Fill every free kept block of ``rows`` rows with NaN (each taken in turn, all held
    until the pool has to make new memory) and free them again: a run on one of them that left
    an element unwritten shows a NaN. Returns a test of an array's being in one of them."""
    held = []
    before = blocks.kept_bytes()
    while not held or blocks.kept_bytes() == before:
        held.append(blocks.output_block(channels, rows))
        held[-1][...] = np.nan
    spans = [(address(block), address(block) + block.nbytes) for block in held]
    return lambda a: any(lo <= address(a) < hi for lo, hi in spans)


def test_runs_on_recycled_blocks_equal_runs_on_fresh_memory():
    config = vl.load_config('sedan')
    other = vl.config_from_flat({'vehicle.mass': config.vehicle.mass_kg + 200.0}, base=config)

    def copy(result):
        return {k: np.array(result[k]) for k in result.keys()}, dict(result.energy)

    # compiled first: a block's idle time counts from its hand-out, and a first compile on a
    # cold cache can take longer than MAX_IDLE_S between two hand-outs below
    vl.drive_cycle(config, 'udds')
    fresh = vl.drive_cycle(config, 'udds')
    rows = fresh.result['speed_m_per_s'].size
    want = copy(fresh.result)
    fields = [fresh.result[k] for k in fresh.result.keys()]
    for a in range(len(fields)):           # the fields of one result do not alias each other
        for b in range(a):
            assert not np.shares_memory(fields[a], fields[b])
    del fields
    held = vl.drive_cycle(other, 'udds')   # while the first is alive: other memory
    for k in held.result.keys():
        assert not np.shares_memory(held.result[k], fresh.result[k])
    at = address(fresh.result['speed_m_per_s'])
    del fresh
    poisoned = poison_free_blocks(rows)
    again = vl.drive_cycle(config, 'udds')  # on a recycled block (NaN in every element)
    assert address(again.result['speed_m_per_s']) == at and poisoned(again.result['time_s'])
    got = copy(again.result)
    assert list(got[0]) == list(want[0])
    for k in want[0]:
        np.testing.assert_array_equal(got[0][k], want[0][k], err_msg=k)
    assert got[1] == want[1]
    pedals = again.pedals
    sim_fresh = copy(vl.simulate(config, pedals))
    poisoned = poison_free_blocks(sim_fresh[0]['speed_m_per_s'].size)
    sim = vl.simulate(config, pedals)
    assert poisoned(sim['speed_m_per_s'])
    sim_again = copy(sim)
    del sim
    for k in sim_fresh[0]:
        np.testing.assert_array_equal(sim_again[0][k], sim_fresh[0][k], err_msg=k)
    assert sim_again[1] == sim_fresh[1]
    for k in sim_again[0]:          # no element left as the poison (NaN equals NaN above)
        assert np.all(np.isfinite(sim_again[0][k])) and np.all(np.isfinite(got[0][k])), k


def test_a_forked_child_does_not_inherit_a_held_lock_or_the_parents_blocks():
    """A fork while another thread is inside ``output_block`` (its lock held) leaves the child
    a lock of its own and no kept blocks: the child's first block is new memory, handed out at
    once (before, the child waited forever on the copied lock). The child reports by its exit
    status; an alarm ends it if it hangs."""
    from conftest import forked_child_status
    kept = blocks.output_block(N_OUT, ROWS)
    del kept                                          # free in the parent's pool
    assert blocks.kept_bytes() > 0

    def child():
        fresh = blocks.kept_bytes() == 0
        return fresh and blocks.output_block(N_OUT, ROWS).shape == (N_OUT, ROWS)

    # "another thread" inside output_block
    assert forked_child_status(blocks._LOCK, child) == 0


def drive_columns(run):
    """Every array of a CycleRun but its result's: the pedals and the driver's record."""
    return {**{f'pedals.{name}': getattr(run.pedals, name)
               for name in ('time_s', 'throttle', 'brake', 'gear', 'road_grade')},
            **{f'drive.{name}': getattr(run.drive, name)
               for name in ('time_s', 'speed_m_per_s', 'target_speed_m_per_s',
                            'engine_speed_rad_per_s', 'gear')}}


def test_a_drive_s_columns_are_recycled_memory_of_their_own():
    """A drive's control-rate columns (its pedals and record) come from one recycled block:
    two live runs share no memory, the columns of one run alias nothing but the two times
    (the pedals' and the record's, one array as before), and a run on a poisoned recycled
    block gives the columns of a run on fresh memory, bit for bit, dtypes and flags too."""
    from vehicle_longdyn.driver.controller import N_COLUMNS
    config = vl.load_config('sedan')
    other = vl.config_from_flat({'vehicle.mass': config.vehicle.mass_kg + 200.0}, base=config)
    vl.drive_cycle(config, 'udds')              # compiled first (as above)
    blocks.release()
    fresh = vl.drive_cycle(config, 'udds')
    columns = drive_columns(fresh)
    n = columns['pedals.time_s'].size
    assert columns['pedals.time_s'] is columns['drive.time_s']
    names = list(columns)
    for a in range(len(names)):
        for b in range(a):
            if {names[a], names[b]} != {'pedals.time_s', 'drive.time_s'}:
                assert not np.shares_memory(columns[names[a]], columns[names[b]]), names[a:b]
    want = {k: np.array(v) for k, v in columns.items()}
    flags = {k: (v.dtype, v.shape, v.flags.writeable, v.flags.c_contiguous)
             for k, v in columns.items()}
    held = drive_columns(vl.drive_cycle(other, 'udds'))     # while the first is alive
    for k in held:
        for j in columns:
            assert not np.shares_memory(held[k], columns[j]), (k, j)
    at = address(columns['pedals.throttle'])
    del fresh, columns
    poisoned = poison_free_blocks(n, N_COLUMNS)
    again = drive_columns(vl.drive_cycle(config, 'udds'))
    assert address(again['pedals.throttle']) == at and poisoned(again['drive.speed_m_per_s'])
    for k, v in again.items():
        assert (v.dtype, v.shape, v.flags.writeable, v.flags.c_contiguous) == flags[k], k
        np.testing.assert_array_equal(v, want[k], err_msg=k)
        assert v.dtype.kind == 'i' or np.all(np.isfinite(v)), k


class _Interrupt(BaseException):
    """Raised where a signal handler's KeyboardInterrupt could land."""


def test_the_running_total_stays_exact_under_an_interrupt_after_any_call(monkeypatch):
    """A KeyboardInterrupt lands after a call returns: here after the n-th call the pool's list
    makes (append, pop), for every n of a run of hand-outs that trims often. The running
    total must equal the kept blocks' bytes after each (before, an interrupt just after
    ``_KEPT.pop(0)`` or ``_KEPT.append`` skipped its update: the total drifted for good and,
    once over MAX_KEPT_BYTES, the pool emptied itself on every call). The oracle: the sum of
    the kept entries' sizes."""
    calls = [0, -1]

    class Kept(list):
        def _maybe(self):
            calls[0] += 1
            if calls[0] == calls[1]:
                raise _Interrupt

        def append(self, item):
            super().append(item)
            self._maybe()

        def pop(self, *i):
            item = super().pop(*i)
            self._maybe()
            return item

    monkeypatch.setattr(blocks, '_KEPT', Kept())
    monkeypatch.setattr(blocks, 'MAX_KEPT_BYTES', 4 * blocks.MIN_BYTES)
    sizes = [9000, 20000, 40000, 9000, 40000, 20000, 9000, 9000]
    held = []
    for n in range(1, 60):
        calls[:] = [0, n]
        try:
            for k, rows in enumerate(sizes):
                held.append(blocks.output_block(1, rows))
                if len(held) > 3:
                    held.pop(k % len(held))
        except _Interrupt:
            pass
        assert blocks.kept_bytes() == sum(8 * e[3] for e in blocks._KEPT), n
    assert calls[0] < 60                    # every call of the last run was interrupted once
