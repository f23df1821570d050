"""Stepping the kernel over an interval of held inputs while writing the output rows.

:func:`advance_recording` is what the compiled driver loop
(:mod:`~vehicle_longdyn.driver.compiled`) runs between two control instants. Time is counted
in fine steps of ``dt`` (``s[NSTEP]``, the reference rate), and an output row is written
whenever the count is a multiple of ``out_every``, exactly as
:func:`~vehicle_longdyn.physics.kernel.run` does.

* ``coarse <= 1``: fixed steps of ``dt`` (what the node and ``simulate`` compute).
* ``coarse > 1``: the error-controlled scheme of the offline tools. The interval is covered by
  macro steps of up to ``coarse`` fine steps (the kernel's linearly implicit step is stable
  at any length; the tyres' relaxation keeps its impulse over a long implicit step). A macro
  step is taken from a checkpoint and accepted only if nothing switched and the tyres stayed
  in their near-linear range over it (:func:`_smooth`): same gear, shift target, clutch and
  standstill state, no wheel locking or unlocking, no stop, the engine below its rev
  limiter, both tyres' slips below ``SLIP_SMOOTH`` and changed by at most ``SLIP_STEP``,
  nothing the gear logic would switch at the next step (:func:`_pending`: a gear threshold
  or the launch speed crossed), and the local error estimate of the speed (half the step
  times the change of the acceleration over it) at most ``SPEED_TOL_ACCEPT`` (the next step
  is sized for ``SPEED_TOL``). The estimate of a step from the start of the interval (the
  inputs have just changed) is not a ground for rejecting it: it compares the step's mean
  acceleration with the previous step's under the old inputs, so it counts the pedal
  change itself, a force step the tyres follow within their relaxation time and the long
  implicit step takes at its impulse (Fusion UDDS: the steps rejected so had an estimate of
  1.8e-2 m/s, median, against a true local error of 3.5e-5 m/s, the same interval in fine
  steps from the same checkpoint); it still sizes the next step, except in a quiet stretch:
  :data:`QUIET_S` after the last event (a switch or pending change a macro step was rejected
  for, a switch taken in a fine step, a shift in progress, the clutch open or slipping),
  where it does not shorten the next try (the pedal's own change is most of it there; Fusion
  UDDS 20,763 -> 19,656 kernel steps).
  Within :data:`QUIET_S` of an event it still does: the driveline's oscillation after a
  lock-up or a shift is what it measures there, and the driver's next decision (the upshift
  after a launch, 3 s later on the sedan) comes within that time (waived after 3 s, one more
  of the 32 mass-scaled vehicles of bench_speed_scheme moved a shift by a control period).
  Otherwise the state goes back to the checkpoint and the step is halved: an event is
  located by bisection down to one fine step (a step that switched something bounds the
  event under these inputs, and the steps after it halve what is left up to the bound; a
  gear threshold or the launch speed crossed is predicted instead: the steps go to just
  before where the driven wheels' speed, linear over the rejected step, crossed it
  (:func:`_crossing`), then through the few fine steps up to just after it), so
  launches, shifts, lock-up, stops and slip events happen at the fine step where the
  reference puts them (a shift's engagement, a
  timed event, is stepped to exactly). Where the state stays rough (a slip event) the fine
  steps go on, trying a macro step again after a doubling wait (``ctl``, kept across calls).
  The output grid is kept: a row whose instant falls inside an accepted macro step is the
  step's own dense output (:data:`HELD_CHANNELS`): the integrated channels (speeds, distance,
  fuel mass, state of charge) linear between its two ends, the forces and rates the implicit
  step applies over its whole length (tractive and tyre forces, slips, normal loads, the
  acceleration, which is the step's mean, the fuel rate, the battery power) held at their end
  values; a row at its end is the state itself. (Interpolating the forces linearly too put
  each pedal change's force step on a ramp over the macro step: +0.1 % positive tractive
  energy on UDDS at a 10 times looser error bound, 0.01 % with the held forces.)
  With actuator dynamics on (their dead time counts fine steps) the steps stay fixed.
"""

