"""The parameter machinery: ``spec`` fields, their validation and the one error format.

A parameter is a field of a frozen dataclass declared with :func:`spec` (default, range, unit,
description, and ``key`` when its parameter name differs from the field name); the dataclass
is a :class:`ParameterGroup`, which validates every field from that metadata and names it by
its dotted parameter name. The vehicle's groups (:mod:`vehicle_longdyn.physics.params`) and
every node's settings (:mod:`vehicle_longdyn.io.node_settings`) are such groups, so there is one
validation and one error format (:func:`invalid`) for all of them.
"""

from __future__ import annotations

from dataclasses import field, fields
import math

from vehicle_longdyn.physics.errors import fail as _fail, ParameterError

__all__ = ['spec', 'describe_range', 'invalid', 'check_scalar', 'ParameterGroup',
           'ParameterError']


def spec(default, lo=None, hi=None, *, unit='', desc='', lo_open=False, hi_open=False,
         choices=None, runtime=False, length=None, key=None):
    """Declare a parameter field: default, allowed range, unit and description.

    ``lo``/``hi`` bound every element of a sequence too. ``length`` is ``None`` (any length
    >= 1 for tuples), an int, or the name of a rule checked by the dataclass itself. ``key``
    is the parameter's name in its group when it differs from the field's: the Python
    attribute says its unit (``mass_kg``), the params file and the ROS parameter keep the
    short name (``key='mass'``: ``vehicle.mass``).
    """
    meta = dict(lo=lo, hi=hi, unit=unit, desc=desc, lo_open=lo_open, hi_open=hi_open,
                choices=choices, runtime=runtime, length=length, key=key)
    if isinstance(default, (list, tuple)):
        return field(default=tuple(default), metadata=meta)
    return field(default=default, metadata=meta)


def describe_range(meta) -> str:
    """Human-readable allowed range, e.g. ``> 0 and <= 1``."""
    if meta['choices']:
        return 'one of ' + ' | '.join(meta['choices'])
    parts = []
    if meta['lo'] is not None:
        parts.append(('> ' if meta['lo_open'] else '>= ') + f"{meta['lo']:g}")
    if meta['hi'] is not None:
        parts.append(('< ' if meta['hi_open'] else '<= ') + f"{meta['hi']:g}")
    text = ' and '.join(parts) if parts else 'any finite value'
    return text + (f" {meta['unit']}" if meta['unit'] else '')


def invalid(name: str, value, allowed: str):
    """Raise the one-line :class:`ParameterError` ``<name> = <value> is invalid: allowed ...``.

    The one error format of every parameter set (use it in cross-field checks).
    """
    _fail(name, value, allowed)


def check_scalar(name: str, value, meta) -> None:
    """Check one value (a number, a bool or a choice) against a field's ``spec`` metadata.

    Raises the one-line :class:`ParameterError` (``<name> = <value> is invalid: allowed
    ...``). Elements of a sequence are checked one by one.
    """
    if meta['choices']:
        if value not in meta['choices']:
            _fail(name, value, describe_range(meta))
        return
    if isinstance(value, bool):
        return
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        _fail(name, value, describe_range(meta))
    lo, hi = meta['lo'], meta['hi']
    if lo is not None and (value < lo or (meta['lo_open'] and value <= lo)):
        _fail(name, value, describe_range(meta))
    if hi is not None and (value > hi or (meta['hi_open'] and value >= hi)):
        _fail(name, value, describe_range(meta))


class ParameterGroup:
    """Mixin for a frozen dataclass of :func:`spec` fields: validation from the metadata.

    Every parameter set of the package (the vehicle's groups, each node's settings) is such a
    dataclass, so one validation and one error format serve them all. The dotted parameter
    name of a field is ``PREFIX.key`` (``key`` without a prefix), ``key`` being the field's
    ``spec(..., key=...)`` or else its name, or the entry of ``PARAMETER_NAMES`` (field name
    -> parameter name) when it has one.
    """

    PREFIX = ''
    PARAMETER_NAMES = {}

    @classmethod
    def parameter_name(cls, field_name: str) -> str:
        """Return the dotted parameter name of a field (``mass_kg`` -> ``vehicle.mass``)."""
        if field_name in cls.PARAMETER_NAMES:
            return cls.PARAMETER_NAMES[field_name]
        key = cls._keys().get(field_name, field_name)
        return f'{cls.PREFIX}.{key}' if cls.PREFIX else key

    @classmethod
    def field_name(cls, parameter_name: str) -> str:
        """Return the field of a dotted parameter name (``vehicle.mass`` -> ``mass_kg``).

        Raises ``KeyError`` for a name that is not a parameter of this group.
        """
        table = cls.__dict__.get('_FIELD_OF')
        if table is None:
            table = {cls.parameter_name(f.name): f.name for f in fields(cls)}
            cls._FIELD_OF = table
        return table[parameter_name]

    @classmethod
    def _keys(cls):
        keys = cls.__dict__.get('_KEYS')
        if keys is None:
            keys = {f.name: f.metadata['key'] for f in fields(cls) if f.metadata.get('key')}
            cls._KEYS = keys
        return keys

    def _validate_fields(self):
        for f in fields(self):
            value = getattr(self, f.name)
            name = self.parameter_name(f.name)
            meta = f.metadata
            if isinstance(value, list):
                value = tuple(value)
                object.__setattr__(self, f.name, value)
            if isinstance(value, tuple):
                if isinstance(meta.get('length'), int) and len(value) != meta['length']:
                    _fail(name, list(value), f"a list of {meta['length']} values")
                for item in value:
                    check_scalar(name, item, meta) if meta else None
            elif isinstance(f.default, str) and not meta.get('choices'):
                if not isinstance(value, str):
                    _fail(name, value, 'a string')
            elif meta:
                if isinstance(f.default, float) and isinstance(value, int) \
                        and not isinstance(value, bool):
                    value = float(value)
                    object.__setattr__(self, f.name, value)
                check_scalar(name, value, meta)

    def __post_init__(self):
        self._validate_fields()

    @classmethod
    def param_fields(cls):
        return fields(cls)
