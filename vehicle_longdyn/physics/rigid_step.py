"""The step of the rigid tyre and what every step shares: the driveline's dry and viscous
drag, an absorbing source as dry friction, and the energy booking of road and source.

Split from :mod:`~vehicle_longdyn.physics.kernel` (which assembles the step): the no-slip
tyre's one degree of freedom ``m_eq v' = T_w / r - T_b / r - F_R`` (3.126-3.132), and the
helpers the slip step uses as well.
"""

from vehicle_longdyn.physics import driveline as DL
from vehicle_longdyn.physics import road_load as RL
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics import vehicle as VH
from vehicle_longdyn.physics.gearbox import driven_speed
from vehicle_longdyn.physics.layout import jit
from vehicle_longdyn.physics.sources import common as SC
from vehicle_longdyn.physics.sources import ELECTRIC_ID, source_torque
from vehicle_longdyn.physics.sources.electric import step_power_torque

# m/s: a step that turns the car round and ends with every wheel's surface speed below this
# comes to rest (the kernel's stop); one that ends faster goes on in the new direction, with
# the dry friction against it after the zero crossing (:func:`rolling_static_part`)
V_CAUGHT = 0.05


@jit
def rolling_static_part(p, v, f_rr):
    """The speed-independent (dry-friction) part ``A cos(theta) sgn(v)`` of the rolling
    resistance ``f_rr = (A + B |v|) cos(theta) sgn(v)`` at speed ``v``.

    Dry friction reverses with the motion: in a step that turns the car round it acts against
    ``v`` until the zero crossing and against the new direction after it. Taken with the sign
    of ``v`` for the whole step (explicitly), it pushed the car back: a car on a 100 % grade
    with ``f0`` 0.5 rolled back at -0.091 m/s after one 10 ms step instead of -0.031 m/s.
    """
    a = p[RL.A_N]
    total = a + p[RL.B_N_S_PER_M] * abs(v)
    return f_rr * (a / total) if total > 0.0 else 0.0


@jit
def crossing_fraction(v, dv):
    """The signed mean of a dry friction over a step that crosses zero speed, per unit
    capacity and with the sign of ``v``: ``2 tau - 1``, ``tau = -v / dv`` the fraction of the
    step before the crossing (under the forces before it, constant over the step)."""
    return 2.0 * (-v / dv) - 1.0


@jit
def book_road_and_source(p, s, dt, v_mid, w_mid, f_rr, f_aero, f_grade, tw, tsrc, n):
    """Energy over the step with mid-point speeds: road losses, potential energy, the work
    of the torque source with the driveline and clutch losses; and the engine angle.

    ``w_mid`` is the driven wheels' mid-point speed, ``tw`` their drive torque.
    """
    s[ST.L_RR] += f_rr * v_mid * dt
    s[ST.L_AERO] += f_aero * v_mid * dt
    s[ST.E_POT] += f_grade * v_mid * dt
    if n <= 0.0:
        return
    s[ST.L_DL] += (tsrc * n - tw) * w_mid * dt
    if s[ST.CLUTCH] == ST.CLUTCH_SLIP:
        s[ST.E_SRC] += tsrc * p[SC.LAUNCH] * dt
        s[ST.L_CL] += tsrc * (p[SC.LAUNCH] - n * w_mid) * dt
        s[ST.ANG_E] += p[SC.LAUNCH] * dt
    else:
        s[ST.E_SRC] += tsrc * n * w_mid * dt
        if s[ST.CLUTCH] == ST.CLUTCH_LOCKED:
            s[ST.ANG_E] += n * w_mid * dt


@jit
def engaged_drag(p, tab, s, n):
    """Driveline drag ``(D, K)`` at the driven wheels while the source is engaged, else 0."""
    if n <= 0.0:
        return 0.0, 0.0
    return DL.drag_terms(p, tab, int(s[ST.GEAR]))


@jit
def dry_and_viscous(tw, drag_d, drag_k, w0):
    """Split the drive torque ``tw`` (:func:`~vehicle_longdyn.physics.driveline.wheel_torque`
    form, drag ``D sgn(w0) + K w0`` included) into what the step integrates:

    ``(t_in, c_dry, c_src)``: ``t_in`` the torque applied as given (the source's torque with
    the explicit part ``- K w0`` of the viscous drag; the implicit part is the inertia
    ``K dt`` the caller adds), ``c_dry`` the dry-friction capacity of the drag ``D`` and
    ``c_src`` that of an absorbing source: a negative source torque (engine braking,
    regeneration, an engine's friction or a negative map torque) opposes the motion whichever
    way the wheel turns, and holds it at rest, as a brake does. Dry friction stops a wheel and
    never reverses it within a step (3.8); a torque that only dissipates cannot add energy.
    Taken as given at zero or backward wheel speed, a negative torque drove a car at rest
    backward (an engaged engine at 0 rpm with a map torque of -5e6 N m at the wheels took a
    10.9 kg car to -107,409 m/s in one step).
    """
    sgn = 1.0 if w0 > 0.0 else (-1.0 if w0 < 0.0 else 0.0)
    t_src = tw + drag_d * sgn + drag_k * w0
    c_src = 0.0
    if t_src < 0.0:
        c_src = -t_src
        t_src = 0.0
    return t_src - drag_k * w0, drag_d, c_src


