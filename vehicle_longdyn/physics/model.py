"""The simulator: packs a :class:`VehicleConfig` for the kernel and runs it.

* :class:`Simulator` - stepwise, for the ROS node: ``advance(n, throttle, brake, gear, grade)``.
* :func:`simulate` - a whole pedal cycle at once (``replay``, tests, benchmarks).
* Curve helpers (:func:`wot_torque_nm`, :func:`source_torque_nm`, :func:`road_load_n`, ...)
  evaluate the kernel's own functions, so analyses and the simulator share one physics.

Energy terms (J, cumulative since reset) in ``SimResult.energy`` / ``Simulator.energy()``:
``source`` (work of the engine or motor at the crank, including what keeps a free engine
turning), losses ``driveline``, ``clutch``, ``tyre`` (slip), ``brake``, ``rolling``, ``aero``
(work against the air, negative with a strong tail wind), ``stop`` (the residual kinetic
energy removed when the vehicle comes to rest), and the state ``stored`` (kinetic +
rotational + potential). The balance ``stored - stored_0 = source - losses`` holds per step.

The source side (docs/model.md#fuel-and-electric-energy): ``fuel`` (chemical energy of the
fuel burnt) = ``source`` + ``aux`` (accessories through the alternator) + ``engine`` (engine
losses); ``battery`` (chemical energy drawn, = SOC drop x capacity) = ``source`` + ``motor``
(motor + inverter losses) + ``battery_resistive`` + ``aux``; ``regen`` is the energy returned
to the battery terminals. Each holds per step, to round-off.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vehicle_longdyn.physics import actuators, battery, components, electrical, fuel, gearbox
from vehicle_longdyn.physics import kernel as K, road_load, sources, tyres
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics import vehicle as VH
from vehicle_longdyn.physics.blocks import output_block
from vehicle_longdyn.physics.params import VehicleConfig
from vehicle_longdyn.physics import stepper
from vehicle_longdyn.physics.rates import check_physics_rate, coarse_steps, divisor_problem
from vehicle_longdyn.physics.records import (deprecated_aliases, MAX_ABS_GRADE, PedalCycle,
                                             SimResult)
from vehicle_longdyn.physics.sources import common as SC

ENERGY_TERMS = ('source', 'driveline', 'clutch', 'tyre', 'brake', 'rolling', 'aero', 'stop',
                'fuel', 'engine', 'aux', 'battery', 'battery_resistive', 'motor', 'regen')
_ENERGY_INDEX = (ST.E_SRC, ST.L_DL, ST.L_CL, ST.L_TY, ST.L_BR, ST.L_RR, ST.L_AERO, ST.L_STOP,
                 fuel.E_FUEL, fuel.L_ENGINE, electrical.E_AUX, battery.E_BATTERY,
                 battery.L_RESISTIVE, battery.L_MOTOR, battery.E_REGEN)
_ENERGY_SLOTS = np.array(_ENERGY_INDEX, dtype=np.intp)    # (one gather per energy_terms)
pack = components.pack


@functools.lru_cache(maxsize=64)
def _packed(config: VehicleConfig):
    """Cached :func:`pack` for the curve helpers (configs are frozen, so hashable)."""
    p, tab = pack(config)
    p.flags.writeable = False
    tab.flags.writeable = False
    return p, tab


def initial_state(p, tab) -> np.ndarray:
    """State at ``initial.speed`` (rolling without slip) in ``initial.gear``."""
    s = ST.empty_state()
    v0 = p[VH.SPEED0]
    r = p[VH.RADIUS]
    s[ST.V] = v0
    s[ST.WF] = v0 / r
    s[ST.WR] = v0 / r
    s[ST.TARGET] = ST.NO_TARGET
    s[ST.CLUTCH] = ST.CLUTCH_OPEN
    s[ST.WE] = p[SC.IDLE]
    s[ST.STUCK] = 1.0 if v0 == 0.0 else 0.0
    gear0 = int(p[VH.GEAR0])
    if gear0 > 0:
        n = gearbox.gear_ratio(p, tab, gear0)
        s[ST.GEAR] = gear0
        if n * v0 / r >= p[SC.LAUNCH]:
            s[ST.CLUTCH] = ST.CLUTCH_LOCKED
            s[ST.WE] = n * v0 / r
        else:
            s[ST.CLUTCH] = ST.CLUTCH_SLIP
            s[ST.WE] = p[SC.LAUNCH]
    s[ST.FZF], s[ST.FZR] = VH.static_loads(p, 1.0, 0.0)
    battery.init_state(p, s)
    return s


@deprecated_aliases
@dataclass(frozen=True)
class SimState:
    """A snapshot of the simulator after the last step (SI units, the channel names; the
    wheel and engine angles in rad, the engine torque in N m)."""

    time_s: float
    speed_m_per_s: float
    wheel_speed_rad_per_s: float
    front_wheel_speed_rad_per_s: float
    rear_wheel_speed_rad_per_s: float
    tractive_force_n: float
    slip: float
    engine_speed_rad_per_s: float
    gear: int
    distance_m: float
    acceleration_m_per_s2: float
    front_wheel_angle_rad: float
    rear_wheel_angle_rad: float
    engine_angle_rad: float
    front_normal_load_n: float
    rear_normal_load_n: float
    engine_torque_nm: float
    fuel_rate_g_per_s: float = 0.0
    fuel_g: float = 0.0
    battery_power_w: float = 0.0
    battery_soc: float = 0.0


@deprecated_aliases
class Simulator:
    """Stepwise simulator with a fixed physics step ``1 / physics_rate_hz``.

    Parameters
    ----------
    config : VehicleConfig
        Validated parameters.
    physics_rate_hz : float
        Fixed step rate, at least :data:`~vehicle_longdyn.physics.rates.MIN_PHYSICS_RATE_HZ`
        (100 Hz); 1000 Hz and 100 Hz both meet the numerics requirements.
    """

    def __init__(self, config: VehicleConfig, physics_rate_hz: float = 1000.0):
        physics_rate_hz = check_physics_rate(physics_rate_hz)
        actuators.check_rate(config, physics_rate_hz)
        self.config = config
        self.dt = 1.0 / physics_rate_hz
        self._p, self._tab = pack(config)
        self._row = np.zeros((K.N_OUT, 1))
        self.reset()

    def reset(self) -> None:
        """Back to the initial state (``initial.speed``, ``initial.gear``, t = 0)."""
        self._s = initial_state(self._p, self._tab)
        self._stored0 = K.system_energy(self._p, self._s)

    def update_runtime(self, config: VehicleConfig) -> None:
        """Take new run-time values (environment, road friction) without resetting."""
        actuators.check_rate(config, 1.0 / self.dt)
        self.config = config
        self._p, self._tab = pack(config)

    def advance(self, n_steps: int, throttle: float, brake: float, gear: int,
                road_grade: float) -> None:
        """Hold the inputs for ``n_steps`` physics steps.

        Raises ValueError (one line: the input, its value, the allowed range) for a
        non-finite or out-of-range input; the state is then unchanged.
        """
        for name, value, lo, hi in (('throttle', throttle, 0.0, 1.0),
                                    ('brake', brake, 0.0, 1.0),
                                    ('road_grade', road_grade, -MAX_ABS_GRADE, MAX_ABS_GRADE)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating,
                                                                 np.integer)) \
                    or not math.isfinite(value) or not lo <= value <= hi:
                raise ValueError(f'{name} = {value!r} is invalid: allowed {lo:g}..{hi:g}')
        n_gears = self.config.n_gears
        top = n_gears if self.config.gearbox.mode == 'manual' else 1_000_000
        for name, value, hi in (('gear', gear, top), ('n_steps', n_steps, 10 ** 12)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                    or not 0 <= value <= hi:
                allowed = f'0..{n_gears} (0 = neutral)' if name == 'gear' and hi == n_gears \
                    else '>= 0 (an integer)'
                raise ValueError(f'{name} = {value!r} is invalid: allowed {allowed}')
        K.advance(self._p, self._tab, self._s, float(throttle), float(brake), int(gear),
                  float(road_grade), self.dt, int(n_steps))

    @property
    def kernel_arrays(self):
        """``(p, tab, s)``: the packed parameters, tables and the state the kernel advances in
        place, for a compiled caller that steps and records in one call (the sim node's tick,
        nodes/compiled_tick.py; its inputs are checked by the caller). A new tuple after
        :meth:`reset` and :meth:`update_runtime`."""
        return self._p, self._tab, self._s

    @property
    def time_s(self) -> float:
        """Simulated time since reset, s."""
        return self._s[ST.NSTEP] * self.dt

    @property
    def state(self) -> SimState:
        s = self._s
        K.record(self._p, s, self.dt, self._row, 0)
        row = self._row[:, 0]
        return SimState(
            time_s=row[0], speed_m_per_s=row[1], wheel_speed_rad_per_s=row[2],
            front_wheel_speed_rad_per_s=s[ST.WF],
            rear_wheel_speed_rad_per_s=s[ST.WR], tractive_force_n=row[3], slip=row[4],
            engine_speed_rad_per_s=row[5], gear=int(row[6]), distance_m=row[7],
            acceleration_m_per_s2=row[8],
            front_wheel_angle_rad=s[ST.ANG_F], rear_wheel_angle_rad=s[ST.ANG_R],
            engine_angle_rad=s[ST.ANG_E], front_normal_load_n=s[ST.FZF],
            rear_normal_load_n=s[ST.FZR], engine_torque_nm=s[ST.TE],
            fuel_rate_g_per_s=row[11], fuel_g=row[12], battery_power_w=row[13],
            battery_soc=row[14])

    def energy(self) -> dict:
        """The energy terms since reset (see the module docstring)."""
        return energy_terms(self._p, self._s, self._stored0)


def energy_terms(p, s, stored0) -> dict:
    """The energy terms of the state ``s`` (see the module docstring); ``stored0`` is the
    stored energy at the start."""
    out = dict(zip(ENERGY_TERMS, s[_ENERGY_SLOTS].tolist()))   # float(s[i]) of each slot
    out['stored'] = float(K.system_energy(p, s) - stored0)
    return out


def simulate(config: VehicleConfig, cycle: PedalCycle, *, physics_rate_hz: float = 1000.0,
             output_rate_hz: float = 100.0, duration_s: float | None = None,
             max_step_s: float = 0.0) -> SimResult:
    """Run a pedal cycle (inputs held between samples) from the initial state.

    The run lasts until the last input sample (or ``duration_s``); outputs are sampled every
    ``physics_rate_hz / output_rate_hz`` steps (a whole number), starting with t = 0.
    ``max_step_s`` 0 steps at ``physics_rate_hz``, fixed; > 0 (a whole number of physics
    steps, at most 100 ms) takes error-controlled steps refined to ``physics_rate_hz`` at
    every event (:mod:`~vehicle_longdyn.physics.stepper`).
    """
    physics_rate_hz = check_physics_rate(physics_rate_hz)
    problem = divisor_problem(output_rate_hz, physics_rate_hz)
    if problem:
        raise ValueError(f'output_rate_hz = {output_rate_hz!r} is invalid: allowed {problem}')
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise ValueError(f'duration_s = {duration_s!r} is invalid: allowed >= 0 s')
    actuators.check_rate(config, physics_rate_hz)
    ratio = physics_rate_hz / output_rate_hz
    cycle.check_gears(config.n_gears, config.gearbox.mode)
    dt = 1.0 / physics_rate_hz
    every = int(round(ratio))
    duration = cycle.duration_s if duration_s is None else duration_s
    n_steps = int(round(duration / dt))
    n_rows = n_steps // every + 1
    p, tab = pack(config)
    s = initial_state(p, tab)
    stored0 = K.system_energy(p, s)
    out = output_block(K.N_OUT, n_rows)         # every row handed out is written
    coarse = coarse_steps(max_step_s, physics_rate_hz)
    if coarse > 1:
        ctl = stepper.control_memory(coarse)
        rows = stepper.run(p, tab, s, np.empty_like(s), ctl, cycle.time_s, cycle.throttle,
                           cycle.brake, cycle.gear, cycle.road_grade, dt, n_steps, every,
                           coarse, out)
    else:
        rows = K.run(p, tab, s, cycle.time_s, cycle.throttle, cycle.brake, cycle.gear,
                     cycle.road_grade, dt, n_steps, every, out)
    return result_from_rows(out[:, :rows], physics_rate_hz, energy_terms(p, s, stored0), every)


def result_from_rows(out, physics_rate_hz: float, energy: dict,
                     out_every: int = 0, *, time_s=None, gear=None) -> SimResult:
    """A :class:`SimResult` of the kernel's channel-major output block ``out[channel, row]``
    (:func:`kernel.record`, shape ``(N_OUT, rows)``).

    Each field but the time and the gear is a view of the block's channel (contiguous when
    the block's rows are), the gear its one conversion to int64. The time of step n is
    ``n / physics_rate_hz``, correctly rounded (the rows' ``n * dt`` carries float noise).
    ``out_every`` > 0 says the rows are every ``out_every`` steps from step 0 (the kernel's
    and the stepper's loops: outputs fall exactly on the output grid); the times are then the
    grid's, the same numbers without a pass over the rows' time channel; a block whose first
    or last row is not on that grid gets its times from the rows (:func:`on_output_grid`).
    ``time_s`` and ``gear``, if given, are those two columns as this function forms them,
    formed by the caller (the driver's one compiled pass over the gear channel,
    :func:`~vehicle_longdyn.driver.compiled.grid_columns`); they are used as they are.
    """
    if out.ndim != 2 or out.shape[0] != K.N_OUT:
        raise ValueError(f'output block of shape {out.shape} is invalid: allowed '
                         f'({K.N_OUT}, rows), channel-major')
    n = out.shape[1]
    if time_s is None:
        if on_output_grid(out, physics_rate_hz, out_every):
            time_s = np.arange(n, dtype=np.float64)
            time_s *= out_every
            time_s /= physics_rate_hz
        else:
            time_s = np.rint(out[0] * physics_rate_hz) / physics_rate_hz
    if gear is None:
        gear = out[6].astype(np.int64)
    return SimResult(time_s=time_s, speed_m_per_s=out[1], wheel_speed_rad_per_s=out[2],
                     tractive_force_n=out[3], slip=out[4], engine_speed_rad_per_s=out[5],
                     gear=gear, distance_m=out[7],
                     acceleration_m_per_s2=out[8], front_wheel_speed_rad_per_s=out[9],
                     rear_wheel_speed_rad_per_s=out[10], energy=energy,
                     fuel_rate_g_per_s=out[11], fuel_g=out[12],
                     battery_power_w=out[13], battery_soc=out[14],
                     front_slip=out[15], rear_slip=out[16],
                     front_tyre_force_n=out[17], rear_tyre_force_n=out[18],
                     front_normal_load_n=out[19], rear_normal_load_n=out[20])


def on_output_grid(out, physics_rate_hz: float, out_every: int) -> bool:
    """True if ``out_every`` > 0 and the block's first and last rows are at steps 0 and
    ``(rows - 1) out_every`` (rows every ``out_every`` steps from step 0, as the kernel's,
    the stepper's and the driver's loops write them): its times are then the grid's,
    ``k out_every / physics_rate_hz`` (:func:`result_from_rows`)."""
    n = out.shape[1]
    return bool(out_every > 0 and n > 0 and np.rint(out[0, 0] * physics_rate_hz) == 0.0
                and np.rint(out[0, n - 1] * physics_rate_hz) == (n - 1) * out_every)


def constant_inputs(duration_s: float, *, throttle=0.0, brake=0.0, gear=0,
                    road_grade=0.0) -> PedalCycle:
    """A pedal cycle that holds one set of inputs for ``duration_s``."""
    return PedalCycle(time_s=[0.0, duration_s], throttle=[throttle] * 2, brake=[brake] * 2,
                      gear=[gear] * 2, road_grade=[road_grade] * 2)


# ---- curves for the analyses (the kernel's own functions) --------------------------------
def _vectorise(fn, *arrays):
    arrays = np.broadcast_arrays(*[np.asarray(a, dtype=float) for a in arrays])
    out = np.empty(arrays[0].shape)
    flat = [a.ravel() for a in arrays]
    res = out.ravel()
    for i in range(res.size):
        res[i] = fn(*[a[i] for a in flat])
    return out if out.ndim else float(out)


def wot_torque_nm(config: VehicleConfig, engine_speed_rad_per_s):
    """Full-load torque of the torque source at the crank, N m (motor: its envelope)."""
    p, tab = _packed(config)
    return _vectorise(lambda w: sources.full_load_torque(p, tab, w), engine_speed_rad_per_s)


def source_torque_nm(config: VehicleConfig, throttle, engine_speed_rad_per_s):
    """Source torque at a throttle 0..1 and speed, N m (with motoring and rev limiter)."""
    p, tab = _packed(config)
    return _vectorise(lambda th, w: sources.source_torque(p, tab, th, 0.0, w, 0.0, 0.0),
                      throttle, engine_speed_rad_per_s)


def max_source_speed_rad_per_s(config: VehicleConfig) -> float:
    """Maximum engine (or motor) speed, rad/s."""
    return sources.source_of(config).max_speed_rad_per_s(config)


def min_source_speed_rad_per_s(config: VehicleConfig) -> float:
    """Lowest speed of a running source (engine idle; 0 for a motor), rad/s."""
    return sources.source_of(config).idle_speed_rad_per_s(config)


def launch_speed_rad_per_s(config: VehicleConfig) -> float:
    """Source speed held while the launch clutch slips (0 for a motor), rad/s."""
    return sources.source_of(config).launch_speed_rad_per_s(config)


def source_inertia_kg_m2(config: VehicleConfig) -> float:
    """Crank-side inertia of the source: engine + flywheel + clutch, or the rotor, kg m^2."""
    return sources.source_of(config).inertia_kg_m2(config)


def road_load_n(config: VehicleConfig, speed_m_per_s, road_grade=0.0):
    """Resistive force F_R = F_RR + F_A + F_G at steady speed, N (3.37)."""
    p, _ = _packed(config)
    return _vectorise(lambda v, grade: road_load.total(p, v, grade), speed_m_per_s, road_grade)


def road_load_function(config: VehicleConfig, road_grade: float = 0.0,
                       terms=('rolling', 'aero', 'grade')):
    """A fast scalar ``f(v)`` of the road load (or the chosen terms of it) on one grade, N."""
    p, _ = _packed(config)
    theta = math.atan(road_grade)                            # (3.35)
    cth, sth = math.cos(theta), math.sin(theta)
    k_rr, k_aero, k_grade = (1.0 if name in terms else 0.0
                             for name in ('rolling', 'aero', 'grade'))
    forces = road_load.forces

    def f(v):
        f_rr, f_aero, f_grade = forces(p, float(v), cth, sth)
        return k_rr * f_rr + k_aero * f_aero + k_grade * f_grade      # (3.37)
    return f


def tyre_force_n(config: VehicleConfig, slip, normal_load_n):
    """Longitudinal force of ONE tyre of the configured model at a slip and tyre load, N."""
    p, _ = _packed(config)
    return _vectorise(lambda sl, fz: tyres.tyre_force_slope(p, sl, fz)[0], slip, normal_load_n)


def tyre_peak_force_n(config: VehicleConfig, normal_load_n):
    """Peak longitudinal force of ONE tyre (times road friction) at a tyre load, N."""
    p, _ = _packed(config)
    return _vectorise(lambda fz: tyres.tyre_peak(p, fz), normal_load_n)


def axle_tyre_force_n(config: VehicleConfig, axle: str, slip, axle_load_n):
    """Force of the ``front`` or ``rear`` axle, ``n F(S, Fz_axle / n)``, N."""
    n = float(config.vehicle.tyres_per_axle[0 if axle == 'front' else 1])
    return n * np.asarray(tyre_force_n(config, slip, np.asarray(axle_load_n) / n))


def axle_peak_force_n(config: VehicleConfig, axle: str, axle_load_n):
    """Peak force of the ``front`` or ``rear`` axle, ``n F_peak(Fz_axle / n)``, N."""
    n = float(config.vehicle.tyres_per_axle[0 if axle == 'front' else 1])
    out = n * np.asarray(tyre_peak_force_n(config, np.asarray(axle_load_n, dtype=float) / n))
    return out if out.ndim else float(out)


def fuel_rate_g_per_s(config: VehicleConfig, engine_speed_rad_per_s, torque_nm,
                      throttle=1.0):
    """Fuel flow of the config's fuel model at an engine speed and crank torque, g/s.

    The torque is what the engine delivers at the crank; the accessories
    (``electrical.aux_power_w`` through the alternator) are added as the kernel adds them.
    """
    p, tab = _packed(config)
    aux_w = p[electrical.AUX_SHAFT_W]
    off = int(p[fuel.TABLE_OFF])

    def f(th, w, t):
        if w <= 0.0:
            return 0.0
        return fuel.fuel_rate(p[fuel.MODEL], tab, off, p[fuel.WILLANS_E], p[fuel.WILLANS_TF],
                              p[fuel.WILLANS_P0], p[fuel.LHV], p[fuel.CUTOFF_W],
                              p[fuel.IDLE_G_PER_S], th, w, t + aux_w / w)
    return _vectorise(f, throttle, engine_speed_rad_per_s, torque_nm)


def battery_power_w(config: VehicleConfig, motor_torque_nm, motor_speed_rad_per_s,
                    soc=None):
    """(terminal, chemical) battery power, W, for a motor torque and speed: motor work +
    motor/inverter loss + accessories at the terminals; chemical = terminal + I^2 R at the
    OCV of ``soc`` (default ``battery.initial_soc``)."""
    p, tab = _packed(config)
    soc = p[battery.SOC0] if soc is None else soc
    v_oc = battery.open_circuit_voltage(tab, int(p[battery.OCV_OFF]), soc)

    def terminal(t, w):
        return (t * w + battery.motor_loss(p[battery.LOSS_MODEL], tab, int(p[battery.LOSS_OFF]),
                                           p[battery.KC], p[battery.KI], p[battery.KW],
                                           p[battery.KCONST], t, w) + p[electrical.AUX_W])

    def chemical(t, w):
        return v_oc * battery.current_for_power(terminal(t, w), v_oc, p[battery.R_OHM])
    return (_vectorise(terminal, motor_torque_nm, motor_speed_rad_per_s),
            _vectorise(chemical, motor_torque_nm, motor_speed_rad_per_s))
