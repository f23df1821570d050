"""Gearbox: ratios, gear selection (manual / automatic), shift interruption, launch clutch.

Parameter group ``gearbox``. The overall ratio of a forward gear is ``n = n_g n_f`` (3.48);
an upshift or downshift opens the clutch for the shift time while the free engine
synchronises to the target gear (3.7.3); below the source's launch speed the clutch slips and
holds the engine there; engaging conserves angular momentum and books the kinetic energy it
destroys as clutch loss.
"""

from vehicle_longdyn.interfaces import RPM_TO_RAD_PER_S
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics import tyres as TY
from vehicle_longdyn.physics import vehicle as VH
from vehicle_longdyn.physics.layout import jit, jit_inline, PARAMS
from vehicle_longdyn.physics.sources import common as SC
from vehicle_longdyn.physics.sources import free_speed
from vehicle_longdyn.physics.tyres import common as TC

(N_GEARS, RATIO_OFFSET, FINAL_DRIVE, AUTO, UPSHIFT, DOWNSHIFT, SHIFT_OFFSET,
 OUTPUT_INERTIA) = PARAMS.allocate('gearbox', 'n_gears', 'ratio_offset', 'final_drive', 'auto',
                                   'upshift_speed', 'downshift_speed', 'shift_offset',
                                   'output_inertia')


def pack(config, p, tab):
    gb = config.gearbox
    ng = config.n_gears
    p[N_GEARS] = ng
    p[RATIO_OFFSET] = len(tab)
    tab.extend(config.overall_ratio(g) for g in range(1, ng + 1))
    p[FINAL_DRIVE] = gb.final_drive
    p[AUTO] = 1.0 if gb.mode == 'auto' else 0.0
    p[UPSHIFT] = gb.upshift_rpm * RPM_TO_RAD_PER_S
    p[DOWNSHIFT] = gb.downshift_rpm * RPM_TO_RAD_PER_S
    p[SHIFT_OFFSET] = len(tab)
    tab.extend(config.shift_time_s(g, g + 1) for g in range(1, max(ng, 2)))
    p[OUTPUT_INERTIA] = gb.output_inertia_kg_m2


@jit
def gear_ratio(p, tab, gear):
    """Overall ratio n = n_g n_f of a forward gear (3.48); 0 in neutral."""
    if gear < 1:
        return 0.0
    return tab[int(p[RATIO_OFFSET]) + gear - 1]


@jit
def shift_time(p, tab, a, b):
    """Interruption of a shift between gears a and b (by the upshift pair; neutral: first)."""
    ng = int(p[N_GEARS])
    if ng < 2:
        return tab[int(p[SHIFT_OFFSET])]
    low = min(a, b)
    if low < 1:
        low = 1
    if low > ng - 1:
        low = ng - 1
    return tab[int(p[SHIFT_OFFSET]) + low - 1]


@jit
def driven_speed(p, s):
    """Speed of the driven wheel group, rad/s."""
    if p[VH.DRIVEN] > 0.5 and p[VH.DRIVEN] < 1.5:
        return s[ST.WR]
    return s[ST.WF]


@jit
def set_driven_speed(p, s, w):
    """Set the driven wheel group's speed (both axles with all-wheel drive), rad/s."""
    d = p[VH.DRIVEN]
    if d < 0.5:
        s[ST.WF] = w
    elif d < 1.5:
        s[ST.WR] = w
    else:
        s[ST.WF] = w
        s[ST.WR] = w


@jit
def engage(p, tab, s, gear):
    """Close the clutch into ``gear``: slip below the launch speed, else lock.

    Locking conserves angular momentum between the engine and the driven side (an inelastic
    engagement); the kinetic energy it destroys is booked as clutch loss.
    """
    s[ST.GEAR] = gear
    s[ST.TARGET] = ST.NO_TARGET
    s[ST.SHIFT_LEFT] = 0.0
    n = gear_ratio(p, tab, gear)
    wc = driven_speed(p, s)
    ie = p[SC.INERTIA]
    if n * wc < p[SC.LAUNCH]:
        ke0 = 0.5 * ie * s[ST.WE] ** 2
        s[ST.WE] = p[SC.LAUNCH]
        s[ST.E_SRC] += 0.5 * ie * s[ST.WE] ** 2 - ke0   # the engine is held at launch speed
        s[ST.CLUTCH] = ST.CLUTCH_SLIP
        return
    ja, jo = VH.axle_inertias(p)
    jd = ja + p[OUTPUT_INERTIA] * p[FINAL_DRIVE] ** 2
    if p[TC.MODEL] == TY.RIGID_ID:
        jd += jo + p[VH.MASS] * p[VH.RADIUS] ** 2
    ke0 = 0.5 * jd * wc * wc + 0.5 * ie * s[ST.WE] ** 2
    w_new = (jd * wc + ie * n * s[ST.WE]) / (jd + ie * n * n)
    ke1 = 0.5 * (jd + ie * n * n) * w_new * w_new
    s[ST.L_CL] += ke0 - ke1
    set_driven_speed(p, s, w_new)
    if p[TC.MODEL] == TY.RIGID_ID:
        s[ST.V] = w_new * p[VH.RADIUS]
        s[ST.WF] = w_new
        s[ST.WR] = w_new
    s[ST.WE] = n * w_new
    s[ST.CLUTCH] = ST.CLUTCH_LOCKED


