"""The driver model's run loop, compiled like the kernel: one loop, no Python per step.

:class:`~vehicle_longdyn.driver.controller.Driver` packs what the control law needs into flat
arrays (:func:`pack_driver`: constants ``d``, per-gear ratios and efficiencies, the engine
torque table over speed x throttle, the full-load curve and the road load over speed) and
calls :func:`drive_loop`, which runs the control law of the controller's module docstring at
every control instant and the kernel's steps in between, and writes the simulator's output
rows at the output rate as it goes (the same rows :func:`~vehicle_longdyn.physics.model.simulate`
writes when it replays the pedal cycle, to the bit). Plain Python when numba is absent or
``VEHICLE_LONGDYN_JIT=0`` (same numbers). The control law allocates nothing (its lookups are
:mod:`~vehicle_longdyn.driver.interp`'s ``np.interp`` without the two arrays numba's allocates
per call; the throttle map is inverted by bisection on the blended row, :func:`throttle_for`)
and runs without reference counting, and so does :func:`drive_loop` (its caller allocates
its scratch arrays), which inlines the control law (:func:`_control_inline`). The vehicle's
tables it reads are built in :mod:`~vehicle_longdyn.driver.tables`.
"""

import math

import numpy as np

from vehicle_longdyn.driver.interp import interp_at, interp_on, interp_slopes, interp_walk
from vehicle_longdyn.driver.tables import fill_road_table, N_ROAD, N_SPEEDS, source_tables
from vehicle_longdyn.interfaces import RPM_TO_RAD_PER_S
from vehicle_longdyn.physics import kernel as K
from vehicle_longdyn.physics import sources
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics import stepper
from vehicle_longdyn.physics.blocks import output_block
from vehicle_longdyn.physics.layout import guard_cache, jit, jit_inline
from vehicle_longdyn.physics.vehicle import neutral_equivalent_mass_kg

STANDSTILL_M_PER_S = 0.05
MOVING_TARGET_M_PER_S = 0.01
UPSHIFT_RESERVE = 0.8       # an upshift may use at most this share of the allowed force
DOWNSHIFT_HEADROOM = 0.92   # a downshift lands below this share of the upshift speed
KICKDOWN_WOT_S = 0.5        # full throttle this long lets the speed error choose the gear

(R, MANUAL, N_GEARS, ETA_REV, J_ENGINE, W_LAUNCH, W_MAX, W_DOWN, W_UP_MIN, W_UP_MAX,
 BRAKE_MAX, M_NEUTRAL, KP, KI, I_LIMIT, PREVIEW, LAUNCH_PREVIEW, BRAKE_BAND, HOLD_BRAKE,
 MARGIN, DWELL, N_LOOK, GRADE_FORCE, DT_CTRL, STANDSTILL, MOVING, RESERVE, HEADROOM,
 KICKDOWN_S, MONOTONE, N_CONST) = range(31)


@jit
def m_eq(d, ratios, gear):
    """Equivalent mass in ``gear`` (3.130-3.132); neutral when gear is 0."""
    if gear < 1:
        return d[M_NEUTRAL]
    n = ratios[gear - 1]
    return d[M_NEUTRAL] + d[J_ENGINE] * n * n / d[R] ** 2


@jit
def throttle_for(d, w_grid, torque, thr_grid, torque_nm, w, row):
    """Throttle 0..1 that gives ``torque_nm`` at the crank at speed w (inverted map).

    The map's row at w is the linear blend of the table's rows j and j + 1, made
    non-decreasing (running maximum) and inverted with ``np.interp``. Where every row of the
    table is non-decreasing (``d[MONOTONE]``) so is the blend of two (rounding is monotone),
    the running maximum changes nothing and the interval is found by bisection on the blended
    values, the same number to the bit in 7 blends instead of 101; otherwise the row is built
    in ``row`` (scratch of the throttle grid's size)."""
    w = min(max(w, 0.0), d[W_MAX])
    j = min(int(w / w_grid[1]), w_grid.shape[0] - 2)
    q = (w - w_grid[j]) / w_grid[1]
    n = thr_grid.shape[0]
    if d[MONOTONE] > 0.5 and 0.0 <= q <= 1.0 and n > 1:
        if math.isnan(torque_nm):
            return torque_nm
        p = 1.0 - q
        hi_val = p * torque[j, n - 1] + q * torque[j + 1, n - 1]
        if torque_nm > hi_val:
            return thr_grid[n - 1]
        lo_val = p * torque[j, 0] + q * torque[j + 1, 0]
        if torque_nm < lo_val:
            return thr_grid[0]
        lo, hi = 0, n - 1           # blend(lo) <= torque_nm; the answer is in [lo, hi]
        while lo < hi:
            mid = (lo + hi + 1) >> 1
            if p * torque[j, mid] + q * torque[j + 1, mid] <= torque_nm:
                lo = mid
            else:
                hi = mid - 1
        x0 = p * torque[j, lo] + q * torque[j + 1, lo]
        x1 = p * torque[j, lo + 1] + q * torque[j + 1, lo + 1] if lo + 1 < n else x0
        return interp_on(torque_nm, lo, n, x0, x1, thr_grid)
    for i in range(n):
        row[i] = (1.0 - q) * torque[j, i] + q * torque[j + 1, i]
    for i in range(1, n):
        row[i] = max(row[i], row[i - 1])
    return interp_at(torque_nm, row, thr_grid)


