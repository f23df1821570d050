"""Time-series records that flow between the physics, the I/O layer and the tools.

* :class:`PedalCycle` - the driver's inputs (what a pedal-cycle CSV or bag holds).
* :class:`SimResult` - the simulator's outputs at the output rate (what ``replay`` writes).

Both are plain numpy arrays with named fields; they validate shape and values on creation.
The fields are the channel names of :mod:`vehicle_longdyn.interfaces` (``time_s``,
``speed_m_per_s``, ...). The names used before (``time``, ``speed``, ...) stay readable for
one minor version: :func:`deprecated_aliases` gives a class read-only properties that return
the new field with a one-line :class:`FieldDeprecationWarning`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Dict, Mapping
import warnings

import numpy as np

from vehicle_longdyn.interfaces import ENERGY_CHANNELS, INPUT_CHANNELS, RESULT_CHANNELS
from vehicle_longdyn.physics import layout as _layout

#: The :class:`PedalCycle` fields, in the order of a pedal CSV (the input channel names).
INPUT_COLUMNS = INPUT_CHANNELS
#: The :class:`SimResult` fields of a result CSV, in its order (the result channel names).
OUTPUT_COLUMNS = RESULT_CHANNELS
#: Result channel names -> the :class:`SimResult` field holding them (the same name: the
#: fields are the channels, the energy channels included).
RESULT_CHANNEL_FIELDS = {name: name for name in RESULT_CHANNELS + ENERGY_CHANNELS}
MAX_ABS_GRADE = 1.0  # rise/run; 100 % (45 degrees) is beyond any road
#: The result fields renamed to unit-bearing names in 0.2.0 (old attribute -> new), shared by
#: :class:`SimResult`, ``physics.model.SimState`` and ``driver.DriveResult``; the old names
#: are deprecated aliases until 0.3.0.
RESULT_RENAMES: Dict[str, str] = {
    'time': 'time_s', 'speed': 'speed_m_per_s', 'wheel_speed': 'wheel_speed_rad_per_s',
    'tractive_force': 'tractive_force_n', 'engine_speed': 'engine_speed_rad_per_s',
    'distance': 'distance_m', 'acceleration': 'acceleration_m_per_s2',
    'front_wheel_speed': 'front_wheel_speed_rad_per_s',
    'rear_wheel_speed': 'rear_wheel_speed_rad_per_s',
    'front_tyre_force': 'front_tyre_force_n', 'rear_tyre_force': 'rear_tyre_force_n',
    'front_normal_load': 'front_normal_load_n', 'rear_normal_load': 'rear_normal_load_n',
    'front_wheel_angle': 'front_wheel_angle_rad', 'rear_wheel_angle': 'rear_wheel_angle_rad',
    'engine_angle': 'engine_angle_rad', 'engine_torque': 'engine_torque_nm',
    'target_speed': 'target_speed_m_per_s',
}
RENAMED_IN = '0.2.0'
REMOVED_IN = '0.3.0'


class FieldDeprecationWarning(DeprecationWarning):
    """An attribute was read by its name from before the unit-bearing rename."""


def deprecated_aliases(cls=None, *, renames: Mapping[str, str] = RESULT_RENAMES):
    """Give ``cls`` a read-only property per renamed field it has (old name -> new field).

    Reading ``obj.<old>`` returns ``obj.<new>`` and warns one line, e.g.
    ``SimResult.speed is deprecated since 0.2.0 (removed in 0.3.0): use speed_m_per_s``. Usable
    as a class decorator (``@deprecated_aliases`` or ``@deprecated_aliases(renames=...)``).
    """
    def add(klass):
        fields = set(getattr(klass, '__dataclass_fields__', ())) | set(vars(klass))
        for old, new in renames.items():
            if new in fields and old not in vars(klass):
                setattr(klass, old, _alias(klass.__name__, old, new))
        return klass
    return add if cls is None else add(cls)


def _alias(owner: str, old: str, new: str) -> property:
    message = (f'{owner}.{old} is deprecated since {RENAMED_IN} (removed in {REMOVED_IN}): '
               f'use {new}')

    def get(self):
        warnings.warn(message, FieldDeprecationWarning, stacklevel=2)
        return getattr(self, new)
    get.__doc__ = f'Deprecated alias of :attr:`{new}`.'
    return property(get)


class InputError(ValueError):
    """A pedal cycle is invalid. The message is one line; ``index`` is the offending sample."""

    def __init__(self, message: str, index: int | None = None):
        super().__init__(message)
        self.index = index


def _columns_valid(arrays) -> bool:
    """True if the pedal cycle's columns (float64, ``gear`` int64, 1-D, of one length >= 1)
    pass every check of :meth:`PedalCycle.__post_init__`, found in one compiled pass
    (:func:`_valid_pass`) when numba's code is in use already (the driver's and the stepper's
    runs) and the columns are writeable; False otherwise (then the numpy checks run, and raise
    the error if there is one). Written for speed:
    a driven UDDS cycle's five columns (13,691 samples) took nine numpy reductions after the
    drive loop, ~0.15 ms of thread CPU there (its memory cold), on every ``drive_cycle``."""
    if not _layout.numba_in_use() or not all(a.flags.writeable for a in arrays.values()):
        return False                  # (read-only columns would compile another version)
    return bool(_valid_pass(arrays['time_s'], arrays['throttle'], arrays['brake'],
                            arrays['gear'], arrays['road_grade'], MAX_ABS_GRADE))


@_layout.jit
def _valid_pass(t, throttle, brake, gear, grade, max_abs_grade):
    """:func:`_columns_valid`'s pass: every column finite (the gear is an integer), the time
    from >= 0 and increasing strictly, throttle and brake within 0..1, the grade within
    +-``max_abs_grade``, the gear >= 0 (the numpy checks' conditions, per sample)."""
    if not t[0] >= 0.0:
        return False
    for i in range(t.shape[0]):
        if not (0.0 <= throttle[i] <= 1.0 and 0.0 <= brake[i] <= 1.0
                and -max_abs_grade <= grade[i] <= max_abs_grade and gear[i] >= 0
                and math.isfinite(t[i])):
            return False
        if i > 0 and not t[i] > t[i - 1]:
            return False
    return True


@deprecated_aliases(renames={'time': 'time_s'})
@dataclass(frozen=True)
class PedalCycle:
    """Driver inputs, held (zero-order) between samples.

    Attributes
    ----------
    time_s : seconds from the start, strictly increasing, first sample at >= 0.
    throttle, brake : pedal positions 0..1.
    gear : 0 neutral, 1..N (in ``auto`` mode any positive value means drive).
    road_grade : rise/run, positive uphill.
    """

    time_s: np.ndarray
    throttle: np.ndarray
    brake: np.ndarray
    gear: np.ndarray
    road_grade: np.ndarray

    def __post_init__(self):
        arrays = {}
        for name in INPUT_COLUMNS:
            dtype = np.int64 if name == 'gear' else np.float64
            arr = np.ascontiguousarray(np.asarray(getattr(self, name), dtype=dtype))
            if arr.ndim != 1:
                raise InputError(f'pedal cycle column {name!r} must be one-dimensional')
            arrays[name] = arr
            object.__setattr__(self, name, arr)
        n = len(arrays['time_s'])
        if n == 0:
            raise InputError('pedal cycle is empty: no samples')
        for name, arr in arrays.items():
            if len(arr) != n:
                raise InputError(f'pedal cycle column {name!r} has {len(arr)} samples, '
                                 f'time has {n}')
        if _columns_valid(arrays):
            return
        # each check is one reduction over a column, a column's minimum and maximum taken
        # once for its finite and its range check; the offending sample is looked up only
        # when it fails (a driven cycle's five columns are checked on every drive_cycle)
        extremes = {}
        for name in ('time_s', 'throttle', 'brake', 'road_grade'):
            arr = arrays[name]
            extremes[name] = low, high = arr.min(), arr.max()
            if not (np.isfinite(low) and np.isfinite(high)):   # a NaN or an inf
                bad = np.flatnonzero(~np.isfinite(arr))
                raise InputError(f'{name} is not finite at sample {bad[0]}', int(bad[0]))
        t = arrays['time_s']
        if t[0] < 0:
            raise InputError(f'time must start at >= 0 s, got {t[0]:g}', 0)
        if n > 1 and not (t[1:] > t[:-1]).all():
            bad = np.flatnonzero(np.diff(t) <= 0)
            raise InputError(f'time must increase strictly: sample {bad[0] + 1} at '
                             f'{t[bad[0] + 1]:g} s follows {t[bad[0]]:g} s', int(bad[0] + 1))
        for name, lo, hi in (('throttle', 0.0, 1.0), ('brake', 0.0, 1.0),
                             ('road_grade', -MAX_ABS_GRADE, MAX_ABS_GRADE)):
            arr = arrays[name]
            low, high = extremes[name]
            if low < lo or high > hi:
                bad = np.flatnonzero((arr < lo) | (arr > hi))
                raise InputError(f'{name} = {arr[bad[0]]:g} at sample {bad[0]} is out of range: '
                                 f'allowed {lo:g}..{hi:g}', int(bad[0]))
        if arrays['gear'].min() < 0:
            bad = np.flatnonzero(arrays['gear'] < 0)
            raise InputError(f'gear = {arrays["gear"][bad[0]]} at sample {bad[0]} is out of '
                             'range: allowed 0 (neutral) or a forward gear', int(bad[0]))

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])

    def check_gears(self, n_gears: int, mode: str) -> None:
        """In manual mode every gear must exist on the gearbox."""
        if mode != 'manual':
            return
        bad = np.flatnonzero(self.gear > n_gears)
        if bad.size:
            raise InputError(f'gear = {self.gear[bad[0]]} at sample {bad[0]} does not exist: '
                             f'allowed 0..{n_gears}', int(bad[0]))

    def as_dict(self) -> Dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in INPUT_COLUMNS}


