"""A reusable recorder: messages of named topics into a crash-safe bag, on one log clock.

The ROS side (a subscription, its callback, the node clock) stays in the node; what a recorder
does with a message is here, the same for every recorder of the package (the demo's, the
coast-down node's):

* :class:`TopicRecorder` - registers the topics with their types and QoS, writes each message
  (raw CDR or a value) at its log time into a :class:`~vehicle_longdyn.io.bags.BagWriter`
  (chunks of at most :data:`~vehicle_longdyn.io.bags.CHUNK_SPAN_S` of log time, synced: a
  SIGKILL or power cut loses less than that), drops messages before the clock has a time
  (log time 0 would put a wall-clock bag in 1970; ``earliest_ns=0`` for a recorder whose
  stamps are sim times, where 0 is the first tick), keeps counts and the newest message per
  topic, and stamps the bag's metadata at the first recorded time.
* :class:`ClockStamper` - for a recorder on sim time: gives each message the sim time that was
  current when it was published (``/clock`` samples against publication times), in
  publication order, whatever order the executor delivers the subscriptions in.
* :class:`StampGrid` - counts the gaps and doubled stamps of one topic's log times (a
  recorder that fell behind a too-fast sim).
"""

from __future__ import annotations

import bisect
import collections
import heapq
import struct
from typing import (Any, Deque, Dict, Hashable, Iterable, List, Mapping, Optional, Set,
                    Tuple)

from vehicle_longdyn.interfaces import NS_PER_S, QosSpec, RECORD_QOS
from vehicle_longdyn.io.bags import BagWriter

__all__ = ['TopicRecorder', 'ClockStamper', 'StampGrid']

_F64 = struct.Struct('<d')
_I8 = struct.Struct('<b')


class TopicRecorder:
    """Write the messages of ``topics`` (``{absolute topic: msgtype}``) into ``bag``.

    ``bag`` is an open :class:`BagWriter`; the recorder registers the topics at once (so a
    bag with no message yet still lists them) and closes the bag in :meth:`close`. A message
    stamped before ``earliest_ns`` is not written (counted in ``dropped_before_clock``): the
    default 1 ns drops log time 0, "the clock has no time yet".
    """

    def __init__(self, bag: BagWriter, topics: Mapping[str, str],
                 qos: Optional[QosSpec] = RECORD_QOS, *, earliest_ns: int = 1):
        self.bag = bag
        self.earliest_ns = int(earliest_ns)
        self.last: Dict[str, bytes] = {}
        self.counts: Dict[str, int] = {}
        self.dropped_before_clock = 0
        for topic, msgtype in topics.items():
            bag.add_topic(topic, msgtype, qos)
            self.counts[topic] = 0

    @property
    def first_ns(self) -> Optional[int]:
        return self.bag.first_ns

    @property
    def last_ns(self) -> Optional[int]:
        return self.bag.last_ns

    def record_raw(self, topic: str, time_ns: int, data: bytes) -> bool:
        """Write one CDR message at log time ``time_ns``; False (not written) before the clock
        has a time (``time_ns < earliest_ns``)."""
        if time_ns < self.earliest_ns:
            self.dropped_before_clock += 1
            return False
        self.bag.write_raw(topic, int(time_ns), data)
        self.last[topic] = data
        self.counts[topic] = self.counts.get(topic, 0) + 1
        return True

    def record(self, topic: str, time_ns: int, value: Any) -> bool:
        """Write one value (float, int, str or a message) at ``time_ns`` (see record_raw)."""
        if time_ns < self.earliest_ns:
            self.dropped_before_clock += 1
            return False
        self.bag.write(topic, int(time_ns), value)
        self.counts[topic] = self.counts.get(topic, 0) + 1
        return True

    def latest_float(self, topic: str) -> Optional[float]:
        """The newest recorded Float64 on ``topic`` (raw path), or None."""
        data = self.last.get(topic)
        return _F64.unpack_from(data, 4)[0] if data else None

    def latest_int8(self, topic: str) -> Optional[int]:
        data = self.last.get(topic)
        return _I8.unpack_from(data, 4)[0] if data else None

    def write_metadata(self, metadata: Mapping[str, Any], topic: str) -> None:
        """The bag's metadata, stamped at the newest recorded time (the first recorded time
        while nothing was recorded yet), so every log time is on one clock."""
        self.bag.write_metadata(metadata, topic, self.bag.last_ns)

    def close(self) -> str:
        """Close the bag (summary, metadata.yaml); one line saying what was recorded."""
        self.bag.close()
        total = sum(self.counts.values())
        span = ''
        if self.first_ns is not None and self.last_ns is not None:
            span = (f', log time {self.first_ns / NS_PER_S:.3f}..'
                    f'{self.last_ns / NS_PER_S:.3f} s')
        return f'{self.bag.path}: {total} messages on {len(self.counts)} topics{span}'


