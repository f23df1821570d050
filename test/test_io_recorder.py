"""The reusable recorder (io/recorder.py): one log clock, crash-safe bag, sim-time stamping."""

from __future__ import annotations

import struct

from bag_checks import check_bag
from vehicle_longdyn.interfaces import FLOAT64, INT8
from vehicle_longdyn.io import bags
from vehicle_longdyn.io.recorder import ClockStamper, TopicRecorder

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
    st = ClockStamper(stale_ns=5_000_000_000)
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
    assert len(out) == 2 * stall - 1                   # only current_gear of the last tick waits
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