@jit
def auto_gear(p, tab, s):
    """Automatic gear choice: up at the upshift speed, down at the downshift speed, never
    into a gear that would over-rev or lug the engine (3.7.5, Example 3.8.1)."""
    ng = int(p[N_GEARS])
    wc = driven_speed(p, s)
    up = min(p[UPSHIFT], SC.LIMITER_START * p[SC.MAX_SPEED])
    down = p[DOWNSHIFT]
    g = int(s[ST.GEAR])
    if g < 1:
        best = 1
        for k in range(ng, 0, -1):
            we = gear_ratio(p, tab, k) * wc
            if down <= we <= up:
                best = k
                break
        return best
    if s[ST.CLUTCH] != ST.CLUTCH_LOCKED:
        return g
    we = gear_ratio(p, tab, g) * wc
    if we >= up and g < ng and gear_ratio(p, tab, g + 1) * wc >= down:
        return g + 1
    if we <= down and g > 1 and gear_ratio(p, tab, g - 1) * wc < up:
        return g - 1
    return g


@jit_inline
def gear_logic(p, tab, s, gear_cmd, throttle, dt):
    """Gear selection, shift interruption and free-engine dynamics for one step."""
    ng = int(p[N_GEARS])
    if gear_cmd <= 0:
        desired = 0
    elif p[AUTO] > 0.5:
        desired = auto_gear(p, tab, s) if s[ST.TARGET] == ST.NO_TARGET else int(s[ST.TARGET])
    else:
        desired = min(int(gear_cmd), ng)
    cur = int(s[ST.GEAR])
    if s[ST.TARGET] != ST.NO_TARGET:            # a shift is in progress
        if desired == 0:
            s[ST.TARGET] = ST.NO_TARGET
            s[ST.SHIFT_LEFT] = 0.0
        else:
            s[ST.TARGET] = desired
    elif desired != cur:
        if desired == 0:
            s[ST.GEAR] = 0
            s[ST.CLUTCH] = ST.CLUTCH_OPEN
        else:
            t_shift = shift_time(p, tab, cur, desired)
            wc = driven_speed(p, s)
            s[ST.GEAR] = 0
            s[ST.CLUTCH] = ST.CLUTCH_OPEN
            if t_shift <= 0.0 or gear_ratio(p, tab, desired) * wc < p[SC.LAUNCH]:
                engage(p, tab, s, desired)
            else:
                s[ST.TARGET] = desired
                s[ST.SHIFT_LEFT] = t_shift
    # free engine (clutch open): synchronise to the target gear during a shift, else rev
    if s[ST.CLUTCH] == ST.CLUTCH_OPEN:
        ie = p[SC.INERTIA]
        we = s[ST.WE]
        ke0 = 0.5 * ie * we * we
        if s[ST.TARGET] != ST.NO_TARGET:
            target_we = gear_ratio(p, tab, int(s[ST.TARGET])) * driven_speed(p, s)
            left = s[ST.SHIFT_LEFT]
            we += (target_we - we) * min(1.0, dt / left) if left > 0.0 else target_we - we
        elif ie > 0.0:
            we = free_speed(p, tab, s, throttle, we, ie, dt)
        else:
            we = p[SC.IDLE]
        we = min(max(we, p[SC.IDLE]), p[SC.MAX_SPEED])   # a running engine never idles lower
        s[ST.WE] = we
        s[ST.E_SRC] += 0.5 * ie * we * we - ke0
        if s[ST.TARGET] != ST.NO_TARGET:
            s[ST.SHIFT_LEFT] -= dt
            if s[ST.SHIFT_LEFT] <= 1e-12:
                engage(p, tab, s, int(s[ST.TARGET]))
    elif s[ST.CLUTCH] == ST.CLUTCH_SLIP:
        if gear_ratio(p, tab, int(s[ST.GEAR])) * driven_speed(p, s) >= p[SC.LAUNCH]:
            engage(p, tab, s, int(s[ST.GEAR]))
    elif s[ST.CLUTCH] == ST.CLUTCH_LOCKED:
        if gear_ratio(p, tab, int(s[ST.GEAR])) * driven_speed(p, s) < p[SC.LAUNCH]:
            engage(p, tab, s, int(s[ST.GEAR]))   # drops back into launch slip


@jit
def finish_engine(p, tab, s):
    """Engine speed after the step: kinematic when locked, launch speed while slipping."""
    if s[ST.CLUTCH] == ST.CLUTCH_LOCKED:
        s[ST.WE] = gear_ratio(p, tab, int(s[ST.GEAR])) * driven_speed(p, s)
    elif s[ST.CLUTCH] == ST.CLUTCH_SLIP:
        s[ST.WE] = p[SC.LAUNCH]
