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

import math
from dataclasses import dataclass, field
from typing import Callable, Dict, Tuple

import numpy as np

from vehicle_longdyn.driver.trace import TraceReport, trace_report
from vehicle_longdyn.physics.model import (launch_speed_rad_per_s, max_source_speed_rad_per_s,
                                           min_source_speed_rad_per_s, road_load_n,
                                           Simulator, source_inertia_kg_m2, source_torque_nm,
                                           wot_torque_nm)
from vehicle_longdyn.interfaces import RPM_TO_RAD_PER_S
from vehicle_longdyn.physics.params import VehicleConfig
from vehicle_longdyn.physics.records import PedalCycle

__all__ = ['DriverParams', 'ControlState', 'DriveResult', 'Driver', 'drive_cycle', 'limit_reason']

_THROTTLE_GRID = np.linspace(0.0, 1.0, 101)
_STANDSTILL_M_PER_S = 0.05
_MOVING_TARGET_M_PER_S = 0.01
_UPSHIFT_RESERVE = 0.8      # an upshift may use at most this share of the allowed force
_DOWNSHIFT_HEADROOM = 0.92  # a downshift lands below this share of the upshift speed
_KICKDOWN_WOT_S = 0.5       # full throttle this long lets the speed error choose the gear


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


@dataclass(frozen=True)
class DriveResult:
    """A driven cycle: the pedal cycle, what the vehicle did at the control samples, the report.

    ``time``, ``speed``, ``target_speed``, ``engine_speed`` and ``gear`` (engaged, 0 in neutral
    and during a shift) are sampled at the control instants, including the end of the cycle.
    ``energy`` holds the simulator's energy terms (J, see :mod:`vehicle_longdyn.physics.model`)
    and ``distance_m`` the distance driven, both at the end of the cycle.
    """

    pedals: PedalCycle
    time: np.ndarray
    speed: np.ndarray
    target_speed: np.ndarray
    engine_speed: np.ndarray
    gear: np.ndarray
    report: TraceReport
    energy: Dict[str, float] = field(default_factory=dict)
    distance_m: float = 0.0