@jit
def dry_share(applied, capacity):
    """The signed fraction of a dry-friction capacity applied (exactly +-1 while sliding)."""
    if applied == capacity:
        return 1.0
    if applied == -capacity:
        return -1.0
    return applied / capacity if capacity > 0.0 else 0.0


@jit
def _start_forces(dt, r, m_eff, v, tw, drag_d, drag_k, w0, b_total, f_res, a_rest):
    """The rigid step's forces for the drive torque ``tw``: ``(t_in, c_dry, c_src, f_drive,
    f_brake_cap, f_brake, a_now, dv)``, ``a_now`` the static rolling resistance a step from
    rest applies (to add to the road load), ``dv`` the speed change they give."""
    t_in, c_dry, c_src = dry_and_viscous(tw, drag_d, drag_k, w0)
    f_drive = t_in / r
    f_brake_cap = (b_total + c_dry + c_src) / r
    a_now = 0.0
    if v > 0.0:
        f_brake = f_brake_cap
    elif v < 0.0:
        f_brake = -f_brake_cap
    else:
        # at rest but not held: the brake and the static rolling resistance oppose the net
        # push up to their capacity, shared by capacity; beyond it the car starts against both
        push = f_drive - f_res
        cap = f_brake_cap + a_rest
        f_dry = min(cap, abs(push)) * (1.0 if push > 0.0 else -1.0)
        if a_rest > 0.0:
            a_now = f_dry * (a_rest / cap)
        f_brake = f_dry - a_now
    dv = dt * (f_drive - f_brake - (f_res + a_now)) / m_eff
    return t_in, c_dry, c_src, f_drive, f_brake_cap, f_brake, a_now, dv


