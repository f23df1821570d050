"""The numerical kernel: one fixed physics step of the whole vehicle.

The dynamics are assembled here from the components, each behind its own dispatch point:
road load (:mod:`~vehicle_longdyn.physics.road_load`), the body and axle loads
(:mod:`~vehicle_longdyn.physics.vehicle`), the torque source
(:mod:`~vehicle_longdyn.physics.sources`), the gearbox and clutch
(:mod:`~vehicle_longdyn.physics.gearbox`), the driveline losses
(:mod:`~vehicle_longdyn.physics.driveline`), the brakes (:mod:`~vehicle_longdyn.physics.brakes`)
and the tyre model (:mod:`~vehicle_longdyn.physics.tyres`). Everything is plain scalar Python
on flat float arrays (``p`` parameters, ``tab`` tables, ``s`` state; slots allocated by the
components, :mod:`~vehicle_longdyn.physics.layout`), compiled by numba when enabled.

Scheme (docs/model.md)
----------------------
* Body ``m v' = sum F_x - F_R`` (3.126) and one wheel equation per wheel group
  ``J w' = T_drive - T_brake - r sum F_x`` (3.136) are advanced together by a linearly
  implicit Euler step: tyre forces are linearised in (v, w) about the start of the step with
  the slip denominator frozen, so the stiff slip coupling is unconditionally stable at 1 ms
  and 10 ms. Destabilising (negative) tyre slopes past the peak stay explicit. The slip
  tyres' step is :mod:`~vehicle_longdyn.physics.slip_step`, the rigid tyre's
  :mod:`~vehicle_longdyn.physics.rigid_step`; this module assembles the step around them.
* Slip uses the kinematic definitions (3.10-3.11) with a floor ``V_EPS`` on the denominator
  (low-speed regularisation), and an optional first-order transient slip with relaxation
  length sigma updated implicitly, relaxing at ``max(|v|, |r w|, V_EPS) / sigma`` (so it never
  freezes at standstill), so |S| <= 1 always and nothing divides by zero at rest. The
  published slip is that slip, the one the tyre force is computed from: 0 at rest.
* An axle of n tyres gives ``n F(S, Fz / n)`` (the tyre coefficients describe one tyre).
* Brakes are Coulomb: a wheel group that would cross zero speed under braking locks, and a
  locked group stays locked while the torque that holds it is within the brake capacity.
* Actuators (:mod:`~vehicle_longdyn.physics.actuators`): the source and the friction brakes
  act on their pedals after a dead time and with a first-order lag (off by default).
* Standstill is explicit (Karnopp stick): at rest the vehicle stays exactly at rest while the
  external and drive forces are within what the brakes and static rolling resistance hold.
* Dry friction stops, never reverses: the brakes, the driveline's speed-independent drag and
  a negative source torque (engine braking, regeneration; either turning direction) act
  together as one Coulomb torque on the driven group; the driveline's viscous drag is
  implicit (:mod:`~vehicle_longdyn.physics.rigid_step`). No dissipative torque can add energy
  however light the wheels or large the torque.
* A tyre force the linearisation would carry past the tyre's peak is held at the peak for
  the step: no tyre pushes harder than its grip.
* Energy: every power term is evaluated with the step's mid-point speeds, which makes the
  discrete energy balance close to round-off; the terms accumulate in ``E_*``/``L_*``.
"""

from vehicle_longdyn.physics import actuators as AC
from vehicle_longdyn.physics import battery as BT
from vehicle_longdyn.physics import brakes as BR
from vehicle_longdyn.physics import driveline as DL
from vehicle_longdyn.physics import fuel as FU
from vehicle_longdyn.physics import gearbox as GB
from vehicle_longdyn.physics import road_load as RL
from vehicle_longdyn.physics import slip_step as SL
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics import tyres as TY
from vehicle_longdyn.physics import vehicle as VH
from vehicle_longdyn.physics.gearbox import driven_speed, finish_engine, gear_logic, gear_ratio
from vehicle_longdyn.physics.layout import guard_cache, jit, jit_inline, JIT_ENABLED  # noqa: F401
from vehicle_longdyn.physics.rigid_step import rigid_step, V_CAUGHT
from vehicle_longdyn.physics.slip_step import slip_step
from vehicle_longdyn.physics.sources import common as SC
from vehicle_longdyn.physics.sources import full_load_torque, LIMITER_START  # noqa: F401
from vehicle_longdyn.physics.sources import source_torque_in_step
from vehicle_longdyn.physics.state import empty_state  # noqa: F401 - re-exported
from vehicle_longdyn.physics.tyres import common as TC