EVERY_TICK_HOLD_NS = 5_000_000_000
"""How long past its newest message an every-tick stream (:data:`EVERY_TICK_WINDOW`) may hold
the other streams back while ``/clock`` goes on without it: longer than a reliable DDS reader
stalls one topic while it waits for a lost sample sent again (Fast DDS's writers repeat their
heartbeat every 3 s; under load three sim topics fell 2.3 s behind, ``make soak``), and the
most a SIGKILL can then lose of the held messages (at real_time_factor 8, 40 s of sim time)."""

EVERY_TICK_WINDOW = 32
"""A stream declared in ``ClockStamper(hold_streams=...)`` (the sim's outputs: one message
after each ``/clock`` sample) is an every-tick stream, which may hold the others back up to
:data:`EVERY_TICK_HOLD_NS`, while its last this many stamped messages fell on
:data:`EVERY_TICK_SPAN` clock samples: one message per sample within about 10 %, so a lost
``/clock`` sample (two messages on one) or a skipped tick is allowed, and a declared topic
published once, a few times, or at a rate unrelated to the clock's is not (the coast-down's
20 Hz commands on a 50 Hz clock span 80; they are not declared either)."""

EVERY_TICK_SPAN = (30, 35)
"""The clock samples, first to last, that :data:`EVERY_TICK_WINDOW` messages of an every-tick
stream span (32 / 1.1 and 32 / 0.9)."""

HISTORY_PIN_NS = 10_000_000_000
"""ClockStamper keeps the clock samples back to the newest message of every stream that
delivered within this long (longer than :data:`EVERY_TICK_HOLD_NS`), so a topic that stalls
(and is then taken for stopped) still gets each late message's own sim time."""


