"""Actuator dynamics: dead time and first-order lag of the torque source and the brakes.

Parameters (issue 11): ``engine.torque_dead_time`` / ``engine.torque_time_constant`` for the
engine, ``motor.torque_dead_time`` / ``motor.torque_time_constant`` for the motor (the group
of the configured ``powertrain.type`` applies), ``brakes.dead_time``, ``brakes.time_constant``
and ``brakes.torque_rate_limit``. All default to 0, which switches the dynamics off: the
kernel then runs exactly the code and numbers it ran without them.

Model (docs/model.md#actuator-dynamics), per physics step ``k`` of length ``dt``:

* **Dead time** ``T_d``: the actuator acts on the pedal of step ``k - D`` with
  ``D = round(T_d / dt)`` (so the dead time is exact to one physics step); pedals before
  t = 0 are released. The pedals of the last :data:`DELAY_CAPACITY` steps are kept in a ring
  buffer in the state; :func:`check_rate` refuses a dead time longer than it holds.
* **First-order lag** ``tau``: ``y_k = y_(k-1) + (u_k - y_(k-1)) (1 - exp(-dt / tau))``, the
  exact response of ``tau y' + y = u`` to ``u`` held over the step, so ``y`` covers 63.2 % of
  a step change one time constant after the dead time, at any step size.
* **Source**: ``u`` is the torque the engine or motor gives at the delayed pedals and its
  present speed (:func:`~vehicle_longdyn.physics.sources.source_torque`, regeneration
  included); the lagged torque never exceeds the full-load torque at the present speed (nor,
  for regeneration, its negative). The battery limits and the rev limiter's fuel cut act
  on it afterwards, without lag. A declutched engine revs on its delayed pedal.
* **Brakes**: ``u`` is the delayed pedal times ``brakes.max_torque``; ``y`` (the total
  friction brake torque, split by ``front_bias``) follows the lag, and its change per step
  is clamped to ``torque_rate_limit dt`` when that is not 0.

The torques are state, so the energy balance books exactly what acts: nothing else changes.
"""

import math

from vehicle_longdyn.physics import brakes as BR
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics.errors import fail
from vehicle_longdyn.physics.layout import jit, jit_inline, PARAMS, STATE
from vehicle_longdyn.physics.sources import full_load_torque, source_of

DELAY_CAPACITY = 1024   # physics steps of pedal history (1.023 s at 1 kHz)

(ACTIVE, SRC_DEAD, SRC_TAU, BRAKE_DEAD, BRAKE_TAU, BRAKE_RATE) = PARAMS.allocate(
    'actuators', 'active', 'source_dead_time', 'source_time_constant', 'brake_dead_time',
    'brake_time_constant', 'brake_rate_limit')
(SRC_TORQUE, BRAKE_TORQUE, SRC_THROTTLE, SRC_BRAKE) = STATE.allocate(
    'actuators', 'source_torque', 'brake_torque', 'source_throttle', 'source_brake')
THROTTLE_BUF = STATE.allocate_block('actuators', 'throttle', DELAY_CAPACITY)
BRAKE_BUF = STATE.allocate_block('actuators', 'brake', DELAY_CAPACITY)


def source_parameters(config):
    """(group name, dead time s, time constant s) of the configured torque source."""
    group = source_of(config).PARAMETER_GROUP
    values = getattr(config, group)
    return group, values.torque_dead_time_s, values.torque_time_constant_s


def pack(config, p, tab):
    _, dead, tau = source_parameters(config)
    brk = config.brakes
    p[SRC_DEAD] = dead
    p[SRC_TAU] = tau
    p[BRAKE_DEAD] = brk.dead_time_s
    p[BRAKE_TAU] = brk.time_constant_s
    p[BRAKE_RATE] = brk.torque_rate_limit_nm_per_s
    p[ACTIVE] = 1.0 if max(dead, tau, brk.dead_time_s, brk.time_constant_s,
                           brk.torque_rate_limit_nm_per_s) > 0.0 else 0.0