import math

import numpy as np

from vehicle_longdyn.physics import actuators as AC
from vehicle_longdyn.physics import gearbox as GB
from vehicle_longdyn.physics import kernel as K
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics.layout import jit, jit_inline
from vehicle_longdyn.physics.sources import common as SC

# the actuators' pedal history: two consecutive blocks of the state
_HISTORY_START = min(AC.THROTTLE_BUF, AC.BRAKE_BUF)
_HISTORY_END = max(AC.THROTTLE_BUF, AC.BRAKE_BUF) + AC.DELAY_CAPACITY
assert _HISTORY_END - _HISTORY_START == 2 * AC.DELAY_CAPACITY

#: largest |slip| a macro step may start or end with (the tyres' near-linear range)
SLIP_SMOOTH = 0.02
#: largest change of a slip over one macro step (a transient after a pedal change; 0.002
#: before: 4 % more kernel steps on the 8 pairs of test_speed_scheme, E+ within 0.011 % of the
#: fixed 1 kHz run then, within 0.025 % now)
SLIP_STEP = 0.004
#: speeds within this of zero (m/s for the body, rad/s for the wheel groups) count as zero in
#: the event test (:func:`_switched`): held at rest at the edge of the standstill hold, the
#: solver leaves the car and its wheels at 1e-31 m/s and up to 1e-4 rad/s and catches them,
#: and every such flicker was an event located by bisection (about 120 fine steps per launch
#: of FASTSim's Fusion on UDDS); a stop or lock-up from any real speed still is one
REST_BAND = 1e-3
#: fine steps either side of a predicted event (:func:`_crossing`) the steps towards it leave
EVENT_MARGIN = 1
#: the local error estimate of a macro step's speed the next step is sized for, m/s: half the
#: step times the change of the body's acceleration over it (the implicit Euler step against
#: the trapezoidal rule); it keeps the steps short while a pedal change's transient or the
#: driveline's oscillation after it lasts, long where the acceleration is steady
SPEED_TOL = 3e-4
#: the largest error estimate a macro step is accepted with, m/s (a step above
#: :data:`SPEED_TOL` but within this is kept and the next one shortened: a rejected step costs
#: a whole kernel step). 1 cm/s with the held forces inside a macro step
#: (:data:`HELD_CHANNELS`; :data:`SPEED_TOL` before them): on the 8 vehicle / cycle pairs of
#: test_speed_scheme E+ within 0.014 % of the fixed 1 kHz run
SPEED_TOL_ACCEPT = 1e-2
#: largest growth of the next macro step over an accepted one (its error estimate permitting)
MAX_GROWTH = 3.0
#: seconds after the last event (module doc) from which the error estimate of a step from a
#: control period's start no longer shortens the next try (it grows by :data:`MAX_GROWTH`)
QUIET_S = 5.0
#: the output channels (:func:`~vehicle_longdyn.physics.kernel.record`'s columns) a row inside
#: a macro step takes from the step's end rather than interpolating: tractive force, slip,
#: acceleration, fuel rate, battery power, front/rear slip, tyre force and normal load
#: (:func:`_rows_inside` takes each channel as :data:`ROW_INSIDE`, derived from these two
#: tuples, says; test_result_rows checks the rows against them)
HELD_CHANNELS = (3, 4, 8, 11, 13, 15, 16, 17, 18, 19, 20)
#: ... and the channels it interpolates linearly: speed, wheel speed, engine speed, distance,
#: front/rear wheel speed, fuel mass, state of charge (time is the row's own, the gear the
#: step's, equal at both ends of a smooth step)
LINEAR_CHANNELS = (1, 2, 5, 7, 9, 10, 12, 14)
assert sorted(HELD_CHANNELS + LINEAR_CHANNELS + (0, 6)) == list(range(K.N_OUT))
_HELD, _LINEAR, _START = range(3)
#: how a row inside a macro step takes each output channel, by index: from
#: :data:`HELD_CHANNELS` and :data:`LINEAR_CHANNELS` (the one place that says it), the rest
#: (the time, written by :func:`_rows_inside` itself, and the gear) the start's value;
#: a constant of the compiled code, so each channel's branch is resolved when it compiles
ROW_INSIDE = tuple(_HELD if ch in HELD_CHANNELS else _LINEAR if ch in LINEAR_CHANNELS
                   else _START for ch in range(K.N_OUT))
