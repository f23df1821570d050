"""The reusable recorder (io/recorder.py): one log clock, crash-safe bag, sim-time stamping."""

from __future__ import annotations

import struct
import sys

import pytest

from bag_checks import check_bag
from vehicle_longdyn.interfaces import FLOAT64, INT8
from vehicle_longdyn.io import bags
from vehicle_longdyn.io.recorder import ClockStamper, EVERY_TICK_HOLD_NS, TopicRecorder

CDR = b'\x00\x01\x00\x00'


def f64(value):
    return CDR + struct.pack('<d', value)


def test_topic_recorder_drops_clockless_messages_and_stamps_metadata_first(tmp_path):
    path = str(tmp_path / 'rec')
    bag = bags.BagWriter(path).open()
    rec = TopicRecorder(bag, {'/speed': FLOAT64, '/current_gear': INT8})
    rec.write_metadata({'tool': 'test'}, '/test/metadata')     # nothing recorded yet
    assert not rec.record_raw('/speed', 0, f64(1.0))            # before the first /clock
    assert rec.latest_float('/speed') is None
    t0 = 1_765_000_000 * 10**9
    for k in range(200):
        assert rec.record_raw('/speed', t0 + k * 10**7, f64(0.5 * k))
        assert rec.record('/current_gear', t0 + k * 10**7, k % 4)
    assert rec.latest_float('/speed') == 99.5
    assert rec.dropped_before_clock == 1
    line = rec.close()
    assert line.startswith(f'{path}: 400 messages on 2 topics, log time 1765000000.000..')
    assert check_bag(path, max_span_s=2.0, max_gap_s=0.01 + 1e-9) == {
        '/speed': 200, '/current_gear': 200, '/test/metadata': 1}
    data = bags.read_bag(path)
    assert data['/test/metadata'].times_ns.tolist() == [t0]
    assert data['/speed'].values.tolist() == [0.5 * k for k in range(200)]
    assert data['/current_gear'].values.tolist() == [k % 4 for k in range(200)]


def test_clock_stamper_orders_by_publication_and_maps_to_sim_time():
    st = ClockStamper()
    st.push(5, 'early')                      # before any clock sample
    assert st.ready() == []
    assert st.on_clock(10, 1000)
    st.push(25, 'b')                         # after clock sample 2 (published at 20)
    st.push(12, 'a')
    assert st.ready() == [] and st.unstamped == 1
    assert st.on_clock(20, 2000)
    got = st.ready()
    assert got == [(1000, 'a')] and st.unstamped == 1           # 'early' had no sim time
    assert not st.on_clock(15, 1500)                            # out of order: ignored
    assert st.on_clock(30, 3000)
    assert st.ready() == [(2000, 'b')]
    st.push(31, 'c')
    assert st.ready() == [] and st.ready(everything=True) == [(3000, 'c')]


def test_clock_stamper_at_the_end_never_doubles_a_stamp():
    """An interrupt while the newest /clock sample is still queued: speed of tick 3 has
    arrived (published at 301, after /clock of tick 3 at 300), that /clock has not. Stamped
    with tick 2's time it would be a second sample at 20 (the grid broken); its sim time is
    unknown, so it is counted and not recorded. Tick 2's own speed is kept."""
    st = ClockStamper()
    assert st.on_clock(100, 10) and st.on_clock(200, 20)   # /clock of tick k at 100 k
    st.push(101, ('speed', 1), stream='speed')
    st.push(201, ('speed', 2), stream='speed')
    st.push(301, ('speed', 3), stream='speed')
    st.push(202, ('gear', 2), stream='gear')
    assert st.ready() == [(10, ('speed', 1))]
    assert st.ready(everything=True) == [(20, ('speed', 2)), (20, ('gear', 2))]
    assert st.unknown_at_end == 1 and st.unstamped == 0


def test_clock_stamper_at_the_end_keeps_a_stream_faster_than_the_clock():
    """A stream that had several messages on one clock sample (a /clock slower than the
    topic) keeps all of them at the end, at the newest sample's time, as before."""
    st = ClockStamper()
    assert st.on_clock(100, 10)
    for source in (101, 102, 103):
        st.push(source, ('speed', source), stream='speed')
    assert st.on_clock(200, 20)
    assert [stamp for stamp, _ in st.ready()] == [10, 10, 10]
    st.push(201, ('speed', 201), stream='speed')
    st.push(202, ('speed', 202), stream='speed')
    assert st.ready(everything=True) == [(20, ('speed', 201)), (20, ('speed', 202))]
    assert st.unknown_at_end == 0