@jit
def wot_force(d, ratios, eta, w_grid, wot, gear, v):
    """Full-load tractive force in gear at speed v, N (3.195-3.196); 0 beyond max rpm."""
    w_kin = ratios[gear - 1] * v / d[R]
    if w_kin >= d[W_MAX]:
        return 0.0
    w = max(w_kin, d[W_LAUNCH])
    t = interp_at(w, w_grid, wot)
    return eta[gear - 1] * ratios[gear - 1] * t / d[R]


@jit
def coast_torque_w(d, ratios, eta, w_grid, torque, gear, v):
    """Wheel torque at closed throttle in gear (reverse flow, 3.197-3.199), N m."""
    if gear < 1:
        return 0.0
    n = ratios[gear - 1]
    w_kin = n * v / d[R]
    if w_kin < d[W_LAUNCH]:
        return 0.0               # slipping launch clutch passes only positive torque
    w = min(max(w_kin, 0.0), d[W_MAX])
    j = min(int(w / w_grid[1]), w_grid.shape[0] - 2)
    q = (w - w_grid[j]) / w_grid[1]
    t = (1.0 - q) * torque[j, 0] + q * torque[j + 1, 0]
    return n * t / d[ETA_REV] if t < 0.0 else eta[gear - 1] * n * t


@jit
def best_gear(d, ratios, eta, w_grid, wot, v, force_n, current):
    """Highest gear at or above the minimum upshift speed able to deliver ``force_n`` with
    the torque margin, else the strongest gear; a downshift must land below the downshift
    headroom of the upshift speed (no up-down chatter at the limit)."""
    best = -1
    strongest, strongest_force = 1, -1.0
    for g in range(int(d[N_GEARS]), 0, -1):
        w = ratios[g - 1] * v / d[R]
        w_cap = d[W_UP_MAX] * (d[HEADROOM] if g < current else 1.0)
        if w > w_cap:
            continue
        f = wot_force(d, ratios, eta, w_grid, wot, g, v)
        if f > strongest_force:
            strongest, strongest_force = g, f
        if g > 1 and w < (d[W_UP_MIN] if best < 0 else d[W_DOWN]):
            continue
        if force_n <= d[MARGIN] * f:
            best = g
            break
    if best < 0 and strongest_force < 0.0:
        return max(current, 1)
    return strongest if best < 0 else best


@jit
def choose_gear(d, ratios, eta, w_grid, wot, gear, v, force_n, braking, since_shift_s,
                force_ahead_n):
    """Manual gear for the next control period (0 = neutral); ``force_ahead_n`` is the
    largest demand of the target over the look-ahead (a voluntary upshift must cover it)."""
    if gear < 1:
        if braking or force_n <= 0.0:
            return 0
        return best_gear(d, ratios, eta, w_grid, wot, v, force_n, 0)
    w = ratios[gear - 1] * v / d[R]
    if braking:
        if w < d[W_DOWN] and gear == 1:
            return 0
        if w < d[W_DOWN]:
            return 0 if v * ratios[0] / d[R] < d[W_DOWN] else gear
        return gear
    capable = force_n <= d[MARGIN] * wot_force(d, ratios, eta, w_grid, wot, gear, v)
    if w > d[W_UP_MAX] or (w < d[W_DOWN] and gear > 1) or not capable:
        return best_gear(d, ratios, eta, w_grid, wot, v, force_n, gear)
    if since_shift_s < d[DWELL]:
        return gear
    ahead = max(force_n, force_ahead_n)
    best = best_gear(d, ratios, eta, w_grid, wot, v, ahead / d[RESERVE], gear)
    return best if best > gear else gear


