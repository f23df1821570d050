"""CSV files for people and spreadsheets: pedal cycles in, simulator results out.

Formats (docs/interfaces.md#csv): the columns are the channel names of
:mod:`vehicle_longdyn.interfaces`, each with its unit in the name.

* pedal cycle: ``time_s,throttle,brake,gear,road_grade`` - pedals 0..1, gear 0 (neutral) or
  1..N, road grade rise/run.  Inputs are held (zero-order) between samples.
* result: ``time_s,speed_m_per_s,wheel_speed_rad_per_s,tractive_force_n,slip,``
  ``engine_speed_rad_per_s,gear,distance_m,acceleration_m_per_s2``, then the energy channels
  ``fuel_rate_g_per_s,fuel_g,battery_power_w,battery_soc`` (written when the result has them,
  as every simulator result does; optional on read, each on its own).

Reading rules: the first non-blank, non-``#`` line is the header; the columns may come in any
order and extra columns are ignored; blank lines and lines starting with ``#`` are skipped.
The names used before the units were added (``time``, ``speed``, ``engine_speed``, ...,
:data:`~vehicle_longdyn.interfaces.DEPRECATED_CHANNELS`) are still read, with one
:class:`ChannelDeprecationWarning` line per file naming the new names.  Every problem is a
:class:`CsvError` (a ``ValueError``) with one line ``FILE:LINE: what is wrong`` where LINE is
the 1-based line of the file.

Values are written with Python's shortest round-trip representation, so a CSV holds exactly the
float64 numbers the simulator produced.  Times are written to the nanosecond, the resolution of
a bag's log time, as exact decimals (``19.99``, never ``19.990000000000002``): a time with at
most 9 decimals is read back as the very same float.
"""

from __future__ import annotations

import csv
import math
import os
import re
from typing import Dict, List, Optional, Sequence, Tuple
import warnings

import numpy as np

from vehicle_longdyn.interfaces import (DEPRECATED_CHANNELS, ENERGY_CHANNELS, GEAR,
                                        INPUT_CHANNELS, NS_PER_S, RESULT_CHANNELS, TIME_S)
from vehicle_longdyn.physics.records import (INPUT_COLUMNS, InputError, OUTPUT_COLUMNS,
                                             PedalCycle, SimResult)

__all__ = ['CsvError', 'ChannelDeprecationWarning', 'read_pedal_csv', 'write_pedal_csv',
           'read_result_csv', 'write_result_csv', 'check_cycle_gears', 'format_time_s']

# channel name (the CSV column) -> field of the record
_PEDAL_FIELDS: Dict[str, str] = dict(zip(INPUT_CHANNELS, INPUT_COLUMNS))
_RESULT_FIELDS: Dict[str, str] = dict(zip(RESULT_CHANNELS, OUTPUT_COLUMNS))


class ChannelDeprecationWarning(FutureWarning):
    """A file uses a column name from before the ``<name>_<unit>`` channels (still read)."""


class CsvError(ValueError):
    """A CSV file is missing or malformed. ``str(exc)`` is ``FILE:LINE: message``.

    Attributes
    ----------
    path : the file.
    line : 1-based line of the file, or None when the problem is the file as a whole.
    """

    def __init__(self, path: str, line: Optional[int], message: str):
        where = f'{path}:{line}' if line is not None else f'{path}'
        super().__init__(f'{where}: {message}')
        self.path = path
        self.line = line


def _rows(path: str) -> Tuple[List[str], List[Tuple[int, List[str]]]]:
    """The header and the data rows of a CSV file, each row with its 1-based file line."""
    if os.path.isdir(path):
        raise CsvError(path, None, 'is a directory, not a CSV file')
    try:
        with open(path, newline='', encoding='utf-8') as stream:
            text = stream.read()
    except FileNotFoundError:
        raise CsvError(path, None, 'no such file') from None
    except UnicodeDecodeError:
        raise CsvError(path, None, 'not a text CSV file (not UTF-8; a bag or binary file?)') \
            from None
    except OSError as exc:
        raise CsvError(path, None, f'cannot read: {exc.strerror}') from None
    if '\x00' in text:
        raise CsvError(path, None, 'not a text CSV file (contains NUL bytes)')
    header = None
    rows = []
    lines = text.splitlines()
    for number, fields in zip(range(1, len(lines) + 1), csv.reader(lines)):
        stripped = [f.strip() for f in fields]
        if not any(stripped) or stripped[0].startswith('#'):
            continue
        if header is None:
            header = (number, stripped)
        else:
            rows.append((number, stripped))
    if header is None:
        raise CsvError(path, None, 'is empty: no header line')
    return header, rows


