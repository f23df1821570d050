"""The settings of the nodes: the parameters that are a node's, not the vehicle's.

A params file holds the vehicle and the node settings side by side (``rate_hz`` next to
``vehicle.mass``), so the loader knows every name a file may hold and refuses the others. Each
settings class is a :class:`~vehicle_longdyn.physics.params.ParameterGroup` of ``spec(...)``
fields, exactly like a group of the vehicle config: one validation, one coercion, one error
format (``<name> = <value> is invalid: allowed >= lo and <= hi``). Which node declares which
sets is :mod:`vehicle_longdyn.nodes.settings`; how is :mod:`vehicle_longdyn.nodes.parameters`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, Mapping, Optional, Tuple

from vehicle_longdyn.coastdown.procedure import (air_density, ProcedureSettings,
                                                 SETTINGS_RENAMES)
from vehicle_longdyn.driver.controller import DriverParams
from vehicle_longdyn.io.parameter_set import ParameterSet
from vehicle_longdyn.io.sensors import SensorSettings
from vehicle_longdyn.physics.params import invalid, ParameterGroup, spec
from vehicle_longdyn.physics.records import deprecated_aliases


def check_whole_divisor(name: str, rate_hz: float, physics_rate_hz: float) -> None:
    """Raise the one-line ParameterError unless ``rate_hz`` divides ``physics_rate_hz``."""
    ratio = physics_rate_hz / rate_hz
    if rate_hz > physics_rate_hz or abs(ratio - round(ratio)) > 1e-9:
        invalid(name, rate_hz, f'a whole divisor of physics_rate_hz ({physics_rate_hz:g}) Hz')


@dataclass(frozen=True)
class SimSettings(ParameterGroup):
    """Settings of the ``sim`` node (the physics rate is the vehicle config's)."""

    PREFIX = ''
    rate_hz: float = spec(100.0, 0.0, 10000.0, unit='Hz', lo_open=True,
                          desc='output publish rate')
    real_time_factor: float = spec(1.0, 0.0, 1000.0, runtime=True,
                                   desc='pace with publish_clock (1 = wall clock, 0 = as fast '
                                        'as possible)')
    publish_clock: bool = spec(False, desc='own time: publish /clock and advance it per step')
    input_timeout_s: float = spec(1.0, 0.0, 3600.0, unit='s',
                                  desc='no input for this long -> throttle 0 (0 = never)')
    lockstep: bool = spec(False, desc='with publish_clock: advance one tick per ~/step call or '
                                      'step message, never by the wall clock')

    def __post_init__(self):
        self._validate_fields()
        if self.lockstep and not self.publish_clock:
            invalid('lockstep', True, 'true only with publish_clock: true (the sim must own '
                                      'time to wait for its steps)')

    def check_rates(self, physics_rate_hz: float) -> None:
        """``rate_hz`` must divide the physics rate (whole physics steps per tick)."""
        check_whole_divisor('rate_hz', self.rate_hz, physics_rate_hz)


@deprecated_aliases(renames=SETTINGS_RENAMES)
@dataclass(frozen=True)
class CoastdownSettings(ParameterGroup):
    """Parameters of the ``coastdown`` node (all read-only: a change needs a restart).

    The Python fields say their unit (``mass_kg``, ``start_speed_m_per_s``, ...); the ROS
    parameters keep the short names (``mass``, ``start_speed``, ``ambient.air_temperature``).
    Grade rise/run. ``0`` for ``mass``, ``wheel_radius`` and the ``ambient.*`` values means
    "take the sim's value" (or unknown without a sim).
    """

    PARAMETER_NAMES = {'ambient_air_temperature_k': 'ambient.air_temperature',
                       'ambient_air_pressure_pa': 'ambient.air_pressure',
                       'ambient_wind_speed_m_per_s': 'ambient.wind_speed'}

    runs: int = spec(4, 1, 1000, desc='number of coast-down runs to record')
    start_speed_m_per_s: float = spec(30.0, 0.5, 150.0, unit='m/s',
                                      desc='speed at which a run starts', key='start_speed')
    end_speed_m_per_s: float = spec(10.0, 0.1, 150.0, unit='m/s',
                                    desc='speed at which a run ends (< start_speed)',
                                    key='end_speed')
    speed_margin_m_per_s: float = spec(1.0, 0.0, 20.0, unit='m/s',
                                       desc='accelerate to start_speed plus this before neutral '
                                            '(watch-only: a run may start this much below '
                                            'start_speed)', key='speed_margin')
    alternate_direction: bool = spec(True, desc='every second run in the opposite direction '
                                                '(flips grade and, on the sim, the wind)')
    grade: float = spec(0.0, -0.3, 0.3, unit='rise/run',
                        desc='road grade in the +1 direction (published on road_grade times '
                             'the direction)')
    watch_only: bool = spec(False, desc='record only: publish no command and set no parameter')
    output: str = spec('', desc='bag directory to create (empty: coastdown_YYYYmmdd_HHMMSS in '
                                'the working directory)')
    sim_node: str = spec('sim', desc='the sim node whose parameters are read (mass, wheel '
                                     'radius, gears, ambient) and whose wind direction is '
                                     'flipped; relative names resolve in the namespace of '
                                     'this node; empty: no sim (a real vehicle)')
    sim_timeout_s: float = spec(30.0, 0.1, 3600.0, unit='s',
                                desc='wall time to wait for the sim node parameter services '
                                     'before giving up')
    mass_kg: float = spec(0.0, 0.0, 1.0e5, unit='kg', desc='test mass (0 = the sim vehicle.mass)',
                          key='mass')
    wheel_radius_m: float = spec(0.0, 0.0, 5.0, unit='m',
                                 desc='rolling radius (0 = the sim vehicle.wheel_radius)',
                                 key='wheel_radius')
    ambient_air_temperature_k: float = spec(0.0, 0.0, 400.0, unit='K',
                                            desc='ambient temperature (0 = the sim '
                                                 'environment.air_temperature)')
    ambient_air_pressure_pa: float = spec(0.0, 0.0, 2.0e5, unit='Pa',
                                          desc='ambient pressure (0 = the sim '
                                               'environment.air_pressure)')
    ambient_wind_speed_m_per_s: float = spec(0.0, 0.0, 50.0, unit='m/s',
                                             desc='wind speed (0 = the sim '
                                                  'environment.wind_speed)')
    throttle: float = spec(1.0, 0.05, 1.0, desc='accelerator pedal while accelerating')
    shift_speeds_m_per_s: Tuple[float, ...] = spec(
        (), 0.0, 150.0, unit='m/s', key='shift_speeds',
        desc='scripted upshift speeds (gear k+1 above the k-th); empty = from the sim gearbox '
             '(drive for an automatic box)')
    recover_brake: float = spec(0.3, 0.0, 1.0, desc='brake pedal while recovering between runs')
    recover_speed_m_per_s: float = spec(5.0, 0.0, 150.0, unit='m/s', key='recover_speed',
                                        desc='brake down to this speed between runs (>= '
                                             'end_speed: no braking)')
    settle_time_s: float = spec(1.0, 0.0, 60.0, unit='s',
                                desc='node-clock time from the vehicle reporting neutral '
                                     '(current_gear 0) to the start of the run (the shift and '
                                     'tyre transients)')
    control_rate_hz: float = spec(20.0, 1.0, 1000.0, unit='Hz',
                                  desc='command publish rate (node clock)')
    accelerate_timeout_s: float = spec(600.0, 1.0, 1.0e5, unit='s',
                                       desc='node-clock time allowed to reach the start speed '
                                            'before the test fails')

    def __post_init__(self):
        self._validate_fields()
        if not self.end_speed_m_per_s < self.start_speed_m_per_s:
            invalid('end_speed', self.end_speed_m_per_s,
                    f'< start_speed ({self.start_speed_m_per_s:g}) m/s')
        if list(self.shift_speeds_m_per_s) != sorted(self.shift_speeds_m_per_s):
            invalid('shift_speeds', list(self.shift_speeds_m_per_s), 'increasing speeds in m/s')

    def procedure_settings(self) -> ProcedureSettings:
        """The settings the test procedure (``coastdown/procedure.py``) runs on."""
        return ProcedureSettings(**{name: getattr(self, name) for name in
                                    ProcedureSettings.__dataclass_fields__})

    def test_conditions(self, sim: Mapping[str, Any], have_sim: bool) -> Dict[str, Any]:
        """The test's vehicle and ambient conditions for the coast-down metadata (``mass_kg``,
        ``wheel_radius_m``, ``vehicle_source``, ``ambient``): these settings, their 0 taken
        from the sim's parameter values ``sim`` (``{'vehicle.mass': ..}``; None when unknown;
        without a sim, ``have_sim`` False, no wind)."""
        def given(value: float, key: str) -> Optional[float]:
            if value:
                return float(value)
            got = sim.get(key)
            return None if got is None else float(got)

        temperature = given(self.ambient_air_temperature_k, 'environment.air_temperature')
        pressure = given(self.ambient_air_pressure_pa, 'environment.air_pressure')
        density = air_density(temperature, pressure,
                              None if self.ambient_air_temperature_k
                              or self.ambient_air_pressure_pa
                              else sim.get('environment.air_density'))
        wind = given(self.ambient_wind_speed_m_per_s, 'environment.wind_speed')
        if wind is None:
            wind = None if have_sim else 0.0
        sources = ['parameter' if value else ('sim' if key in sim else 'unknown')
                   for value, key in ((self.mass_kg, 'vehicle.mass'),
                                      (self.wheel_radius_m, 'vehicle.wheel_radius'))]
        return {
            'mass_kg': given(self.mass_kg, 'vehicle.mass'),
            'wheel_radius_m': given(self.wheel_radius_m, 'vehicle.wheel_radius'),
            'vehicle_source': {'mass': sources[0], 'wheel_radius': sources[1]},
            'ambient': {'air_temperature_k': temperature, 'air_pressure_pa': pressure,
                        'air_density_kg_per_m3': density, 'wind_speed_m_per_s': wind,
                        'wind_direction_deg': sim.get('environment.wind_direction_deg')}}


@dataclass(frozen=True)
class CruiseSettings(ParameterGroup):
    """Parameters of the ``cruise`` node (read-only: a change needs a restart).

    The vehicle is not among them: the node reads it from the sim's parameters
    (``sim_node``). The gains and the brake band are those of the driver model
    (:class:`~vehicle_longdyn.driver.controller.DriverParams`), with its defaults.
    """

    sim_node: str = spec('sim', desc='the sim node whose parameters describe the vehicle '
                                     '(read once at start through its parameter services); '
                                     'relative names resolve in the namespace of this node')
    sim_timeout_s: float = spec(30.0, 0.1, 3600.0, unit='s',
                                desc='wall time to wait for the sim node parameter services '
                                     'before giving up (exit 1)')
    control_rate_hz: float = spec(10.0, 1.0, 1000.0, unit='Hz',
                                  desc='control period of the pedals and gear (node clock)')
    cmd_timeout_s: float = spec(1.0, 0.0, 3600.0, unit='s',
                                desc='no cmd_speed for this long (node clock) -> release the '
                                     'throttle and brake to a stop (0 = never)')
    accel_limit_m_per_s2: float = spec(2.0, 0.1, 10.0, unit='m/s^2',
                                       desc='the target rises to a higher cmd_speed at this '
                                            'rate (a step becomes a ramp)')
    decel_limit_m_per_s2: float = spec(2.0, 0.1, 10.0, unit='m/s^2',
                                       desc='the target falls to a lower cmd_speed at this '
                                            'rate')
    stop_decel_m_per_s2: float = spec(2.0, 0.1, 10.0, unit='m/s^2',
                                      desc='deceleration of the stop without a command')
    target_lead_m_per_s: float = spec(1.0, 0.0, 50.0, unit='m/s',
                                      desc='the ramp waits while the vehicle lags it by more '
                                           'than this (launch, shifts, full load)')
    grade_feedforward: bool = spec(True, desc='feed the grade published on road_grade (to the '
                                              'sim) forward, as the driver model does; false: '
                                              'an unknown grade, the integral action alone '
                                              'holds the speed')
    kp_per_s: float = spec(3.0, 0.0, 100.0, unit='1/s',
                           desc='proportional gain, (m/s^2) per (m/s) of speed error')
    ki_per_s2: float = spec(1.0, 0.0, 100.0, unit='1/s^2',
                            desc='integral gain, (m/s^2) per (m) of integrated speed error')
    integral_limit_m_per_s2: float = spec(1.0, 0.0, 20.0, unit='m/s^2',
                                          desc='clamp of the integral action (anti-windup)')
    brake_band_n: float = spec(150.0, 0.0, 1.0e5, unit='N',
                               desc='hysteresis between coasting and braking, at the wheels')
    hold_brake: float = spec(0.3, 0.0, 1.0, desc='brake pedal held at standstill')
    upshift_min_rpm: float = spec(1700.0, 0.0, 20000.0, unit='rpm',
                                  desc='lowest engine speed the controller upshifts into')
    shift_dwell_s: float = spec(2.0, 0.0, 60.0, unit='s',
                                desc='minimum time between two shifts that are not forced')

    def driver_params(self):
        """The :class:`~vehicle_longdyn.driver.controller.DriverParams` of these settings.

        The node does not step the physics, so the driver's physics rate is its control rate
        (the control law uses only the control period).
        """
        return DriverParams(control_rate_hz=self.control_rate_hz,
                            physics_rate_hz=self.control_rate_hz, kp_per_s=self.kp_per_s,
                            ki_per_s2=self.ki_per_s2,
                            integral_limit_m_per_s2=self.integral_limit_m_per_s2,
                            brake_band_n=self.brake_band_n, hold_brake=self.hold_brake,
                            upshift_min_rpm=self.upshift_min_rpm,
                            shift_dwell_s=self.shift_dwell_s)


SIM_SETTINGS = ParameterSet.of_group('sim', SimSettings)
COASTDOWN_SETTINGS = ParameterSet.of_group('coastdown', CoastdownSettings)
SENSOR_SETTINGS = ParameterSet.of_group('sensors', SensorSettings)
CRUISE_SETTINGS = ParameterSet.of_group('cruise', CruiseSettings)
NODE_SETTINGS = (SIM_SETTINGS, SENSOR_SETTINGS, COASTDOWN_SETTINGS, CRUISE_SETTINGS)
"""Every node's settings: the names a params file may hold besides the vehicle's."""

__all__ = ['SimSettings', 'CoastdownSettings', 'CruiseSettings', 'SIM_SETTINGS',
           'COASTDOWN_SETTINGS', 'SENSOR_SETTINGS', 'CRUISE_SETTINGS', 'NODE_SETTINGS',
           'check_whole_divisor']