#: slots of the step control memory ``ctl`` (:func:`control_memory`): the next macro step
#: to try, the fine steps to wait before trying one, the wait after the next failed try;
#: then the counts of accepted macro steps, rejected macro steps and fine steps; the fine
#: step of the last event (:data:`QUIET_S`; a rejected macro step's end, or the fine step a
#: switch was taken in)
CTL_TRY, CTL_WAIT, CTL_BACKOFF, CTL_MACRO, CTL_REJECTED, CTL_FINE, CTL_EVENT, N_CTL = range(8)
#: longest wait, in fine steps, before a macro step is tried again in a rough stretch
MAX_BACKOFF = 64.0


def control_memory(coarse: int):
    """The step control memory at the start of a run (:data:`N_CTL` floats)."""
    ctl = np.zeros(N_CTL)
    ctl[CTL_TRY] = coarse
    ctl[CTL_BACKOFF] = 1.0
    return ctl


def step_counts(ctl) -> dict:
    """The kernel steps a run took: accepted and rejected macro steps, fine steps."""
    return {'macro': int(ctl[CTL_MACRO]), 'rejected': int(ctl[CTL_REJECTED]),
            'fine': int(ctl[CTL_FINE])}


@jit_inline
def _rough(p, s):
    """True if the state is outside the range a macro step may start from (module doc)."""
    return abs(s[ST.SLIPF]) > SLIP_SMOOTH or abs(s[ST.SLIPR]) > SLIP_SMOOTH \
        or s[ST.WE] >= SC.LIMITER_START * p[SC.MAX_SPEED] * 0.98


@jit_inline
def _pending(p, tab, s, gear_cmd):
    """True if the gear logic would switch something at the start of the next step: a gear
    command or threshold, or the launch speed crossed (a macro step ending so is located
    with fine steps; a macro step starting so begins with a fine step)."""
    if s[ST.TARGET] != ST.NO_TARGET:
        return False
    cur = int(s[ST.GEAR])
    if gear_cmd <= 0:
        if cur != 0:
            return True
    elif p[GB.AUTO] > 0.5:
        if GB.auto_gear(p, tab, s) != cur:
            return True
    elif min(int(gear_cmd), int(p[GB.N_GEARS])) != cur:
        return True
    if cur > 0:
        w = GB.gear_ratio(p, tab, cur) * GB.driven_speed(p, s)
        if s[ST.CLUTCH] == ST.CLUTCH_SLIP and w >= p[SC.LAUNCH]:
            return True
        if s[ST.CLUTCH] == ST.CLUTCH_LOCKED and w < p[SC.LAUNCH]:
            return True
    return False


@jit_inline
def _switched(c, s):
    """True if the macro step from checkpoint ``c`` to ``s`` switched something discrete: the
    gear, a shift target, the clutch, the standstill hold, a wheel locking or unlocking, a
    stop or a turn-round (an event: it happened at one point inside the step). A speed within
    :data:`REST_BAND` of zero counts as zero: leaving rest by 1e-31 m/s is no event, nor is
    the hold letting go or catching while the body stays within it."""
    if s[ST.GEAR] != c[ST.GEAR] or s[ST.TARGET] != c[ST.TARGET] \
            or s[ST.CLUTCH] != c[ST.CLUTCH]:
        return True
    if (abs(s[ST.WF]) <= REST_BAND) != (abs(c[ST.WF]) <= REST_BAND) \
            or (abs(s[ST.WR]) <= REST_BAND) != (abs(c[ST.WR]) <= REST_BAND):
        return True
    rest_c = abs(c[ST.V]) <= REST_BAND
    rest_s = abs(s[ST.V]) <= REST_BAND
    if rest_s != rest_c:
        return True
    if rest_s:
        # the hold let go and caught again, or not yet caught: no motion to locate
        return False
    return s[ST.STUCK] != c[ST.STUCK] or s[ST.V] * c[ST.V] < 0.0


