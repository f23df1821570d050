"""Vehicle parameters as validated, frozen dataclasses.

Every field carries its unit, its allowed range and a one-line description in its
``metadata`` (see :func:`spec`; the machinery - ``spec``, :class:`ParameterGroup`, the one
error format - is :mod:`vehicle_longdyn.physics.parameter_group`, re-exported here). The ROS
node builds its ``ParameterDescriptor`` s from the same metadata and the YAML loader validates
through the same ``__post_init__``, so there is one source of truth for names, units and
ranges.

A bad value raises :class:`ParameterError` (a ``ValueError``) whose message is one line naming
the dotted parameter, the value and the allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Tuple

from vehicle_longdyn.physics import road_load, sources, tyres
from vehicle_longdyn.physics.errors import fail as _fail, ParameterError  # noqa: F401
from vehicle_longdyn.physics.parameter_group import (  # noqa: F401 - re-exported
    check_scalar, describe_range, invalid, ParameterGroup, spec)
from vehicle_longdyn.physics.rates import MAX_PHYSICS_RATE_HZ, MIN_PHYSICS_RATE_HZ

GAS_CONSTANT_AIR_J_PER_KG_K = 287.05  # (3.30)
WOT_MIN_STEP_RPM = 1.0                # smallest spacing of the full-load table's speeds


@dataclass(frozen=True)
class Vehicle(ParameterGroup):
    PREFIX = 'vehicle'
    mass_kg: float = spec(1500.0, 1.0, 1e6, unit='kg', desc='vehicle mass', key='mass')
    wheel_radius_m: float = spec(0.3, 0.05, 3.0, unit='m', desc='tyre rolling radius',
                                 key='wheel_radius')
    wheelbase_m: float = spec(2.7, 0.0, 20.0, unit='m',
                              desc='wheelbase (0 = no load transfer)', key='wheelbase')
    cg_height_m: float = spec(0.55, 0.0, 5.0, unit='m',
                              desc='centre of gravity height (0 = no load transfer)',
                              key='cg_height')
    front_axle_load_fraction: float = spec(0.6, 0.0, 1.0, unit='',
                                           desc='static share of the weight on the front axle')
    driven_axle: str = spec('front', choices=('front', 'rear', 'all'),
                            desc='driven axle (all = both axles, locked centre)')
    drag_coefficient: float = spec(0.3, 0.0, 3.0, desc='aerodynamic drag coefficient Cd')
    frontal_area_m2: float = spec(2.2, 0.0, 20.0, unit='m^2', desc='frontal area A',
                                  key='frontal_area')
    tyres_per_axle: Tuple[float, ...] = spec((2.0, 2.0), 1.0, 8.0, length=2,
                                             desc='tyres on the [front, rear] axle (twin rear '
                                                  'tyres: [2, 4]); whole numbers')

    def __post_init__(self):
        self._validate_fields()
        if any(n != int(n) for n in self.tyres_per_axle):
            _fail('vehicle.tyres_per_axle', list(self.tyres_per_axle),
                  'whole numbers 1..8 (tyres on the front and on the rear axle)')


@dataclass(frozen=True)
class RollingResistance(ParameterGroup):
    PREFIX = 'rolling_resistance'
    f0: float = spec(0.012, 0.0, 0.5, desc='rolling resistance coefficient (3.36)')
    f1_s_per_m: float = spec(0.0, 0.0, 0.05, unit='s/m',
                             desc='speed-proportional rolling resistance', key='f1')


@dataclass(frozen=True)
class Environment(ParameterGroup):
    PREFIX = 'environment'
    air_density_kg_per_m3: float = spec(0.0, 0.0, 5.0, unit='kg/m^3', runtime=True,
                                        desc='air density (0 = from air_pressure and '
                                             'air_temperature)', key='air_density')
    air_pressure_pa: float = spec(101325.0, 1000.0, 200000.0, unit='Pa', runtime=True,
                                  desc='ambient pressure', key='air_pressure')
    air_temperature_k: float = spec(288.15, 150.0, 400.0, unit='K', runtime=True,
                                    desc='ambient temperature', key='air_temperature')
    wind_speed_m_per_s: float = spec(0.0, 0.0, 100.0, unit='m/s', runtime=True, desc='wind speed',
                                     key='wind_speed')
    wind_direction_deg: float = spec(0.0, -360.0, 360.0, unit='deg', runtime=True,
                                     desc='direction the wind blows towards, relative to travel '
                                          '(0 tail, 180 head)')
    gravity_m_per_s2: float = spec(9.81, 0.0, 30.0, unit='m/s^2', runtime=True,
                                   desc='gravitational acceleration', lo_open=True, key='gravity')

    @property
    def rho_kg_per_m3(self) -> float:
        """Air density: given, or ``p / (R T)`` (3.30)."""
        if self.air_density_kg_per_m3 > 0.0:
            return self.air_density_kg_per_m3
        return self.air_pressure_pa / (GAS_CONSTANT_AIR_J_PER_KG_K * self.air_temperature_k)


@dataclass(frozen=True)
class Road(ParameterGroup):
    PREFIX = 'road'
    friction_scale: float = spec(1.0, 0.01, 2.0, runtime=True,
                                 desc='multiplies the tyre peak force D (wet 0.7, ice 0.1)')


@dataclass(frozen=True)
class Engine(ParameterGroup):
    PREFIX = 'engine'
    wot_torque_poly: Tuple[float, ...] = spec((), unit='N·m (speed in rpm)', length='poly',
                                              desc='WOT torque polynomial in rpm, highest '
                                                   'power first (numpy.polyval)')
    wot_speeds_rpm: Tuple[float, ...] = spec((), 0.0, 30000.0, unit='rpm', length='table',
                                             desc='WOT table speeds (strictly increasing, '
                                                  '>= 1 rpm apart)')
    wot_torques_nm: Tuple[float, ...] = spec((), -1e5, 1e5, unit='N·m', length='table',
                                             desc='WOT table torques (PCHIP interpolated)',
                                             key='wot_torques')
    idle_rpm: float = spec(800.0, 0.0, 5000.0, unit='rpm', desc='idle speed')
    max_rpm: float = spec(6500.0, 100.0, 30000.0, unit='rpm',
                          desc='maximum speed (rev limiter: no positive torque above)')
    launch_rpm: float = spec(1200.0, 0.0, 10000.0, unit='rpm',
                             desc='engine speed held while the launch clutch slips')
    inertia_kg_m2: float = spec(0.15, 0.0, 100.0, unit='kg·m^2',
                                desc='engine, flywheel and clutch inertia', key='inertia')
    part_throttle: str = spec('linear', choices=('linear', 'mt', 'map'),
                              desc='part-throttle torque model')
    mt_a: float = spec(4.0, -100.0, 100.0, desc='mt part-throttle coefficient A')
    mt_b_per_percent: float = spec(0.09, 0.0, 10.0, unit='1/%',
                                   desc='mt part-throttle coefficient B', key='mt_b')
    mt_c_rpm: float = spec(0.0, -30000.0, 30000.0, unit='rpm', desc='mt coefficient C', key='mt_c')
    mt_d_rpm: float = spec(1000.0, 1.0, 1e6, unit='rpm', desc='mt coefficient D', key='mt_d')
    map_throttles: Tuple[float, ...] = spec((), 0.0, 1.0, length='map',
                                            desc='map throttle breakpoints 0..1, increasing')
    map_speeds_rpm: Tuple[float, ...] = spec((), 0.0, 30000.0, unit='rpm', length='map',
                                             desc='map speed breakpoints, increasing')
    map_torques_nm: Tuple[float, ...] = spec((), -1e5, 1e5, unit='N·m', length='map',
                                             desc='map torques, row-major [throttle][speed], '
                                                  'including closed-throttle motoring',
                                             key='map_torques')
    friction_k0_nm: float = spec(10.0, 0.0, 1e4, unit='N·m',
                                 desc='closed-throttle motoring torque, constant part',
                                 key='friction_k0')
    friction_k1_nm_s_per_rad: float = spec(0.03, 0.0, 100.0, unit='N·m·s/rad',
                                           desc='closed-throttle motoring torque, per rad/s',
                                           key='friction_k1')
    torque_dead_time_s: float = spec(0.0, 0.0, 1.0, unit='s',
                                     desc='dead time from throttle to engine torque (0 = none)',
                                     key='torque_dead_time')
    torque_time_constant_s: float = spec(0.0, 0.0, 10.0, unit='s',
                                         desc='first-order lag of the engine torque (0 = none)',
                                         key='torque_time_constant')
    fuel_model: str = spec('none', choices=('none', 'bsfc_map', 'willans'),
                           desc='fuel consumption model (none = fuel not computed)')
    fuel_type: str = spec('petrol', choices=('petrol', 'diesel'),
                          desc='fuel: density, lower heating value and CO2 per litre')
    bsfc_speeds_rpm: Tuple[float, ...] = spec((), 0.0, 30000.0, unit='rpm', length='bsfc',
                                              desc='BSFC map speed breakpoints, increasing')
    bsfc_torques_nm: Tuple[float, ...] = spec((), 0.0, 1e5, unit='N·m', length='bsfc',
                                              desc='BSFC map torque breakpoints (> 0), '
                                                   'increasing, up to the WOT torque')
    bsfc_g_per_kwh: Tuple[float, ...] = spec((), 0.0, 1e5, unit='g/kWh', length='bsfc',
                                             desc='BSFC map, row-major [speed][torque]; fuel '
                                                  'flow interpolated bilinearly')
    fuel_willans_efficiency: float = spec(0.38, 0.01, 1.0,
                                          desc='Willans line: indicated efficiency e')
    fuel_willans_friction_nm: float = spec(0.0, 0.0, 1e4, unit='N·m',
                                           desc='Willans line: friction torque T_f')
    fuel_willans_offset_w: float = spec(0.0, 0.0, 1e6, unit='W',
                                        desc='Willans line: constant fuel-power offset P_0')
    fuel_cutoff_rpm: float = spec(0.0, 0.0, 30000.0, unit='rpm',
                                  desc='closed throttle at or above this speed: no fuel '
                                       '(0 = no overrun cut-off)')
    idle_fuel_g_per_s: float = spec(0.0, 0.0, 100.0, unit='g/s',
                                    desc='fuel flow with the throttle closed below the '
                                         'cut-off speed')

    def __post_init__(self):
        self._validate_fields()
        poly, spd, trq = self.wot_torque_poly, self.wot_speeds_rpm, self.wot_torques_nm
        if bool(poly) == bool(spd):
            _fail('engine.wot_torque_poly', list(poly),
                  'exactly one of engine.wot_torque_poly or engine.wot_speeds_rpm + '
                  'engine.wot_torques')
        for c in poly:
            if not math.isfinite(c):
                _fail('engine.wot_torque_poly', list(poly), 'finite coefficients')
        if spd:
            if len(spd) != len(trq) or len(spd) < 2:
                _fail('engine.wot_torques', list(trq),
                      f'a list as long as engine.wot_speeds_rpm ({len(spd)}), at least 2')
            if any(b - a < WOT_MIN_STEP_RPM for a, b in zip(spd, spd[1:])):
                # closer breakpoints make the PCHIP slopes overflow (a torque step of 1e5 N m
                # over 1e-281 rpm): no measured curve is that fine
                _fail('engine.wot_speeds_rpm', list(spd),
                      f'strictly increasing speeds at least {WOT_MIN_STEP_RPM:g} rpm apart')
        if self.max_rpm <= self.idle_rpm:
            _fail('engine.max_rpm', self.max_rpm, f'> engine.idle_rpm ({self.idle_rpm:g}) rpm')
        if not self.idle_rpm <= self.launch_rpm < self.max_rpm:
            _fail('engine.launch_rpm', self.launch_rpm,
                  f'>= engine.idle_rpm ({self.idle_rpm:g}) and < engine.max_rpm '
                  f'({self.max_rpm:g}) rpm')
        if self.part_throttle == 'map':
            nt, ns = len(self.map_throttles), len(self.map_speeds_rpm)
            if nt < 2 or ns < 2:
                _fail('engine.map_throttles', list(self.map_throttles),
                      'at least 2 throttles and 2 speeds for part_throttle: map')
            if len(self.map_torques_nm) != nt * ns:
                _fail('engine.map_torques', f'{len(self.map_torques_nm)} values',
                      f'len(map_throttles) * len(map_speeds_rpm) = {nt * ns} values')
            for name, seq in (('engine.map_throttles', self.map_throttles),
                              ('engine.map_speeds_rpm', self.map_speeds_rpm)):
                if any(b <= a for a, b in zip(seq, seq[1:])):
                    _fail(name, list(seq), 'strictly increasing values')
        if self.fuel_model == 'bsfc_map':
            from vehicle_longdyn.physics.maps import check_bsfc_map
            check_bsfc_map(self.bsfc_speeds_rpm, self.bsfc_torques_nm, self.bsfc_g_per_kwh,
                           self.wot_torque_at_rpm, self.idle_rpm, self.max_rpm)

    def wot_torque_at_rpm(self, rpm):
        """Full-load torque (N·m) at engine speeds ``rpm`` (array), as the kernel evaluates it:
        the polynomial, or the PCHIP table held at its end values."""
        import numpy as np
        rpm = np.asarray(rpm, dtype=float)
        if self.wot_torque_poly:
            return np.polyval(self.wot_torque_poly, rpm)
        from vehicle_longdyn.physics.maps import pchip_curve
        return pchip_curve(self.wot_speeds_rpm, self.wot_torques_nm, rpm)


@dataclass(frozen=True)
class Motor(ParameterGroup):
    PREFIX = 'motor'
    max_torque_nm: float = spec(300.0, 0.0, 1e5, unit='N·m', lo_open=True,
                                desc='constant-torque limit up to base speed', key='max_torque')
    max_power_w: float = spec(150000.0, 1.0, 5e6, unit='W',
                              desc='constant-power limit above base speed', key='max_power')
    max_rpm: float = spec(12000.0, 100.0, 50000.0, unit='rpm', desc='maximum motor speed')
    inertia_kg_m2: float = spec(0.05, 0.0, 100.0, unit='kg·m^2', desc='rotor inertia',
                                key='inertia')
    torque_dead_time_s: float = spec(0.0, 0.0, 1.0, unit='s',
                                     desc='dead time from the pedals to motor torque (0 = none)',
                                     key='torque_dead_time')
    torque_time_constant_s: float = spec(0.0, 0.0, 10.0, unit='s',
                                         desc='first-order lag of the motor torque (0 = none)',
                                         key='torque_time_constant')
    regen: bool = spec(True, desc='regenerative braking with the brake pedal')
    regen_blending: str = spec('pedal', choices=('pedal', 'series'),
                               desc='regenerative torque: pedal = the brake pedal share of the '
                                    'motor envelope; series = motor first up to its envelope, '
                                    'friction for the rest')
    loss_model: str = spec('polynomial', choices=('polynomial', 'map'),
                           desc='motor + inverter losses: polynomial k_c T^2 + k_i |w| + '
                                'k_w w^2 + C, or an efficiency map')
    loss_kc_w_per_nm2: float = spec(0.0, 0.0, 100.0, unit='W/(N·m)^2',
                                    desc='loss polynomial: copper k_c')
    loss_ki_w_per_rad_per_s: float = spec(0.0, 0.0, 1e3, unit='W/(rad/s)',
                                          desc='loss polynomial: iron k_i')
    loss_kw_w_per_rad2_per_s2: float = spec(0.0, 0.0, 10.0, unit='W/(rad/s)^2',
                                            desc='loss polynomial: windage k_w')
    loss_c_w: float = spec(0.0, 0.0, 1e5, unit='W', desc='loss polynomial: constant C')
    efficiency_speeds_rpm: Tuple[float, ...] = spec((), 0.0, 50000.0, unit='rpm',
                                                    length='eff',
                                                    desc='efficiency map speed breakpoints')
    efficiency_torques_nm: Tuple[float, ...] = spec((), -1e5, 1e5, unit='N·m', length='eff',
                                                    desc='efficiency map torque breakpoints '
                                                         '(negative = generating)')
    efficiency: Tuple[float, ...] = spec((), 0.01, 1.0, length='eff',
                                         desc='motor + inverter efficiency map, row-major '
                                              '[speed][torque]')

    def __post_init__(self):
        self._validate_fields()
        if self.loss_model == 'map':
            from vehicle_longdyn.physics.maps import check_efficiency_map
            check_efficiency_map(self.efficiency_speeds_rpm, self.efficiency_torques_nm,
                                 self.efficiency, self.max_torque_nm, self.max_rpm, self.regen)


@dataclass(frozen=True)
class Gearbox(ParameterGroup):
    PREFIX = 'gearbox'
    ratios: Tuple[float, ...] = spec((3.5, 2.1, 1.4, 1.0, 0.8), 0.05, 50.0, length='gears',
                                     desc='gear ratios n_g, first gear first')
    final_drive: float = spec(4.0, 0.1, 50.0, desc='final drive ratio n_f')
    mode: str = spec('manual', choices=('manual', 'auto'), desc='gear selection')
    upshift_rpm: float = spec(5500.0, 0.0, 30000.0, unit='rpm', desc='auto upshift speed')
    downshift_rpm: float = spec(1500.0, 0.0, 30000.0, unit='rpm', desc='auto downshift speed')
    shift_time_s: Tuple[float, ...] = spec((0.3,), 0.0, 10.0, unit='s', length='shifts',
                                           desc='torque interruption per shift: one value, or '
                                                'one per upshift (1-2, 2-3, ...)',
                                           key='shift_time')
    output_inertia_kg_m2: float = spec(0.05, 0.0, 100.0, unit='kg·m^2',
                                       desc='gearbox output / propshaft inertia I_g',
                                       key='output_inertia')

    def __post_init__(self):
        self._validate_fields()
        n = len(self.ratios)
        if n < 1:
            _fail('gearbox.ratios', [], 'at least one ratio')
        if len(self.shift_time_s) not in (1, max(n - 1, 1)):
            _fail('gearbox.shift_time', list(self.shift_time_s),
                  f'one value or {n - 1} values (one per upshift)')
        if self.mode == 'auto' and self.downshift_rpm >= self.upshift_rpm:
            _fail('gearbox.downshift_rpm', self.downshift_rpm,
                  f'< gearbox.upshift_rpm ({self.upshift_rpm:g}) rpm')


@dataclass(frozen=True)
class Driveline(ParameterGroup):
    PREFIX = 'driveline'
    efficiency_gearbox: Tuple[float, ...] = spec((0.97,), 0.01, 1.0,
                                                 length='gears',
                                                 desc='gearbox efficiency, one or per gear')
    efficiency_final_drive: float = spec(0.97, 0.01, 1.0,
                                         desc='final drive efficiency')
    efficiency_other: float = spec(1.0, 0.01, 1.0,
                                   desc='other driveline efficiency (joints, bearings)')
    efficiency_reverse: float = spec(0.9, 0.01, 1.0,
                                     desc="overall efficiency eta' when the wheels drive the "
                                          'engine (3.197)')
    gearbox_drag_torque_nm: Tuple[float, ...] = spec((0.0,), 0.0, 1000.0, unit='N·m',
                                                     length='gears',
                                                     desc='gearbox loss torque T_0 at its input '
                                                          '(bearings, seals), one or per gear',
                                                     key='gearbox_drag_torque')
    gearbox_viscous_coefficient_nm_s_per_rad: Tuple[float, ...] = spec(
        (0.0,), 0.0, 10.0, unit='N·m·s/rad', length='gears',
        desc='gearbox loss torque per input speed k_w (churning), one or per gear',
        key='gearbox_viscous_coefficient')
    final_drive_drag_torque_nm: float = spec(0.0, 0.0, 1000.0, unit='N·m',
                                             desc='final drive loss torque T_0 at its input',
                                             key='final_drive_drag_torque')
    final_drive_viscous_coefficient_nm_s_per_rad: float = spec(
        0.0, 0.0, 10.0, unit='N·m·s/rad', desc='final drive loss torque per input speed k_w',
        key='final_drive_viscous_coefficient')
    other_drag_torque_nm: float = spec(0.0, 0.0, 1000.0, unit='N·m',
                                       desc='other driveline loss torque T_0 at the wheels',
                                       key='other_drag_torque')
    other_viscous_coefficient_nm_s_per_rad: float = spec(0.0, 0.0, 10.0, unit='N·m·s/rad',
                                                         desc='other driveline loss torque per '
                                                              'wheel '
                                                              'speed k_w',
                                                         key='other_viscous_coefficient')


@dataclass(frozen=True)
class Wheels(ParameterGroup):
    PREFIX = 'wheels'
    front_axle_inertia_kg_m2: float = spec(1.6, 0.0, 1000.0, unit='kg·m^2',
                                           desc='front axle with both wheels',
                                           key='front_axle_inertia')
    rear_axle_inertia_kg_m2: float = spec(1.6, 0.0, 1000.0, unit='kg·m^2',
                                          desc='rear axle with both wheels',
                                          key='rear_axle_inertia')


@dataclass(frozen=True)
class Tyre(ParameterGroup):
    PREFIX = 'tyre'
    model: str = spec('magic_formula', choices=tyres.NAMES,
                      desc='tyre model (rigid = no slip, v = r·omega; brush = parabolic '
                           'pressure brush model)')
    mf_a1: float = spec(-21.3, -1e4, 1e4, desc='MF D coefficient a1 (N/kN^2)')
    mf_a2: float = spec(1144.0, -1e5, 1e5, desc='MF D coefficient a2 (N/kN)')
    mf_a3: float = spec(49.6, -1e4, 1e4, desc='MF BCD coefficient a3')
    mf_a4: float = spec(226.0, -1e5, 1e5, desc='MF BCD coefficient a4')
    mf_a5: float = spec(0.069, -10.0, 10.0, desc='MF BCD coefficient a5 (1/kN)')
    mf_a6: float = spec(-0.006, -10.0, 10.0, desc='MF E coefficient a6')
    mf_a7: float = spec(0.056, -10.0, 10.0, desc='MF E coefficient a7')
    mf_a8: float = spec(0.486, -10.0, 1.0, desc='MF E coefficient a8')
    # C <= 2: sin(C atan(.)) keeps the sign of the slip up to full slip; a larger C turns the
    # force round past the peak (a tyre that pushes with the slip makes energy)
    mf_c: float = spec(1.65, 0.1, 2.0,
                       desc="MF shape factor C (<= 2: the force keeps the slip's sign)")
    brush_mu: float = spec(1.05, 0.0, 3.0, lo_open=True,
                           desc='brush model peak friction coefficient (before '
                                'road.friction_scale)')
    brush_slip_stiffness: float = spec(30.0, 1.0, 200.0,
                                       desc='brush model slip stiffness per unit normal load '
                                            '(C_x = value x Fz per tyre)')
    relaxation_length_m: float = spec(0.1, 0.0, 5.0, unit='m',
                                      desc='longitudinal relaxation length (0 = none)',
                                      key='relaxation_length')


@dataclass(frozen=True)
class Brakes(ParameterGroup):
    PREFIX = 'brakes'
    max_torque_nm: float = spec(6000.0, 0.0, 1e6, unit='N·m',
                                desc='total brake torque of all wheels at full pedal',
                                key='max_torque')
    front_bias: float = spec(0.65, 0.0, 1.0, desc='front share of the brake torque')
    dead_time_s: float = spec(0.0, 0.0, 1.0, unit='s',
                              desc='dead time from brake pedal to brake torque (0 = none)',
                              key='dead_time')
    time_constant_s: float = spec(0.0, 0.0, 10.0, unit='s',
                                  desc='first-order lag of the brake torque (0 = none)',
                                  key='time_constant')
    torque_rate_limit_nm_per_s: float = spec(0.0, 0.0, 1e7, unit='N·m/s',
                                             desc='largest rate of change of the total brake '
                                                  'torque '
                                                  '(0 = no limit)', key='torque_rate_limit')


@dataclass(frozen=True)
class RoadLoad(ParameterGroup):
    """How the road load is given: physically, or as target coefficients (issue 12)."""

    PREFIX = 'road_load'
    mode: str = spec('physical', choices=('physical', 'coefficients'),
                     desc='physical = rolling_resistance + aero of vehicle; coefficients = '
                          'F0 + F1 v + F2 v^2 from a coast-down (grade still applies)')
    f0_n: float = spec(0.0, 0.0, 1e5, unit='N',
                       desc='target road-load coefficient F0 (road_load.mode coefficients)')
    f1_n_per_m_per_s: float = spec(0.0, -1e3, 1e3, unit='N/(m/s)',
                                   desc='target road-load coefficient F1 (may be negative '
                                        'in a fit)')
    f2_n_per_m2_per_s2: float = spec(0.0, 0.0, 100.0, unit='N/(m/s)^2',
                                     desc='target road-load coefficient F2 (acts on the air '
                                          'speed)')


@dataclass(frozen=True)
class Electrical(ParameterGroup):
    """Auxiliary load and the charger (issue 12)."""

    PREFIX = 'electrical'
    aux_power_w: float = spec(0.0, 0.0, 1e5, unit='W',
                              desc='auxiliary electrical load (HVAC, accessories): on the '
                                   'battery, or on the engine through the alternator')
    alternator_efficiency: float = spec(0.6, 0.01, 1.0,
                                        desc='engine shaft to electrical power (ice)')
    charger_efficiency: float = spec(0.9, 0.01, 1.0,
                                     desc='socket to battery terminals (Wh/km at the plug)')


@dataclass(frozen=True)
class Battery(ParameterGroup):
    """Traction battery of an electric powertrain (issue 12, physics/battery.py)."""

    PREFIX = 'battery'
    capacity_kwh: float = spec(60.0, 0.001, 1e4, unit='kWh',
                               desc='usable energy from SOC 0 to 1 (SOC is energy-based)')
    ocv_soc: Tuple[float, ...] = spec((0.0, 1.0), 0.0, 1.0, length='ocv',
                                      desc='open-circuit voltage table: SOC breakpoints 0..1, '
                                           'increasing')
    ocv_v: Tuple[float, ...] = spec((350.0, 400.0), 1.0, 2000.0, unit='V', length='ocv',
                                    desc='open-circuit voltage at each battery.ocv_soc')
    resistance_ohm: float = spec(0.0, 0.0, 100.0, unit='ohm', desc='internal resistance R')
    max_discharge_current_a: float = spec(1e5, 0.0, 1e5, unit='A',
                                          desc='discharge current limit')
    max_charge_current_a: float = spec(1e5, 0.0, 1e5, unit='A',
                                       desc='charge current limit (caps regeneration)')
    soc_min: float = spec(0.0, 0.0, 1.0, desc='no discharge at or below this SOC')
    soc_max: float = spec(1.0, 0.0, 1.0, desc='no charge (regeneration) at or above this SOC')
    initial_soc: float = spec(0.9, 0.0, 1.0, desc='state of charge at the start')

    def __post_init__(self):
        self._validate_fields()
        from vehicle_longdyn.physics.maps import check_ocv_curve
        check_ocv_curve(self.ocv_soc, self.ocv_v)
        if self.soc_min >= self.soc_max:
            _fail('battery.soc_min', self.soc_min, f'< battery.soc_max ({self.soc_max:g})')


@dataclass(frozen=True)
class Initial(ParameterGroup):
    PREFIX = 'initial'
    speed_m_per_s: float = spec(0.0, 0.0, 150.0, unit='m/s', desc='initial speed', key='speed')
    gear: int = spec(0, 0, 50, desc='initial gear (0 = neutral)')


@dataclass(frozen=True)
class Simulation(ParameterGroup):
    """The physics step rate (the node settings, such as ``rate_hz``, belong to the nodes)."""

    PREFIX = ''
    physics_rate_hz: float = spec(1000.0, MIN_PHYSICS_RATE_HZ, MAX_PHYSICS_RATE_HZ, unit='Hz',
                                  desc='fixed physics step rate (10 ms is the longest step the '
                                       'numerics are verified at)')


@dataclass(frozen=True)
class VehicleConfig:
    """The whole parameter set of one vehicle (one YAML file)."""

    powertrain_type: str = 'ice'
    vehicle: Vehicle = field(default_factory=Vehicle)
    rolling_resistance: RollingResistance = field(default_factory=RollingResistance)
    environment: Environment = field(default_factory=Environment)
    road: Road = field(default_factory=Road)
    engine: Engine = field(default_factory=lambda: Engine(
        wot_speeds_rpm=(1000.0, 3000.0, 6000.0), wot_torques_nm=(150.0, 200.0, 160.0)))
    motor: Motor = field(default_factory=Motor)
    gearbox: Gearbox = field(default_factory=Gearbox)
    driveline: Driveline = field(default_factory=Driveline)
    wheels: Wheels = field(default_factory=Wheels)
    tyre: Tyre = field(default_factory=Tyre)
    brakes: Brakes = field(default_factory=Brakes)
    initial: Initial = field(default_factory=Initial)
    simulation: Simulation = field(default_factory=Simulation)
    road_load: RoadLoad = field(default_factory=RoadLoad)
    electrical: Electrical = field(default_factory=Electrical)
    battery: Battery = field(default_factory=Battery)

    GROUPS = ('vehicle', 'rolling_resistance', 'environment', 'road', 'engine', 'motor',
              'gearbox', 'driveline', 'wheels', 'tyre', 'brakes', 'initial', 'road_load',
              'electrical', 'battery')

    def __post_init__(self):
        if self.powertrain_type not in sources.NAMES:
            _fail('powertrain.type', self.powertrain_type, 'one of ' + ' | '.join(sources.NAMES))
        n = len(self.gearbox.ratios)
        for name in ('efficiency_gearbox', 'gearbox_drag_torque_nm',
                     'gearbox_viscous_coefficient_nm_s_per_rad'):
            values = getattr(self.driveline, name)
            if len(values) not in (1, n):
                _fail(Driveline.parameter_name(name), list(values),
                      f'one value or {n} values (one per gear)')
        if self.initial.gear > n:
            _fail('initial.gear', self.initial.gear,
                  f'>= 0 and <= {n} (the gearbox has {n} gears)')
        tyres.model_of(self).check(self)       # combinations that would break the model
        road_load.check(self)
        sources.source_of(self).check(self)

    @property
    def n_gears(self) -> int:
        return len(self.gearbox.ratios)

    def gear_efficiency(self, gear: int) -> float:
        """Forward-flow overall efficiency eta = eta_g * eta_f * eta_rest in ``gear`` (3.196)."""
        eff = self.driveline.efficiency_gearbox
        eta_g = eff[0] if len(eff) == 1 else eff[gear - 1]
        return eta_g * self.driveline.efficiency_final_drive * self.driveline.efficiency_other

    def driveline_drag(self, gear: int) -> Tuple[float, float]:
        """Speed-independent and per-speed loss torque of the driveline in ``gear``, reflected
        to the driven wheels: ``(n T_0g + n_f T_0f + T_0o, n^2 k_wg + n_f^2 k_wf + k_wo)``."""
        dl = self.driveline

        def pick(values):
            return values[0] if len(values) == 1 else values[gear - 1]
        n, n_f = self.overall_ratio(gear), self.gearbox.final_drive
        drag = n * pick(dl.gearbox_drag_torque_nm) + n_f * dl.final_drive_drag_torque_nm \
            + dl.other_drag_torque_nm
        viscous = n * n * pick(dl.gearbox_viscous_coefficient_nm_s_per_rad) \
            + n_f * n_f * dl.final_drive_viscous_coefficient_nm_s_per_rad \
            + dl.other_viscous_coefficient_nm_s_per_rad
        return drag, viscous

    def overall_ratio(self, gear: int) -> float:
        """n = n_g * n_f (3.48)."""
        return self.gearbox.ratios[gear - 1] * self.gearbox.final_drive

    def shift_time_s(self, from_gear: int, to_gear: int) -> float:
        """Torque interruption of a shift between two forward gears (by the upshift pair)."""
        times = self.gearbox.shift_time_s
        if len(times) == 1:
            return times[0]
        low = min(from_gear, to_gear)
        return times[min(max(low, 1), len(times)) - 1]

    @property
    def aero_coefficient(self) -> float:
        """c = 1/2 rho Cd A (3.59), N s^2/m^2."""
        return 0.5 * self.environment.rho_kg_per_m3 * self.vehicle.drag_coefficient \
            * self.vehicle.frontal_area_m2

    @property
    def road_load_f0_n(self) -> float:
        """Constant road-load term on the flat, N: f0 m g, or ``road_load.f0_n``."""
        if self.road_load.mode == 'coefficients':
            return self.road_load.f0_n
        return self.rolling_resistance.f0 * self.vehicle.mass_kg \
            * self.environment.gravity_m_per_s2

    @property
    def road_load_f1_n_per_m_per_s(self) -> float:
        """Speed-proportional road-load term, N/(m/s): f1 m g, or ``road_load.f1_...``."""
        if self.road_load.mode == 'coefficients':
            return self.road_load.f1_n_per_m_per_s
        return self.rolling_resistance.f1_s_per_m * self.vehicle.mass_kg \
            * self.environment.gravity_m_per_s2

    @property
    def road_load_f2_n_per_m2_per_s2(self) -> float:
        """Road-load term on the air speed squared, N/(m/s)^2: the aero coefficient c
        (3.59), or ``road_load.f2_n_per_m2_per_s2``."""
        if self.road_load.mode == 'coefficients':
            return self.road_load.f2_n_per_m2_per_s2
        return self.aero_coefficient
