"""A driver model: closed loop on the simulator, it turns a speed cycle into a pedal cycle.

Every control period (``1 / control_rate_hz``, 10 Hz by default) the driver reads the
simulator's state, chooses throttle, brake and gear, and holds them while the simulator runs
``physics_rate_hz / control_rate_hz`` physics steps.  The pedal cycle it returns is exactly
those held inputs, so replaying it (``simulate``) reproduces the run.

Control law (per control step, SI units)
----------------------------------------
* Target: the speed cycle interpolated linearly; ``v_ref(t)``.
* Acceleration command, feedforward from the previewed target slope plus PI feedback on the
  speed error ``e = v_ref(t) - v``::

      a_cmd = [v_ref(t + T_p + dt) - v_ref(t + T_p)] / dt + k_p e + k_i * integral(e)

  With the zero-order hold of the pedals the slope over the coming control period
  ``[t, t + dt]`` is the preview that lands the speed on ``v_ref(t + dt)``; ``T_p`` (default
  0) reads further ahead for a plant with more lag.  Further previews: the driver leaves
  standstill ``launch_preview_s`` before the target does, and a voluntary upshift must be able
  to follow the target over the next ``upshift_look_ahead_s``.
  The integrator is frozen while an actuator is saturated in the direction of the error, while
  a shift interrupts the drive and at standstill (anti-windup), and is clamped.
* Force demand at the wheels from inertia and road load::

      F = m_eq(gear) a_cmd + F_R(v)                          (3.126, 3.130-3.132, 3.37)
      m_eq = m + (I_f + I_r + I_g n_f^2 + I_e n^2) / r^2     (I_e term only in gear)

* Powertrain: with the clutch in, the wheel torque of closed throttle (motoring, reverse flow
  ``T_w = n T_c / eta'`` (3.197-3.199)) is the coast torque.  Demand above it is met by the
  throttle: the engine torque ``T_e = F r / (eta n)`` (3.195-3.196) is inverted through the
  part-throttle map (``source_torque_nm`` tabulated over throttle and engine speed).  Demand
  below it is met by the brake, ``brake = (T_coast - F r) / T_b,max``.  Brake mode is entered
  only ``brake_band_n`` below the coast force and left at the coast force (hysteresis: no
  chatter), and the two pedals are never pressed together.
* Gears (manual box): neutral and the brake held at standstill, first gear for the launch;
  while driving the highest gear whose engine speed is at least ``upshift_min_rpm`` and that
  can deliver the demand with a margin, kept for at least ``shift_dwell_s`` unless the engine
  would fall below ``gearbox.downshift_rpm`` (then down, or neutral when braking) or cannot
  deliver the demand (kick-down).  The demand used for the gear is the feedforward one (what
  the trace asks), so a transient error after a shift does not shift back; only a full
  throttle held for 0.5 s lets the feedback demand choose the gear.  No gear decision is
  taken while a shift is in progress.  In ``auto`` mode the gear input is 1 (drive) when moving.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from vehicle_longdyn.driver import compiled as C
from vehicle_longdyn.driver.tables import THROTTLE_GRID
from vehicle_longdyn.driver.trace import driven_trace_report, TraceReport
from vehicle_longdyn.physics import kernel as K
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics import stepper
from vehicle_longdyn.physics.blocks import output_block
from vehicle_longdyn.physics.model import (energy_terms, initial_state, min_source_speed_rad_per_s,
                                           on_output_grid, pack, result_from_rows)
from vehicle_longdyn.physics.params import VehicleConfig
from vehicle_longdyn.physics.rates import check_physics_rate, coarse_steps, divisor_problem
from vehicle_longdyn.physics.records import (checked_pedal_cycle, deprecated_aliases,
                                             MAX_ABS_GRADE, PedalCycle, SimResult)

N_COLUMNS = 9
"""Rows of a drive's block of control-rate columns (:meth:`Driver.drive`)."""

__all__ = ['DriverParams', 'ControlState', 'DriveResult', 'Driver', 'drive_cycle', 'limit_reason']


def _positive(name, value):
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} = {value!r} is invalid: allowed > 0')


def _non_negative(name, value):
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f'{name} = {value!r} is invalid: allowed >= 0')


