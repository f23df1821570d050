"""The sim node's tick clock without ROS: due ticks, stamps, catch-up, re-anchoring, pacing.

Oracles are hand-counted tick grids: at 100 Hz tick k of a grid anchored at t0 is at
t0 + k * 10 ms; own time puts tick k at exactly k * 10 ms.
"""

from __future__ import annotations

import pytest

from vehicle_longdyn.nodes.tick_clock import (FAST_BURST_S, FAST_TICKS_PER_CALLBACK,
                                              MAX_BACKLOG_S, MAX_CATCHUP_TICKS, TickClock)

MS = 1_000_000


def run(clock, due):
    return [clock.advance() for _ in range(due.ticks)]


def test_first_reading_anchors_and_asks_for_the_initial_state():
    clock = TickClock(100.0, own_time=False)
    assert not clock.anchored
    due = clock.on_clock(1000 * MS)
    assert due.initial and not due.jumped and due.ticks == 0
    assert clock.time_of_tick_ns(0) == 1000 * MS and clock.time_of_tick_ns(7) == 1070 * MS


def test_jittery_clock_runs_every_tick_once_in_order():
    clock = TickClock(100.0, own_time=False)
    clock.on_clock(1000 * MS)
    stamps = []
    # late by up to 1.6 periods, early, standing still (the in-process test uses the same)
    for off in [10, 20, 47, 50, 50, 61, 88, 89, 130, 131, 140, 175, 200, 236, 240]:
        due = clock.on_clock((1000 + off) * MS)
        assert due.warning is None
        stamps += run(clock, due)
        assert clock.ticks == round(off / 10)
    assert stamps == [(1000 + 10 * k) * MS for k in range(1, 25)]


def test_catch_up_is_bounded_per_call():
    clock = TickClock(100.0, own_time=False)
    clock.on_clock(1000 * MS)
    due = clock.on_clock(1700 * MS)          # 70 ticks late, 0.7 s < MAX_BACKLOG_S
    assert 0.7 < MAX_BACKLOG_S
    assert due.ticks == MAX_CATCHUP_TICKS and due.warning[0] == 'catchup'
    assert '70 ticks due at once' in due.warning[1]
    run(clock, due)
    due = clock.on_clock(1710 * MS)
    assert due.ticks == 71 - MAX_CATCHUP_TICKS and due.warning is None
    stamps = run(clock, due)
    assert stamps[-1] == 1710 * MS and clock.ticks == 71


def test_far_behind_drops_the_backlog_and_re_anchors():
    clock = TickClock(100.0, own_time=False)
    clock.on_clock(1000 * MS)
    run(clock, clock.on_clock(1010 * MS))
    due = clock.on_clock(9000 * MS)          # 7.99 s behind
    assert due.ticks == 1 and due.warning[0] == 'backlog'
    assert '7.99 s behind' in due.warning[1]
    assert run(clock, due) == [9000 * MS]    # the next tick is the clock's present
    assert run(clock, clock.on_clock(9010 * MS)) == [9010 * MS]
    assert clock.ticks == 3


def test_clock_jumping_back_re_anchors_without_an_initial_publish():
    clock = TickClock(100.0, own_time=False)
    clock.on_clock(5000 * MS)
    run(clock, clock.on_clock(5020 * MS))
    due = clock.on_clock(100 * MS)
    assert due.jumped and not due.initial and due.ticks == 0
    assert run(clock, clock.on_clock(110 * MS)) == [110 * MS]
    assert clock.ticks == 3


def test_own_time_is_exact_multiples_of_the_period():
    clock = TickClock(200.0, own_time=True)
    assert clock.anchored and clock.time_of_tick_ns(0) == 0
    assert [clock.advance() for _ in range(3)] == [5 * MS, 10 * MS, 15 * MS]
    # 1e9 / 3 Hz is no whole number of ns: round each tick from k * period, no drift
    third = TickClock(3.0, own_time=True)
    assert third.time_of_tick_ns(3) == 1_000_000_000 and third.time_of_tick_ns(1) == 333_333_333


@pytest.mark.parametrize('rtf', [1.0, 10.0])
def test_pacing_runs_one_tick_per_call_when_due(rtf):
    clock = TickClock(100.0, own_time=True)
    period = clock.start_pacing(rtf, wall_ns=0)
    assert period == pytest.approx(0.01 / rtf)
    wall_per_tick_ns = round(10 * MS / rtf)
    assert clock.on_wall(wall_per_tick_ns // 3).ticks == 0        # not yet due
    late = clock.on_wall(5 * wall_per_tick_ns)                    # 5 due: one per call
    assert late.ticks == 1 and late.warning is None
    run(clock, late)
    for _ in range(4):
        run(clock, clock.on_wall(5 * wall_per_tick_ns))
    assert clock.ticks == 5 and clock.on_wall(5 * wall_per_tick_ns).ticks == 0


def test_pacing_that_cannot_keep_up_says_the_achieved_factor():
    clock = TickClock(100.0, own_time=True)
    clock.start_pacing(10.0, wall_ns=0)
    for _ in range(20):
        run(clock, clock.on_wall(1 * MS * 100))
    due = clock.on_wall(2_000 * MS)          # 2 s of wall time for 20 ticks = 0.2 s of sim
    assert due.ticks == 1 and due.warning[0] == 'backlog'
    assert 'cannot keep real_time_factor 10 (achieved 0.1)' in due.warning[1]
    run(clock, due)
    # re-anchored at 2 s: 0.4 ms later is 0.4 ticks at 10x (not due), 1 ms later one tick
    assert clock.on_wall(2_000 * MS + 400_000).ticks == 0
    assert clock.on_wall(2_000 * MS + 1 * MS).ticks == 1


def test_as_fast_as_possible_runs_bursts_and_a_new_factor_re_anchors():
    clock = TickClock(100.0, own_time=True, real_time_factor=0.0)
    assert clock.start_pacing(0.0, wall_ns=0) == 0.0
    due = clock.on_wall(123)
    assert (due.ticks, due.budget_s) == (FAST_TICKS_PER_CALLBACK, FAST_BURST_S)
    assert clock.on_wall(124).budget_s > 0.0 and FAST_TICKS_PER_CALLBACK >= 10_000
    run(clock, clock.on_wall(123))
    clock.start_pacing(1.0, wall_ns=50 * MS)
    assert clock.on_wall(55 * MS).ticks == 0 and clock.on_wall(60 * MS).ticks == 1
