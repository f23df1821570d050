"""Guard (issue 9 item 8): every vehicle config field with a unit says it in its Python name.

The params file and the ROS parameter keep their short names (``vehicle.mass``); the field is
``mass_kg`` with ``spec(..., key='mass')``. A new parameter with a unit that is not in
``UNIT_SUFFIXES`` fails here until its suffix is added (say the unit the way the others do).
"""

import dataclasses

import pytest

from vehicle_longdyn.io.config import config_from_flat, parameter_specs, to_flat
from vehicle_longdyn.physics.params import Engine, Vehicle, VehicleConfig

#: unit (the ``spec`` metadata) -> the suffix the field name ends with
UNIT_SUFFIXES = {
    'kg': '_kg', 'm': '_m', 'm^2': '_m2', 's/m': '_s_per_m', 'kg/m^3': '_kg_per_m3',
    'Pa': '_pa', 'K': '_k', 'm/s': '_m_per_s', 'm/s^2': '_m_per_s2', 'deg': '_deg',
    'rpm': '_rpm', 'N·m': '_nm', 'kg·m^2': '_kg_m2', '1/%': '_per_percent',
    'N·m·s/rad': '_nm_s_per_rad', 'g/kWh': '_g_per_kwh', 'W': '_w', 'g/s': '_g_per_s',
    'Hz': '_hz', 's': '_s', 'kWh': '_kwh', 'V': '_v', 'ohm': '_ohm', 'A': '_a', 'N': '_n',
    'N/(m/s)': '_n_per_m_per_s', 'N/(m/s)^2': '_n_per_m2_per_s2',
    'W/(N·m)^2': '_w_per_nm2', 'W/(rad/s)': '_w_per_rad_per_s',
    'W/(rad/s)^2': '_w_per_rad2_per_s2', 'N·m/s': '_nm_per_s',
}
#: fields whose unit is not one quantity: the WOT polynomial's coefficients (N·m per rpm^k)
MIXED_UNITS = {'engine.wot_torque_poly'}


def _group_fields():
    config = VehicleConfig()
    for group in ('simulation',) + VehicleConfig.GROUPS:
        obj = getattr(config, group)
        for f in dataclasses.fields(obj):
            yield obj, f


def test_every_field_with_a_unit_has_its_suffix():
    missing = []
    for obj, f in _group_fields():
        unit, name = f.metadata.get('unit', ''), obj.parameter_name(f.name)
        if not unit or name in MIXED_UNITS:
            continue
        assert unit in UNIT_SUFFIXES, f'{name}: unit {unit!r} has no suffix in UNIT_SUFFIXES'
        if not f.name.endswith(UNIT_SUFFIXES[unit]):
            missing.append(f'{name} ({f.name}, {unit}: ends with {UNIT_SUFFIXES[unit]})')
    assert not missing, 'fields without their unit suffix: ' + '; '.join(missing)


def test_parameter_names_stay_short_and_map_back_to_the_fields():
    names = [name for name, _, _ in parameter_specs()]
    assert len(names) == len(set(names))
    for expected in ('vehicle.mass', 'vehicle.wheel_radius', 'environment.gravity',
                     'engine.inertia', 'motor.max_torque', 'brakes.max_torque',
                     'initial.speed', 'driveline.gearbox_drag_torque', 'engine.wot_torques'):
        assert expected in names
    for name in names:
        assert not name.endswith(('.mass_kg', '.wheel_radius_m', '.inertia_kg_m2')), name
    assert Vehicle.parameter_name('mass_kg') == 'vehicle.mass'
    assert Vehicle.field_name('vehicle.mass') == 'mass_kg'
    assert Engine.field_name('engine.wot_speeds_rpm') == 'wot_speeds_rpm'  # no key: the same
    with pytest.raises(KeyError):
        Vehicle.field_name('vehicle.mass_kg')


def test_a_params_value_lands_in_the_unit_bearing_attribute():
    config = config_from_flat({'vehicle.mass': 1234.0, 'environment.gravity': 9.0,
                               'engine.inertia': 0.2, 'initial.speed': 3.0,
                               'gearbox.shift_time': [0.1]})
    assert config.vehicle.mass_kg == 1234.0
    assert config.environment.gravity_m_per_s2 == 9.0
    assert config.engine.inertia_kg_m2 == 0.2
    assert config.initial.speed_m_per_s == 3.0
    assert config.gearbox.shift_time_s == (0.1,)
    flat = to_flat(config)
    assert flat['vehicle.mass'] == 1234.0 and 'vehicle.mass_kg' not in flat
    assert config_from_flat(flat) == config


def test_errors_name_the_parameter_not_the_attribute():
    with pytest.raises(ValueError, match=r'^vehicle\.mass = 0\.5 is invalid: allowed >= 1 '):
        config_from_flat({'vehicle.mass': 0.5})
    with pytest.raises(ValueError, match=r'^driveline\.gearbox_drag_torque = '):
        config_from_flat({'driveline.gearbox_drag_torque': [1.0, 2.0]})


# -- result fields and node settings (issue 9 item 8, second part) --------------------------
def _result_records():
    from vehicle_longdyn.driver.controller import DriveResult
    from vehicle_longdyn.physics.model import SimState
    from vehicle_longdyn.physics.records import PedalCycle, SimResult
    return SimResult, SimState, DriveResult, PedalCycle


