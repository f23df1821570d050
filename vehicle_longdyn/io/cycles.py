"""Standard speed cycles (speed against time), shipped in ``vehicle_longdyn/data/cycles/``.

Files are CSV ``time_s,speed_m_per_s`` (1 Hz for the shipped regulatory cycles; any strictly
increasing time base for a user's own file).  See the README next to them for the sources.

>>> time_s, speed_m_per_s = load_speed_cycle('wltc_class3b')
>>> time_s, speed_m_per_s = load_speed_cycle('my_cycle.csv')

These are *speed* cycles; the driver model (``cycle`` CLI) turns one into a *pedal* cycle.
"""

from __future__ import annotations

import functools
import os
import time
from typing import List, Tuple

import numpy as np

from vehicle_longdyn.io.csvio import _parse_table, CsvError
from vehicle_longdyn.io.suggest import did_you_mean, match_name

__all__ = ['SPEED_COLUMNS', 'cycles_dir', 'list_speed_cycles', 'speed_cycle_path',
           'load_speed_cycle', 'sample_pedals_path']

SPEED_COLUMNS = ('time_s', 'speed_m_per_s')
MAX_SPEED_M_PER_S = 150.0  # 540 km/h: anything above is a unit mistake (km/h in the file?)


@functools.lru_cache(maxsize=1)
def cycles_dir() -> str:
    """The directory of the shipped speed cycles (inside the installed package; found once,
    ``drive_cycle(config, 'udds')`` asks three times per call)."""
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                        'data', 'cycles')


def sample_pedals_path() -> str:
    """The shipped sample pedal cycle ``data/samples/pedals.csv`` (60 s: launch, 1st to 3rd
    gear, a 2 % hill, braking to a stop), a template for a user's own pedal CSV."""
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                        'data', 'samples', 'pedals.csv')


def list_speed_cycles() -> List[str]:
    """Names of the shipped cycles, e.g. ``['hwfet', 'nedc', 'udds', 'us06', 'wltc_class3b']``."""
    return list(_shipped_names())


#: the shipped directory -> (its stat key, its cycle names): listed again when the directory's
#: entries change (its modification time); ``drive_cycle(config, 'udds')`` resolves the name
#: on every call, and a stat costs a third of a listing (4.6 vs 15.6 us on the project's VM)
_LISTED: dict = {}
RACY_NS = 3_000_000_000
"""A listing is kept only once the directory's modification time is this much older than the
clock (as git treats a "racy" index entry): a file system's time stamps can be coarse (a
kernel tick, 2 s on FAT), so a second change within one stamp would leave the key as it was;
a directory (a cycle file) changed since is listed (parsed) on every call until it is older
than this."""


def _settled(mtime_ns: int) -> bool:
    """Whether a stat key with this modification time may be kept (:data:`RACY_NS`)."""
    return time.time_ns() - mtime_ns > RACY_NS


def _shipped_names() -> Tuple[str, ...]:
    """:func:`list_speed_cycles` as a tuple, listed once per state of the directory."""
    directory = cycles_dir()
    try:
        st = os.stat(directory)
    except OSError:
        return ()
    key = st.st_ino, st.st_mtime_ns
    known = _LISTED.get(directory)
    if known is not None and known[0] == key:
        return known[1]
    try:
        names = os.listdir(directory)
    except OSError:
        return ()
    listed = tuple(sorted(n[:-4] for n in names if n.endswith('.csv')))
    if _settled(st.st_mtime_ns):
        _LISTED[directory] = (key, listed)
    else:
        _LISTED.pop(directory, None)
    return listed


def speed_cycle_path(name_or_path: str) -> str:
    """A shipped cycle name or a path to a CSV file -> the file path.

    Names match in any case and by a unique start: ``'NEDC'`` and ``'wltc'`` are ``nedc`` and
    ``wltc_class3b``. An existing file wins over a name.
    """
    name_or_path = os.fspath(name_or_path)
    if os.path.exists(name_or_path) or name_or_path.lower().endswith('.csv') or \
            os.sep in name_or_path:
        return name_or_path
    shipped = _shipped_names()
    name = match_name(name_or_path, shipped)
    if name is not None:
        return os.path.join(cycles_dir(), name + '.csv')
    raise CsvError(name_or_path, None, f'unknown speed cycle{did_you_mean(name_or_path, shipped)}'
                   f' (allowed {" | ".join(shipped)}, any case, or a CSV file '
                   'time_s,speed_m_per_s)')


def load_speed_cycle(name_or_path: str) -> Tuple[np.ndarray, np.ndarray]:
    """Load a speed cycle: ``(time_s, speed_m_per_s)`` float64 arrays.

    Parameters
    ----------
    name_or_path : a shipped name (:func:`list_speed_cycles`) or a CSV file with the columns
        ``time_s,speed_m_per_s``.

    Raises
    ------
    CsvError
        ``FILE:LINE: ...`` for an unknown name, a missing file or column, a non-number, a time
        that does not increase or starts below 0, or a speed that is negative or above
        150 m/s (km/h by mistake).
    """
    path = speed_cycle_path(name_or_path)
    key = _shipped_key(path)
    known = _SHIPPED_PARSED.get(path) if key is not None else None
    if known is not None and known[0] == key:
        return known[1].copy(), known[2].copy()
    time_s, speed = _parse_speed_cycle(path)
    if key is not None and _settled(key[2]):
        _SHIPPED_PARSED[path] = (key, time_s.copy(), speed.copy())
    return time_s, speed


#: shipped cycle file -> (its stat key, time_s, speed_m_per_s): a shipped cycle is parsed once
#: per process (1.5 ms for UDDS; ``drive_cycle(config, 'udds')`` looks it up on every call);
#: a file whose size or modification time changed is parsed again (one changed within
#: :data:`RACY_NS` on every call)
_SHIPPED_PARSED: dict = {}


def _shipped_key(path: str):
    """``(inode, size, mtime_ns)`` of a file among the shipped cycles, else None."""
    if os.path.dirname(os.path.abspath(path)) != cycles_dir():
        return None
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_ino, st.st_size, st.st_mtime_ns


def _parse_speed_cycle(path: str) -> Tuple[np.ndarray, np.ndarray]:
    """Read and check a speed-cycle CSV (the errors of :func:`load_speed_cycle`)."""
    values, lines = _parse_table(path, SPEED_COLUMNS, (), time_column='time_s')
    time_s = np.asarray(values['time_s'], dtype=np.float64)
    speed = np.asarray(values['speed_m_per_s'], dtype=np.float64)
    if time_s[0] < 0:
        raise CsvError(path, lines[0], f'time_s = {time_s[0]:g} is out of range: allowed >= 0')
    bad = np.flatnonzero((speed < 0) | (speed > MAX_SPEED_M_PER_S))
    if bad.size:
        k = int(bad[0])
        raise CsvError(path, lines[k], f'speed_m_per_s = {speed[k]:g} is out of range: allowed '
                       f'0..{MAX_SPEED_M_PER_S:g} m/s')
    return time_s, speed