@jit
def rigid_step(p, tab, s, dt, tw, jpt, j_axles, b_total, f_res, f_rr, f_aero, f_grade, tsrc,
               n, k_rr, k_aero, a_rest):
    """No-slip tyre: one degree of freedom, m_eq v' = T_w / r - T_b / r - F_R (3.126-3.132).

    The driveline's viscous drag is implicit (it adds ``K dt / r^2`` to the mass of the step),
    its dry drag and an absorbing source torque act with the brakes as dry friction
    (:func:`dry_and_viscous`). ``k_rr``, ``k_aero``: the road load's speed slopes taken
    implicitly (0: explicit), as mass ``dt k``. ``a_rest``: the static rolling resistance
    ``A cos(theta)`` of a step that starts at rest and is not held (``f_rr`` is 0 there, sgn
    0): dry friction against the push with the brakes (without it a car pushed off by a tail
    wind started with no rolling resistance for a step). An engaged motor gives no more than
    its max power on the mean over the step (a 1 kW, 1e5 N m motor in a 1850 kg car
    gave its full torque for the first step from rest: 0.35 m/s, twice what 1 kW can give).
    """
    m = p[VH.MASS]
    r = p[VH.RADIUS]
    v = s[ST.V]
    w0 = driven_speed(p, s)
    drag_d, drag_k = engaged_drag(p, tab, s, n)
    m_eq = m + (j_axles + jpt) / (r * r)
    m_eff = m_eq + dt * drag_k / (r * r) + dt * (k_rr + k_aero)
    t_in, c_dry, c_src, f_drive, f_brake_cap, f_brake, a_now, dv = _start_forces(
        dt, r, m_eff, v, tw, drag_d, drag_k, w0, b_total, f_res, a_rest)
    if n > 0.0 and tsrc > 0.0 and p[SC.KIND] == ELECTRIC_ID and \
            s[ST.CLUTCH] == ST.CLUTCH_LOCKED:
        # the motor's power limit over the step: its mean power no more than max_power
        # (electric.step_power_torque), the step affine in the torque (forward flow)
        gear = int(s[ST.GEAR])
        t_new = step_power_torque(p, tsrc, n * w0, n * (v + dv) / r,
                                  dt * DL.gear_efficiency(p, tab, gear) * n * n
                                  / (r * r * m_eff))
        if t_new < tsrc:
            tsrc = t_new
            tw = DL.wheel_torque(p, tab, gear, n, tsrc, w0)
            t_in, c_dry, c_src, f_drive, f_brake_cap, f_brake, a_now, dv = _start_forces(
                dt, r, m_eff, v, tw, drag_d, drag_k, w0, b_total, f_res, a_rest)
    f_rr += a_now
    f_res += a_now
    v_lim = p[SC.MAX_SPEED] * r / n if n > 0.0 else 0.0
    limited = False
    if n > 0.0 and s[ST.CLUTCH] == ST.CLUTCH_LOCKED and v + dv > v_lim:
        # implicit rev limiter: no more drive than ends the step at the speed limit, and
        # never less than the fuel cut (closed-throttle torque); the source torque acts as
        # given here (no dry-friction share)
        gear = int(s[ST.GEAR])
        sgn = 1.0 if w0 > 0.0 else (-1.0 if w0 < 0.0 else 0.0)
        t_cut = source_torque(p, tab, 0.0, 0.0, n * v / r, n, 0.0)
        f_cut = (DL.wheel_torque(p, tab, gear, n, t_cut, w0) + drag_d * sgn) / r
        f_now = (tw + drag_d * sgn) / r
        if f_cut < f_now:
            limited = True
            c_src = 0.0
            f_brake_cap = (b_total + c_dry) / r
            f_brake = f_brake_cap if v > 0.0 else (-f_brake_cap if v < 0.0 else 0.0)
            f_drive = max(f_cut, m_eff * (v_lim - v) / dt + f_brake + f_res)
            tw = f_drive * r - drag_d * sgn
            tsrc = t_cut if f_drive == f_cut else DL.source_torque_for(p, tab, gear, n, tw, w0)
            dv = dt * (f_drive - f_brake - f_res) / m_eff
    if v != 0.0 and (v + dv) * v < 0.0 and f_brake != 0.0 and \
            abs(f_drive - f_res) <= f_brake_cap:
        dv = -v                     # the brake stops the car exactly
        f_brake = f_drive - f_res + m_eff * v / dt
    elif v != 0.0 and (v + dv) * v < 0.0 and abs(v + dv) >= V_CAUGHT and \
            f_brake_cap + abs(rolling_static_part(p, v, f_rr)) > 0.0:
        # turned round and not caught by the stop: the dry friction (brakes, driveline drag,
        # absorbing source, the rolling resistance's static part A) holds the car at the
        # crossing if it can, else acts against the new direction after it (its mean over
        # the step; exact for this one degree of freedom). Without any dry friction (a
        # purely viscous rolling resistance, no brake) nothing turns: the step stands.
        a_rr = rolling_static_part(p, v, f_rr)
        cap = f_brake_cap + abs(a_rr)
        push = f_drive - (f_res - a_rr)          # the net force at rest, dry friction apart
        if abs(push) <= cap:
            f_dry = push + m_eff * v / dt
            dv = -v
        else:
            f_dry = cap * (1.0 if v > 0.0 else -1.0) * crossing_fraction(v, dv)
            dv = dt * (push - f_dry) / m_eff
        f_brake = f_dry * (f_brake_cap / cap)
        a_new = f_dry - f_brake
        f_rr += a_new - a_rr
        f_res += a_new - a_rr
    v1 = v + dv
    v_mid = 0.5 * (v + v1)
    w_mid = v_mid / r
    s[ST.V] = v1
    s[ST.X] += v_mid * dt
    s[ST.WF] = v1 / r
    s[ST.WR] = v1 / r
    s[ST.ANG_F] += w_mid * dt
    s[ST.ANG_R] += w_mid * dt
    s[ST.ACCEL] = dv / dt
    f_rr += k_rr * dv                         # the road load applied over the step
    f_aero += k_aero * dv
    fx = m * dv / dt + f_res + (k_rr + k_aero) * dv     # ground force on the body
    s[ST.FXF] = fx
    s[ST.FXR] = 0.0
    s[ST.SLIPF] = 0.0
    s[ST.SLIPR] = 0.0
    f_brake_only = f_brake
    if c_dry + c_src > 0.0:
        # the dry-friction force applied, shared by capacity: brakes, drag, source
        share = dry_share(f_brake, f_brake_cap)
        f_brake_only = share * b_total / r
        tw = r * f_drive - drag_k * dv / r - (c_dry + c_src) * share
        if c_src > 0.0 and not limited:
            tsrc = tsrc * share
    elif drag_k > 0.0:
        tw = r * f_drive - drag_k * dv / r
    s[ST.TE] = tsrc
    s[ST.L_BR] += f_brake_only * v_mid * dt
    book_road_and_source(p, s, dt, v_mid, w_mid, f_rr, f_aero, f_grade, tw, tsrc, n)