V_STOP = 1e-3     # m/s, below this a decelerating vehicle with stopped wheels is at rest
# the road load is explicit while dt dF_R/dv <= STIFF_ROAD_LOAD m (a realistic car: ~1e-5);
# beyond (a 1 kg body in a 100 m/s wind) its speed slopes join the implicit step
STIFF_ROAD_LOAD = 0.1
V_EPS = SL.V_EPS   # re-exported: the slip step's constants (physics/slip_step.py)


@jit
def system_energy(p, s):
    """Kinetic + rotational energy of the state plus the accumulated potential energy, J."""
    r = p[VH.RADIUS]
    ig = p[GB.OUTPUT_INERTIA]
    nf = p[GB.FINAL_DRIVE]
    if p[TC.MODEL] == TY.RIGID_ID:
        # rigid tyre: both axles turn at v / r whatever the stored wheel speeds
        ke = 0.5 * p[VH.MASS] * s[ST.V] ** 2 \
            + 0.5 * (p[VH.INERTIA_FRONT] + p[VH.INERTIA_REAR] + ig * nf ** 2) \
            * (s[ST.V] / r) ** 2 + 0.5 * p[SC.INERTIA] * s[ST.WE] ** 2
        return ke + s[ST.E_POT]
    ke = 0.5 * p[VH.MASS] * s[ST.V] ** 2
    ke += 0.5 * p[VH.INERTIA_FRONT] * s[ST.WF] ** 2 + 0.5 * p[VH.INERTIA_REAR] * s[ST.WR] ** 2
    wc = driven_speed(p, s)
    ke += 0.5 * ig * (nf * wc) ** 2
    ke += 0.5 * p[SC.INERTIA] * s[ST.WE] ** 2
    return ke + s[ST.E_POT]


@jit_inline
def _drive(p, tab, s, throttle, brake, share_brake_nm, dt):
    """Wheel torque of the driven group, powertrain inertia seen there, source torque, n.

    ``throttle`` and ``brake`` are the pedals as the source sees them (after its dead time);
    the source torque follows its lag (:mod:`~vehicle_longdyn.physics.actuators`).
    """
    gear = int(s[ST.GEAR])
    n = gear_ratio(p, tab, gear)
    jpt = p[GB.OUTPUT_INERTIA] * p[GB.FINAL_DRIVE] ** 2
    if gear < 1 or s[ST.CLUTCH] == ST.CLUTCH_OPEN:
        if p[AC.SRC_TAU] > 0.0:           # the lag goes on while declutched
            AC.lag_source(p, tab, s, source_torque_in_step(p, tab, s, throttle, 0.0, s[ST.WE],
                                                           0.0, 0.0),
                          s[ST.WE], dt)
        return 0.0, jpt, 0.0, 0.0
    if s[ST.CLUTCH] == ST.CLUTCH_SLIP:
        tc = max(AC.lag_source(p, tab, s, source_torque_in_step(p, tab, s, throttle, 0.0,
                                                                p[SC.LAUNCH], n, 0.0),
                               p[SC.LAUNCH], dt), 0.0)
        return DL.wheel_torque(p, tab, gear, n, tc, driven_speed(p, s)), jpt, tc, n
    wc = driven_speed(p, s)
    we = n * wc
    te = AC.lag_source(p, tab, s, source_torque_in_step(p, tab, s, throttle, brake, we, n,
                                                        share_brake_nm), we, dt)
    if p[BT.ACTIVE] > 0.5:       # battery limits (the full-load torque only where they apply)
        te = BT.limit_torque(p, tab, s, te, we, full_load_torque(p, tab, we))
    return DL.wheel_torque(p, tab, gear, n, te, wc), jpt + p[SC.INERTIA] * n * n, te, n


@jit
def _hold(p, tw, cap_brake_nm, fz_f, fz_r, cth, sth):
    """Karnopp stick test at rest: can brakes + static rolling resistance hold the car?"""
    r = p[VH.RADIUS]
    _, f_aero, f_grade = RL.forces(p, 0.0, cth, sth)
    f_ext = -(f_aero + f_grade)                      # forward positive
    if abs(tw) > cap_brake_nm:
        return False, 0.0
    cap = p[RL.A_N] * cth                            # static rolling resistance
    grip = min(cap_brake_nm / r, TY.axle_peak(p, fz_f, p[VH.TYRES_FRONT])
               + TY.axle_peak(p, fz_r, p[VH.TYRES_REAR]))
    net = f_ext + tw / r
    if abs(net) <= cap + grip:
        return True, -f_ext
    return False, 0.0