def check_rate(config, physics_rate_hz: float) -> None:
    """Refuse (one line) a dead time longer than the delay line holds at this rate."""
    group, dead, _ = source_parameters(config)
    limit_steps = DELAY_CAPACITY - 1
    for name, value in ((f'{group}.torque_dead_time', dead),
                        ('brakes.dead_time', config.brakes.dead_time_s)):
        if delay_steps(value, 1.0 / physics_rate_hz) > limit_steps:
            fail(name, value, f'<= {limit_steps / physics_rate_hz:g} s at physics_rate_hz = '
                              f'{physics_rate_hz:g} (the delay line holds {limit_steps} '
                              'physics steps)')


@jit
def delay_steps(dead_time, dt):
    """Whole physics steps of a dead time (nearest)."""
    return int(math.floor(dead_time / dt + 0.5))


@jit
def _delayed(s, buf, k, steps, now):
    if steps == 0:
        return now
    if k < steps:
        return 0.0                      # before t = 0 the pedals were released
    return s[buf + (k - steps) % DELAY_CAPACITY]


@jit
def delayed_pedals(p, s, throttle, brake, dt):
    """Store this step's pedals; return (throttle, brake) of the source and the brake pedal
    of the friction brakes, each as its actuator sees it after its dead time.

    Call once per step after the step counter has advanced.
    """
    if p[ACTIVE] < 0.5:
        return throttle, brake, brake
    k = int(s[ST.NSTEP]) - 1            # this step's index
    i = k % DELAY_CAPACITY
    s[THROTTLE_BUF + i] = throttle
    s[BRAKE_BUF + i] = brake
    d_src = delay_steps(p[SRC_DEAD], dt)
    d_brk = delay_steps(p[BRAKE_DEAD], dt)
    thr = _delayed(s, THROTTLE_BUF, k, d_src, throttle)
    brk_src = _delayed(s, BRAKE_BUF, k, d_src, brake)
    s[SRC_THROTTLE] = thr
    s[SRC_BRAKE] = brk_src
    return thr, brk_src, _delayed(s, BRAKE_BUF, k, d_brk, brake)


@jit
def source_throttle(p, s, throttle):
    """The throttle the source acted on in the last step (the delayed one when active)."""
    if p[ACTIVE] < 0.5:
        return throttle
    return s[SRC_THROTTLE]


@jit_inline
def lag_source(p, tab, s, demand, w, dt):
    """The source torque after its lag, N m, for the ``demand`` at source speed ``w``
    (inlined: without a lag, the default, the step pays no call)."""
    if p[SRC_TAU] <= 0.0:
        return demand
    return _lagged(p, tab, s, demand, w, dt)


@jit
def _lagged(p, tab, s, demand, w, dt):
    """:func:`lag_source` of a source with a lag (``tau > 0``)."""
    tau = p[SRC_TAU]
    y = s[SRC_TORQUE]
    y += (demand - y) * -math.expm1(-dt / tau)
    full = full_load_torque(p, tab, w)
    y = min(y, max(full, demand))       # never beyond what the source gives at this speed
    if full > 0.0:
        y = max(y, min(-full, demand))  # ... nor regenerates beyond its envelope
    s[SRC_TORQUE] = y
    return y


@jit
def brake_torque(p, s, pedal, dt):
    """Total friction brake torque capacity after lag and rate limit, N m."""
    demand = pedal * p[BR.MAX_TORQUE]
    if p[ACTIVE] < 0.5:
        return demand
    tau = p[BRAKE_TAU]
    rate = p[BRAKE_RATE]
    if tau <= 0.0 and rate <= 0.0:
        s[BRAKE_TORQUE] = demand
        return demand
    y = s[BRAKE_TORQUE]
    change = demand - y
    if tau > 0.0:
        change *= -math.expm1(-dt / tau)
    if rate > 0.0:
        change = min(max(change, -rate * dt), rate * dt)
    y += change
    s[BRAKE_TORQUE] = y
    return y
