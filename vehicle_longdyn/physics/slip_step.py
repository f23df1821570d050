"""The step of the slip tyres: body and wheel groups, linearly implicit Euler.

Split from :mod:`~vehicle_longdyn.physics.kernel` (which assembles the step, docs/model.md): the
tyre forces linearised in (v, w) about the start of the step with the slip denominator frozen
(:func:`_tyre_lin`, with the transient slip of relaxation length sigma), the coupled implicit
solve of the body and the wheel groups with Coulomb brake locking (:func:`_slip_solve`), the
driveline's dry and viscous drag and an absorbing source as dry friction
(:func:`_solve_driven`), a tyre force held at its peak, the implicit rev limiter, and the
energy booking of the step (:func:`slip_step`).
"""

import math

from vehicle_longdyn.physics import brakes as BR
from vehicle_longdyn.physics import driveline as DL
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics import tyres as TY
from vehicle_longdyn.physics import vehicle as VH
from vehicle_longdyn.physics.layout import jit, jit_inline
from vehicle_longdyn.physics.rigid_step import (book_road_and_source, crossing_fraction,
                                                dry_and_viscous, dry_share, engaged_drag,
                                                rolling_static_part, V_CAUGHT)
from vehicle_longdyn.physics.sources import common as SC
from vehicle_longdyn.physics.sources import source_torque
from vehicle_longdyn.physics.tyres import common as TC

V_EPS = 0.5       # m/s, floor of the slip denominator (low-speed regularisation)
V_RELAX = 3.0     # m/s, below this the relaxation length shrinks with the speed
SIGMA_MIN = 0.01  # m, ... down to this (a lag of a few steps keeps 10 ms steps stable)
J_MIN = VH.J_MIN


@jit_inline
def _tyre_lin(p, s, idx_st, w, v, fz, n_tyres, dt, j_wheel, mode):
    """Tyre force linearised about the step start: F0, dF/dw, dF/dv, relaxed slip weights.

    ``j_wheel`` is the inertia of the wheel group the axle belongs to: near and past the
    peak, where the tangent falls below the chord to zero slip, the chord ``F0 / S`` is used
    instead when the tangent's explicit force would turn that wheel round within the step
    (``dt r^2 (F0 / S) / (den J) > 1``: a light wheel on a stiff tyre). ``mode`` 0: the
    relaxed slip; 1: the kinematic slip itself (no lag); 2: that on the chord (see
    :func:`slip_step`).
    """
    return _tyre_slopes(p, tyre_start(p, s, idx_st, w, v, fz, n_tyres, dt, mode), dt,
                        j_wheel, mode)


@jit_inline
def tyre_start(p, s, idx_st, w, v, fz, n_tyres, dt, mode):
    """The tyre model's part of :func:`_tyre_lin`: ``(F0, dF/dS, S, cw, ds, den)``, the
    axle's force and slope at the (relaxed) slip ``S`` of the step's start, the relaxed slip's
    weights and the slip denominator (:func:`_relaxed_slip`)."""
    st, cw, ds, den = _relaxed_slip(p, s, idx_st, w, v, dt, mode)
    f0, dfds = TY.axle_force_slope(p, st, fz, n_tyres)
    return f0, dfds, st, cw, ds, den


@jit_inline
def tyre_start_pair(p, s, fz_f, fz_r, dt):
    """:func:`tyre_start` of the front and the rear axle (relaxed slips, mode 0), the two
    axles' tyre forces taken together (``tyres.axle_pair_force_slope``: the Magic Formula's
    two libm chains overlap). It reads the state
    only (the start's speeds and relaxed slips), so the kernel evaluates it as soon as the
    axle loads are known, ahead of the drive and the road load: those chains are the longest
    path of a step, and started first the rest of the step runs in their shadow (issue 13);
    the same operations on the same numbers as :func:`tyre_start`."""
    v = s[ST.V]
    st_f, cw_f, ds_f, den_f = _relaxed_slip(p, s, ST.STF, s[ST.WF], v, dt, 0)
    st_r, cw_r, ds_r, den_r = _relaxed_slip(p, s, ST.STR, s[ST.WR], v, dt, 0)
    f0_f, dfds_f, f0_r, dfds_r = TY.axle_pair_force_slope(p, st_f, fz_f, p[VH.TYRES_FRONT],
                                                          st_r, fz_r, p[VH.TYRES_REAR])
    return (f0_f, dfds_f, st_f, cw_f, ds_f, den_f), (f0_r, dfds_r, st_r, cw_r, ds_r, den_r)


