"""The sim node's tick clock: which publish ticks are due, and at what time (pure Python).

Tick ``k`` advances the physics by ``physics_rate_hz / rate_hz`` steps and is published with
one stamp. :class:`TickClock` is the arithmetic behind that, with no ROS in it, so it is
tested on its own (``test/test_tick_clock.py``); the node only feeds it clock readings and
runs the ticks it says are due.

* **Follow the clock** (default, :meth:`TickClock.on_clock`): the first reading anchors the
  grid, tick ``k`` belongs to ``anchor_ns + (k - anchor_tick) * period``. A late reading
  makes the missing ticks due (every tick runs once, in order), at most
  :data:`MAX_CATCHUP_TICKS` per call; a backlog beyond :data:`MAX_BACKLOG_S` (or a clock
  that jumps back) re-anchors the grid.
* **Own time** (``publish_clock``, :meth:`TickClock.on_wall`): tick ``k`` is at exactly
  ``k * period`` of sim time; the wall clock paces it to ``real_time_factor`` (0 = as fast
  as possible), one tick per call so that replies to ``/clock`` land before the next tick.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

from vehicle_longdyn.interfaces import NS_PER_S

MAX_CATCHUP_TICKS = 50          # ticks run in one callback at most when the timer ran late
MAX_BACKLOG_S = 1.0             # a larger backlog (in clock time) re-anchors the tick grid
# real_time_factor 0: a callback runs ticks for FAST_BURST_S of wall time (at most
# FAST_TICKS_PER_CALLBACK), then the executor serves inputs, services and parameters (the
# inputs are taken at every tick anyway). A wake of the executor costs some 200-300 us of
# CPU, ~20 ticks of the compiled tick (nodes/compiled_tick.py, ~11 us at load 10): bursts of
# 100 ticks ran 13.0-14.3 us of CPU per tick, bursts of 1000 11.0-11.6 (in-process, A B A B).
# The old count of 100 was ~1 s of sim time and 10-25 ms of wall time per burst.
FAST_TICKS_PER_CALLBACK = 100_000
FAST_BURST_S = 0.005


@dataclass(frozen=True)
class Due:
    """What a clock reading asks for: run ``ticks`` ticks now (in order).

    ``warning`` is ``(key, text)`` for a throttled warning; ``initial`` asks for the initial
    state to be published (tick 0 on the first reading); ``jumped`` says the clock went back;
    ``behind`` is the number of ticks still due after these (caught up on the next calls);
    ``budget_s`` (> 0): stop after the tick that ends this much wall time after the first.
    """

    ticks: int = 0
    warning: Optional[Tuple[str, str]] = None
    initial: bool = False
    jumped: bool = False
    behind: int = 0
    budget_s: float = 0.0


class TickClock:
    """Tick bookkeeping of the sim node (see the module docstring).

    Parameters
    ----------
    rate_hz : publish ticks per second of clock time.
    own_time : True with ``publish_clock`` (sim time starts at 0 and is owned by the node).
    real_time_factor : pace of own time against the wall clock (0 = as fast as possible).
    """

    def __init__(self, rate_hz: float, own_time: bool, real_time_factor: float = 1.0):
        self.period_s = 1.0 / rate_hz
        self.own_time = own_time
        self.ticks = 0
        self.real_time_factor = real_time_factor
        self._anchor_ns: Optional[int] = 0 if own_time else None
        self._anchor_tick = 0
        self._last_clock_ns: Optional[int] = None
        self._wall_anchor_ns = 0
        self._wall_anchor_tick = 0

    # ------------------------------------------------------------------ times
    def time_of_tick_ns(self, tick: int) -> int:
        """The clock time of tick ``tick`` (ns); the stamp of its outputs."""
        if self.own_time:
            return int(round(tick * self.period_s * NS_PER_S))
        return self._anchor_ns + int(round((tick - self._anchor_tick)
                                           * self.period_s * NS_PER_S))

    def advance(self) -> int:
        """Count one tick as run; return its time (ns)."""
        self.ticks += 1
        return self.time_of_tick_ns(self.ticks)

    @property
    def anchored(self) -> bool:
        return self._anchor_ns is not None

    # ------------------------------------------------------------------ follow the clock
    def on_clock(self, now_ns: int) -> Due:
        """A reading of the node clock (follow mode): the ticks due now."""
        if self._anchor_ns is None or (self._last_clock_ns is not None
                                       and now_ns < self._last_clock_ns):
            jumped = self._anchor_ns is not None
            self._anchor_ns, self._anchor_tick = now_ns, self.ticks
            self._last_clock_ns = now_ns
            return Due(initial=self.ticks == 0, jumped=jumped)
        self._last_clock_ns = now_ns
        target = self._anchor_tick + int(round(
            (now_ns - self._anchor_ns) / NS_PER_S / self.period_s))
        due = target - self.ticks
        if due <= 0:
            return Due()
        backlog_s = due * self.period_s
        if backlog_s > MAX_BACKLOG_S:
            self._anchor_ns, self._anchor_tick = now_ns, self.ticks + 1
            return Due(1, ('backlog', f'the simulation is {backlog_s:.2f} s behind its clock: '
                           'dropping the backlog (the physics stays continuous, no step is '
                           'skipped)'))
        if due > MAX_CATCHUP_TICKS:
            return Due(MAX_CATCHUP_TICKS, (
                'catchup', f'{due} ticks due at once: running {MAX_CATCHUP_TICKS} now and '
                'catching up on the next callbacks (the machine is too slow for rate_hz)'),
                behind=due - MAX_CATCHUP_TICKS)
        return Due(due)

    # ------------------------------------------------------------------ own time
    def start_pacing(self, real_time_factor: float, wall_ns: int) -> float:
        """(Re)start wall pacing at ``real_time_factor``; return the pacing timer period (s).

        0 means "as fast as possible" (a zero-period timer); the node floors any other
        period at its own minimum (a late timer is caught up tick by tick).
        """
        self.real_time_factor = real_time_factor
        self._wall_anchor_ns = wall_ns
        self._wall_anchor_tick = self.ticks
        return 0.0 if real_time_factor == 0.0 else self.period_s / real_time_factor

    def on_wall(self, wall_ns: int) -> Due:
        """A pacing callback (own time): at most one tick, or a burst of :data:`FAST_BURST_S`
        of wall time when as fast as possible."""
        rtf = self.real_time_factor
        if rtf == 0.0:
            return Due(FAST_TICKS_PER_CALLBACK, budget_s=FAST_BURST_S)
        elapsed_s = (wall_ns - self._wall_anchor_ns) / NS_PER_S
        target = self._wall_anchor_tick + int(round(elapsed_s * rtf / self.period_s))
        if target <= self.ticks:
            return Due()
        behind_s = elapsed_s - (self.ticks - self._wall_anchor_tick) * self.period_s / rtf
        if behind_s > MAX_BACKLOG_S:
            achieved = (self.ticks - self._wall_anchor_tick) * self.period_s / max(elapsed_s,
                                                                                   1e-9)
            self._wall_anchor_ns, self._wall_anchor_tick = wall_ns, self.ticks + 1
            return Due(1, ('backlog', f'cannot keep real_time_factor {rtf:g} (achieved '
                           f'{achieved:.1f}): the sim runs slower, every step is still run'))
        return Due(1)


__all__ = ['TickClock', 'Due', 'MAX_CATCHUP_TICKS', 'MAX_BACKLOG_S', 'FAST_TICKS_PER_CALLBACK',
           'FAST_BURST_S']