def test_clock_stamper_keeps_publication_order_across_streams_that_arrive_late():
    """A subscriber behind its publisher takes one topic's backlog before another's: speed of
    ticks 2 and 3 arrives before wheel_speed of tick 2. Nothing is released ahead of a stream
    still delivering, so the written order is the publication order."""
    st = ClockStamper(stale_ns=1000)
    assert st.on_clock(100, 10)                       # /clock of tick k published at 100 k
    st.push(101, ('speed', 1), stream='speed')
    st.push(102, ('wheel_speed', 1), stream='wheel_speed')
    assert st.on_clock(200, 20) and st.on_clock(300, 30)
    assert st.ready() == [(10, ('speed', 1))]          # wheel_speed 1 waits for speed 2
    st.push(201, ('speed', 2), stream='speed')
    st.push(301, ('speed', 3), stream='speed')
    assert st.ready() == [(10, ('wheel_speed', 1))]    # speed 2 waits: wheel_speed 2 not in
    st.push(202, ('wheel_speed', 2), stream='wheel_speed')
    assert st.ready() == [(20, ('speed', 2)), (20, ('wheel_speed', 2))]
    st.push(302, ('wheel_speed', 3), stream='wheel_speed')
    assert st.on_clock(400, 40)
    assert st.ready() == [(30, ('speed', 3))]         # wheel_speed 3 waits for speed 4
    st.push(401, ('speed', 4), stream='speed')
    assert st.ready() == [(30, ('wheel_speed', 3))]
    # streams that stopped (nothing within stale_ns of the newest clock) hold nothing back
    assert st.on_clock(2000, 200)
    assert st.ready() == [(40, ('speed', 4))]


def test_clock_stamper_waits_for_a_topic_stalled_by_a_reliable_repair():
    """The soak's trial 38 (2026-12-17): under load, speed stalled 2.3 s of wall time (a
    reliable reader waiting for a lost sample sent again) while current_gear and /clock went
    on. With a stale_ns longer than the stall nothing of current_gear is written ahead of
    speed: every message comes out in publication order (with the default 0.5 s, speed is
    taken for stopped and its backlog comes out after the others)."""
    st = ClockStamper(stale_ns=5_000_000_000, hold_streams=('speed', 'current_gear'))
    tick = 10_000_000                                  # the sim's ticks, 10 ms of wall apart
    stall = 230                                        # speed's backlog: 2.3 s of ticks
    out = []
    for k in range(1, stall + 1):
        assert st.on_clock(k * tick, 20 * k)           # sim time 20 per tick (RTF 2)
        st.push(k * tick + 1, ('current_gear', k), stream='current_gear')
        if k == 1:
            st.push(k * tick + 2, ('speed', k), stream='speed')
        out += st.ready()
    for k in range(2, stall + 1):                      # the repair: speed's backlog arrives
        st.push(k * tick + 2, ('speed', k), stream='speed')
        out += st.ready()
    assert st.on_clock((stall + 1) * tick, 20 * (stall + 1))
    out += st.ready()
    stamps = [stamp for stamp, _ in out]
    assert stamps == sorted(stamps)
    # all of them: current_gear is an every-tick stream (its next message follows the clock
    # sample after its newest), so speed of the last tick does not wait for it
    assert len(out) == 2 * stall
    assert out[:3] == [(20, ('current_gear', 1)), (20, ('speed', 1)), (40, ('current_gear', 2))]