@jit_inline
def _relaxed_slip(p, s, idx_st, w, v, dt, mode):
    """The slip the tyre force is taken at, ``(S, cw, ds, den)``: the kinematic slip with the
    regularised denominator ``den`` (``ds`` 0 where it is held at +-1) relaxed with weight
    ``cw`` towards the stored transient slip ``s[idx_st]`` (``mode`` 0; 1 and 2: the kinematic
    slip itself, see :func:`_tyre_lin`)."""
    r = p[VH.RADIUS]
    rw = r * w
    den = max(abs(rw), abs(v), V_EPS)
    s_kin = (rw - v) / den
    ds = 1.0
    if s_kin > 1.0:
        s_kin = 1.0
        ds = 0.0
    elif s_kin < -1.0:
        s_kin = -1.0
        ds = 0.0
    sigma = p[TC.RELAXATION_LENGTH]
    vel = max(abs(v), abs(rw))
    k = 0.0
    if sigma > 0.0:
        # low-speed treatment: the relaxation length shrinks with the square of the speed below
        # V_RELAX, so the transient slip tends to the steady one at rest instead of building a
        # lag (and a lightly damped wheel oscillation) that no real tyre shows there
        if vel < V_RELAX:
            sigma = max(sigma * (vel / V_RELAX) ** 2, min(sigma, SIGMA_MIN))
        k = dt * max(vel, V_EPS) / sigma
    if mode == 0 and sigma > 0.0 and k < 1e300:
        inv = 1.0 / (1.0 + k)
        cw = k * inv
        st = (s[idx_st] + k * s_kin) * inv
    else:
        # no relaxation, or a length so short (5e-324 m) that it relaxes within any step
        cw = 1.0
        st = s_kin
    return st, cw, ds, den


@jit_inline
def _tyre_slopes(p, start, dt, j_wheel, mode):
    """:func:`_tyre_lin` from :func:`tyre_start`'s ``start``: the chord near and past the
    peak, the slopes in (w, v)."""
    f0, dfds, st, cw, ds, den = start
    r = p[VH.RADIUS]
    if f0 * st > 0.0 and dfds < f0 / st and \
            (mode == 2 or dt * (f0 / st) * cw * ds * r * r > den * j_wheel):
        dfds = f0 / st
    dfds = max(dfds, 0.0)        # slopes past the peak stay explicit
    kv = -dfds * cw * ds / den
    return f0, -kv * r, kv, st, cw, ds, den


@jit
def _slip_solve(m, r, dt, tw, f_res, awd, w0, w1, j0, j1, g0_f0, g0_kw, g0_kv, g1_f0, g1_kw,
                g1_kv, caps0, caps1):
    """:func:`_slip_solve_inline` as a compiled call (the step's rarer solves)."""
    return _slip_solve_inline(m, r, dt, tw, f_res, awd, w0, w1, j0, j1, g0_f0, g0_kw, g0_kv,
                              g1_f0, g1_kw, g1_kv, caps0, caps1)


