"""The one config format: a ROS 2 parameters YAML file <-> :class:`VehicleConfig`.

The file is what ``ros2 run ... --ros-args --params-file`` takes::

    /**:
      ros__parameters:
        rate_hz: 100.0
        vehicle:
          mass: 1400.0

Nested mappings are dotted names (``vehicle.mass``).  Unknown names, wrong types and values
out of range fail with one line naming the parameter (:class:`ConfigError`).

One file serves the vehicle and the nodes: besides the vehicle's parameters (its groups
``vehicle.*``, ``engine.*``, ..., ``powertrain.type`` and ``physics_rate_hz``) it may hold the
settings of a node (``rate_hz``, ...; :mod:`vehicle_longdyn.io.node_settings`).
:func:`config_from_flat` and :func:`load_config` build the vehicle and leave the node settings
to their node; any other name is refused (with the closest known name).
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Callable, Dict, Iterator, Mapping, Optional, Tuple

import yaml

from vehicle_longdyn.io.node_settings import NODE_SETTINGS
from vehicle_longdyn.io.parameter_set import coerce_value as _coerce
from vehicle_longdyn.io.parameter_set import ConfigError, ParameterSet
from vehicle_longdyn.io.schema import SchemaError, upgrade
from vehicle_longdyn.io.suggest import did_you_mean
from vehicle_longdyn.physics import sources
from vehicle_longdyn.physics.parameter_group import check_scalar, ParameterError
from vehicle_longdyn.physics.params import VehicleConfig


def flatten(tree: Mapping[str, Any], prefix: str = '',
            leaf: Optional[Callable[[str], bool]] = None) -> Dict[str, Any]:
    """Nested mapping -> ``{'vehicle.mass': 1400.0, ...}``.

    The one walk from nested names to dotted ones. A mapping is a level of nesting, unless
    ``leaf(name)`` says the name is a value of its own (a sweep's ``vehicle.mass: {normal:
    ...}`` distribution); a list is always a value.
    """
    flat = {}
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, Mapping) and not (leaf is not None and leaf(name)):
            flat.update(flatten(value, name, leaf))
        else:
            flat[name] = value
    return flat


def parameter_specs() -> Iterator[Tuple[str, Any, dict]]:
    """Every parameter: (dotted name, default, metadata) in file order."""
    yield 'powertrain.type', 'ice', dict(choices=sources.NAMES, unit='', lo=None,
                                         hi=None, desc='torque source', runtime=False,
                                         lo_open=False, hi_open=False, length=None)
    for name, f, value in _named_fields(VehicleConfig()):
        yield name, value, dict(f.metadata)


_WOT_FIELDS = frozenset({'wot_torque_poly', 'wot_speeds_rpm', 'wot_torques_nm'})
_FIELDS = None


def _field_of(name: str) -> Tuple[str, str]:
    """Dotted parameter name -> (group attribute of VehicleConfig, field name).

    ``vehicle.mass`` -> ``('vehicle', 'mass_kg')``: the Python attributes carry their unit,
    the parameter names do not (``spec(..., key=...)``).
    """
    global _FIELDS
    if _FIELDS is None:
        config = VehicleConfig()
        _FIELDS = {}
        for group in ('simulation',) + VehicleConfig.GROUPS:
            obj = getattr(config, group)
            for f in dataclasses.fields(obj):
                _FIELDS[obj.parameter_name(f.name)] = (group, f.name)
    return _FIELDS[name]


def _named_fields(config: VehicleConfig):
    """(dotted name, dataclass field, value) of every group field, in file order."""
    for group in ('simulation',) + VehicleConfig.GROUPS:
        obj = getattr(config, group)
        for f in dataclasses.fields(obj):
            yield obj.parameter_name(f.name), f, getattr(obj, f.name)


ROS_PARAMETERS = ('use_sim_time',)     # set by rclpy/launch on every node, not ours


def node_setting_names() -> frozenset:
    """The names of every node's settings (a params file may hold them besides the vehicle)."""
    return frozenset().union(*(s.names for s in NODE_SETTINGS))


_SPECS = None


def _spec_table():
    global _SPECS
    if _SPECS is None:
        _SPECS = {name: (default, meta) for name, default, meta in parameter_specs()}
    return _SPECS


def check_parameter(name: str, value: Any) -> Any:
    """One parameter on its own: a known name, its type and its range; returns the value.

    The value is coerced as in a params file (an int for a float is a float, a number for a
    list is a one-element list). Rules between parameters (a list per gear, ``rate_hz``
    dividing ``physics_rate_hz``) are checked when a whole config is built.
    """
    specs = _spec_table()
    if name not in specs:
        config_from_flat({name: value})      # raises the one-line unknown-name error
        raise ConfigError(f'{name} is not a vehicle parameter')
    default, meta = specs[name]
    value = _coerce(name, value, default)
    try:
        for item in (value if isinstance(value, tuple) else (value,)):
            check_scalar(name, item, meta)
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None
    return value


