"""Torque sources: the registry and the one dispatch point of the kernel.

A torque source is a module with ``NAME`` (the ``powertrain.type`` value),
``PARAMETER_GROUP`` (its config group), ``pack(config, p, tab)`` (fills the shared slots of
:mod:`~vehicle_longdyn.physics.sources.common` for this source), ``pack_curves`` (its own
slots; every source's curves are packed, so switching ``powertrain.type`` at run time needs no
new layout), the speed and inertia helpers (``idle_speed_rad_per_s``, ``max_speed_rad_per_s``,
``launch_speed_rad_per_s``, ``inertia_kg_m2``) and compiled torque functions, called here
through :func:`source_torque` and :func:`full_load_torque`, which branch over the source id
(the position in :data:`SOURCES`; see ``docs/CONTRIBUTING.md`` for why a branch and not a
table of functions).
"""

from vehicle_longdyn.physics.layout import jit
from vehicle_longdyn.physics.sources import common, electric, ice

SOURCES = (ice, electric)
NAMES = tuple(s.NAME for s in SOURCES)
SOURCE_IDS = {s.NAME: float(i) for i, s in enumerate(SOURCES)}
_ICE = SOURCE_IDS[ice.NAME]
ELECTRIC_ID = SOURCE_IDS[electric.NAME]      # the motor's id in the packed ``common.KIND`` slot
LIMITER_START = common.LIMITER_START


def source_of(config):
    """The registered module of ``config.powertrain_type``."""
    return SOURCES[int(SOURCE_IDS[config.powertrain_type])]


def pack(config, p, tab):
    p[common.KIND] = SOURCE_IDS[config.powertrain_type]
    p[common.BLENDS_BRAKE] = 0.0
    for source in SOURCES:
        source.pack_curves(config, p, tab)
    source_of(config).pack(config, p, tab)


@jit
def source_torque(p, tab, throttle, brake, w, n_ratio, share_brake_nm):
    """Torque of the packed source at the crank, N m (negative = braking / regeneration).

    ``n_ratio`` is the overall ratio engaged (0 in neutral), ``share_brake_nm`` the friction
    brake torque of the driven wheels (what regeneration may replace).
    """
    if p[common.KIND] == ELECTRIC_ID:
        return electric.torque(p, tab, throttle, brake, w, n_ratio, share_brake_nm)
    return ice.torque(p, tab, throttle, w)


@jit
def source_torque_in_step(p, tab, s, throttle, brake, w, n_ratio, share_brake_nm):
    """:func:`source_torque` in the kernel's step, with the step's state ``s`` (the engine
    keeps the part-throttle factor of a held throttle there; the same numbers)."""
    if p[common.KIND] == ELECTRIC_ID:
        return electric.torque(p, tab, throttle, brake, w, n_ratio, share_brake_nm)
    return ice.torque_in_step(p, tab, s, throttle, w)


@jit
def free_speed(p, tab, s, throttle, w, inertia, dt):
    """The free source's speed after a step ``dt`` with the clutch open and ``inertia`` > 0
    (the caller holds it within idle and max speed): the engine at its start speed's torque,
    the motor exactly on its torque-speed envelope (:func:`electric.free_speed`: its power
    limit holds over the step)."""
    if p[common.KIND] == ELECTRIC_ID:
        return electric.free_speed(p, throttle, w, inertia, dt)
    return w + dt * ice.torque_in_step(p, tab, s, throttle, w) / inertia


@jit
def full_load_torque(p, tab, w):
    """Full-pedal torque of the packed source at speed ``w``, N m (motor: its envelope)."""
    if p[common.KIND] == ELECTRIC_ID:
        return electric.envelope(p, w)
    return ice.torque(p, tab, 1.0, w)