def _columns(path: str, header: Tuple[int, List[str]], required: Sequence[str]) -> List[int]:
    line, names = header
    seen = set()
    for name in names:
        if name in seen:
            raise CsvError(path, line, f'column {name!r} appears twice')
        seen.add(name)
    renamed = [(old, new) for old, new in DEPRECATED_CHANNELS.items()
               if old in names and new in required]
    for old, new in renamed:
        if new in names:
            raise CsvError(path, line, f'columns {old!r} and {new!r} are the same channel '
                           f'(renamed): keep only {new!r}')
    if renamed:
        warnings.warn(f'{path}: old column names '
                      f'{", ".join(f"{old} -> {new}" for old, new in renamed)}: the names '
                      'without units are deprecated, write the new header '
                      f'{",".join(required)}', ChannelDeprecationWarning, stacklevel=4)
        new_name = dict(renamed)
        names = [new_name.get(n, n) for n in names]
    missing = [name for name in required if name not in names]
    if missing:
        raise CsvError(path, line, f'missing column(s) {", ".join(missing)}: expected header '
                       f'{",".join(required)} (got {",".join(names) or "nothing"})')
    return [names.index(name) for name in required]


def _parse_table(path: str, required: Sequence[str], int_columns: Sequence[str] = (GEAR,),
                 time_column: str = TIME_S, optional: Sequence[str] = ()):
    """The values of the ``required`` columns and of those of ``optional`` the header has."""
    header, rows = _rows(path)
    index = _columns(path, header, required)
    present = [name for name in optional if name in header[1]]
    if present:
        index += _columns(path, header, present)
        required = tuple(required) + tuple(present)
    n_fields = len(header[1])
    if not rows:
        raise CsvError(path, None, 'has a header but no data rows')
    values = {name: [] for name in required}
    lines = []
    for line, fields in rows:
        if len(fields) != n_fields:
            raise CsvError(path, line, f'{len(fields)} fields, the header has {n_fields}')
        for name, col in zip(required, index):
            text = fields[col]
            try:
                number = float(text)
            except ValueError:
                raise CsvError(path, line, f'{name} = {text!r} is not a number') from None
            if not math.isfinite(number):
                raise CsvError(path, line, f'{name} = {text!r} is not finite')
            if name in int_columns:
                if number != int(number):
                    raise CsvError(path, line, f'{name} = {text!r} is not a whole number')
                number = int(number)
            values[name].append(number)
        lines.append(line)
    time = values[time_column]
    for k in range(1, len(time)):
        if time[k] <= time[k - 1]:
            raise CsvError(path, lines[k], f'{time_column} = {time[k]:g} s does not increase '
                           f'(previous row: {time[k - 1]:g} s); time must increase strictly')
    return values, lines


def check_cycle_gears(cycle: PedalCycle, config) -> None:
    """Raise :class:`InputError` if a gear does not exist on ``config``'s gearbox (manual mode).

    ``config`` is a :class:`~vehicle_longdyn.physics.params.VehicleConfig`; in ``auto`` mode
    any positive gear means drive, so only negative gears (already refused) are errors.
    """
    cycle.check_gears(config.n_gears, config.gearbox.mode)