def config_from_flat(flat: Dict[str, Any], base: VehicleConfig | None = None) -> VehicleConfig:
    """Build a validated config from dotted names; missing names keep ``base`` values.

    ``schema_version`` and renamed parameters are handled by :func:`.schema.upgrade`.

    The settings of a node (``rate_hz``, ...: :func:`node_setting_names`) are left to their
    node and ignored here; any other unknown name fails with the closest known one.
    """
    specs = _spec_table()
    try:
        flat = upgrade(flat)
    except SchemaError as exc:
        raise ConfigError(str(exc)) from None
    base = base or VehicleConfig()
    groups: Dict[str, Dict[str, Any]] = {}
    ptype = base.powertrain_type
    for name, value in flat.items():
        if name not in specs and (name in node_setting_names() or name in ROS_PARAMETERS):
            continue
        if name not in specs:
            raise ConfigError(f'unknown parameter {name!r}'
                              f'{did_you_mean(name, [*specs, *node_setting_names()])} (every '
                              'name: docs/interfaces.md#parameter-reference)')
        value = _coerce(name, value, specs[name][0])
        if name == 'powertrain.type':
            ptype = value
            continue
        group, attr = _field_of(name)
        groups.setdefault(group, {})[attr] = value
    try:
        kwargs = {}
        for group in ('simulation',) + VehicleConfig.GROUPS:
            current = getattr(base, group)
            if group == 'engine' and groups.get('engine', {}).keys() & _WOT_FIELDS:
                # A WOT curve in the file replaces the default one as a whole.
                fresh = {f.name: getattr(base.engine, f.name)
                         for f in dataclasses.fields(base.engine) if f.name not in _WOT_FIELDS}
                fresh.update(groups['engine'])
                kwargs[group] = type(base.engine)(**fresh)
                continue
            kwargs[group] = dataclasses.replace(current, **groups.get(group, {}))
        return VehicleConfig(powertrain_type=ptype, **kwargs)
    except ParameterError as exc:
        raise ConfigError(str(exc)) from None


def to_flat(config: VehicleConfig) -> Dict[str, Any]:
    """Config -> dotted names (the inverse of :func:`config_from_flat`)."""
    flat = {'powertrain.type': config.powertrain_type}
    flat.update((name, value) for name, _, value in _named_fields(config))
    return flat


def read_params_file(path: str) -> Dict[str, Any]:
    """Read a ROS 2 params YAML into dotted names (all node sections merged, in file order)."""
    flat: Dict[str, Any] = {}
    for params in read_params_sections(path).values():
        flat.update(params)
    return flat


def read_yaml(path: str, error: type = ConfigError) -> Any:
    """The document of a YAML file; ``error`` (one line: path and line) if it is not YAML."""
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark is not None else ''
        raise error(f'{path}: not valid YAML{where}') from None


def read_params_sections(path: str) -> Dict[str, Dict[str, Any]]:
    """Read a ROS 2 params YAML: node name (``/**``, ``/ns/sim``, ...) -> dotted names."""
    if not os.path.isfile(path):
        raise ConfigError(f'{path}: no such params file (the shipped ones are '
                          f'{os.path.join(package_config_dir(), "NAME.yaml")}, NAME one of '
                          f'{", ".join(shipped_configs())})')
    doc = read_yaml(path)
    if not isinstance(doc, dict) or not doc:
        raise ConfigError(f'{path}: expected a ROS 2 params file (/**: ros__parameters: ...)')
    sections: Dict[str, Dict[str, Any]] = {}
    for node_name, section in doc.items():
        if not isinstance(section, dict) or 'ros__parameters' not in section:
            raise ConfigError(f'{path}: section {node_name!r} has no ros__parameters mapping')
        params = section['ros__parameters']
        if not isinstance(params, dict):
            raise ConfigError(f'{path}: {node_name}.ros__parameters must be a mapping')
        sections[str(node_name)] = flatten(params)
    return sections


def load_config(path: str) -> VehicleConfig:
    """Load and validate a params file. Raises :class:`ConfigError` with one line."""
    flat = read_params_file(path)
    try:
        return config_from_flat(upgrade(flat, path))
    except SchemaError as exc:
        raise ConfigError(f'{path}: {exc}') from None
    except ConfigError as exc:
        raise ConfigError(f'{path}: {exc}') from None


def package_config_dir() -> str:
    """Directory of the shipped configs: the installed share dir, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        share = os.path.join(get_package_share_directory('vehicle_longdyn'), 'config')
        if os.path.isdir(share):
            return share
    except Exception:  # noqa: BLE001 - not installed with ament: fall back to the source tree
        pass
    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return os.path.join(here, 'config')


def shipped_configs() -> list:
    """The names of the shipped configs (``['diesel_van', 'ev', 'sedan', ...]``)."""
    try:
        names = os.listdir(package_config_dir())
    except OSError:
        return []
    return sorted(name[:-5] for name in names if name.endswith('.yaml'))


def resolve_config_path(name_or_path: str) -> str:
    """``sedan`` or ``sedan.yaml`` -> the shipped file; any existing path is returned as is.

    Raises
    ------
    ConfigError
        Neither a file nor a shipped name: one line with the closest shipped name and the
        list of them (names are exact: ``Sedan`` is refused with ``did you mean 'sedan'?``).
    """
    if os.path.exists(name_or_path):
        return name_or_path
    candidate = os.path.join(package_config_dir(), name_or_path)
    if not candidate.endswith('.yaml'):
        candidate += '.yaml'
    if os.path.exists(candidate):
        return candidate
    shipped = shipped_configs()
    stem = os.path.basename(name_or_path)
    stem = stem[:-5] if stem.endswith('.yaml') else stem
    raise ConfigError(f'{name_or_path}: no such params file or shipped config'
                      f'{did_you_mean(stem, shipped)} (allowed a path or one of '
                      f'{" | ".join(shipped)})')


VEHICLE_PARAMETERS = ParameterSet('vehicle', parameter_specs, config_from_flat, to_flat)


def load_settings(parameter_set: ParameterSet, path: str):
    """Read one node's settings from a (shared) params file; the other names are ignored.

    For the offline tools that follow a node's setting (``replay`` uses the sim's
    ``rate_hz``). Raises :class:`ConfigError` with one line.
    """
    flat = read_params_file(path)
    try:
        return parameter_set.from_flat({k: v for k, v in flat.items()
                                        if k in parameter_set.names})
    except ConfigError as exc:
        raise ConfigError(f'{path}: {exc}') from None