@jit_inline
def road_terms(p, grade):
    """What a step takes of the grade: ``(cos theta, sin theta, static front load, static
    rear load)`` (3.35, :func:`~vehicle_longdyn.physics.vehicle.static_loads`), a function
    of the grade alone. :func:`run` takes it once per input sample, not once per step: a
    held grade then costs no square root and two divisions per step (issue 13: the same
    numbers; bench_physics 0.986 of the session's start, within the VM's noise: those ran
    beside the step's longest path, the tyres' libm chain)."""
    cth, sth = RL.grade_cos_sin(grade)            # (3.35)
    fz_f, fz_r = VH.static_loads(p, cth, sth)
    return cth, sth, fz_f, fz_r


@jit
def step(p, tab, s, throttle, brake, gear_cmd, grade, dt):
    """Advance the state ``s`` by one physics step ``dt`` (s) under the given inputs.

    The motion first (:func:`_step_motion`), then the source side of the energy: the work the
    engine or motor did over the step at its mean speed is booked by the fuel model
    (:mod:`~vehicle_longdyn.physics.fuel`) or the battery
    (:mod:`~vehicle_longdyn.physics.battery`), whichever the powertrain has. A compiled call
    of :func:`step_on` (:func:`_step_inline`, whose code :func:`run` has inlined instead).
    """
    step_on(p, tab, s, throttle, brake, gear_cmd, road_terms(p, grade), dt)


@jit
def step_on(p, tab, s, throttle, brake, gear_cmd, road, dt):
    """:func:`step` on a grade given by its :func:`road_terms` ``road``: for a caller that
    holds the grade over many steps (the stepper) and takes them once."""
    _step_inline(p, tab, s, throttle, brake, gear_cmd, road, dt)


@jit_inline
def _step_inline(p, tab, s, throttle, brake, gear_cmd, road, dt):
    """:func:`step_on`'s body, inlined into :func:`run`'s loop (its only other caller): a call
    of the step passed its three arrays as 21 machine words and 5 scalars, mostly on the
    stack, and saved and restored six registers and a 1.8 kB frame per step (issue 13:
    bench_physics 1.06x). The other callers (``advance``, the error-controlled stepper, the
    driver) call :func:`step_on`, so the step's code is compiled twice, not once per
    caller."""
    e_src0 = s[ST.E_SRC]
    we0 = s[ST.WE]
    # the source's mean speed over the motion: from the end speed the motion booked its work
    # at, not the speed a stop inside the step sets afterwards (a locked motor caught at rest
    # ends at 0, so 0.5 we0 made work / (w dt) a mean torque of 1e6 N m at a launch the stop
    # caught: a 31.6 GW battery power and 381 MJ of motor loss on one EV UDDS run)
    w_end = _step_motion(p, tab, s, throttle, brake, gear_cmd, road, dt)
    work = s[ST.E_SRC] - e_src0
    w_mean = 0.5 * (we0 + w_end)
    # each books only for its powertrain (asked here: a call that returns at once is not free)
    if p[FU.MODEL] >= 0.5:
        FU.book(p, tab, s, AC.source_throttle(p, s, min(max(throttle, 0.0), 1.0)), w_mean,
                work, dt)
    if p[BT.ACTIVE] >= 0.5:
        BT.book(p, tab, s, s[ST.TE], w_mean, work, dt)