@jit
def engaged_gear(s):
    """The gear engaged now (0 in neutral and during a shift), as the simulator reports it."""
    return int(s[ST.GEAR]) if s[ST.CLUTCH] != ST.CLUTCH_OPEN else 0


#: slots of the control law's memory ``cs`` (the controller's ``ControlState``)
CS_INTEGRAL, CS_BRAKING, CS_GEAR, CS_SINCE_SHIFT, CS_WOT, N_CS = range(6)
#: slots of the target samples ``refs`` one period needs: v_ref at t, t + launch preview,
#: t + preview, t + preview + dt, then at t + 0.5 i for the upshift look-ahead (i < N_LOOK)
REF_NOW, REF_LAUNCH, REF_PRE0, REF_PRE1, REF_LOOK = range(5)


@jit
def control(d, ratios, eta, w_grid, torque, wot, v_grid, road, thr_grid, row, cs, v,
            engaged, refs, k):
    """The control law of one period (the controller's module docstring): throttle, brake
    and gear for measured speed ``v`` and engaged gear ``engaged``, the target samples
    ``refs[:, k]`` (column ``k`` of :func:`ref_rows`' block: indexed in place, not sliced,
    which in the driver loop took a reference count per period); ``cs`` is updated for the next
    period. A compiled call of :func:`_control_inline`, which :func:`drive_loop` inlines."""
    return _control_inline(d, ratios, eta, w_grid, torque, wot, v_grid, road, thr_grid, row,
                           cs, v, engaged, refs, k)


