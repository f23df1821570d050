"""The vehicle body and its wheel groups: mass, geometry, axle loads, wheel inertias.

Parameter groups ``vehicle``, ``wheels`` and ``initial``. The driven layout is coded as
:data:`FRONT`, :data:`REAR` or :data:`ALL` (both axles on a locked centre); "group 0" of the
kernel is the driven wheel group, "group 1" the other axle (absent with all-wheel drive).
"""

from vehicle_longdyn.physics import road_load as RL
from vehicle_longdyn.physics.layout import jit, PARAMS

(MASS, RADIUS, WHEELBASE, CG_HEIGHT, FRONT_FRACTION, DRIVEN, INERTIA_FRONT, INERTIA_REAR,
 TYRES_FRONT, TYRES_REAR, SPEED0, GEAR0) = PARAMS.allocate(
    'vehicle', 'mass', 'wheel_radius', 'wheelbase', 'cg_height', 'front_fraction', 'driven',
    'inertia_front', 'inertia_rear', 'tyres_front', 'tyres_rear', 'initial_speed',
    'initial_gear')

FRONT, REAR, ALL = 0.0, 1.0, 2.0
DRIVEN_CODES = {'front': FRONT, 'rear': REAR, 'all': ALL}
J_MIN = 1e-3      # kg m^2, floor of a wheel group's inertia with a slip tyre model


def pack(config, p, tab):
    v = config.vehicle
    p[MASS] = v.mass_kg
    p[RADIUS] = v.wheel_radius_m
    p[WHEELBASE] = v.wheelbase_m
    p[CG_HEIGHT] = v.cg_height_m
    p[FRONT_FRACTION] = v.front_axle_load_fraction
    p[DRIVEN] = DRIVEN_CODES[v.driven_axle]
    p[INERTIA_FRONT] = config.wheels.front_axle_inertia_kg_m2
    p[INERTIA_REAR] = config.wheels.rear_axle_inertia_kg_m2
    p[TYRES_FRONT], p[TYRES_REAR] = v.tyres_per_axle
    p[SPEED0] = config.initial.speed_m_per_s
    p[GEAR0] = config.initial.gear


@jit
def load_transfer_ratio(p):
    """h / L, or 0 when either is 0 (no load transfer)."""
    if p[WHEELBASE] > 0.0 and p[CG_HEIGHT] > 0.0:
        return p[CG_HEIGHT] / p[WHEELBASE]
    return 0.0


@jit
def static_loads(p, cth, sth):
    """Axle loads on a grade at rest: static split of m g cos(theta), grade transfer."""
    m = p[MASS]
    g = p[RL.GRAVITY]
    fz = m * g * cth
    dfz = 0.0
    if p[WHEELBASE] > 0.0 and p[CG_HEIGHT] > 0.0:
        dfz = m * (g * sth) * p[CG_HEIGHT] / p[WHEELBASE]
        # at most the weight (a subnormal wheelbase made it inf and the loads inf - inf)
        dfz = min(max(dfz, -fz), fz)
    return fz * p[FRONT_FRACTION] - dfz, fz * (1.0 - p[FRONT_FRACTION]) + dfz


@jit
def axle_loads(p, fz_f, fz_r, accel):
    """Axle loads with the longitudinal load transfer m a h / L, N, from the grade's
    :func:`static_loads` ``fz_f``, ``fz_r`` (the kernel's run takes those once per input
    sample): each within 0 and the weight m g cos(theta) (an axle that lifts leaves the
    whole weight on the other)."""
    dfz = 0.0
    if p[WHEELBASE] > 0.0 and p[CG_HEIGHT] > 0.0:
        dfz = p[MASS] * accel * p[CG_HEIGHT] / p[WHEELBASE]
    total = fz_f + fz_r
    front = min(max(fz_f - dfz, 0.0), total)
    return front, total - front


@jit
def driven_pick(p, front, rear):
    """The driven group's value of a front/rear pair (front for all-wheel drive)."""
    if p[DRIVEN] > 0.5 and p[DRIVEN] < 1.5:
        return rear
    return front


@jit
def axle_inertias(p):
    """(driven-group axle inertia, other-group axle inertia), kg m^2."""
    d = p[DRIVEN]
    if d < 0.5:
        return p[INERTIA_FRONT], p[INERTIA_REAR]
    if d < 1.5:
        return p[INERTIA_REAR], p[INERTIA_FRONT]
    return p[INERTIA_FRONT] + p[INERTIA_REAR], 0.0


def neutral_rotating_inertia_kg_m2(config) -> float:
    """``I_w + I_g n_f^2``: what turns with the wheels in neutral, at the wheels, kg m^2.

    ``I_w`` is the front plus the rear axle (each with its wheels), ``I_g`` the gearbox
    output / propshaft turning at ``n_f`` times the wheel speed (3.131, 3.172).
    """
    j_wheels = config.wheels.front_axle_inertia_kg_m2 + config.wheels.rear_axle_inertia_kg_m2
    return j_wheels + config.gearbox.output_inertia_kg_m2 * config.gearbox.final_drive ** 2


def neutral_equivalent_mass_kg(config) -> float:
    """``m_eq = m + (I_w + I_g n_f^2) / r^2`` in neutral (3.172), kg: the one definition that
    the analyses, the driver model and the sweeps' coast-down use."""
    return config.vehicle.mass_kg + neutral_rotating_inertia_kg_m2(config) \
        / config.vehicle.wheel_radius_m ** 2


@jit
def split_brakes(p, front_nm, rear_nm):
    """(driven-group, other-group) brake capacity from the per-axle capacities, N m."""
    d = p[DRIVEN]
    if d < 0.5:
        return front_nm, rear_nm
    if d < 1.5:
        return rear_nm, front_nm
    return front_nm + rear_nm, 0.0