@jit_inline
def _step_motion(p, tab, s, throttle, brake, gear_cmd, road, dt):
    """The motion over one step: gears, loads, brakes, drive, body and wheels, stopping.

    Returns the engine (motor) speed at the end of the motion, before a stop inside the step
    zeroes a locked driveline: the speed the step's source work was booked at."""
    cth, sth, fzs_f, fzs_r = road
    throttle = min(max(throttle, 0.0), 1.0)
    brake = min(max(brake, 0.0), 1.0)
    r = p[VH.RADIUS]
    s[ST.NSTEP] += 1.0
    # the pedals as each actuator sees them, after its dead time
    throttle, brake_src, brake = AC.delayed_pedals(p, s, throttle, brake, dt)

    gear_logic(p, tab, s, gear_cmd, throttle, dt)

    fz_f, fz_r = VH.axle_loads(p, fzs_f, fzs_r, s[ST.ACCEL])
    s[ST.FZF] = fz_f
    s[ST.FZR] = fz_r
    # the slip tyres' forces at the step's start, first: their libm chains are the step's
    # longest path (slip_step.tyre_start_pair; nothing below changes what they read)
    if p[TC.MODEL] != TY.RIGID_ID:
        start_f, start_r = SL.tyre_start_pair(p, s, fz_f, fz_r, dt)
    else:
        start_f = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        start_r = start_f

    bf, br = BR.split(p, AC.brake_torque(p, s, brake, dt))
    b_driven, b_other = VH.split_brakes(p, bf, br)
    tw, jpt, tsrc, n = _drive(p, tab, s, throttle, brake_src, b_driven, dt)
    if p[SC.BLENDS_BRAKE] > 0.5 and tsrc < 0.0 and brake_src > 0.0:
        # regeneration replaces friction braking on the driven wheels
        b_driven = max(b_driven + tw, 0.0)
    s[ST.TE] = tsrc

    ja, jo = VH.axle_inertias(p)
    v = s[ST.V]

    # ---- standstill (Karnopp stick) ----
    if s[ST.STUCK] > 0.5:
        held, fx = _hold(p, tw, b_driven + b_other, fz_f, fz_r, cth, sth)
        if held:
            _set_holding(s, fx, fz_f, fz_r)
            finish_engine(p, tab, s)
            return s[ST.WE]
        s[ST.STUCK] = 0.0

    # ---- resistive forces (explicit) ----
    f_rr, f_aero, f_grade = RL.forces(p, v, cth, sth)
    f_res = f_rr + f_aero + f_grade                              # (3.37)
    k_rr, k_aero = RL.slopes(p, v, cth)
    if dt * (k_rr + k_aero) <= STIFF_ROAD_LOAD * p[VH.MASS]:
        k_rr = 0.0
        k_aero = 0.0

    # a step from rest: the static rolling resistance (f_rr is 0 at v = 0) as dry friction
    a_rest = p[RL.A_N] * cth if v == 0.0 else 0.0
    if p[TC.MODEL] == TY.RIGID_ID:
        rigid_step(p, tab, s, dt, tw, jpt, ja + jo, b_driven + b_other, f_res, f_rr, f_aero,
                   f_grade, tsrc, n, k_rr, k_aero, a_rest)
    else:
        slip_step(p, tab, s, dt, tw, jpt, ja, jo, b_driven, b_other, fz_f, fz_r, f_res, f_rr,
                  f_aero, f_grade, tsrc, n, k_rr, k_aero, a_rest, start_f, start_r)

    # ---- coming to rest ----
    v1 = s[ST.V]
    r_wf = abs(s[ST.WF]) * r
    r_wr = abs(s[ST.WR]) * r
    crossed = v != 0.0 and v1 * v < 0.0
    creeping = abs(v1) < V_STOP and abs(v1) < abs(v) and r_wf < V_STOP and r_wr < V_STOP
    stopped = False
    w_end = 0.0
    if (crossed or creeping) and r_wf < V_CAUGHT and r_wr < V_CAUGHT:
        if crossed:
            # it stops inside the step: travel only up to the zero crossing (the step's
            # mid-point distance would run backwards past it)
            s[ST.X] += 0.5 * v * dt * (v / (v - v1)) - 0.5 * (v + v1) * dt
        finish_engine(p, tab, s)          # the engine at the wheels' end speed before booking
        w_end = s[ST.WE]
        stopped = True
        ke = system_energy(p, s)
        s[ST.V] = 0.0
        s[ST.WF] = 0.0
        s[ST.WR] = 0.0
        if s[ST.CLUTCH] == ST.CLUTCH_LOCKED:
            s[ST.WE] = 0.0
        s[ST.L_STOP] += ke - system_energy(p, s)
        s[ST.SLIPF] = 0.0                  # at rest: no slip, by definition
        s[ST.SLIPR] = 0.0
        held, fx = _hold(p, tw, b_driven + b_other, fz_f, fz_r, cth, sth)
        if held:
            s[ST.STUCK] = 1.0
            s[ST.STF] = 0.0
            s[ST.STR] = 0.0
            _set_holding(s, fx, fz_f, fz_r)
    finish_engine(p, tab, s)
    if not stopped:
        w_end = s[ST.WE]
    return w_end


@jit
def _set_holding(s, fx, fz_f, fz_r):
    """At rest and held: the ground force ``fx`` that holds the car, split by axle load."""
    s[ST.FXF] = fx * (fz_f / max(fz_f + fz_r, 1e-9))
    s[ST.FXR] = fx - s[ST.FXF]
    s[ST.SLIPF] = 0.0
    s[ST.SLIPR] = 0.0
    s[ST.ACCEL] = 0.0