@jit_inline
def _control_inline(d, ratios, eta, w_grid, torque, wot, v_grid, road, thr_grid, row, cs, v,
                    engaged, refs, k):
    """:func:`control`'s body, inlined into :func:`drive_loop` (its other caller is the
    per-period ``Driver.control``): a call passed its 13 arrays as 91 machine words per
    control period."""
    dtc = d[DT_CTRL]
    r = d[R]
    manual = d[MANUAL] > 0.5
    n_gears = int(d[N_GEARS])
    e = refs[REF_NOW, k] - v
    target_ahead = max(refs[REF_LAUNCH, k], refs[REF_PRE1, k])
    if v < d[STANDSTILL] and target_ahead < d[MOVING]:
        # standstill: neutral, brake held, integrator reset
        cs[CS_INTEGRAL] = 0.0
        cs[CS_BRAKING] = 1.0
        if cs[CS_GEAR] != 0:
            cs[CS_SINCE_SHIFT] = 0.0
        cs[CS_GEAR] = 0.0
        cs[CS_SINCE_SHIFT] += dtc
        return 0.0, d[HOLD_BRAKE], 0
    braking = cs[CS_BRAKING] > 0.5
    gear_cmd = int(cs[CS_GEAR])
    a_ff = (refs[REF_PRE1, k] - refs[REF_PRE0, k]) / dtc
    a_cmd = a_ff + d[KP] * e + d[KI] * cs[CS_INTEGRAL]
    g_model = engaged if engaged > 0 else gear_cmd
    if not manual:
        g_model = max(engaged, 1)
    road_n = interp_at(v, v_grid, road) + d[GRADE_FORCE] * (1.0 if v > 0 else 0.0)
    force = m_eq(d, ratios, g_model) * a_cmd + road_n
    # the gear is chosen for what the trace asks (feedforward), not for transient
    # errors; a sustained full throttle (the error does not close) kicks down
    force_gear = m_eq(d, ratios, g_model) * a_ff + road_n
    if cs[CS_WOT] >= d[KICKDOWN_S]:
        force_gear = max(force_gear, force)
    shifting = manual and gear_cmd > 0 and engaged != gear_cmd and engaged == 0 \
        and cs[CS_SINCE_SHIFT] > 0.0
    if manual and not shifting:
        n_look = int(d[N_LOOK])
        v_max = refs[REF_LOOK, k]
        a_max = -np.inf
        for i in range(1, n_look):
            a_max = max(a_max, refs[REF_LOOK + i, k] - refs[REF_LOOK + i - 1, k])
            v_max = max(v_max, refs[REF_LOOK + i, k])
        a_look = a_max / 0.5 if n_look > 1 else 0.0
        force_ahead = m_eq(d, ratios, gear_cmd + 1 if gear_cmd < n_gears else gear_cmd) \
            * a_look + interp_at(v_max, v_grid, road)
        new_gear = choose_gear(d, ratios, eta, w_grid, wot, gear_cmd, v, force_gear, braking,
                               cs[CS_SINCE_SHIFT], force_ahead)
        if new_gear != gear_cmd:
            gear_cmd = new_gear
            cs[CS_SINCE_SHIFT] = 0.0
    elif not manual:
        gear_cmd = 1
    cs[CS_GEAR] = gear_cmd
    in_gear = (engaged == gear_cmd and gear_cmd > 0) if manual else engaged > 0
    g_now = engaged if not manual else gear_cmd
    coast_w = coast_torque_w(d, ratios, eta, w_grid, torque, g_now, v) if in_gear else 0.0
    need_w = force * r
    if braking and need_w > coast_w:
        braking = False
    elif not braking and need_w < coast_w - d[BRAKE_BAND] * r:
        braking = True
    cs[CS_BRAKING] = 1.0 if braking else 0.0
    throttle = 0.0
    brake = 0.0
    if braking:
        # (a vehicle without brakes gets the pedal floored, to no effect)
        brake = min(max((coast_w - need_w) / d[BRAKE_MAX], 0.0), 1.0) \
            if d[BRAKE_MAX] > 0.0 else 1.0
    elif in_gear or (manual and gear_cmd > 0 and engaged == 0
                     and ratios[gear_cmd - 1] * v / r < d[W_LAUNCH]):
        n = ratios[g_now - 1]
        w = max(ratios[g_now - 1] * v / r, d[W_LAUNCH])
        if need_w > 0:
            te = need_w / (eta[g_now - 1] * n)              # (3.195-3.196)
        else:
            te = need_w * d[ETA_REV] / n                    # (3.197-3.199)
        throttle = min(max(throttle_for(d, w_grid, torque, thr_grid, te, w, row), 0.0), 1.0)
    # anti-windup: integrate only when the actuators can act on the error
    saturated = (throttle >= 1.0 and e > 0) or (brake >= 1.0 and e < 0)
    interrupted = manual and gear_cmd > 0 and not in_gear and not braking
    if not saturated and not interrupted:
        integral = cs[CS_INTEGRAL] + e * dtc
        lim = d[I_LIMIT] / d[KI] if d[KI] > 0 else 0.0
        cs[CS_INTEGRAL] = min(max(integral, -lim), lim)
    cs[CS_WOT] = cs[CS_WOT] + dtc if throttle >= 1.0 else 0.0
    cs[CS_SINCE_SHIFT] += dtc
    return throttle, brake, gear_cmd


