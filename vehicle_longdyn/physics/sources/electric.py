"""Electric motor: constant torque to base speed, then constant power (3.2.2); regeneration.

Parameter group ``motor``. Regeneration answers the brake pedal within the friction brake
torque of the driven wheels it replaces, fading out below 2 m/s: with ``motor.regen_blending:
pedal`` it is the pedal's share of the motor envelope; with ``series`` the motor takes as much
of that braking as its envelope allows and the friction brakes the rest (regeneration first,
as most production electric cars blend). The battery's limits then cap it
(:mod:`~vehicle_longdyn.physics.battery`).
"""

import math

from vehicle_longdyn.interfaces import RPM_TO_RAD_PER_S
from vehicle_longdyn.physics import driveline as DL
from vehicle_longdyn.physics import vehicle as VH
from vehicle_longdyn.physics.layout import jit, PARAMS
from vehicle_longdyn.physics.sources.common import BLENDS_BRAKE, IDLE, INERTIA, LAUNCH, \
    MAX_SPEED

NAME = 'electric'
PARAMETER_GROUP = 'motor'
MAX_TORQUE, MAX_POWER, REGEN, REGEN_SERIES = PARAMS.allocate(
    'motor', 'max_torque', 'max_power', 'regen', 'regen_series')


def inertia_kg_m2(config) -> float:
    return config.motor.inertia_kg_m2


def idle_speed_rad_per_s(config) -> float:
    return 0.0


def max_speed_rad_per_s(config) -> float:
    return config.motor.max_rpm * RPM_TO_RAD_PER_S


def launch_speed_rad_per_s(config) -> float:
    return 0.0


def check(config):
    """Nothing beyond the field ranges."""


def pack(config, p, tab):
    mot = config.motor
    p[IDLE] = 0.0
    p[MAX_SPEED] = max_speed_rad_per_s(config)
    p[LAUNCH] = 0.0
    p[INERTIA] = mot.inertia_kg_m2
    p[BLENDS_BRAKE] = 1.0


def pack_curves(config, p, tab):
    mot = config.motor
    p[MAX_TORQUE] = mot.max_torque_nm
    p[MAX_POWER] = mot.max_power_w
    p[REGEN] = 1.0 if mot.regen else 0.0
    p[REGEN_SERIES] = 1.0 if mot.regen_blending == 'series' else 0.0


@jit
def envelope(p, w):
    """Motor limit: T_max to base speed, then P_max / w, zero above max speed (3.2.2)."""
    aw = abs(w)
    if aw >= p[MAX_SPEED]:
        return 0.0
    if aw * p[MAX_TORQUE] <= p[MAX_POWER]:
        return p[MAX_TORQUE]
    return p[MAX_POWER] / aw


@jit
def torque(p, tab, throttle, brake, w, n_ratio, share_brake_nm):
    """Motor torque, N m (negative = regeneration)."""
    env = envelope(p, w)
    t = throttle * env
    if p[REGEN] > 0.5 and brake > 0.0 and w > 0.0 and n_ratio > 0.0:
        fade = min(1.0, w / n_ratio * p[VH.RADIUS] / 2.0)
        share = 1.0 if p[REGEN_SERIES] > 0.5 else brake
        regen = min(share * env * fade, share_brake_nm * p[DL.EFFICIENCY_REVERSE] / n_ratio)
        t -= regen
    return t


@jit
def free_speed(p, throttle, w, inertia, dt):
    """The free motor's speed after a step ``dt`` (clutch open: its rotor of ``inertia`` > 0
    alone), ``J w' = throttle envelope(w)`` solved exactly from ``w`` >= 0: the constant
    torque ``throttle T_max`` up to the base speed ``P_max / T_max``, then the constant power
    ``throttle P_max`` (``w1^2 = w^2 + 2 throttle P_max t / J``); the caller holds it below
    max speed. The power limit holds over the step: taken at the start speed, a motor near
    0 rad/s gave its full torque for the whole step (a 100 W, 1e5 N m motor of 100 kg m^2 spun
    to 10 rad/s, 5,000 J, in one 10 ms step, instead of sqrt(2 P dt / J) = 0.141 rad/s).
    """
    if throttle <= 0.0 or w < 0.0 or w >= p[MAX_SPEED]:
        return w + dt * throttle * envelope(p, w) / inertia
    t_full = throttle * p[MAX_TORQUE]
    w_base = p[MAX_POWER] / p[MAX_TORQUE]
    t = dt
    if w < w_base:
        w_torque = w + dt * t_full / inertia
        if w_torque <= w_base:
            return w_torque
        t = max(dt - (w_base - w) * inertia / t_full, 0.0)      # the time left at the base
        w = w_base
    return math.sqrt(w * w + 2.0 * throttle * p[MAX_POWER] * t / inertia)


@jit
def step_power_torque(p, t, w0, w1, dw1_dt):
    """The engaged motor's torque over a step whose end speed is affine in it: ``t`` > 0 the
    torque at the start speed ``w0`` >= 0, ``w1`` the end speed it gives (both at the motor),
    ``dw1_dt`` > 0 the end speed per N m. If the step's mean power ``t (w0 + w1) / 2`` exceeds
    ``P_max``, the torque that gives exactly ``P_max`` on the mean (the root of
    ``t' (w0 + w1 + (t' - t) dw1_dt) / 2 = P_max``), else ``t``. For a pure inertia this is the
    exact constant-power speed, ``w1^2 = w0^2 + 2 P_max dt / J``.
    """
    p_max = p[MAX_POWER]
    if not t * 0.5 * (w0 + w1) > p_max:
        return t
    a = 0.5 * dw1_dt
    b = 0.5 * (w0 + w1 - t * dw1_dt)
    root = math.sqrt(b * b + 4.0 * a * p_max)
    if b >= 0.0:
        return 2.0 * p_max / (b + root)
    return (root - b) / (2.0 * a)