@jit_inline
def _slip_solve_inline(m, r, dt, tw, f_res, awd, w0, w1, j0, j1, g0_f0, g0_kw, g0_kv, g1_f0,
                       g1_kw, g1_kv, caps0, caps1):
    """The linearly implicit step of body and wheel groups for a drive torque ``tw`` at the
    driven wheels: (dv, dw0, dw1, tb0, tb1), with Coulomb brake locking. Affine in ``tw`` as
    long as no wheel group changes between locked and turning."""
    lock0 = w0 == 0.0 and caps0 > 0.0
    lock1 = (w1 == 0.0 and caps1 > 0.0) or awd
    tb0 = caps0 * (1.0 if w0 > 0.0 else (-1.0 if w0 < 0.0 else 0.0))
    tb1 = caps1 * (1.0 if w1 > 0.0 else (-1.0 if w1 < 0.0 else 0.0))
    no_relock0 = False
    no_relock1 = False
    dv = 0.0
    dw0 = 0.0
    dw1 = 0.0
    for _ in range(4):
        if lock0:
            a0, b0 = -w0, 0.0
        else:
            den0 = j0 / dt + r * g0_kw
            a0 = (tw - tb0 - r * g0_f0) / den0
            b0 = -r * g0_kv / den0
        if lock1:
            a1, b1 = -w1, 0.0
        else:
            den1 = j1 / dt + r * g1_kw
            a1 = (-tb1 - r * g1_f0) / den1
            b1 = -r * g1_kv / den1
        if awd:
            a1, b1 = 0.0, 0.0
        coef = m / dt - g0_kv - g1_kv - g0_kw * b0 - g1_kw * b1
        rhs = g0_f0 + g1_f0 - f_res + g0_kw * a0 + g1_kw * a1
        dv = rhs / coef
        dw0 = a0 + b0 * dv
        dw1 = a1 + b1 * dv
        changed = False
        # a braked wheel that would reverse locks instead (Coulomb brake)
        if not lock0 and caps0 > 0.0 and w0 != 0.0 and (w0 + dw0) * w0 < 0.0 and not no_relock0:
            lock0 = True
            changed = True
        if not awd and not lock1 and caps1 > 0.0 and w1 != 0.0 and (w1 + dw1) * w1 < 0.0 \
                and not no_relock1:
            lock1 = True
            changed = True
        # a locked wheel stays locked only while the brake can hold it
        if lock0:
            lock0, tb0 = BR.hold_locked(tw - r * (g0_f0 + g0_kw * a0 + g0_kv * dv)
                                        + j0 * w0 / dt, caps0)
            if not lock0:
                no_relock0 = True
                changed = True
        if lock1 and not awd:
            lock1, tb1 = BR.hold_locked(-r * (g1_f0 + g1_kw * a1 + g1_kv * dv)
                                        + j1 * w1 / dt, caps1)
            if not lock1:
                no_relock1 = True
                changed = True
        if not changed:
            break
    if awd:
        dw1 = dw0
        tb1 = 0.0
    return dv, dw0, dw1, tb0, tb1


@jit
def _groups(d, f0f, kwf, kvf, f0r, kwr, kvr):
    """Tyre terms of group 0 (driven) and group 1 (the other axle, none with all-wheel
    drive) from the front and rear axles' linearised forces."""
    if d < 0.5:
        return f0f, kwf, kvf, f0r, kwr, kvr
    if d < 1.5:
        return f0r, kwr, kvr, f0f, kwf, kvf
    return f0f + f0r, kwf + kwr, kvf + kvr, 0.0, 0.0, 0.0


@jit
def _axle_forces(d, f0f, kwf, kvf, f0r, kwr, kvr, dv, dw0, dw1):
    """Front and rear tyre forces applied over the step by the linearised model."""
    if d < 0.5:
        return f0f + kwf * dw0 + kvf * dv, f0r + kwr * dw1 + kvr * dv
    if d < 1.5:
        return f0f + kwf * dw1 + kvf * dv, f0r + kwr * dw0 + kvr * dv
    return f0f + kwf * dw0 + kvf * dv, f0r + kwr * dw0 + kvr * dv


@jit_inline
def _solve_driven_inline(m, r, dt, tw, drag_d, drag_k, f_res, awd, w0, w1, j0, j1, g0_f0,
                         g0_kw, g0_kv, g1_f0, g1_kw, g1_kv, b_d, b_o):
    """:func:`_solve_driven` inlined with its solve (:func:`_slip_solve_inline`): the first
    solve of every step (:func:`slip_step`'s loop), where a compiled call passed 20 numbers
    and returned 8 through memory and spilled every live register around it (issue 13)."""
    t_in, c_dry, c_src = dry_and_viscous(tw, drag_d, drag_k, w0)
    dv, dw0, dw1, tb0, tb1 = _slip_solve_inline(m, r, dt, t_in, f_res, awd, w0, w1,
                                                j0 + drag_k * dt, j1, g0_f0, g0_kw, g0_kv,
                                                g1_f0, g1_kw, g1_kv, b_d + c_dry + c_src, b_o)
    return dv, dw0, dw1, tb0, tb1, t_in, c_dry, c_src


@jit
def _solve_driven(m, r, dt, tw, drag_d, drag_k, f_res, awd, w0, w1, j0, j1, g0_f0, g0_kw,
                  g0_kv, g1_f0, g1_kw, g1_kv, b_d, b_o):
    """:func:`_slip_solve` for a drive torque ``tw`` in the driveline's form (drag included):
    the viscous drag implicit (inertia ``K dt``), the dry drag and an absorbing source torque
    as dry friction with the brakes
    (:func:`~vehicle_longdyn.physics.rigid_step.dry_and_viscous`). Returns the solution and
    ``(t_in, c_dry, c_src)``."""
    t_in, c_dry, c_src = dry_and_viscous(tw, drag_d, drag_k, w0)
    dv, dw0, dw1, tb0, tb1 = _slip_solve(m, r, dt, t_in, f_res, awd, w0, w1, j0 + drag_k * dt,
                                         j1, g0_f0, g0_kw, g0_kv, g1_f0, g1_kw, g1_kv,
                                         b_d + c_dry + c_src, b_o)
    return dv, dw0, dw1, tb0, tb1, t_in, c_dry, c_src