@jit
def drive_loop(p, tab, s, d, ratios, eta, w_grid, torque, wot, v_grid, road, thr_grid, cs,
               ref_rows, n_ctrl, per, dt, coarse, grade, out_every, out, thr, brk, gears, speed,
               w_eng, g_eng, ctl, row, work):
    """Drive the speed cycle for ``n_ctrl`` control periods of ``per`` physics
    steps of ``dt`` from the control memory ``cs``; pedals into thr/brk/gears,
    control-instant samples into speed/w_eng/g_eng, output rows every ``out_every`` steps
    into the channel-major ``out`` (``(N_OUT, rows)``, :func:`~vehicle_longdyn.physics.kernel.
    record`); ``coarse`` > 1 lets the physics take error-controlled steps of up to ``coarse``
    steps of ``dt`` (:mod:`~vehicle_longdyn.physics.stepper`). ``ref_rows`` holds the target
    samples of each period (:func:`ref_rows`, one column per period); ``row`` is scratch of
    the throttle grid's size, ``work`` of the state's.

    Returns ``(rows, pedals_ok)``: the number of output rows, and whether every throttle and
    brake written is within 0..1 and every gear >= 0 (the pedal cycle's checks of these
    columns, made as they are written).

    Compiled without reference counting (the scratch arrays come from the caller: a
    reference-counted loop counted every array the inlined control law touched; the control
    law inlined into it then took 1.4 ms more on Fusion UDDS, session 8) and with the control
    law inlined (:func:`_control_inline`: a call passed its 13 arrays, 91 machine words, per
    period; inlined, Fusion UDDS drive_loop 8.56 -> 8.14 ms thread CPU, median of 4
    alternating processes x 21 calls, load 5). Measured and not done (session 10): the
    target samples and the trace report's samples taken here, each instant's as the loop
    reaches it (one interval walk per sample, the report's state in small arrays), instead
    of the passes before and after the loop, bit-identical: Fusion UDDS around the loop
    1.61 -> 0.79 ms but the loop 10.81 -> 12.64 ms, the call 12.38 -> 13.43 ms (inlined;
    medians of 5 alternating processes x 15 calls, load 5.2); as compiled calls the loop
    10.54 -> 13.14 ms (4 pairs, load 5.5). The result's time and gear columns formed here,
    each period's rows as they are written (in cache), instead of :func:`grid_columns`' pass
    after the loop: the result 0.242 -> 0.037 ms but the rows 1.96 -> 2.30 ms (a division
    per row, not vectorised; 5 pairs at load 5.4)."""
    K.record(p, s, dt, out, 0)
    n_rows = 1
    pedals_ok = True
    for k in range(n_ctrl + 1):
        speed[k] = s[ST.V]
        w_eng[k] = s[ST.WE]
        g_eng[k] = engaged_gear(s)
        if k == n_ctrl:
            break
        throttle, brake, gear_cmd = _control_inline(d, ratios, eta, w_grid, torque, wot,
                                                    v_grid, road, thr_grid, row, cs, s[ST.V],
                                                    engaged_gear(s), ref_rows, k)
        thr[k] = throttle
        brk[k] = brake
        gears[k] = gear_cmd
        pedals_ok = pedals_ok and 0.0 <= throttle <= 1.0 and 0.0 <= brake <= 1.0 \
            and gear_cmd >= 0
        n_rows = stepper.advance_recording(p, tab, s, work, ctl, throttle, brake, gear_cmd,
                                           grade, dt, per, out_every, coarse, out, n_rows)
    return n_rows, pedals_ok


@jit
def grid_columns(gear_channel, out_every, physics_rate_hz, time_s, gear):
    """The result's time and gear columns of output rows on the grid: row k's
    time ``k out_every / physics_rate_hz`` (formed as ``np.arange(n) * out_every /
    physics_rate_hz`` forms it: an exact whole number over the rate, correctly rounded) into
    ``time_s``, its gear channel as int64 (numpy's ``astype``: the channel holds whole
    numbers) into ``gear`` (:func:`~vehicle_longdyn.physics.model.result_from_rows`' two
    columns, tested to the bit). ``gear`` may be the channel's own memory viewed as int64
    (each number is read before its place is written). Two loops, not one: the times' alone
    (no array it reads) is vectorised, 137k rows 220 -> 183 us (Fusion UDDS, warm)."""
    for k in range(time_s.shape[0]):
        time_s[k] = float(k * out_every) / physics_rate_hz
    for k in range(gear_channel.shape[0]):
        gear[k] = int(gear_channel[k])


@jit
def speed_cycle_ok(tt, vt):
    """``not (np.any(np.diff(tt) <= 0) or not np.all(np.isfinite(tt)) or not
    np.all(np.isfinite(vt)) or np.any(vt < 0))``: the speed cycle's times are finite and
    increase and its speeds are finite and >= 0, in one pass (a NaN time, which no
    difference flags, ended in a bare "cannot convert float NaN to integer")."""
    for i in range(tt.shape[0]):
        if not (math.isfinite(tt[i]) and math.isfinite(vt[i]) and vt[i] >= 0.0):
            return False
        if i > 0 and tt[i] - tt[i - 1] <= 0.0:
            return False
    return True