def test_result_fields_are_the_channel_names():
    from vehicle_longdyn.interfaces import ENERGY_CHANNELS, INPUT_CHANNELS, RESULT_CHANNELS
    from vehicle_longdyn.physics.records import PedalCycle, SimResult
    names = [f.name for f in dataclasses.fields(SimResult)]
    assert names[:len(RESULT_CHANNELS)] == list(RESULT_CHANNELS)
    assert set(ENERGY_CHANNELS) <= set(names)
    assert [f.name for f in dataclasses.fields(PedalCycle)] == list(INPUT_CHANNELS)


def test_result_fields_say_their_unit():
    # the per-axle, angle and torque fields too; slip, gear, pedals, SOC and the records
    # (energy dict, pedals, report) and the step counts (kernel_steps) have no unit
    unitless = {'slip', 'front_slip', 'rear_slip', 'gear', 'energy', 'battery_soc', 'throttle',
                'brake', 'road_grade', 'pedals', 'report', 'result', 'kernel_steps'}
    suffixes = ('_s', '_m_per_s', '_rad_per_s', '_n', '_m', '_m_per_s2', '_rad', '_nm',
                '_g_per_s', '_g', '_w')
    for cls in _result_records():
        for f in dataclasses.fields(cls):
            assert f.name in unitless or f.name.endswith(suffixes), f'{cls.__name__}.{f.name}'


def test_old_result_names_are_deprecated_aliases_with_one_line():
    import warnings

    from vehicle_longdyn.physics.model import constant_inputs, Simulator, simulate
    from vehicle_longdyn.physics.records import FieldDeprecationWarning, RESULT_RENAMES
    config = VehicleConfig()
    cycle = constant_inputs(0.5, throttle=0.4, gear=1)
    res = simulate(config, cycle)
    sim = Simulator(config)
    sim.advance(20, 0.4, 0.0, 1, 0.0)
    state = sim.state
    per_axle = ('front_wheel_speed', 'rear_wheel_speed', 'front_normal_load', 'rear_normal_load')
    common = ('time', 'speed', 'wheel_speed', 'tractive_force', 'engine_speed', 'distance',
              'acceleration') + per_axle
    expected = {'SimResult': common + ('front_tyre_force', 'rear_tyre_force'),
                'SimState': common + ('front_wheel_angle', 'rear_wheel_angle', 'engine_angle',
                                      'engine_torque')}
    for obj in (res, state):
        olds = expected[type(obj).__name__]
        assert {old for old, new in RESULT_RENAMES.items()
                if new in obj.__dataclass_fields__} == set(olds)
        for old in olds:
            new = RESULT_RENAMES[old]
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter('always')
                value = getattr(obj, old)
            assert value is getattr(obj, new)
            assert len(caught) == 1 and caught[0].category is FieldDeprecationWarning
            assert str(caught[0].message) == (f'{type(obj).__name__}.{old} is deprecated since '
                                              f'0.2.0 (removed in 0.3.0): use {new}')
    for obj in (cycle, sim):
        with pytest.warns(FieldDeprecationWarning, match=r'\.time is deprecated.*use time_s$'):
            assert obj.time is not None
    with pytest.raises(AttributeError):
        getattr(res, 'target_speed')     # a DriveResult field, not a SimResult one


def test_coastdown_settings_fields_say_their_unit_and_keep_their_ros_names():
    from vehicle_longdyn.io.node_settings import CoastdownSettings, CruiseSettings, SimSettings
    from vehicle_longdyn.physics.records import FieldDeprecationWarning
    for cls in (SimSettings, CoastdownSettings, CruiseSettings):
        for f in dataclasses.fields(cls):
            unit = f.metadata.get('unit', '')
            if unit in UNIT_SUFFIXES:
                assert f.name.endswith(UNIT_SUFFIXES[unit]), f'{cls.__name__}.{f.name}'
    for field, name in (('mass_kg', 'mass'), ('wheel_radius_m', 'wheel_radius'),
                        ('start_speed_m_per_s', 'start_speed'),
                        ('shift_speeds_m_per_s', 'shift_speeds'),
                        ('ambient_air_temperature_k', 'ambient.air_temperature'),
                        ('ambient_wind_speed_m_per_s', 'ambient.wind_speed')):
        assert CoastdownSettings.parameter_name(field) == name
        assert CoastdownSettings.field_name(name) == field
    s = CoastdownSettings(mass_kg=1500.0)
    with pytest.warns(FieldDeprecationWarning, match='CoastdownSettings.mass is deprecated'):
        assert getattr(s, 'mass') == 1500.0     # the old name, read on purpose
    assert s.procedure_settings().start_speed_m_per_s == s.start_speed_m_per_s


def test_the_result_aliases_expire_in_a_later_version():
    import pathlib
    import re

    from vehicle_longdyn.physics import records
    root = pathlib.Path(__file__).resolve().parents[1]
    current = re.search(r'<version>([\d.]+)</version>',
                        (root / 'package.xml').read_text()).group(1)

    def version(text):
        return tuple(int(part) for part in text.split('.'))
    assert version(records.RENAMED_IN) < version(records.REMOVED_IN)
    assert version(records.REMOVED_IN) > version(current), (
        f'the deprecated result aliases were to be removed in {records.REMOVED_IN}: remove '
        'deprecated_aliases and its uses')