@jit_inline
def _smooth(p, c, s):
    """True if the tyres stayed near-linear over the macro step from checkpoint ``c`` to
    ``s`` (module doc). The caller has found that the step switched nothing
    (:func:`_switched`) and starts a macro step only from a checkpoint that is not rough."""
    if abs(s[ST.SLIPF] - c[ST.SLIPF]) > SLIP_STEP \
            or abs(s[ST.SLIPR] - c[ST.SLIPR]) > SLIP_STEP:
        return False
    return not _rough(p, s)


@jit
def _crossing(p, tab, c, s):
    """The fraction of the macro step from checkpoint ``c`` to ``s`` at which the driven
    wheels' speed, linear over the step, crosses a threshold of the gear logic in the
    engaged gear (the launch speed; an automatic's upshift and downshift speeds); -1.0 if it
    crosses none (the event is of another kind: it is located by bisection)."""
    g = int(c[ST.GEAR])
    if g < 1 or s[ST.GEAR] != c[ST.GEAR]:
        return -1.0
    n = GB.gear_ratio(p, tab, g)
    w0 = n * GB.driven_speed(p, c)
    w1 = n * GB.driven_speed(p, s)
    if w0 == w1:
        return -1.0
    best = 2.0
    for k in range(3):
        if k == 0:
            limit = p[SC.LAUNCH]
        elif p[GB.AUTO] <= 0.5:
            break
        elif k == 1:
            limit = min(p[GB.UPSHIFT], SC.LIMITER_START * p[SC.MAX_SPEED])
        else:
            limit = p[GB.DOWNSHIFT]
        f = (limit - w0) / (w1 - w0)
        if 0.0 <= f < best:
            best = f
    return best if best <= 1.0 else -1.0


@jit_inline
def _factor(err, most):
    """The next macro step's length over this one's for its error estimate ``err``: the
    error grows about as the square of the step (0.9 for safety), at most ``most``."""
    if err <= 0.0:
        return most
    return max(min(0.9 * math.sqrt(SPEED_TOL / err), most), 0.2)


@jit_inline
def _steps_before_engaging(s, dt):
    """Fine steps a shift in progress may still be covered by before the step that engages
    (which is taken fine, as the reference takes it)."""
    return int(s[ST.SHIFT_LEFT] / dt) - 1


@jit_inline
def _copy(src, dst):
    """The state without the actuators' pedal history (unused while they are off): four
    slots read before the four are written, so LLVM may move them as one 32-byte vector
    (``src`` and ``dst`` might overlap for all it knows: slot by slot it kept 55 scalar loads
    and stores, at every macro step's checkpoint)."""
    for i in range(0, _HISTORY_START - 3, 4):
        a0, a1, a2, a3 = src[i], src[i + 1], src[i + 2], src[i + 3]
        dst[i], dst[i + 1], dst[i + 2], dst[i + 3] = a0, a1, a2, a3
    for i in range(_HISTORY_START & ~3, _HISTORY_START):
        dst[i] = src[i]
    for i in range(_HISTORY_END, src.shape[0]):
        dst[i] = src[i]


@jit_inline
def _inside(how, f, start, end):
    """A channel's value in a row at the fraction ``f`` of a macro step: ``ROW_INSIDE``'s
    ``how`` for it (a constant where :func:`_rows_inside` asks: only its branch is compiled)."""
    if how == _LINEAR:
        return start + f * (end - start)
    if how == _HELD:
        return end
    return start