class ClockStamper:
    """Sim time for messages stamped with their publication (wall) time.

    Feed every ``/clock`` sample with :meth:`on_clock` (its publication time and its sim time)
    and every message with :meth:`push` (its publication time and anything); :meth:`ready`
    returns ``[(sim time, item)]`` in publication order for the messages published before the
    newest clock sample - a message published after clock sample k and before k + 1 belongs
    to sim time k (the sim publishes ``/clock``, then that tick's outputs).  A message
    published before the first clock sample has no known sim time: it is counted in
    :attr:`unstamped` and dropped.

    Messages given a ``stream`` (their topic) come out in publication order across streams:
    a subscriber that falls behind takes each topic's queue in its own order, so a message of
    one topic may arrive after a later one of another. A message is released only once no
    stream still delivering can deliver one published before it:

    * a stream named in ``hold_streams`` (the node declares the sim's output topics,
      :data:`~vehicle_longdyn.interfaces.OUTPUT_TOPICS`) that is also observed *every-tick*
      (its last :data:`EVERY_TICK_WINDOW` stamped messages one per clock sample,
      :data:`EVERY_TICK_SPAN`) publishes its next message after the clock sample that follows
      its newest one, so it holds back what was published from that sample on. It counts as
      delivering while its newest message is within :data:`EVERY_TICK_HOLD_NS` (5 s, at least
      ``stale_ns``) of the newest clock sample: a sim topic stalled behind the others (under
      load three fell 2.3 s behind ``/clock``, ``make soak``) has the others wait for it and
      every message is written in publication order. If it really stops while ``/clock`` goes
      on (the topic unpublished, its writer gone) the others wait the cap and are then
      written, each at its own sim time. If ``/clock`` stops too (the sim died) it holds
      nothing: its next message could only follow a clock sample that has not come, and
      everything published before the newest sample is released. Until it has
      :data:`EVERY_TICK_WINDOW` stamped messages it is not every-tick.
    * any other stream (a topic published once, e.g. ``ros2 topic pub --once``, a few times,
      at its own rate, or at the clock's rate but not declared: ``ros2 topic pub -r 50`` at a
      50 Hz clock, a ``cruise`` node whose ``control_rate_hz`` is the sim's ``rate_hz``) holds
      back what was published after its newest message while that is within ``stale_ns``
      (0.5 s) of the newest clock sample.

    Messages pushed without a stream hold nothing back and are released as soon as a later
    clock sample is known (one tick): the coast-down node feeds its procedure's inputs through
    a second stamper that way, so its decisions never wait for the hold.

    What a SIGKILL can lose of the held messages, on top of the bag's open chunk: normally
    what was published after the newest message of the slowest stream that is still
    delivering, until its next message: the coast-down node's own commands (``control_rate_hz``,
    20 Hz of node-clock time by default) hold back up to one control period (at most
    ``stale_ns`` of wall time), the sim's outputs one tick (until the next clock sample);
    while another stream is quiet, at most ``stale_ns`` of publication (wall) time; while a
    declared every-tick stream is silent and ``/clock`` goes on, at most
    :data:`EVERY_TICK_HOLD_NS`. All of these are measured from the newest clock sample
    received: a ``/clock`` reader that stalls (the node behind on ``/clock`` alone) holds
    everything published after that sample until the next one arrives, however long. A
    stream silent for longer than its cap is written after the others (each message at its
    own sim time; the bag's chunks then out of time order, valid MCAP that readers merge by
    log time). The held messages are a heap by publication time, so a release costs what it
    releases (10 s of a fast sim, /clock and 5 topics at 800 Hz, one every-tick topic
    stopped, 16,000 messages held: 0.20 s of CPU; 0.14 s with 0.5 s for every stream; the
    scan of every held message per callback the heap replaced, 9.7 s), a callback's other
    work is per stream, and the clock history is trimmed only below the oldest held message
    and the newest message of each stream that delivered within :data:`HISTORY_PIN_NS`, so a
    held or late message keeps its sample at any clock rate.

    At the end (:meth:`ready` with ``everything``, an interrupt) the newest clock samples may
    still be queued while messages of their ticks have arrived. A stream that has never had
    two messages on one clock sample (the sim's: one per tick) and already has one after the
    newest clock sample cannot place a further one: its clock sample is one not received, so
    its sim time is unknown. Such a message is counted in :attr:`unknown_at_end` and dropped
    rather than stamped with the time of the message before it (a doubled stamp).
    """

    def __init__(self, history: int = 20000, stale_ns: int = 500_000_000, *,
                 hold_streams: Iterable[Hashable] = ()):
        self._may_hold = frozenset(hold_streams)    # may be every-tick (the sim's outputs)
        self._sources: List[int] = []
        self._values: List[int] = []
        # a heap by (publication time, arrival order)
        self._pending: List[Tuple[int, int, Any, Optional[Hashable]]] = []
        self._latest: Dict[Hashable, int] = {}
        self._history = history
        self._stale_ns = stale_ns
        self._order = 0
        self.unstamped = 0
        self.unknown_at_end = 0
        # per stream: the clock sample (its publication time) its last stamped message got,
        # and whether two of its messages ever got the same one
        self._last_sample: Dict[Hashable, int] = {}
        self._several: Dict[Hashable, bool] = {}
        # per stream: the serial numbers of the clock samples its last stamped messages got
        # (self._first_serial is the serial of self._sources[0]), and the every-tick ones
        self._first_serial = 0
        self._ticks: Dict[Hashable, Deque[int]] = {}
        self._every_tick: Set[Hashable] = set()

    def on_clock(self, source_ns: int, sim_ns: int) -> bool:
        """Add a clock sample; False if it is out of order (a second clock source: ignored)."""
        if source_ns <= 0 or (self._sources and source_ns < self._sources[-1]):
            return False
        self._sources.append(source_ns)
        self._values.append(sim_ns)
        if len(self._sources) > 2 * self._history:
            cut = len(self._sources) - self._history
            # keep the samples of the messages still held and of those a stream that
            # delivered within HISTORY_PIN_NS may yet deliver (after its newest: a stall)
            keep = [last for last in self._latest.values()
                    if source_ns - last <= HISTORY_PIN_NS]
            if self._pending:
                keep.append(self._pending[0][0])
            if keep:
                cut = min(cut, bisect.bisect_right(self._sources, min(keep)) - 1)
            if cut > 0:
                del self._sources[:cut]
                del self._values[:cut]
                self._first_serial += cut
        return True

    def push(self, source_ns: int, item: Any, stream: Optional[Hashable] = None) -> None:
        self._order += 1
        # the key as given (an int; a test counts what its comparisons touch)
        heapq.heappush(self._pending, (source_ns, self._order, item, stream))
        if stream is not None:
            self._latest[stream] = max(self._latest.get(stream, 0), int(source_ns))

    def ready(self, everything: bool = False) -> List[Tuple[int, Any]]:
        """``[(sim_ns, item)]`` that can be stamped now (all of them with ``everything``)."""
        if not self._pending or (not self._sources and not everything):
            return []
        if everything:
            batch, self._pending = sorted(self._pending), []
        else:
            sources = self._sources
            newest = sources[-1]
            cutoff = newest
            hold = max(EVERY_TICK_HOLD_NS, self._stale_ns)
            for stream, last in self._latest.items():
                if stream in self._every_tick:
                    if newest - last <= hold:   # its next one follows the next clock sample
                        k = bisect.bisect_right(sources, last)
                        if k < len(sources):
                            cutoff = min(cutoff, sources[k])
                elif newest - last <= self._stale_ns:     # still delivering: wait for it
                    cutoff = min(cutoff, last + 1)
            pending, batch = self._pending, []
            while pending and pending[0][0] < cutoff:
                batch.append(heapq.heappop(pending))
        out = []
        for source_ns, _, item, stream in batch:
            if not self._sources or source_ns < self._sources[0]:
                self.unstamped += 1
                continue
            k = max(bisect.bisect_right(self._sources, source_ns) - 1, 0)
            sample = self._sources[k]
            if stream is not None:
                repeat = self._last_sample.get(stream) == sample
                if repeat and everything and k == len(self._sources) - 1 \
                        and not self._several.get(stream, False):
                    self.unknown_at_end += 1      # its clock sample was not received
                    continue
                self._several[stream] = self._several.get(stream, False) or repeat
                self._last_sample[stream] = sample
                if stream in self._may_hold:
                    self._classify(stream, self._first_serial + k)
            out.append((self._values[k], item))
        return out

    def _classify(self, stream: Hashable, serial: int) -> None:
        """Note that a message of ``stream`` got clock sample ``serial``; is it every-tick?"""
        ticks = self._ticks.get(stream)
        if ticks is None:
            ticks = self._ticks[stream] = collections.deque(maxlen=EVERY_TICK_WINDOW)
        ticks.append(serial)
        low, high = EVERY_TICK_SPAN
        if len(ticks) == EVERY_TICK_WINDOW and low <= ticks[-1] - ticks[0] + 1 <= high:
            self._every_tick.add(stream)
        else:
            self._every_tick.discard(stream)


class StampGrid:
    """Gaps and doubled stamps in one topic's log times, in :attr:`counts` (``{samples: n,
    'gaps': n, 'doubled_stamps': n}``, ``samples`` the name given): a step <= 0 is a doubled
    stamp, one longer than 1.5 times the shortest step seen a gap (a lost sample)."""

    def __init__(self, samples: str = 'samples'):
        self._samples = samples
        self.counts = {samples: 0, 'gaps': 0, 'doubled_stamps': 0}
        self.last_ns: Optional[int] = None          # the newest stamp added
        self._step_ns: Optional[int] = None

    def add(self, stamp_ns: int) -> bool:
        """Count one stamp; True when it is a gap or a doubled stamp."""
        counts = self.counts
        counts[self._samples] += 1
        last, self.last_ns = self.last_ns, stamp_ns
        if last is None:
            return False
        step = stamp_ns - last
        if step <= 0:
            counts['doubled_stamps'] += 1
        elif self._step_ns and step > 1.5 * self._step_ns:
            counts['gaps'] += 1
        else:
            self._step_ns = min(step, self._step_ns or step)
            return False
        return True