@dataclass(frozen=True)
class DriverParams:
    """Tuning of the driver model (defaults suit passenger cars).

    Attributes
    ----------
    control_rate_hz : pedal-cycle sample rate, Hz (a whole divisor of the physics rate).
    physics_rate_hz : simulator step rate, Hz.
    kp_per_s : proportional gain, (m/s^2) per (m/s).
    ki_per_s2 : integral gain, (m/s^2) per (m).
    integral_limit_m_per_s2 : clamp of the integral action, m/s^2.
    preview_s : how far ahead the target slope is read for the feedforward, s.
    launch_preview_s : how early the driver leaves standstill before the target does, s.
    brake_band_n : hysteresis between coasting and braking, N at the wheels.
    hold_brake : brake pedal held at standstill, 0..1.
    upshift_min_rpm : lowest engine speed the driver upshifts into, rpm.
    torque_margin : fraction of the full-load force a gear may be asked for before a kick-down.
    shift_dwell_s : minimum time between two shifts that are not forced, s.
    upshift_look_ahead_s : horizon of the target a voluntary upshift must be able to follow, s.
    max_step_s : 0 (default) steps the physics at ``physics_rate_hz``, fixed (what the sim
        node computes); > 0 lets it take error-controlled steps of up to this long, a whole
        number of physics steps and at most 100 ms, refined to ``physics_rate_hz`` at every
        launch, shift, lock-up, stop and slip event (:mod:`vehicle_longdyn.physics.stepper`).
    """

    control_rate_hz: float = 10.0
    physics_rate_hz: float = 1000.0
    kp_per_s: float = 2.0
    ki_per_s2: float = 0.5
    integral_limit_m_per_s2: float = 1.0
    preview_s: float = 0.0
    launch_preview_s: float = 0.3
    brake_band_n: float = 150.0
    hold_brake: float = 0.3
    upshift_min_rpm: float = 1700.0
    torque_margin: float = 0.9
    shift_dwell_s: float = 2.0
    upshift_look_ahead_s: float = 2.0
    max_step_s: float = 0.0

    def __post_init__(self):
        for name in ('control_rate_hz', 'physics_rate_hz', 'torque_margin'):
            _positive(f'driver.{name}', getattr(self, name))
        for name in ('kp_per_s', 'ki_per_s2', 'integral_limit_m_per_s2', 'preview_s',
                     'launch_preview_s', 'brake_band_n', 'upshift_min_rpm', 'shift_dwell_s',
                     'upshift_look_ahead_s'):
            _non_negative(f'driver.{name}', getattr(self, name))
        ratio = self.physics_rate_hz / self.control_rate_hz
        if self.control_rate_hz > self.physics_rate_hz or abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f'driver.control_rate_hz = {self.control_rate_hz!r} is invalid: '
                             f'allowed a whole divisor of physics_rate_hz '
                             f'({self.physics_rate_hz:g} Hz)')
        if not 0.0 <= self.hold_brake <= 1.0:
            raise ValueError(f'driver.hold_brake = {self.hold_brake!r} is invalid: '
                             'allowed 0..1')
        try:
            coarse_steps(self.max_step_s, self.physics_rate_hz)
        except ValueError as exc:
            raise ValueError(f'driver.{exc}') from None
        if self.torque_margin > 1.0:
            raise ValueError(f'driver.torque_margin = {self.torque_margin!r} is invalid: '
                             'allowed > 0 and <= 1')


@dataclass
class ControlState:
    """What the control law remembers from one control period to the next.

    ``integral`` of the speed error (m), ``braking`` (brake mode of the hysteresis),
    ``gear_cmd`` (the gear asked for, 0 = neutral), ``since_shift_s`` (time since the last
    gear decision) and ``wot_s`` (how long the throttle has been full).
    """

    integral: float = 0.0
    braking: bool = False
    gear_cmd: int = 0
    since_shift_s: float = 1e9
    wot_s: float = 0.0