def ref_rows(d, tt, vt, n_rows, columns=None):
    """The target samples of every control period, the control instants and the target at
    each: ``(refs, times, target, times_ok)``; ``refs`` holds :func:`control`'s ``refs`` of
    each period, one column per period (a row per sample: each written in one sequential
    pass), ``n_rows`` columns, pedal time 0 = the cycle's first sample, ``target`` its
    ``REF_NOW`` row's numbers: ``np.interp`` of the cycle at each time formed as the
    per-period :meth:`~vehicle_longdyn.driver.controller.Driver.control` forms it (the same
    numbers to the bit), in compiled passes (:func:`fill_ref_rows`); ``times_ok`` whether
    the instants pass the pedal cycle's checks of its time (from >= 0, finite, increasing
    strictly). Only the samples the control law reads: without a manual gearbox
    (``d[MANUAL]`` 0) no upshift look-ahead, the rows end at ``REF_LOOK``. ``columns``, if
    given, is a ``(2, n_rows)`` float64 block whose rows become ``times`` and ``target``
    (the caller's recycled memory); ``refs`` is a block of
    :func:`~vehicle_longdyn.physics.blocks.output_block` (438 KB on Fusion UDDS, a
    temporary the next run gets again)."""
    n_look = int(d[N_LOOK]) if d[MANUAL] > 0.5 else 0
    refs = output_block(REF_LOOK + n_look, n_rows)
    times, target = np.empty((2, n_rows)) if columns is None else columns
    times_ok = fill_ref_rows(d, tt, vt, np.empty(tt.size - 1), refs, times, target)
    return refs, times, target, times_ok


@jit
def fill_ref_rows(d, tt, vt, slopes, out, times, target):
    """:func:`ref_rows` into ``out`` (a row per sample), the control instants into ``times``
    (``k dt``, as ``np.arange(n) * dt`` forms them) and the current target (``out[REF_NOW]``)
    into ``target`` too, a row at a time: the sample
    times ``k dt + offset + t0`` of the row (formed as numpy forms ``np.arange(n) * dt +
    offset + t0``, :func:`_ref_offsets`), then ``np.interp``'s numbers of them in place
    (:func:`~vehicle_longdyn.driver.interp.interp_walk`, numpy's precomputed ``slopes``).
    Without a preview (``d[PREVIEW]`` 0) the preview's row is the current target's: ``t +
    0 + t0`` is ``t + t0`` to the bit (``t = k dt >= +0``), the sample is copied; so is the
    look-ahead's first row (``t + 0 * 0.5 + t0``). ``slopes`` (scratch of the cycle's
    intervals) gets numpy's interpolation slopes first, ``(vt[1:] - vt[:-1]) / (tt[1:] -
    tt[:-1])``, as ``np.interp`` computes them for many points. Returns whether the instants
    start at >= 0, are finite and increase strictly (the pedal cycle's time checks).

    Written for speed: a row per sample, each written in one sequential pass (a column per
    sample had each pass over the cycle write one number per 32 bytes, through a scratch
    column): Fusion UDDS, 13,691 periods x 4 samples, 0.228 -> 0.167 ms thread CPU in situ
    (bench_drive_parts, medians of 4 alternating processes x 15 calls, load 8.5)."""
    interp_slopes(tt, vt, slopes)
    t0 = tt[0]
    dtc = d[DT_CTRL]
    n = out.shape[1]
    ok = n > 0
    for k in range(n):
        times[k] = float(k) * dtc
        ok = ok and math.isfinite(times[k]) and (times[k] > times[k - 1] if k > 0
                                                 else times[k] >= 0.0)
    for c in range(out.shape[0]):          # REF_NOW (0) first: the copies read it
        x = out[c]
        if c == REF_LOOK or (c == REF_PRE0 and d[PREVIEW] == 0.0):
            for k in range(n):
                x[k] = target[k]
            continue
        a, b = _ref_offsets(d, c)
        y = target if c == REF_NOW else x
        for k in range(n):
            y[k] = times[k] + a + b + t0
        interp_walk(y, tt, vt, slopes, y)
        if c == REF_NOW:
            for k in range(n):
                x[k] = target[k]
    return ok


@jit
def _ref_offsets(d, c):
    """``(a, b)`` of column ``c``'s sample times ``t + a + b + t0`` (:func:`fill_ref_rows`),
    as the per-period control forms them: ``t + t0`` (``t + 0 + 0`` is ``t`` to the bit:
    ``t >= +0``), ``t + launch preview``, ``t + preview``, ``t + preview + dt``, ``t +
    0.5 i`` for the look-ahead's sample i (every offset >= 0, so a ``+ 0`` leaves the sum's
    bits alone)."""
    if c == REF_NOW:
        return 0.0, 0.0
    if c == REF_LAUNCH:
        return d[LAUNCH_PREVIEW], 0.0
    if c == REF_PRE0:
        return d[PREVIEW], 0.0
    if c == REF_PRE1:
        return d[PREVIEW], d[DT_CTRL]
    return float(c - REF_LOOK) * 0.5, 0.0


