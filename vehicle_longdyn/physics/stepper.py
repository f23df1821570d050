"""Stepping the kernel over an interval of held inputs while writing the output rows.

:func:`advance_recording` is what the compiled driver loop
(:mod:`~vehicle_longdyn.driver.compiled`) runs between two control instants. Time is counted
in fine steps of ``dt`` (``s[NSTEP]``, the reference rate), and an output row is written
whenever the count is a multiple of ``out_every``, exactly as
:func:`~vehicle_longdyn.physics.kernel.run` does.

* ``coarse <= 1``: fixed steps of ``dt`` (what the node and ``simulate`` compute).
* ``coarse > 1``: the error-controlled scheme of the offline tools. The interval is covered by
  macro steps of up to ``coarse`` fine steps that never cross an output instant. A macro step
  is taken from a checkpoint and accepted only if nothing switched and the tyres stayed in
  their near-linear range over it (:func:`_smooth`): same gear, shift target, clutch and
  standstill state, no wheel locking or unlocking, no stop, the engine below its rev limiter,
  no gear threshold or launch speed crossed (the gear logic would switch at the next step),
  both tyres' slips below ``SLIP_SMOOTH`` and changed by less than ``SLIP_STEP`` (the
  transient after a pedal change). Otherwise the state goes back to the
  checkpoint and the macro step is redone in fine steps, so launches, shifts, lock-up, stops
  and slip events are resolved at the reference rate, at the step where the reference puts
  them. The output grid is kept: every row is at a multiple of ``out_every`` fine steps.
  With actuator dynamics on (their dead time counts fine steps) the steps stay fixed.
"""

from vehicle_longdyn.physics import actuators as AC
from vehicle_longdyn.physics import gearbox as GB
from vehicle_longdyn.physics import kernel as K
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics.layout import jit
from vehicle_longdyn.physics.sources import common as SC

# the actuators' pedal history: two consecutive blocks of the state
_HISTORY_START = min(AC.THROTTLE_BUF, AC.BRAKE_BUF)
_HISTORY_END = max(AC.THROTTLE_BUF, AC.BRAKE_BUF) + AC.DELAY_CAPACITY
assert _HISTORY_END - _HISTORY_START == 2 * AC.DELAY_CAPACITY

#: largest |slip| a macro step may start or end with (the tyres' near-linear range)
SLIP_SMOOTH = 0.02
#: largest change of a slip over one macro step (a transient after a pedal change)
SLIP_STEP = 0.002


@jit
def _pending(p, tab, s, gear_cmd):
    """True if the gear logic would switch something at the start of the next step: a gear
    threshold or the launch speed was crossed inside the macro step (which then locates it
    with fine steps)."""
    if s[ST.TARGET] != ST.NO_TARGET:
        return False
    cur = int(s[ST.GEAR])
    if gear_cmd > 0 and p[GB.AUTO] > 0.5:
        if GB.auto_gear(p, tab, s) != cur:
            return True
    if cur > 0:
        w = GB.gear_ratio(p, tab, cur) * GB.driven_speed(p, s)
        if s[ST.CLUTCH] == ST.CLUTCH_SLIP and w >= p[SC.LAUNCH]:
            return True
        if s[ST.CLUTCH] == ST.CLUTCH_LOCKED and w < p[SC.LAUNCH]:
            return True
    return False


@jit
def _smooth(p, c, s):
    """True if the macro step from checkpoint ``c`` to ``s`` switched nothing (module doc)."""
    if s[ST.GEAR] != c[ST.GEAR] or s[ST.TARGET] != c[ST.TARGET] \
            or s[ST.CLUTCH] != c[ST.CLUTCH] or s[ST.STUCK] != c[ST.STUCK]:
        return False
    if (s[ST.WF] == 0.0) != (c[ST.WF] == 0.0) or (s[ST.WR] == 0.0) != (c[ST.WR] == 0.0):
        return False
    if (s[ST.V] == 0.0) != (c[ST.V] == 0.0) or s[ST.V] * c[ST.V] < 0.0:
        return False
    if s[ST.WE] >= SC.LIMITER_START * p[SC.MAX_SPEED] * 0.98:
        return False
    for i in (ST.SLIPF, ST.SLIPR):
        if abs(s[i]) > SLIP_SMOOTH or abs(c[i]) > SLIP_SMOOTH \
                or abs(s[i] - c[i]) > SLIP_STEP:
            return False
    return True


@jit
def _copy(src, dst):
    """The state without the actuators' pedal history (unused while they are off)."""
    for i in range(_HISTORY_START):
        dst[i] = src[i]
    for i in range(_HISTORY_END, src.shape[0]):
        dst[i] = src[i]


@jit
def _fine(p, tab, s, throttle, brake, gear_cmd, grade, dt, n_steps, out_every, out, n_rows):
    """``n_steps`` fixed steps under held inputs; returns the number of rows written so far."""
    for _ in range(n_steps):
        K.step(p, tab, s, throttle, brake, gear_cmd, grade, dt)
        if int(s[ST.NSTEP]) % out_every == 0 and n_rows < out.shape[0]:
            K.record(p, s, dt, out, n_rows)
            n_rows += 1
    return n_rows


@jit
def advance_recording(p, tab, s, work, throttle, brake, gear_cmd, grade, dt, n_steps,
                      out_every, coarse, out, n_rows):
    """Advance ``n_steps`` fine steps of ``dt`` under held inputs (module docstring);
    ``work`` is scratch space of the state's size. Returns the number of rows written."""
    if coarse <= 1 or p[AC.ACTIVE] > 0.5:
        # actuator dynamics count their dead time in fine steps: fixed steps then
        return _fine(p, tab, s, throttle, brake, gear_cmd, grade, dt, n_steps, out_every,
                     out, n_rows)
    left = n_steps
    while left > 0:
        done = int(s[ST.NSTEP])
        m = min(coarse, left, out_every - done % out_every)
        if m > 1:
            _copy(s, work)
            K.step(p, tab, s, throttle, brake, gear_cmd, grade, m * dt)
            s[ST.NSTEP] = done + m
            if _smooth(p, work, s) and not _pending(p, tab, s, gear_cmd):
                if (done + m) % out_every == 0 and n_rows < out.shape[0]:
                    K.record(p, s, dt, out, n_rows)
                    n_rows += 1
                left -= m
                continue
            _copy(work, s)
        n_rows = _fine(p, tab, s, throttle, brake, gear_cmd, grade, dt, m, out_every, out,
                       n_rows)
        left -= m
    return n_rows


@jit
def run(p, tab, s, work, t_in, thr_in, brk_in, gear_in, grade_in, dt, n_steps, out_every,
        coarse, out):
    """:func:`~vehicle_longdyn.physics.kernel.run` (zero-order-hold inputs, a row every
    ``out_every`` steps, row 0 the initial state) with :func:`advance_recording` over each
    stretch of held inputs: the same rows as the kernel's loop with ``coarse <= 1``.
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
        k = advance_recording(p, tab, s, work, thr_in[j], brk_in[j], gear_in[j], grade_in[j],
                              dt, m, out_every, coarse, out, k)
        i += m
    return k