@deprecated_aliases
@dataclass(frozen=True)
class DriveResult:
    """A driven cycle: the pedal cycle, what the vehicle did at the control samples, the report.

    ``time_s``, ``speed_m_per_s``, ``target_speed_m_per_s``, ``engine_speed_rad_per_s`` and
    ``gear`` (engaged, 0 in neutral and during a shift) are sampled at the control instants,
    including the end of the cycle.
    ``energy`` holds the simulator's energy terms (J, see :mod:`vehicle_longdyn.physics.model`)
    and ``distance_m`` the distance driven, both at the end of the cycle; ``result`` the
    simulator's outputs at the output rate when one was asked for; ``kernel_steps`` the
    kernel steps the run took (``macro``, ``rejected`` and ``fine``,
    :func:`~vehicle_longdyn.physics.stepper.step_counts`; fixed steps count as fine).
    """

    pedals: PedalCycle
    time_s: np.ndarray
    speed_m_per_s: np.ndarray
    target_speed_m_per_s: np.ndarray
    engine_speed_rad_per_s: np.ndarray
    gear: np.ndarray
    report: TraceReport
    energy: Dict[str, float] = field(default_factory=dict)
    distance_m: float = 0.0
    result: Optional[SimResult] = None
    kernel_steps: Dict[str, int] = field(default_factory=dict)


def _slot(index: int, doc: str) -> property:
    """A read-only attribute of :class:`Driver`: its packed constant ``d[index]`` as a float."""
    return property(lambda self: float(self._d[index]), doc=doc)