class Driver:
    """The control law of the module docstring, for one vehicle config."""

    def __init__(self, config: VehicleConfig, params: DriverParams = DriverParams()):
        self.config = config
        self.params = params
        veh = config.vehicle
        self.r = veh.wheel_radius_m
        self.mass = veh.mass_kg
        self.manual = config.gearbox.mode == 'manual'
        self.n_gears = config.n_gears
        self.ratios = np.array([config.overall_ratio(g) for g in range(1, self.n_gears + 1)])
        self.eta = np.array([config.gear_efficiency(g) for g in range(1, self.n_gears + 1)])
        self.eta_rev = config.driveline.efficiency_reverse
        self.engine_inertia = source_inertia_kg_m2(config)
        self.launch_rad_per_s = launch_speed_rad_per_s(config)
        self.w_min = min_source_speed_rad_per_s(config)
        self.w_max = max_source_speed_rad_per_s(config)
        self.w_down = max(config.gearbox.downshift_rpm * RPM_TO_RAD_PER_S,
                          1.05 * self.launch_rad_per_s)
        self.w_up_min = max(params.upshift_min_rpm * RPM_TO_RAD_PER_S, self.w_down * 1.1)
        self.w_up_max = min(config.gearbox.upshift_rpm * RPM_TO_RAD_PER_S, 0.97 * self.w_max)
        self.brake_max_nm = config.brakes.max_torque_nm
        j_wheels = config.wheels.front_axle_inertia_kg_m2 + config.wheels.rear_axle_inertia_kg_m2
        j_out = config.gearbox.output_inertia_kg_m2 * config.gearbox.final_drive ** 2
        self.m_neutral = self.mass + (j_wheels + j_out) / self.r ** 2          # (3.172)
        # tables: engine torque over (speed, throttle); WOT; road load over speed
        self.w_grid = np.linspace(0.0, self.w_max, 131)
        self.torque_table = np.asarray(source_torque_nm(
            config, _THROTTLE_GRID[None, :], self.w_grid[:, None]))     # (speed, throttle)
        self.wot_table = np.asarray(wot_torque_nm(config, self.w_grid))
        v_top = self.w_max * self.r / min(self.ratios.min(), 1e9) * 1.05 + 1.0
        self.v_grid = np.linspace(0.0, v_top, 200)
        self.road_table = np.asarray(road_load_n(config, self.v_grid))

    # -- vehicle relations --------------------------------------------------------------------
    def m_eq(self, gear: int) -> float:
        """Equivalent mass in ``gear`` (3.130-3.132); neutral when gear is 0."""
        if gear < 1:
            return self.m_neutral
        n = self.ratios[gear - 1]
        return self.m_neutral + self.engine_inertia * n * n / self.r ** 2

    def road_load(self, v: float) -> float:
        return float(np.interp(v, self.v_grid, self.road_table))     # (3.37), flat road

    def _torque_row(self, w: float) -> np.ndarray:
        """Engine torque over the throttle grid at speed w."""
        w = min(max(w, 0.0), self.w_max)
        j = min(int(w / self.w_grid[1]), len(self.w_grid) - 2)
        q = (w - self.w_grid[j]) / self.w_grid[1]
        return (1.0 - q) * self.torque_table[j] + q * self.torque_table[j + 1]

    def throttle_for(self, torque_nm: float, w: float) -> float:
        """Throttle 0..1 that gives ``torque_nm`` at the crank at speed w (inverted map)."""
        row = np.maximum.accumulate(self._torque_row(w))
        return float(np.interp(torque_nm, row, _THROTTLE_GRID))

    def engine_speed(self, gear: int, v: float) -> float:
        """Crank speed in gear at vehicle speed v: kinematic, or the launch speed while the
        clutch slips (3.47)."""
        return max(self.ratios[gear - 1] * v / self.r, self.launch_rad_per_s)

    def wot_force(self, gear: int, v: float) -> float:
        """Full-load tractive force in gear at speed v, N (3.195-3.196); 0 beyond max rpm."""
        w_kin = self.ratios[gear - 1] * v / self.r
        if w_kin >= self.w_max:
            return 0.0
        w = max(w_kin, self.launch_rad_per_s)
        t = float(np.interp(w, self.w_grid, self.wot_table))
        return self.eta[gear - 1] * self.ratios[gear - 1] * t / self.r

    def coast_torque_w(self, gear: int, v: float) -> float:
        """Wheel torque at closed throttle in gear (reverse flow, 3.197-3.199), N m."""
        if gear < 1:
            return 0.0
        n = self.ratios[gear - 1]
        w_kin = n * v / self.r
        if w_kin < self.launch_rad_per_s:
            return 0.0               # slipping launch clutch passes only positive torque
        t = float(self._torque_row(w_kin)[0])
        return n * t / self.eta_rev if t < 0.0 else self.eta[gear - 1] * n * t

    # -- gear strategy --------------------------------------------------------------------------
    def choose_gear(self, gear: int, v: float, force_n: float, braking: bool,
                    since_shift_s: float, force_ahead_n: float | None = None) -> int:
        """Manual gear for the next control period (0 = neutral).

        ``force_n`` is the demand now; ``force_ahead_n`` the largest demand of the target over
        the next ``upshift_look_ahead_s`` (a voluntary upshift must cover it too).
        """
        p = self.params
        if gear < 1:
            if braking or force_n <= 0.0:
                return 0
            return self._best_gear(v, force_n, launch=True)
        w = self.ratios[gear - 1] * v / self.r
        if braking:
            if w < self.w_down and gear == 1:
                return 0
            if w < self.w_down:
                return 0 if v * self.ratios[0] / self.r < self.w_down else gear
            return gear
        capable = force_n <= p.torque_margin * self.wot_force(gear, v)
        if w > self.w_up_max or (w < self.w_down and gear > 1) or not capable:
            return self._best_gear(v, force_n, launch=False, current=gear)
        if since_shift_s < p.shift_dwell_s:
            return gear
        # a voluntary upshift must leave a reserve, or the next period would kick down again
        ahead = force_n if force_ahead_n is None else max(force_n, force_ahead_n)
        best = self._best_gear(v, ahead / _UPSHIFT_RESERVE, launch=False, current=gear)
        return best if best > gear else gear

    def _best_gear(self, v: float, force_n: float, launch: bool, current: int = 0) -> int:
        """Highest gear at or above ``upshift_min_rpm`` able to deliver ``force_n`` with the
        torque margin, else the strongest gear; a downshift must land below
        ``_DOWNSHIFT_HEADROOM`` of the upshift speed (no up-down chatter at the limit)."""
        p = self.params
        best = None
        strongest, strongest_force = 1, -1.0
        for g in range(self.n_gears, 0, -1):
            w = self.ratios[g - 1] * v / self.r
            w_cap = self.w_up_max * (_DOWNSHIFT_HEADROOM if g < current else 1.0)
            if w > w_cap:
                continue
            f = self.wot_force(g, v)
            if f > strongest_force:
                strongest, strongest_force = g, f
            if g > 1 and w < (self.w_up_min if best is None else self.w_down):
                continue
            if force_n <= p.torque_margin * f:
                best = g
                break
        if best is None and strongest_force < 0.0:
            return max(current, 1)
        return strongest if best is None else best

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
        updated for the next period. This is the whole control law: :meth:`drive` and the
        ``cruise`` node both call it once per period.
        """
        p = self.params
        dt = 1.0 / p.control_rate_hz
        e = ref(t) - v
        target_ahead = max(ref(t + p.launch_preview_s), ref(t + p.preview_s + dt))
        if v < _STANDSTILL_M_PER_S and target_ahead < _MOVING_TARGET_M_PER_S:
            # standstill: neutral, brake held, integrator reset
            state.integral = 0.0
            state.braking = True
            if state.gear_cmd != 0:
                state.since_shift_s = 0.0
            state.gear_cmd = 0
            state.since_shift_s += dt
            return 0.0, p.hold_brake, 0
        a_ff = (ref(t + p.preview_s + dt) - ref(t + p.preview_s)) / dt
        a_cmd = a_ff + p.kp_per_s * e + p.ki_per_s2 * state.integral
        gear_cmd = state.gear_cmd
        g_model = engaged if engaged > 0 else gear_cmd
        if not self.manual:
            g_model = max(engaged, 1)
        road = self.road_load(v) + grade_force_n * (1.0 if v > 0 else 0.0)
        force = self.m_eq(g_model) * a_cmd + road
        # the gear is chosen for what the trace asks (feedforward), not for transient
        # errors; a sustained full throttle (the error does not close) kicks down
        force_gear = self.m_eq(g_model) * a_ff + road
        if state.wot_s >= _KICKDOWN_WOT_S:
            force_gear = max(force_gear, force)
        # gear for this period
        shifting = self.manual and gear_cmd > 0 and engaged != gear_cmd and engaged == 0 \
            and state.since_shift_s > 0.0
        if self.manual and not shifting:
            look = t + np.arange(0.0, p.upshift_look_ahead_s + 1e-9, 0.5)
            v_look = refs(look)
            a_look = float(np.max(np.diff(v_look))) / 0.5 if look.size > 1 else 0.0
            force_ahead = self.m_eq(gear_cmd + 1 if gear_cmd < self.n_gears else gear_cmd) \
                * a_look + self.road_load(float(v_look.max()))
            new_gear = self.choose_gear(gear_cmd, v, force_gear, state.braking,
                                        state.since_shift_s, force_ahead)
            if new_gear != gear_cmd:
                gear_cmd = new_gear
                state.since_shift_s = 0.0
        elif not self.manual:
            gear_cmd = 1
        state.gear_cmd = gear_cmd
        in_gear = (engaged == gear_cmd and gear_cmd > 0) if self.manual else engaged > 0
        g_now = engaged if not self.manual else gear_cmd
        coast_w = self.coast_torque_w(g_now, v) if in_gear else 0.0
        need_w = force * self.r
        if state.braking and need_w > coast_w:
            state.braking = False
        elif not state.braking and need_w < coast_w - p.brake_band_n * self.r:
            state.braking = True
        throttle = brake = 0.0
        if state.braking:
            brake = min(max((coast_w - need_w) / self.brake_max_nm, 0.0), 1.0)
        elif in_gear or (self.manual and gear_cmd > 0 and engaged == 0
                         and self.ratios[gear_cmd - 1] * v / self.r < self.launch_rad_per_s):
            n = self.ratios[g_now - 1]
            w = self.engine_speed(g_now, v)
            if need_w > 0:
                te = need_w / (self.eta[g_now - 1] * n)          # (3.195-3.196)
            else:
                te = need_w * self.eta_rev / n                   # (3.197-3.199)
            throttle = min(max(self.throttle_for(te, w), 0.0), 1.0)
        # anti-windup: integrate only when the actuators can act on the error
        saturated = (throttle >= 1.0 and e > 0) or (brake >= 1.0 and e < 0)
        interrupted = self.manual and gear_cmd > 0 and not in_gear and not state.braking
        if not saturated and not interrupted:
            integral = state.integral + e * dt
            lim = p.integral_limit_m_per_s2 / p.ki_per_s2 if p.ki_per_s2 > 0 else 0.0
            state.integral = min(max(integral, -lim), lim)
        state.wot_s = state.wot_s + dt if throttle >= 1.0 else 0.0
        state.since_shift_s += dt
        return throttle, brake, gear_cmd

    # -- the run ------------------------------------------------------------------------------
    def drive(self, cycle_time_s, cycle_speed_m_per_s, road_grade: float = 0.0) -> DriveResult:
        """Drive the speed cycle from the config's initial state; see the module docstring."""
        tt = np.asarray(cycle_time_s, dtype=np.float64)
        vt = np.asarray(cycle_speed_m_per_s, dtype=np.float64)
        if tt.ndim != 1 or tt.shape != vt.shape or tt.size < 2:
            raise ValueError('speed cycle must have at least 2 samples of time and speed')
        if np.any(np.diff(tt) <= 0) or not np.all(np.isfinite(vt)) or np.any(vt < 0):
            raise ValueError('speed cycle must have increasing time and finite speeds >= 0')
        p = self.params
        dt = 1.0 / p.control_rate_hz
        per = int(round(p.physics_rate_hz / p.control_rate_hz))
        n_ctrl = int(math.floor((tt[-1] - tt[0]) / dt + 1e-9))
        t0 = tt[0]
        sim = Simulator(self.config, physics_rate_hz=p.physics_rate_hz)

        def ref(t):
            return float(np.interp(t + t0, tt, vt))     # pedal time 0 = first sample

        def refs(times):
            return np.interp(times + t0, tt, vt)

        times = np.arange(n_ctrl + 1) * dt
        thr = np.zeros(n_ctrl + 1)
        brk = np.zeros(n_ctrl + 1)
        gears = np.zeros(n_ctrl + 1, dtype=np.int64)
        speed = np.zeros(n_ctrl + 1)
        w_eng = np.zeros(n_ctrl + 1)
        g_eng = np.zeros(n_ctrl + 1, dtype=np.int64)
        state = self.initial_state(sim.state.gear)
        mass_g = self.mass * self.config.environment.gravity_m_per_s2
        grade_force = mass_g * math.sin(math.atan(road_grade))
        for k in range(n_ctrl + 1):
            st = sim.state
            speed[k], w_eng[k], g_eng[k] = st.speed, st.engine_speed, st.gear
            if k == n_ctrl:
                break
            throttle, brake, gear = self.control(state, times[k], st.speed, st.gear, ref, refs,
                                                 grade_force)
            thr[k], brk[k], gears[k] = throttle, brake, gear
            sim.advance(per, throttle, brake, gear, road_grade)
        thr[-1], brk[-1], gears[-1] = thr[-2], brk[-2], gears[-2]
        pedals = PedalCycle(time=times, throttle=thr, brake=brk, gear=gears,
                            road_grade=np.full(times.size, float(road_grade)))
        target = np.interp(times + t0, tt, vt)
        report = trace_report(tt - t0, vt, times, speed)
        return DriveResult(pedals=pedals, time=times, speed=speed, target_speed=target,
                           engine_speed=w_eng, gear=g_eng, report=report,
                           energy=sim.energy(), distance_m=sim.state.distance)


def drive_cycle(config: VehicleConfig, cycle_time_s, cycle_speed_m_per_s, *,
                params: DriverParams = DriverParams(), road_grade: float = 0.0) -> DriveResult:
    """Drive a speed cycle with :class:`Driver` and return the pedal cycle and the report."""
    return Driver(config, params).drive(cycle_time_s, cycle_speed_m_per_s, road_grade)


def limit_reason(result: DriveResult, start_s: float, end_s: float) -> str:
    """Why the vehicle left the band over [start, end]: what the pedals were doing.

    ``'full throttle'`` (the powertrain cannot do more), ``'full brake'``, ``'gear shift'``
    (drive interrupted), or ``'tracking'`` (the controller, not the vehicle).
    """
    sel = (result.time >= start_s - 1.0) & (result.time <= end_s)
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
