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