def read_pedal_csv(path: str, config=None) -> PedalCycle:
    """Read a pedal-cycle CSV ``time_s,throttle,brake,gear,road_grade``.

    Parameters
    ----------
    path : the CSV file.
    config : optional :class:`VehicleConfig`; in manual mode every gear must exist on it.

    Raises
    ------
    CsvError
        ``FILE:LINE: ...`` for a missing file or column, a non-number, NaN/inf, a time that does
        not increase, a value out of range, or a gear the gearbox does not have.
    """
    path = os.fspath(path)
    values, lines = _parse_table(path, INPUT_CHANNELS)
    try:
        cycle = PedalCycle(**{field: np.asarray(values[channel])
                              for channel, field in _PEDAL_FIELDS.items()})
        if config is not None:
            check_cycle_gears(cycle, config)
    except InputError as exc:
        line = lines[exc.index] if exc.index is not None else None
        raise CsvError(path, line, _strip_sample(str(exc))) from None
    return cycle


def _strip_sample(message: str) -> str:
    """Drop the physics' ``at sample N`` (the CSV message names the line instead)."""
    message = re.sub(r' at sample \d+', '', message)
    return re.sub(r'^time ', f'{TIME_S} ', message)


def _fmt(values) -> List[str]:
    return [repr(v) for v in np.asarray(values, dtype=np.float64).tolist()]


def format_time_s(time_s) -> List[str]:
    """Times (s) as exact decimals of whole nanoseconds: ``19.990000000000002`` -> ``19.99``."""
    ns = np.rint(np.asarray(time_s, dtype=np.float64) * NS_PER_S)
    out = []
    for value in ns.tolist():
        whole, frac = divmod(abs(int(value)), NS_PER_S)
        sign = '-' if value < 0 else ''
        out.append(f'{sign}{whole}.{frac:09d}'.rstrip('0') + ('0' if frac == 0 else ''))
    return out


def _write_table(path: str, columns: Sequence[str], data: dict) -> None:
    cols = []
    for name in columns:
        arr = np.asarray(data[name])
        if name == TIME_S:
            cols.append(format_time_s(arr))
        elif np.issubdtype(arr.dtype, np.integer):
            cols.append([str(v) for v in arr.tolist()])
        else:
            cols.append(_fmt(arr))
    path = os.fspath(path)
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise CsvError(path, None, f'cannot write: directory {parent} does not exist')
    tmp = path + '.tmp'
    try:
        with open(tmp, 'w', newline='', encoding='utf-8') as stream:
            stream.write(','.join(columns) + '\n')
            stream.writelines(','.join(row) + '\n' for row in zip(*cols))
        os.replace(tmp, path)
    except OSError as exc:
        raise CsvError(path, None, f'cannot write: {exc.strerror}') from None


def write_pedal_csv(path: str, cycle: PedalCycle) -> None:
    """Write a :class:`PedalCycle` as ``time_s,throttle,brake,gear,road_grade``."""
    data = cycle.as_dict()
    _write_table(path, INPUT_CHANNELS, {c: data[f] for c, f in _PEDAL_FIELDS.items()})


def write_result_csv(path: str, result: SimResult) -> None:
    """Write a :class:`SimResult` with the result channels of docs/interfaces.md#csv, then
    the energy channels the result has."""
    data = result.columns()
    data['gear'] = np.asarray(data['gear']).astype(np.int64)
    table = {c: data[f] for c, f in _RESULT_FIELDS.items()}
    energy = [c for c in ENERGY_CHANNELS if getattr(result, c) is not None]
    table.update((c, getattr(result, c)) for c in energy)
    _write_table(path, RESULT_CHANNELS + tuple(energy), table)


def read_result_csv(path: str) -> SimResult:
    """Read a result CSV written by :func:`write_result_csv` (or by hand) into a SimResult."""
    path = os.fspath(path)
    values, _ = _parse_table(path, RESULT_CHANNELS, optional=ENERGY_CHANNELS)
    arrays = {field: np.asarray(values[channel],
                                dtype=np.int64 if channel == GEAR else np.float64)
              for channel, field in _RESULT_FIELDS.items()}
    arrays.update((c, np.asarray(values[c], dtype=np.float64)) for c in ENERGY_CHANNELS
                  if c in values)
    return SimResult(**arrays)
