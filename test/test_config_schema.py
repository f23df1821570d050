"""Config evolution: ``schema_version`` in the params file and renamed parameters."""

import argparse
import pathlib
import re
import warnings

import pytest

from vehicle_longdyn.cli.common import run_main
from vehicle_longdyn.io import schema
from vehicle_longdyn.io.config import (config_from_flat, ConfigError, load_config,
                                       parameter_specs)
from vehicle_longdyn.io.schema import ConfigDeprecationWarning, Rename

ROOT = pathlib.Path(__file__).resolve().parents[1]
SEDAN = ROOT / 'config' / 'sedan.yaml'
# A rename as a later version would add one (vehicle.weight -> vehicle.mass).
WEIGHT = {'vehicle.weight': Rename('vehicle.mass', since='0.2.0', removed_in='0.3.0')}


def version_tuple(text):
    return tuple(int(part) for part in text.split('.'))


def package_version():
    text = (ROOT / 'package.xml').read_text()
    return re.search(r'<version>([\d.]+)</version>', text).group(1)


def write_params(tmp_path, body, name='car.yaml'):
    path = tmp_path / name
    path.write_text('/**:\n  ros__parameters:\n' + body)
    return str(path)


def test_without_schema_version_the_current_one_is_assumed(tmp_path):
    current = write_params(tmp_path, f'    schema_version: {schema.SCHEMA_VERSION}\n'
                                     '    vehicle:\n      mass: 1234.0\n')
    implicit = write_params(tmp_path, '    vehicle:\n      mass: 1234.0\n', 'implicit.yaml')
    assert load_config(current) == load_config(implicit)
    assert load_config(current).vehicle.mass_kg == 1234.0


@pytest.mark.parametrize('value', [schema.SCHEMA_VERSION + 1, 0, True, '1', 1.0])
def test_unknown_schema_version_is_one_line_with_the_allowed_range(tmp_path, value):
    path = write_params(tmp_path, f'    schema_version: {value!r}\n')
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert message.startswith(f'{path}: schema_version = ')
    assert f'allowed an integer 1..{schema.SCHEMA_VERSION}' in message
    assert '\n' not in message


def test_a_renamed_parameter_works_under_its_old_name_with_one_warning(monkeypatch, tmp_path):
    monkeypatch.setattr(schema, 'RENAMED_PARAMETERS', WEIGHT)
    path = write_params(tmp_path, '    vehicle:\n      weight: 987.0\n')
    with pytest.warns(ConfigDeprecationWarning) as record:
        config = load_config(path)
    assert config.vehicle.mass_kg == 987.0
    assert len(record) == 1
    message = str(record[0].message)
    assert message == (f'{path}: vehicle.weight is deprecated: renamed to vehicle.mass in '
                       '0.2.0, the old name stops working in 0.3.0')
    with pytest.warns(ConfigDeprecationWarning):
        assert config_from_flat({'vehicle.weight': 987.0}) == config_from_flat(
            {'vehicle.mass': 987.0})


def test_old_and_new_name_together_is_an_error(monkeypatch):
    monkeypatch.setattr(schema, 'RENAMED_PARAMETERS', WEIGHT)
    with pytest.raises(ConfigError) as info:
        config_from_flat({'vehicle.mass': 1.0, 'vehicle.weight': 2.0})
    assert str(info.value) == ('vehicle.weight and vehicle.mass are the same parameter '
                               '(renamed in 0.2.0): keep only vehicle.mass')


def test_current_names_raise_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        load_config(str(SEDAN))


def test_every_rename_points_to_a_parameter_and_expires_in_a_later_version():
    names = {name for name, _, _ in parameter_specs()}
    current = version_tuple(package_version())
    for old, rename in schema.RENAMED_PARAMETERS.items():
        assert rename.new in names, f'{old} -> {rename.new}: no such parameter'
        assert old not in names, f'{old} is renamed but still a parameter'
        assert version_tuple(rename.removed_in) > current, (
            f'{old}: the old name was to be removed in {rename.removed_in}; delete the entry')
        assert version_tuple(rename.since) < version_tuple(rename.removed_in)
        assert f'`{old}`' in (ROOT / 'CHANGELOG.md').read_text(), f'{old}: no CHANGELOG line'


def test_setup_py_and_package_xml_carry_one_version():
    setup = (ROOT / 'setup.py').read_text()
    assert f"version='{package_version()}'" in setup


def test_cli_prints_a_deprecation_as_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(schema, 'RENAMED_PARAMETERS', WEIGHT)
    path = write_params(tmp_path, '    vehicle:\n      weight: 987.0\n')

    def run(args):
        return f'mass {load_config(path).vehicle.mass_kg:g}'

    assert run_main('tool', argparse.ArgumentParser, run, []) == 0
    out, err = capsys.readouterr()
    assert out == 'mass 987\n'
    assert err == (f'tool: warning: {path}: vehicle.weight is deprecated: renamed to '
                   'vehicle.mass in 0.2.0, the old name stops working in 0.3.0\n')