def test_clock_stamper_keeps_the_clock_samples_of_held_messages():
    """A stream that stops holds the others back for stale_ns; at a fast clock that is more
    samples than the history keeps. The samples of held messages stay, so every message gets
    its own tick's sim time (with the history trimmed to the newest 100, 400 of the 500 were
    dropped as unstamped)."""
    st = ClockStamper(history=100, stale_ns=5_000_000_000)
    tick = 1_000_000                                   # 1 kHz of /clock: 500 ms = 500 samples
    assert st.on_clock(tick // 2, 0)
    st.push(tick // 2 + 1, ('cmd', 0), stream='cmd')   # then stops
    for k in range(1, 501):
        assert st.on_clock(k * tick, 10 * k)
        st.push(k * tick + 1, ('speed', k), stream='speed')
    assert st.ready() == [(0, ('cmd', 0))]             # speed waits for the stale 'cmd'
    assert st.on_clock(6000 * tick, 60000)             # 'cmd' stale: the held ones go
    got = st.ready()
    assert st.unstamped == 0
    assert got == [(10 * k, ('speed', k)) for k in range(1, 501)]


def test_clock_stamper_keeps_the_clock_samples_of_a_stalled_topic():
    """A topic that stalls for longer than stale_ns is taken for stopped, and its backlog
    arrives later than the history's length: each late message still gets its own tick's
    sim time (with the history trimmed to the newest 100, 800 of them were unstamped)."""
    st = ClockStamper(history=100)                     # stale_ns 0.5 s
    tick = 1_000_000                                   # 1 kHz of /clock
    out = []
    for k in range(1, 1001):
        assert st.on_clock(k * tick, 10 * k)
        if k <= 100:
            st.push(k * tick + 1, ('speed', k), stream='speed')
        out += st.ready()
    for k in range(101, 1001):                         # the backlog, 0.9 s late
        st.push(k * tick + 1, ('speed', k), stream='speed')
        out += st.ready()
    out += st.ready(everything=True)
    assert st.unstamped == 0
    assert out == [(10 * k, ('speed', k)) for k in range(1, 1001)]


# ---------------------------------------------------------------- every-tick streams (issue 14)
# The soak's sim (test/coastdown_signals.py): rate_hz 50 at real_time_factor 8, so a tick every
# 2.5 ms of wall time and 20 ms of sim time; /clock first, then the tick's four outputs, and
# the coast-down node's four commands at 20 Hz of sim time (one every 2.5 ticks).
SIM_TOPICS = ('speed', 'wheel_speed', 'tractive_force', 'current_gear')
COMMANDS = ('throttle', 'brake', 'gear', 'road_grade')
WALL_TICK = 2_500_000
SIM_TICK = 20_000_000
T0 = 1_765_000_000 * 10**9


def soak_tick(k):
    """Tick k's publications [(publication time, stream)] after its /clock sample, in order."""
    source = T0 + k * WALL_TICK
    out = [(source + 1 + i, name) for i, name in enumerate(SIM_TOPICS)]
    if (2 * k) // 5 != (2 * k - 2) // 5:              # 20 Hz of the 50 Hz ticks
        out += [(source + 100 + i, name) for i, name in enumerate(COMMANDS)]
    return source, out


def held_for(got_at, published):
    """The longest a message waited: its release's newest clock sample minus its publication."""
    return max(got_at[key] - source for key, source in published.items() if key in got_at)


def test_a_stall_of_three_every_tick_topics_leaves_the_chunks_in_time_order(tmp_path):
    """The soak's trial 38 (2026-12-17): speed, wheel_speed and tractive_force reached the node
    2.3 s of wall time behind current_gear and /clock (a reliable reader waiting for a repair).
    They have been arriving once per clock sample, so they hold the others back (up to the
    cap) and every message is written in publication order at its own tick's sim time: the
    bag's chunks stay in time order. With the default stale_ns taken for stopped after 0.5 s,
    the others were written ahead of them: "chunks out of time order" (4835 chunks)."""
    st = ClockStamper(hold_streams=SIM_TOPICS)
    path = str(tmp_path / 'stall')
    rec = TopicRecorder(bags.BagWriter(path).open(),
                        {f'/car1/{n}': INT8 if n in ('current_gear', 'gear') else FLOAT64
                         for n in SIM_TOPICS + COMMANDS}, earliest_ns=0)
    stalled = SIM_TOPICS[:3]
    stall = range(801, 801 + 920)                      # 2.3 s of wall time from 2 s on
    backlog, out = [], []

    def deliver(source, name, k):
        st.push(source, (name, k), stream=name)
        out.extend(st.ready())

    for k in range(1, 801 + 920 + 400):
        source, pubs = soak_tick(k)
        assert st.on_clock(source, k * SIM_TICK)
        out.extend(st.ready())
        if k == stall.stop:                            # the repair: each topic's queue in turn
            for pub, name, j in sorted(backlog, key=lambda b: stalled.index(b[1])):
                deliver(pub, name, j)
        for pub, name in pubs:
            if k in stall and name in stalled:
                backlog.append((pub, name, k))
            else:
                deliver(pub, name, k)
    out.extend(st.ready(everything=True))
    for stamp, (name, k) in out:
        assert stamp == k * SIM_TICK, (name, k, stamp)
        rec.record(f'/car1/{name}', stamp, k % 3 if name in ('current_gear', 'gear') else 0.5 * k)
    rec.close()
    assert st.unstamped == 0 and len(out) == sum(len(soak_tick(k)[1]) for k in range(1, 2121))
    counts = check_bag(path, max_gap_s=SIM_TICK / 1e9)     # chunks in time order
    assert counts['/car1/speed'] == 2120


def test_a_topic_published_once_holds_nothing_beyond_stale_ns():
    """A quiet topic (``ros2 topic pub --once /road_grade``, or a topic published a few times
    at the clock's rate) is not an every-tick stream: it holds the sim's topics back at most
    stale_ns (0.5 s) past its last message, not the every-tick cap (the 5 s of a301037 held
    every message 5 s: 40 s of sim time at RTF 8 not yet in the bag)."""
    st = ClockStamper(hold_streams=SIM_TOPICS)
    got_at, published = {}, {}
    for k in range(1, 2001):                           # 5 s of wall time
        source, pubs = soak_tick(k)
        assert st.on_clock(source, k * SIM_TICK)
        pubs = [p for p in pubs if p[1] in SIM_TOPICS]
        if k == 400:
            pubs.append((source + 50, 'road_grade'))   # published once
        if 1000 <= k < 1020:
            pubs.append((source + 60, 'brake'))        # 20 messages at the clock's rate
        for pub, name in pubs:
            published[(name, k)] = pub
            st.push(pub, (name, k), stream=name)
            for _, key in st.ready():
                got_at[key] = source
    assert held_for(got_at, published) <= 500_000_000 + WALL_TICK
    assert len(got_at) == len(published) - 4           # only the last tick's outputs wait


@pytest.mark.parametrize('declared', [None, SIM_TOPICS], ids=['default', 'sim declared'])
def test_an_undeclared_topic_at_the_clocks_rate_that_stops_holds_nothing_beyond_stale_ns(
        declared):
    """Another node's topic at the clock's rate (``ros2 topic pub -r 50 road_grade`` at a 50 Hz
    clock, or ``cruise`` with control_rate_hz = the sim's rate_hz) for 60 ticks, then stopped:
    it is not one of the declared streams (the sim's outputs), so it keeps stale_ns. Before,
    any stream observed every-tick for 32 messages held the sim's topics the 5 s cap (40 s of
    sim time at RTF 8 not in the bag, against the documented 0.5 s)."""
    st = ClockStamper() if declared is None else ClockStamper(hold_streams=declared)
    got_at, published = {}, {}
    for k in range(1, 2001):                           # 5 s of wall time
        source, pubs = soak_tick(k)
        assert st.on_clock(source, k * SIM_TICK)
        pubs = [p for p in pubs if p[1] in SIM_TOPICS]
        if 400 <= k < 460:
            pubs.append((source + 50, 'road_grade'))   # at the clock's rate, then stopped
        for pub, name in pubs:
            published[(name, k)] = pub
            st.push(pub, (name, k), stream=name)
            for stamp, key in st.ready():
                assert stamp == key[1] * SIM_TICK
                got_at[key] = source
    assert held_for(got_at, published) <= 500_000_000 + WALL_TICK
    assert len(got_at) == len(published) - 4           # only the last tick's outputs wait


def test_an_every_tick_topic_that_stops_holds_the_others_at_most_the_cap():
    """The sim stops publishing speed (unpublished, or its writer gone) while /clock and its
    other outputs go on: speed has been arriving once per clock sample, so the others wait
    for it past stale_ns (a stall that long happens under load), but at most
    EVERY_TICK_HOLD_NS; then they are written, each at its own tick's time."""
    st = ClockStamper(hold_streams=SIM_TOPICS)
    got_at, published = {}, {}
    ticks = EVERY_TICK_HOLD_NS // WALL_TICK + 400      # the cap and 1 s more
    for k in range(1, 200 + ticks):
        source, pubs = soak_tick(k)
        assert st.on_clock(source, k * SIM_TICK)
        for stamp, key in st.ready():
            assert stamp == key[1] * SIM_TICK
            got_at[key] = source
        for pub, name in pubs[:4]:                     # the sim's outputs
            if name == 'speed' and k > 200:
                continue                               # stopped after tick 200
            published[(name, k)] = pub
            st.push(pub, (name, k), stream=name)
            for stamp, key in st.ready():
                assert stamp == key[1] * SIM_TICK
                got_at[key] = source
        if k == 200 + 2 * 500_000_000 // WALL_TICK:     # 1 s after it stopped: all still held
            assert not any(j > 200 for _, j in got_at), 'released after stale_ns'
    longest = held_for(got_at, published)
    assert EVERY_TICK_HOLD_NS - WALL_TICK <= longest <= EVERY_TICK_HOLD_NS + WALL_TICK
    assert len(got_at) == len(published) - 3           # all but the newest tick's


def test_an_every_tick_topic_holds_nothing_when_the_clock_stops_too():
    """The sim dies between its /clock of tick 301 and that tick's outputs: the every-tick
    topics stop with /clock. A message of tick 300 published after speed's is not held for
    speed (its next message could only follow a clock sample that never comes): everything
    published before the newest clock sample is written (before, tick 300's wheel_speed,
    tractive_force and current_gear waited for speed until the node ended)."""
    st = ClockStamper(hold_streams=SIM_TOPICS)
    out = []
    for k in range(1, 301):
        source, pubs = soak_tick(k)
        assert st.on_clock(source, k * SIM_TICK)
        out += st.ready()
        for pub, name in pubs:
            st.push(pub, (name, k), stream=name)
            out += st.ready()
    assert st.on_clock(T0 + 301 * WALL_TICK, 301 * SIM_TICK)      # then it dies
    out += st.ready()
    held = {(name, k) for k in range(1, 301) for _, name in soak_tick(k)[1]}
    held -= {key for _, key in out}
    # the sim's outputs are all written; of the node's commands (quiet streams, stale_ns),
    # those published after tick 300's throttle wait for it within stale_ns of the clock
    assert held == {('brake', 300), ('gear', 300), ('road_grade', 300)}


def count_opcodes(call):
    """Python opcodes executed by ``call()`` (a deterministic measure of work, not time)."""
    count = 0

    def tracer(frame, event, arg):
        nonlocal count
        frame.f_trace_opcodes = True
        if event == 'opcode':
            count += 1
        return tracer
    before = sys.gettrace()
    sys.settrace(tracer)
    try:
        call()
    finally:
        sys.settrace(before)
    return count


class CountedNs(int):
    """A publication time whose comparisons are counted in :data:`TOUCHED`: what a scan of
    the held messages inside a builtin (``sorted``, ``min``, ``list.sort``) touches, which no
    opcode count sees."""

    def __lt__(self, other):
        TOUCHED[0] += 1
        return int.__lt__(self, other)

    def __le__(self, other):
        TOUCHED[0] += 1
        return int.__le__(self, other)

    def __gt__(self, other):
        TOUCHED[0] += 1
        return int.__gt__(self, other)

    def __ge__(self, other):
        TOUCHED[0] += 1
        return int.__ge__(self, other)

    def __eq__(self, other):
        TOUCHED[0] += 1
        return int.__eq__(self, other)

    __hash__ = int.__hash__


TOUCHED = [0]


def count_touches(call):
    """Comparisons of the pushed publication times during ``call()``."""
    before = TOUCHED[0]
    call()
    return TOUCHED[0] - before


def test_a_release_costs_what_it_releases_while_an_every_tick_topic_holds_the_rest():
    """A fast sim (800 Hz of /clock, four every-tick topics) whose speed stops: the others are
    held up to the cap (5 s: 4,000 ticks), 11,700 messages at its end. A callback's work does
    not grow with the messages held (a scan of every held message per callback cost 14 s of
    CPU per 10 s; the heap 0.20 s): the opcodes of a second of callbacks late in the hold, and
    the comparisons of held messages' publication times (what a scan inside a builtin such as
    ``sorted(self._pending)`` touches: a sort of the held list per callback passes the opcode
    count, not this one), are those of one early in it."""
    st = ClockStamper(hold_streams=SIM_TOPICS)
    tick = 1_250_000                                   # 800 Hz of wall time

    def second(start):
        for k in range(start, start + 800):
            source = T0 + k * tick
            st.on_clock(source, k * 10**6)
            st.ready()
            for i, name in enumerate(SIM_TOPICS):
                if name != 'speed' or k <= 100:
                    st.push(CountedNs(source + 1 + i), (name, k), stream=name)
                    st.ready()

    second(1)                                          # speed every tick, stops after 100
    early = count_opcodes(lambda: second(801))         # 2,100 .. 4,500 held
    early_touched = count_touches(lambda: second(1601))
    late_touched = count_touches(lambda: second(2401))
    late = count_opcodes(lambda: second(3201))         # 9,300 .. 11,700 held
    assert len(st._pending) > 11_000
    assert late < 1.2 * early, (early, late)
    # each push compares its time with the held ones' (so the count sees the held messages)
    assert early_touched >= 2400, early_touched
    assert late_touched < 1.2 * early_touched, (early_touched, late_touched)