@jit
def advance(p, tab, s, throttle, brake, gear_cmd, grade, dt, n_steps):
    """Hold the inputs for ``n_steps`` physics steps (the grade's :func:`road_terms` taken
    once)."""
    road = road_terms(p, grade)
    for _ in range(n_steps):
        step_on(p, tab, s, throttle, brake, gear_cmd, road, dt)


N_OUT = 21  # time, speed, wheel_speed, tractive_force, slip, engine_speed, gear, distance,
#            acceleration, front_wheel_speed, rear_wheel_speed, fuel_rate_g_per_s, fuel_g,
#            battery_power_w, battery_soc, front/rear slip, front/rear tyre force,
#            front/rear normal load
# The output block is channel-major, ``out[channel, row]`` (shape ``(N_OUT, rows)``): each
# channel's samples are contiguous, so every result field is a view of one row of the block.


@jit_inline
def channels(p, s, dt):
    """The output channels of the state, in :func:`record`'s order (:data:`N_OUT` floats):
    the one place a channel's value is read off the state (the stepper's rows inside a macro
    step take theirs from it too)."""
    d = p[VH.DRIVEN]
    if d > 0.5 and d < 1.5:
        wheel = s[ST.WR]
        slip = s[ST.SLIPR]
    else:
        wheel = s[ST.WF]
        slip = s[ST.SLIPF]
        if d > 1.5 and abs(s[ST.SLIPR]) > abs(s[ST.SLIPF]):
            slip = s[ST.SLIPR]
    gear = s[ST.GEAR] if s[ST.CLUTCH] != ST.CLUTCH_OPEN else 0.0
    return (s[ST.NSTEP] * dt, s[ST.V], wheel, s[ST.FXF] + s[ST.FXR], slip, s[ST.WE], gear,
            s[ST.X], s[ST.ACCEL], s[ST.WF], s[ST.WR], s[FU.RATE_G_PER_S], s[FU.MASS_G],
            s[BT.POWER_W], s[BT.SOC], s[ST.SLIPF], s[ST.SLIPR], s[ST.FXF], s[ST.FXR],
            s[ST.FZF], s[ST.FZR])


@jit
def record(p, s, dt, out, k):
    """Write output sample ``k`` (column ``k`` of the channel-major block) from the state
    (:func:`channels`)."""
    v = channels(p, s, dt)
    out[0, k] = v[0]
    out[1, k] = v[1]
    out[2, k] = v[2]
    out[3, k] = v[3]
    out[4, k] = v[4]
    out[5, k] = v[5]
    out[6, k] = v[6]
    out[7, k] = v[7]
    out[8, k] = v[8]
    out[9, k] = v[9]
    out[10, k] = v[10]
    out[11, k] = v[11]
    out[12, k] = v[12]
    out[13, k] = v[13]
    out[14, k] = v[14]
    out[15, k] = v[15]
    out[16, k] = v[16]
    out[17, k] = v[17]
    out[18, k] = v[18]
    out[19, k] = v[19]
    out[20, k] = v[20]


@jit
def run(p, tab, s, t_in, thr_in, brk_in, gear_in, grade_in, dt, n_steps, out_every, out):
    """Simulate ``n_steps`` with zero-order-hold inputs; a sample every ``out_every`` steps
    into the channel-major ``out`` (:func:`record`).

    Sample 0 is the initial state; returns the number of samples written. The grade's
    :func:`road_terms` are taken when the input sample changes (the step's ``road``).
    """
    j = 0
    n_in = t_in.shape[0]
    record(p, s, dt, out, 0)
    k = 1
    t0 = s[ST.NSTEP] * dt
    left = out_every           # steps to the next row (a count down, no division per step)
    j_road = -1                # the input sample whose grade ``road`` is of
    road = (1.0, 0.0, 0.0, 0.0)
    for i in range(n_steps):
        t = t0 + i * dt
        while j + 1 < n_in and t_in[j + 1] <= t + 1e-9:
            j += 1
        if j != j_road:
            road = road_terms(p, grade_in[j])
            j_road = j
        _step_inline(p, tab, s, thr_in[j], brk_in[j], gear_in[j], road, dt)
        left -= 1
        if left == 0:
            left = out_every
            if k < out.shape[1]:
                record(p, s, dt, out, k)
                k += 1
    return k


guard_cache()   # every compiled component is imported by now: drop stale machine code