def checked_pedal_cycle(time_s, throttle, brake, gear, road_grade) -> PedalCycle:
    """The :class:`PedalCycle` of columns its checks were made on by their producer (the
    driver loop checks the pedals it writes, its instants and grade are checked where they
    are formed): C-contiguous 1-D float64 arrays (``gear`` int64) of one length >= 1 that
    pass every check of :meth:`PedalCycle.__post_init__`, which is not run again. The same
    object as ``PedalCycle(...)`` of them (its fields these arrays themselves). Written for
    speed: a driven UDDS cycle's constructor took ~0.1 ms of Python after the drive loop, on
    every ``drive_cycle``."""
    cycle = object.__new__(PedalCycle)
    for name, value in zip(INPUT_COLUMNS, (time_s, throttle, brake, gear, road_grade)):
        object.__setattr__(cycle, name, value)
    return cycle


@deprecated_aliases
@dataclass(frozen=True)
class SimResult:
    """Simulator outputs sampled at the output rate (SI units; the fields are the channels).

    The result CSV's columns (:data:`OUTPUT_COLUMNS`), then per axle
    ``front_wheel_speed_rad_per_s`` / ``rear_wheel_speed_rad_per_s``, ``front_slip`` /
    ``rear_slip``, ``front_tyre_force_n`` / ``rear_tyre_force_n`` (the axle's ground force)
    and ``front_normal_load_n`` / ``rear_normal_load_n``, and ``energy`` (J, cumulative terms
    of the balance, see :mod:`vehicle_longdyn.physics.model`) come along for analyses, and
    the energy channels: ``fuel_rate_g_per_s`` and the cumulative ``fuel_g`` (0 without a
    fuel model), ``battery_power_w`` (terminal power, positive discharging) and
    ``battery_soc`` (an electric powertrain's; 0 otherwise).
    """

    time_s: np.ndarray
    speed_m_per_s: np.ndarray
    wheel_speed_rad_per_s: np.ndarray
    tractive_force_n: np.ndarray
    slip: np.ndarray
    engine_speed_rad_per_s: np.ndarray
    gear: np.ndarray
    distance_m: np.ndarray
    acceleration_m_per_s2: np.ndarray
    front_wheel_speed_rad_per_s: np.ndarray = field(default=None)
    rear_wheel_speed_rad_per_s: np.ndarray = field(default=None)
    front_slip: np.ndarray = field(default=None)
    rear_slip: np.ndarray = field(default=None)
    front_tyre_force_n: np.ndarray = field(default=None)
    rear_tyre_force_n: np.ndarray = field(default=None)
    front_normal_load_n: np.ndarray = field(default=None)
    rear_normal_load_n: np.ndarray = field(default=None)
    energy: Dict[str, float] = field(default_factory=dict)
    fuel_rate_g_per_s: np.ndarray = field(default=None)
    fuel_g: np.ndarray = field(default=None)
    battery_power_w: np.ndarray = field(default=None)
    battery_soc: np.ndarray = field(default=None)

    def columns(self) -> Dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in OUTPUT_COLUMNS}

    def __getitem__(self, channel: str) -> np.ndarray:
        """The array of a channel by its name (``result['speed_m_per_s']``)."""
        try:
            return getattr(self, RESULT_CHANNEL_FIELDS[channel])
        except KeyError:
            raise KeyError(f'{channel!r} is not a result channel: allowed '
                           f'{", ".join(RESULT_CHANNEL_FIELDS)}') from None

    def keys(self):
        """The channel names, in the order of a result CSV."""
        return dict.fromkeys(RESULT_CHANNELS).keys()

    def __len__(self):
        return len(self.time_s)