@jit_inline
def slip_step(p, tab, s, dt, tw, jpt, ja, jo, b_d, b_o, fz_f, fz_r, f_res, f_rr, f_aero,
              f_grade, tsrc, n, k_rr, k_aero, a_rest, start_f, start_r):
    """Body + wheel groups with slip tyres (any registered model), linearly implicit Euler.

    A tyre force the linearisation carries past the tyre's peak (a huge torque step, a stiff
    tyre on a light wheel) is held at the peak for the step (re-solved with that axle's force
    constant): no tyre pushes harder than its grip. A step that turns the car round with a
    force whose slip has the opposite sign of the axle's kinematic slip at the end of the step
    (a relaxed slip lagging through zero, or a sliding force with no slope carrying the slip
    velocity through zero) makes the tyre drive the car against its own slip, energy from
    nowhere (a 5 kg car rolled back at 0.05 m/s, pushed by its spinning rear wheels): that
    axle is re-solved on its kinematic slip without lag, and if the force still opposes the
    slip at the end, on the chord ``F0 / S``, which tends to zero with the slip. ``k_rr``,
    ``k_aero``: the road load's speed slopes taken implicitly (0: explicit), as mass ``dt k``
    of the body. ``a_rest``: the static rolling resistance ``A cos(theta)`` of a step that
    starts at rest (``f_rr`` is 0 there, sgn 0): it acts on the body against the motion the
    step starts, or holds the body if it stops that motion. ``start_f``, ``start_r``: each
    axle's :func:`tyre_start` at the step's start (relaxed slip, mode 0).
    """
    m = p[VH.MASS] + dt * (k_rr + k_aero)
    r = p[VH.RADIUS]
    d = p[VH.DRIVEN]
    v = s[ST.V]
    awd = d > 1.5
    # group 0 = driven, group 1 = the other axle (absent with all-wheel drive)
    if d < 0.5:
        w0, w1 = s[ST.WF], s[ST.WR]
    elif d < 1.5:
        w0, w1 = s[ST.WR], s[ST.WF]
    else:
        w0, w1 = s[ST.WF], s[ST.WF]
    j0 = max(ja + jpt, J_MIN)
    j1 = max(jo, J_MIN)
    drag_d, drag_k = engaged_drag(p, tab, s, n)
    j_front = j1 if d > 0.5 and d < 1.5 else j0
    j_rear = j0 if d > 0.5 else j1
    f0f, kwf, kvf, stf, cwf, dsf, denf = _tyre_slopes(p, start_f, dt, j_front, 0)
    f0r, kwr, kvr, str_, cwr, dsr, denr = _tyre_slopes(p, start_r, dt, j_rear, 0)
    peak_f = TY.axle_peak(p, fz_f, p[VH.TYRES_FRONT])
    peak_r = TY.axle_peak(p, fz_r, p[VH.TYRES_REAR])
    mode_f = 0
    mode_r = 0
    for _ in range(7):
        g0_f0, g0_kw, g0_kv, g1_f0, g1_kw, g1_kv = _groups(d, f0f, kwf, kvf, f0r, kwr, kvr)
        dv, dw0, dw1, tb0, tb1, t_in, c_dry, c_src = _solve_driven_inline(
            m, r, dt, tw, drag_d, drag_k, f_res, awd, w0, w1, j0, j1, g0_f0, g0_kw, g0_kv,
            g1_f0, g1_kw, g1_kv, b_d, b_o)
        over = False
        # the car turned round by a force against the axle's own slip at the step's end: the
        # kinematic slip instead
        if (v + dv) * v < 0.0:
            dwf = dw1 if d > 0.5 and d < 1.5 else dw0
            dwr = dw0 if d > 0.5 else dw1
            if mode_f < 2 and stf * (r * (s[ST.WF] + dwf) - v - dv) < 0.0:
                mode_f += 1
                over = True
                f0f, kwf, kvf, stf, cwf, dsf, denf = _tyre_lin(
                    p, s, ST.STF, s[ST.WF], v, fz_f, p[VH.TYRES_FRONT], dt, j_front, mode_f)
            if mode_r < 2 and str_ * (r * (s[ST.WR] + dwr) - v - dv) < 0.0:
                mode_r += 1
                over = True
                f0r, kwr, kvr, str_, cwr, dsr, denr = _tyre_lin(
                    p, s, ST.STR, s[ST.WR], v, fz_r, p[VH.TYRES_REAR], dt, j_rear, mode_r)
            if over:
                continue
        fxf, fxr = _axle_forces(d, f0f, kwf, kvf, f0r, kwr, kvr, dv, dw0, dw1)
        if abs(fxf) > peak_f and (kwf != 0.0 or kvf != 0.0):
            f0f, kwf, kvf = math.copysign(peak_f, fxf), 0.0, 0.0
            over = True
        if abs(fxr) > peak_r and (kwr != 0.0 or kvr != 0.0):
            f0r, kwr, kvr = math.copysign(peak_r, fxr), 0.0, 0.0
            over = True
        if not over:
            break
    g0_f0, g0_kw, g0_kv, g1_f0, g1_kw, g1_kv = _groups(d, f0f, kwf, kvf, f0r, kwr, kvr)
    if over:
        dv, dw0, dw1, tb0, tb1, t_in, c_dry, c_src = _solve_driven(
            m, r, dt, tw, drag_d, drag_k, f_res, awd, w0, w1, j0, j1, g0_f0, g0_kw, g0_kv,
            g1_f0, g1_kw, g1_kv, b_d, b_o)
    if a_rest > 0.0 and v == 0.0 and dv != 0.0:
        # from rest: the static rolling resistance against the motion the step starts; if it
        # stops that motion it holds the body (dv affine in the resistance: dv = 0)
        f_try = f_res + math.copysign(a_rest, dv)
        c = _solve_driven(m, r, dt, tw, drag_d, drag_k, f_try, awd, w0, w1, j0, j1, g0_f0,
                          g0_kw, g0_kv, g1_f0, g1_kw, g1_kv, b_d, b_o)
        if c[0] * dv <= 0.0 and c[0] != dv:
            f_try = f_res + (f_try - f_res) * (dv / (dv - c[0]))
            c = _solve_driven(m, r, dt, tw, drag_d, drag_k, f_try, awd, w0, w1, j0, j1,
                              g0_f0, g0_kw, g0_kv, g1_f0, g1_kw, g1_kv, b_d, b_o)
        dv, dw0, dw1, tb0, tb1, t_in, c_dry, c_src = c
        f_rr += f_try - f_res
        f_res = f_try
    if v != 0.0 and (v + dv) * v < 0.0 and \
            max(abs(r * (w0 + dw0)), abs(r * (w1 + dw1))) >= V_CAUGHT:
        # turned round and not caught by the stop: the rolling resistance's static part
        # (dry friction on the body) acts against the new direction after the crossing, its
        # mean over the step; if that no longer turns the car, it holds the body at the
        # crossing (dv affine in the resistance: interpolated to v + dv = 0)
        a_rr = rolling_static_part(p, v, f_rr)
        if a_rr != 0.0:
            f_mean = f_res - a_rr + a_rr * crossing_fraction(v, dv)
            c = _solve_driven(m, r, dt, tw, drag_d, drag_k, f_mean, awd, w0, w1, j0, j1,
                              g0_f0, g0_kw, g0_kv, g1_f0, g1_kw, g1_kv, b_d, b_o)
            if (v + c[0]) * v >= 0.0 and c[0] != dv:
                f_mean = f_res + (f_mean - f_res) * ((-v - dv) / (c[0] - dv))
                c = _solve_driven(m, r, dt, tw, drag_d, drag_k, f_mean, awd, w0, w1, j0, j1,
                                  g0_f0, g0_kw, g0_kv, g1_f0, g1_kw, g1_kv, b_d, b_o)
            dv, dw0, dw1, tb0, tb1, t_in, c_dry, c_src = c
            f_rr += f_mean - f_res
            f_res = f_mean
    w_lim = p[SC.MAX_SPEED]
    if n > 0.0 and s[ST.CLUTCH] == ST.CLUTCH_LOCKED and n * (w0 + dw0) > w_lim:
        # implicit rev limiter: the fuel cut (closed-throttle torque) or, if that already
        # holds the engine below its limit, the drive torque that ends the step exactly at it
        gear = int(s[ST.GEAR])
        t_cut = source_torque(p, tab, 0.0, 0.0, n * w0, n, 0.0)
        tw_cut = DL.wheel_torque(p, tab, gear, n, t_cut, w0)
        if tw_cut < tw:
            c = _solve_driven(m, r, dt, tw_cut, drag_d, drag_k, f_res, awd, w0, w1, j0, j1,
                              g0_f0, g0_kw, g0_kv, g1_f0, g1_kw, g1_kv, b_d, b_o)
            we_cut = n * (w0 + c[1])
            if we_cut >= w_lim:
                tw, tsrc = tw_cut, t_cut
                dv, dw0, dw1, tb0, tb1, t_in, c_dry, c_src = c
            else:
                lam = (w_lim - we_cut) / (n * (w0 + dw0) - we_cut)
                tw = tw_cut + lam * (tw - tw_cut)
                tsrc = DL.source_torque_for(p, tab, gear, n, tw, w0)
                dv, dw0, dw1, tb0, tb1, t_in, c_dry, c_src = _solve_driven(
                    m, r, dt, tw, drag_d, drag_k, f_res, awd, w0, w1, j0, j1, g0_f0, g0_kw,
                    g0_kv, g1_f0, g1_kw, g1_kv, b_d, b_o)
    # the dry friction applied on the driven group, shared by capacity (brakes, driveline
    # drag, an absorbing source) and the drive torque the wheels actually received
    tb0_brake = tb0
    if c_dry + c_src > 0.0 or drag_k > 0.0:
        share = dry_share(tb0, b_d + c_dry + c_src)
        if c_dry + c_src > 0.0:
            tb0_brake = share * b_d
        tw = t_in - drag_k * dw0 - (c_dry + c_src) * share
        if c_src > 0.0:
            tsrc = tsrc * share
    s[ST.TE] = tsrc
    f_rr += k_rr * dv                # the road load applied over the step
    f_aero += k_aero * dv
    v1 = v + dv
    w0n = w0 + dw0
    w1n = w1 + dw1
    v_mid = 0.5 * (v + v1)
    w0m = 0.5 * (w0 + w0n)
    w1m = 0.5 * (w1 + w1n)
    # forces actually applied over the step (linearised), per axle
    if d < 0.5:
        wfm, wrm = w0m, w1m
        fxf = f0f + kwf * dw0 + kvf * dv
        fxr = f0r + kwr * dw1 + kvr * dv
        s[ST.WF], s[ST.WR] = w0n, w1n
    elif d < 1.5:
        wfm, wrm = w1m, w0m
        fxf = f0f + kwf * dw1 + kvf * dv
        fxr = f0r + kwr * dw0 + kvr * dv
        s[ST.WF], s[ST.WR] = w1n, w0n
    else:
        wfm, wrm = w0m, w0m
        fxf = f0f + kwf * dw0 + kvf * dv
        fxr = f0r + kwr * dw0 + kvr * dv
        s[ST.WF], s[ST.WR] = w0n, w0n
    # relaxed slip state (implicit update with the end-of-step kinematic slip)
    _relax(p, s, ST.STF, stf, cwf, dsf, denf, dw0 if d < 0.5 or d > 1.5 else dw1, dv)
    _relax(p, s, ST.STR, str_, cwr, dsr, denr, dw1 if d < 0.5 else dw0, dv)
    s[ST.V] = v1
    s[ST.X] += v_mid * dt
    s[ST.ANG_F] += wfm * dt
    s[ST.ANG_R] += wrm * dt
    s[ST.ACCEL] = dv / dt
    s[ST.FXF] = fxf
    s[ST.FXR] = fxr
    # the published slip is the one the force was computed from: the (relaxed) slip with the
    # regularised denominator, so F = n F(S, Fz / n) holds and S is 0 at rest
    s[ST.SLIPF] = s[ST.STF]
    s[ST.SLIPR] = s[ST.STR]
    # energy over the step, mid-point powers
    s[ST.L_BR] += (tb0_brake * w0m + tb1 * w1m) * dt
    s[ST.L_TY] += (fxf * (r * wfm - v_mid) + fxr * (r * wrm - v_mid)) * dt
    book_road_and_source(p, s, dt, v_mid, w0m, f_rr, f_aero, f_grade, tw, tsrc, n)


@jit
def _relax(p, s, idx, st_start, cw, ds, den, dw, dv):
    """Store the transient slip at the end of the step (consistent with the force used)."""
    r = p[VH.RADIUS]
    st = st_start + cw * ds * (r * dw - dv) / den
    s[idx] = min(1.0, max(-1.0, st))