def pack_driver(config, params, p, tab):
    """The driver's constants and tables for :func:`drive_loop`:
    ``(d, ratios, eta, w_grid, torque, wot, v_grid, road)``."""
    veh = config.vehicle
    ng = config.n_gears
    ratio_list = [config.overall_ratio(g) for g in range(1, ng + 1)]
    ratios = np.array(ratio_list)
    eta = np.array([config.gear_efficiency(g) for g in range(1, ng + 1)])
    source = sources.source_of(config)
    launch = source.launch_speed_rad_per_s(config)
    w_max = source.max_speed_rad_per_s(config)
    d = np.zeros(N_CONST)
    d[R] = veh.wheel_radius_m
    d[MANUAL] = 1.0 if config.gearbox.mode == 'manual' else 0.0
    d[N_GEARS] = ng
    d[ETA_REV] = config.driveline.efficiency_reverse
    d[J_ENGINE] = source.inertia_kg_m2(config)
    d[W_LAUNCH] = launch
    d[W_MAX] = w_max
    d[W_DOWN] = max(config.gearbox.downshift_rpm * RPM_TO_RAD_PER_S, 1.05 * launch)
    d[W_UP_MIN] = max(params.upshift_min_rpm * RPM_TO_RAD_PER_S, d[W_DOWN] * 1.1)
    d[W_UP_MAX] = min(config.gearbox.upshift_rpm * RPM_TO_RAD_PER_S, 0.97 * w_max)
    d[BRAKE_MAX] = config.brakes.max_torque_nm
    d[M_NEUTRAL] = neutral_equivalent_mass_kg(config)                              # (3.172)
    d[KP] = params.kp_per_s
    d[KI] = params.ki_per_s2
    d[I_LIMIT] = params.integral_limit_m_per_s2
    d[PREVIEW] = params.preview_s
    d[LAUNCH_PREVIEW] = params.launch_preview_s
    d[BRAKE_BAND] = params.brake_band_n
    d[HOLD_BRAKE] = params.hold_brake
    d[MARGIN] = params.torque_margin
    d[DWELL] = params.shift_dwell_s
    d[N_LOOK] = len(np.arange(0.0, params.upshift_look_ahead_s + 1e-9, 0.5))
    d[DT_CTRL] = 1.0 / params.control_rate_hz
    d[STANDSTILL] = STANDSTILL_M_PER_S
    d[MOVING] = MOVING_TARGET_M_PER_S
    d[RESERVE] = UPSHIFT_RESERVE
    d[HEADROOM] = DOWNSHIFT_HEADROOM
    d[KICKDOWN_S] = KICKDOWN_WOT_S
    w_grid = _linspace_from_zero(w_max, N_SPEEDS)
    torque, wot, monotone = source_tables(p, tab, w_grid)
    d[MONOTONE] = 1.0 if monotone else 0.0
    v_top = w_max * veh.wheel_radius_m / min(min(ratio_list), 1e9) * 1.05 + 1.0
    v_grid = _linspace_from_zero(v_top, N_ROAD)
    road = np.empty(N_ROAD)
    fill_road_table(p, v_grid, road)
    return d, ratios, eta, w_grid, torque, wot, v_grid, road


def _linspace_from_zero(stop, num):
    """``np.linspace(0.0, stop, num)`` of a float ``stop`` and an int ``num`` >= 2, to the
    bit: numpy's own operations (``arange(num) * step``, ``step = (stop - 0.0) / (num - 1)``;
    a zero step, from a tiny ``stop``, divides then multiplies; ``+ 0.0``; the last sample
    ``stop``) without its Python around them (written for speed: 8 -> 2 us per grid warm,
    ~25 us after a drive loop; the driver's two grids per call)."""
    delta = float(stop) - 0.0
    div = num - 1
    y = np.arange(num, dtype=np.float64)
    step = delta / div
    if step == 0:
        y /= div
        y *= delta
    else:
        y *= step
    y += 0.0
    y[-1] = stop
    return y


def set_grade_force(d, grade_force_n):
    """The grade force (m g sin(atan(grade)), N) the control law adds to the road load."""
    d[GRADE_FORCE] = grade_force_n


guard_cache()   # the loop embeds the kernel: drop its cached code when the physics changed