class Driver:
    """The control law of the module docstring, for one vehicle config.

    The control law and the run loop are compiled (:mod:`~vehicle_longdyn.driver.compiled`):
    :meth:`control` (one period, what the ``cruise`` node calls) and :meth:`drive` (a whole
    cycle, one compiled loop) run the same function; the relations below evaluate its parts.
    The vehicle's constants (``r``, ``w_max``, ...) are read off the packed constants when
    asked, and :meth:`control`'s scratch arrays are made on its first call: a
    ``drive_cycle`` (one :meth:`drive`) needs neither (written for speed: ~20 us of Python
    per call).
    """

    r = _slot(C.R, 'Wheel radius, m.')
    eta_rev = _slot(C.ETA_REV, 'Driveline efficiency in reverse flow (coasting).')
    engine_inertia = _slot(C.J_ENGINE, 'Crank-side inertia of the source, kg m^2.')
    launch_rad_per_s = _slot(C.W_LAUNCH, 'Source speed held while the launch clutch slips.')
    w_max = _slot(C.W_MAX, 'Maximum source speed, rad/s.')
    w_down = _slot(C.W_DOWN, 'Downshift speed, rad/s.')
    w_up_min = _slot(C.W_UP_MIN, 'Lowest engine speed of a voluntary upshift, rad/s.')
    w_up_max = _slot(C.W_UP_MAX, 'Upshift speed, rad/s.')
    brake_max_nm = _slot(C.BRAKE_MAX, 'Maximum brake torque, N m.')
    m_neutral = _slot(C.M_NEUTRAL, 'Equivalent mass in neutral, kg (3.172).')

    def __init__(self, config: VehicleConfig, params: DriverParams = DriverParams()):
        self.config = config
        self.params = params
        self.manual = config.gearbox.mode == 'manual'
        self.n_gears = config.n_gears
        self._p, self._tab = pack(config)
        (self._d, self.ratios, self.eta, self.w_grid, self.torque_table, self.wot_table,
         self.v_grid, self.road_table) = C.pack_driver(config, params, self._p, self._tab)
        self.mass = config.vehicle.mass_kg

    @property
    def w_min(self) -> float:
        """Lowest speed of the running source (engine idle; 0 for a motor), rad/s."""
        return min_source_speed_rad_per_s(self.config)

    @functools.cached_property
    def _scratch(self):
        """:meth:`control`'s arrays: the throttle row, the control memory, one column of
        :func:`~vehicle_longdyn.driver.compiled.ref_rows`' block, the look-ahead's offsets."""
        return (np.zeros(THROTTLE_GRID.size), np.zeros(C.N_CS),
                np.zeros((C.REF_LOOK + int(self._d[C.N_LOOK]), 1)),
                np.arange(0.0, self.params.upshift_look_ahead_s + 1e-9, 0.5))

    # -- vehicle relations --------------------------------------------------------------------
    def m_eq(self, gear: int) -> float:
        """Equivalent mass in ``gear`` (3.130-3.132); neutral when gear is 0."""
        return float(C.m_eq(self._d, self.ratios, int(gear)))

    def road_load(self, v: float) -> float:
        return float(np.interp(v, self.v_grid, self.road_table))     # (3.37), flat road

    def throttle_for(self, torque_nm: float, w: float) -> float:
        """Throttle 0..1 that gives ``torque_nm`` at the crank at speed w (inverted map)."""
        return float(C.throttle_for(self._d, self.w_grid, self.torque_table, THROTTLE_GRID,
                                    float(torque_nm), float(w), self._scratch[0]))

    def engine_speed(self, gear: int, v: float) -> float:
        """Crank speed in gear at vehicle speed v: kinematic, or the launch speed while the
        clutch slips (3.47)."""
        return max(self.ratios[gear - 1] * v / self.r, self.launch_rad_per_s)

    def wot_force(self, gear: int, v: float) -> float:
        """Full-load tractive force in gear at speed v, N (3.195-3.196); 0 beyond max rpm."""
        return float(C.wot_force(self._d, self.ratios, self.eta, self.w_grid, self.wot_table,
                                 int(gear), float(v)))

    def coast_torque_w(self, gear: int, v: float) -> float:
        """Wheel torque at closed throttle in gear (reverse flow, 3.197-3.199), N m."""
        return float(C.coast_torque_w(self._d, self.ratios, self.eta, self.w_grid,
                                      self.torque_table, int(gear), float(v)))

    def choose_gear(self, gear: int, v: float, force_n: float, braking: bool,
                    since_shift_s: float, force_ahead_n: float | None = None) -> int:
        """Manual gear for the next control period (0 = neutral).

        ``force_n`` is the demand now; ``force_ahead_n`` the largest demand of the target over
        the next ``upshift_look_ahead_s`` (a voluntary upshift must cover it too).
        """
        ahead = force_n if force_ahead_n is None else force_ahead_n
        return int(C.choose_gear(self._d, self.ratios, self.eta, self.w_grid, self.wot_table,
                                 int(gear), float(v), float(force_n), bool(braking),
                                 float(since_shift_s), float(ahead)))

    # -- one control period ---------------------------------------------------------------------
    def initial_state(self, gear: int) -> 'ControlState':
        """The controller's memory at the start, the vehicle in ``gear`` (0 = neutral)."""
        gear_cmd = gear if self.manual else 0
        return ControlState(gear_cmd=gear_cmd,
                            since_shift_s=0.0 if gear_cmd > 0 else 1e9)   # kept for the dwell

    def control(self, state: 'ControlState', t: float, v: float, engaged: int,
                ref: Callable[[float], float], refs: Callable[[np.ndarray], np.ndarray],
                grade_force_n: float = 0.0) -> Tuple[float, float, int]:
        """Throttle, brake and gear for the control period that starts at ``t``.

        ``v`` is the measured speed and ``engaged`` the engaged gear (0 in neutral and while a
        shift is in progress); ``ref(t)`` / ``refs(times)`` give the target speed at control
        times (scalar / array; the cycle's trace, or a held speed command);
        ``grade_force_n`` the grade's force, fed forward once the vehicle moves. ``state`` is
        updated for the next period. This is the whole control law: :meth:`drive` (compiled,
        the same function) and the ``cruise`` node both run it once per period.
        """
        p = self.params
        dt = 1.0 / p.control_rate_hz
        row, cs, column, look = self._scratch
        r = column[:, 0]
        r[C.REF_NOW] = ref(t)
        r[C.REF_LAUNCH] = ref(t + p.launch_preview_s)
        r[C.REF_PRE0] = ref(t + p.preview_s)
        r[C.REF_PRE1] = ref(t + p.preview_s + dt)
        r[C.REF_LOOK:] = refs(t + look)
        cs[C.CS_INTEGRAL] = state.integral
        cs[C.CS_BRAKING] = 1.0 if state.braking else 0.0
        cs[C.CS_GEAR] = state.gear_cmd
        cs[C.CS_SINCE_SHIFT] = state.since_shift_s
        cs[C.CS_WOT] = state.wot_s
        C.set_grade_force(self._d, float(grade_force_n))
        throttle, brake, gear = C.control(self._d, self.ratios, self.eta, self.w_grid,
                                          self.torque_table, self.wot_table, self.v_grid,
                                          self.road_table, THROTTLE_GRID, row, cs,
                                          float(v), int(engaged), column, 0)
        state.integral = float(cs[C.CS_INTEGRAL])
        state.braking = bool(cs[C.CS_BRAKING] > 0.5)
        state.gear_cmd = int(cs[C.CS_GEAR])
        state.since_shift_s = float(cs[C.CS_SINCE_SHIFT])
        state.wot_s = float(cs[C.CS_WOT])
        return float(throttle), float(brake), int(gear)

    # -- the run ------------------------------------------------------------------------------
    def drive(self, cycle_time_s, cycle_speed_m_per_s, road_grade: float = 0.0, *,
              output_rate_hz: Optional[float] = None) -> DriveResult:
        """Drive the speed cycle from the config's initial state; see the module docstring.

        ``output_rate_hz`` (a whole divisor of the physics rate) also returns the simulator's
        output rows of the run in ``DriveResult.result`` (what replaying the pedal cycle
        gives, to the bit, with fixed steps).
        """
        tt = np.ascontiguousarray(cycle_time_s, dtype=np.float64)
        vt = np.ascontiguousarray(cycle_speed_m_per_s, dtype=np.float64)
        if tt.ndim != 1 or tt.shape != vt.shape or tt.size < 2:
            raise ValueError('speed cycle must have at least 2 samples of time and speed')
        if not C.speed_cycle_ok(tt, vt):
            raise ValueError('speed cycle must have increasing time and finite speeds >= 0')
        if isinstance(road_grade, bool) or not isinstance(road_grade, (int, float)) \
                or not math.isfinite(road_grade) or abs(road_grade) > MAX_ABS_GRADE:
            raise ValueError(f'road_grade = {road_grade!r} is invalid: allowed '
                             f'{-MAX_ABS_GRADE:g}..{MAX_ABS_GRADE:g}')
        p = self.params
        rate = check_physics_rate(p.physics_rate_hz)
        every = 0
        if output_rate_hz is not None:
            problem = divisor_problem(output_rate_hz, rate)
            if problem:
                raise ValueError(f'output_rate_hz = {output_rate_hz!r} is invalid: allowed '
                                 f'{problem}')
            every = int(round(rate / output_rate_hz))
        dt_ctrl = 1.0 / p.control_rate_hz
        per = int(round(rate / p.control_rate_hz))
        coarse = coarse_steps(p.max_step_s, rate)
        n_ctrl = int(math.floor((tt[-1] - tt[0]) / dt_ctrl + 1e-9))
        if n_ctrl < 1:
            raise ValueError(f'speed cycle duration = {tt[-1] - tt[0]!r} s is invalid: allowed '
                             f'>= {dt_ctrl:g} s (one control period at control_rate_hz '
                             f'{p.control_rate_hz:g})')
        grade = float(road_grade)
        C.set_grade_force(self._d, self.mass * self.config.environment.gravity_m_per_s2
                          * math.sin(math.atan(grade)))
        s = initial_state(self._p, self._tab)
        stored0 = K.system_energy(self._p, s)
        start = self.initial_state(int(C.engaged_gear(s)))
        cs = np.array([start.integral, 1.0 if start.braking else 0.0, start.gear_cmd,
                       start.since_shift_s, start.wot_s])
        n = n_ctrl + 1
        # the run's control-rate columns, one recycled block (physics.blocks: 1.0 MB on UDDS,
        # no fresh memory per run): the control instants, the target, the pedals, the record,
        # the grade; every sample written by the loop (the last pedals after it): no zeroing
        # pass
        columns = output_block(N_COLUMNS, n)
        thr, brk, speed, w_eng = columns[2], columns[3], columns[6], columns[7]
        gears, g_eng = columns[4].view(np.int64), columns[5].view(np.int64)
        grades = columns[8]
        grades.fill(grade)                  # np.full(n, grade)
        # channel-major (kernel.record), every row handed out is written (out[:, :rows]): no
        # zeroing pass over ~23 MB for UDDS; memory of a block no result uses any more
        out = output_block(K.N_OUT, n_ctrl * per // every + 1 if every else 1)
        ctl = stepper.control_memory(coarse)
        # (the last row: the target at the end; the control instants np.arange(n) * dt_ctrl;
        # the target np.interp(times + tt[0], tt, vt), to the bit)
        refs, times, target, times_ok = C.ref_rows(self._d, tt, vt, n, columns[:2])
        rows, pedals_ok = C.drive_loop(
            self._p, self._tab, s, self._d, self.ratios, self.eta, self.w_grid,
            self.torque_table, self.wot_table, self.v_grid, self.road_table, THROTTLE_GRID, cs,
            refs, n_ctrl, per, 1.0 / rate, coarse, grade, every if every else n_ctrl * per + 1,
            out, thr, brk, gears, speed, w_eng, g_eng, ctl, np.zeros(THROTTLE_GRID.size),
            np.empty_like(s))
        thr[-1], brk[-1], gears[-1] = thr[-2], brk[-2], gears[-2]
        del refs                            # its block free for the next run
        # the columns passed the pedal cycle's checks as the loop and ref_rows wrote them (the
        # grade was checked above): no second pass over them; otherwise its own checks raise
        pedal_columns = dict(time_s=times, throttle=thr, brake=brk, gear=gears,
                             road_grade=grades)
        pedals = checked_pedal_cycle(**pedal_columns) if times_ok and pedals_ok \
            else PedalCycle(**pedal_columns)
        # the target at the control instants is the trace report's at its samples when the
        # cycle starts at +0 s (np.interp(times + 0, tt, vt) is np.interp(times, tt - 0, vt))
        start_zero = tt[0] == 0.0 and math.copysign(1.0, tt[0]) > 0.0
        report = driven_trace_report(tt - tt[0], vt, times, speed,
                                     target if start_zero else None)
        energy = energy_terms(self._p, s, stored0)
        result = rows_result(out[:, :rows], rate, energy, every) if every else None
        return DriveResult(pedals=pedals, time_s=times, speed_m_per_s=speed,
                           target_speed_m_per_s=target,
                           engine_speed_rad_per_s=w_eng, gear=g_eng, report=report, energy=energy,
                           distance_m=float(s[ST.X]), result=result,
                           kernel_steps=stepper.step_counts(ctl))


def drive_cycle(config: VehicleConfig, cycle_time_s, cycle_speed_m_per_s, *,
                params: DriverParams = DriverParams(), road_grade: float = 0.0,
                output_rate_hz: Optional[float] = None) -> DriveResult:
    """Drive a speed cycle with :class:`Driver` and return the pedal cycle and the report
    (and the simulator's outputs at ``output_rate_hz`` if given)."""
    return Driver(config, params).drive(cycle_time_s, cycle_speed_m_per_s, road_grade,
                                        output_rate_hz=output_rate_hz)


def rows_result(block, rate, energy, every) -> SimResult:
    """:func:`result_from_rows` of a drive's output rows, the block handed over: when the
    rows are on the output grid (as the loop writes them) their time and gear columns are
    formed in one compiled call (:func:`~vehicle_longdyn.driver.compiled.grid_columns`) in
    the block's own time and gear channels (the gear's as int64 in place of its floats), so
    every field is a view of the block, none of another's: no new memory to write (Fusion
    UDDS: two fewer arrays of 1.1 MB)."""
    if not on_output_grid(block, rate, every):
        return result_from_rows(block, rate, energy, every)
    time_s, gear = block[0], block[6].view(np.int64)
    C.grid_columns(block[6], every, float(rate), time_s, gear)
    return result_from_rows(block, rate, energy, every, time_s=time_s, gear=gear)


def limit_reason(result: DriveResult, start_s: float, end_s: float) -> str:
    """Why the vehicle left the band over [start, end]: what the pedals were doing.

    ``'full throttle'`` (the powertrain cannot do more), ``'full brake'``, ``'gear shift'``
    (drive interrupted), or ``'tracking'`` (the controller, not the vehicle).
    """
    sel = (result.time_s >= start_s - 1.0) & (result.time_s <= end_s)
    thr = result.pedals.throttle[sel]
    brk = result.pedals.brake[sel]
    if thr.size and np.mean(thr >= 0.999) > 0.5:
        return 'full throttle'
    if brk.size and np.mean(brk >= 0.999) > 0.5:
        return 'full brake'
    gear_cmd = result.pedals.gear[sel]
    engaged = result.gear[sel]
    if np.any((gear_cmd > 0) & (engaged != gear_cmd)):
        return 'gear shift'
    return 'tracking'