@jit
def _rows_inside(p, c, s, dt, done, m, out_every, out, n_rows):
    """The rows of an accepted macro step from ``c`` (step ``done``) to ``s`` (``done + m``)
    into the channel-major ``out``: its dense output inside (:data:`HELD_CHANNELS` at the
    end's values, :data:`LINEAR_CHANNELS` linear, the time the row's own, the gear the
    start's), the state at its end. Both ends' channels are read off the states once
    (:func:`~vehicle_longdyn.physics.kernel.channels`, inlined: in registers), the fraction
    of the step a row lies at is divided out once per row, and a row's channels are written
    before the next row's. Each channel is taken as :data:`ROW_INSIDE` says (:func:`_inside`
    with a constant index: its branch resolved when this compiles, no cost per row; a loop
    over the channels instead, not unrolled by LLVM, took 2.7 ms more on Fusion UDDS,
    session 8). Session 7 on Fusion UDDS (A/B in alternating processes): the
    rows 4.21 -> 2.41 ms; channel by channel, each channel a contiguous run, the fraction
    divided out per row and linear channel, took 1.0 ms more, and the ends recorded into a
    scratch block and read back per row (the stores to ``out`` might alias it) 0.7 ms more.
    Inlined into its caller, with the end row stored from the channels already read, it took
    no less (0.1 ms more).

    The rows are written here, as the steps go. Measured slower on Fusion UDDS (session 6,
    A/B in alternating processes): through a small staging block copied out every 128 rows
    (+1.8 ms), from a log of the steps' ends expanded channel by channel after every 2,048
    ends (+0.3 ms), that with cache-bypassing stores (+2.4 ms). The 23 MB of 100 Hz rows cost
    their memory traffic wherever they are written (a fill of 23 MB alone: 1.3 ms with one
    block in use, 3.1 ms with two, as a caller holding the last result has). Session 9: a
    row's column is indexed as uint64 (``u``; ``r`` is never negative), so no index is tested
    for a negative value (numpy's wraparound) per row: this function alone over Fusion UDDS'
    17,900 macro steps into a recycled block 2.38 -> 1.51 ms thread CPU (in-process, median of
    41, alternating processes x 3, load 6). Measured and not done (Fusion UDDS, alternating
    processes, load ~5): the rows are not bound by the memory's reads for ownership in situ
    (the recycled block is mostly in the 32 MB L3): through a stage of one cache line per
    channel streamed into a block of whole lines with non-temporal stores (the same numbers)
    the rows took 2.21 -> 2.19 ms and the loop 11.59 -> 11.63 ms; a write prefetch of each
    channel's line 32 rows ahead, the rows 2.08 -> 2.13 ms (each cut a bare fill of the
    block by a fifth to a quarter, alone)."""
    end = done + m
    j = (done // out_every + 1) * out_every       # the first grid step after ``done``
    if j < end:
        inside = min((end - 1 - j) // out_every + 1, out.shape[1] - n_rows)
        if inside > 0:
            stop = n_rows + inside
            a = K.channels(p, c, dt)
            b = K.channels(p, s, dt)
            jj = j
            for r in range(n_rows, stop):
                f = (jj - done) / m
                u = np.uint64(r)          # >= 0: no wraparound test (docstring)
                out[0, u] = float(jj) * dt
                out[1, u] = _inside(ROW_INSIDE[1], f, a[1], b[1])
                out[2, u] = _inside(ROW_INSIDE[2], f, a[2], b[2])
                out[3, u] = _inside(ROW_INSIDE[3], f, a[3], b[3])
                out[4, u] = _inside(ROW_INSIDE[4], f, a[4], b[4])
                out[5, u] = _inside(ROW_INSIDE[5], f, a[5], b[5])
                out[6, u] = _inside(ROW_INSIDE[6], f, a[6], b[6])
                out[7, u] = _inside(ROW_INSIDE[7], f, a[7], b[7])
                out[8, u] = _inside(ROW_INSIDE[8], f, a[8], b[8])
                out[9, u] = _inside(ROW_INSIDE[9], f, a[9], b[9])
                out[10, u] = _inside(ROW_INSIDE[10], f, a[10], b[10])
                out[11, u] = _inside(ROW_INSIDE[11], f, a[11], b[11])
                out[12, u] = _inside(ROW_INSIDE[12], f, a[12], b[12])
                out[13, u] = _inside(ROW_INSIDE[13], f, a[13], b[13])
                out[14, u] = _inside(ROW_INSIDE[14], f, a[14], b[14])
                out[15, u] = _inside(ROW_INSIDE[15], f, a[15], b[15])
                out[16, u] = _inside(ROW_INSIDE[16], f, a[16], b[16])
                out[17, u] = _inside(ROW_INSIDE[17], f, a[17], b[17])
                out[18, u] = _inside(ROW_INSIDE[18], f, a[18], b[18])
                out[19, u] = _inside(ROW_INSIDE[19], f, a[19], b[19])
                out[20, u] = _inside(ROW_INSIDE[20], f, a[20], b[20])
                jj += out_every
            n_rows = stop
    if end % out_every == 0 and n_rows < out.shape[1]:
        K.record(p, s, dt, out, n_rows)
        n_rows += 1
    return n_rows


@jit_inline
def _back_off(ctl):
    """Fine steps from here (``ctl``'s next try 1), a macro step tried again after the wait,
    which doubles up to :data:`MAX_BACKOFF` each time."""
    ctl[CTL_TRY] = 1.0
    ctl[CTL_WAIT] = ctl[CTL_BACKOFF]
    ctl[CTL_BACKOFF] = min(2.0 * ctl[CTL_BACKOFF], MAX_BACKOFF)


@jit
def advance_recording(p, tab, s, work, ctl, throttle, brake, gear_cmd, grade, dt, n_steps,
                      out_every, coarse, out, n_rows):
    """Advance ``n_steps`` fine steps of ``dt`` under held inputs (module docstring);
    ``work`` is scratch space of the state's size, ``ctl`` the step control memory
    (:func:`control_memory`). Returns the number of rows written.

    Every step, fine or macro, is the one call of ``kernel.step_on`` below. (Its body inlined
    here, as :func:`~vehicle_longdyn.physics.kernel.run` has it, saved 0.2-0.3 ms of 11-12 ms
    on Fusion UDDS but doubled the first call's compile time, 88 -> 169 s CPU: not done.)
    A macro step accepted has found its end state not rough and nothing pending there
    (:func:`_smooth`, :func:`_pending`), the next step's start checks under the same inputs:
    they are not asked again."""
    # actuator dynamics count their dead time in fine steps: fixed steps then
    fixed = coarse <= 1 or p[AC.ACTIVE] > 0.5
    if fixed:
        ctl[CTL_FINE] += n_steps
    left = n_steps
    # an event (a switch, a gear threshold) known to lie at or before this fine step under
    # these inputs: the steps towards it halve what is left up to it (bisection), instead of
    # growing past it again after each accepted step
    bound = -1
    # the step just before a predicted event (_crossing): the steps go there first, then
    # through the few steps up to the bound placed just after it
    near = -1
    # the state is the end of an accepted macro step: not rough, nothing pending
    clean = False
    start = int(s[ST.NSTEP])
    done = 0
    if not fixed and (s[ST.TARGET] != ST.NO_TARGET or s[ST.CLUTCH] != ST.CLUTCH_LOCKED):
        ctl[CTL_EVENT] = start
    road = K.road_terms(p, grade)       # the held grade's, once (kernel.step_on)
    while left > 0:
        m = 1
        trial = False
        if not fixed:
            done = int(s[ST.NSTEP])
            m = min(int(ctl[CTL_TRY]), left)
            if s[ST.TARGET] != ST.NO_TARGET:
                m = min(m, _steps_before_engaging(s, dt))
            if near > done:
                m = min(m, near - done)
            elif bound > done:
                m = min(m, max((bound - done) // 2, 1))
            if m > 1:
                if clean:
                    trial = True
                elif _rough(p, s):
                    # rough: go on in fine steps, try again after a wait
                    _back_off(ctl)
                else:
                    trial = not _pending(p, tab, s, gear_cmd)
            if not trial:
                m = 1
            # a macro step's checkpoint; before a fine step, what it switched is read from
            _copy(s, work)
        K.step_on(p, tab, s, throttle, brake, gear_cmd, road, m * dt)
        if not trial:
            if int(s[ST.NSTEP]) % out_every == 0 and n_rows < out.shape[1]:
                K.record(p, s, dt, out, n_rows)
                n_rows += 1
            left -= 1
            clean = False
            if not fixed:
                ctl[CTL_FINE] += 1.0
                # a switch taken in a fine step is an event too (a gear engaged at once, a
                # shift's engagement, a lock-up or stop stepped through): QUIET_S from here
                if _switched(work, s):
                    ctl[CTL_EVENT] = s[ST.NSTEP]
                if ctl[CTL_TRY] < 2.0:
                    ctl[CTL_WAIT] -= 1.0
                    if ctl[CTL_WAIT] <= 0.0:
                        ctl[CTL_TRY] = 2.0
            continue
        s[ST.NSTEP] = done + m
        event = _switched(work, s) or _pending(p, tab, s, gear_cmd)
        smooth = not event and _smooth(p, work, s)
        err = 0.5 * m * dt * abs(s[ST.ACCEL] - work[ST.ACCEL])
        # a step from the interval's start is not rejected for its estimate (it counts
        # the change of the inputs: module doc); the estimate still sizes the next step
        if smooth and (err <= SPEED_TOL_ACCEPT or done == start):
            n_rows = _rows_inside(p, work, s, dt, done, m, out_every, out, n_rows)
            left -= m
            ctl[CTL_MACRO] += 1.0
            # the next try from this step's error (not from a quiet stretch's first step's:
            # module doc); a step cut short by the end of the interval (or a shift's
            # engagement) does not shorten it
            if done == start and (done - ctl[CTL_EVENT]) * dt > QUIET_S:
                grow = max(m * MAX_GROWTH, ctl[CTL_TRY])
            else:
                grow = m * _factor(err, MAX_GROWTH)
            if m < int(ctl[CTL_TRY]):
                grow = max(grow, ctl[CTL_TRY])
            ctl[CTL_TRY] = max(min(int(grow), coarse), 2)
            ctl[CTL_BACKOFF] = 1.0
            clean = True
            continue
        f = _crossing(p, tab, work, s) if event and m > 4 else -1.0
        _copy(work, s)
        clean = False
        ctl[CTL_REJECTED] += 1.0
        if event:
            bound = done + m
            ctl[CTL_EVENT] = bound
            if f >= 0.0:
                # a threshold crossed: step to just before where the driven speed,
                # linear over the step, crossed it; a prediction that misses is
                # rejected and bounds the event again
                k = int(f * m)
                bound = min(bound, done + k + EVENT_MARGIN + 1)
                near = done + k - EVENT_MARGIN
                continue
        if m >= 4:
            # bisect towards an event; shorten by the error's estimate where smooth
            ctl[CTL_TRY] = max(int(m * min(_factor(err, 0.5), 0.5)), 2) if smooth \
                else m // 2
            continue
        # rough at two or three fine steps: the next step is a fine one
        _back_off(ctl)
    return n_rows


@jit
def run(p, tab, s, work, ctl, t_in, thr_in, brk_in, gear_in, grade_in, dt, n_steps, out_every,
        coarse, out):
    """:func:`~vehicle_longdyn.physics.kernel.run` (zero-order-hold inputs, a row every
    ``out_every`` steps into the channel-major ``out``, row 0 the initial state) with
    :func:`advance_recording` over each stretch of held inputs: the same rows as the kernel's
    loop with ``coarse <= 1``.
    Returns the number of rows written."""
    n_in = t_in.shape[0]
    K.record(p, s, dt, out, 0)
    k = 1
    t0 = s[ST.NSTEP] * dt
    j = 0
    i = 0
    while i < n_steps:
        t = t0 + i * dt
        while j + 1 < n_in and t_in[j + 1] <= t + 1e-9:
            j += 1
        m = 1          # steps until the next input sample takes over
        while i + m < n_steps and not (j + 1 < n_in and t_in[j + 1] <= t0 + (i + m) * dt + 1e-9):
            m += 1
        k = advance_recording(p, tab, s, work, ctl, thr_in[j], brk_in[j], gear_in[j], grade_in[j],
                              dt, m, out_every, coarse, out, k)
        i += m
    return k
