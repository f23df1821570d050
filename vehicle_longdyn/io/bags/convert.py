"""Pedal cycles and simulator results <-> bags (and either format by file name).

* pedal cycle (:func:`write_pedal_bag`, :func:`read_pedal_bag`): ``throttle``, ``brake``,
  ``road_grade`` (std_msgs/msg/Float64), ``gear`` (std_msgs/msg/Int8) - the sim's inputs.
  The four topics may be sampled independently (a recording of a live driver): the cycle is the
  zero-order hold of each topic on the union of their timestamps, with time measured from the
  first of those messages.  Before a topic's first message its value is
  :data:`PEDAL_DEFAULTS` (what the sim assumes without input); a topic missing from the bag is
  an error unless ``defaults`` names it.  :func:`write_pedal_bag` writes all four topics at
  every sample, stamped ``start_ns + time``.
* simulator outputs (:func:`write_result_bag`, :func:`read_result_bag`): the sim's output
  topics (``speed`` ... ``odom``, ``joint_states``, the energy topics ``fuel_rate``,
  ``battery_power``, ``battery_soc``) plus ``acceleration`` (Float64, m/s^2) and
  ``fuel_used`` (Float64, g since the start) so a result survives CSV -> bag -> CSV without
  loss.  Every message of one output sample has the same log time and header stamp: sim time
  (``start_ns`` + t, default start 0).  The energy topics are written when the result has the
  energy channels (every simulator result does) and are optional on read.

Times: log times are int nanoseconds, sim time ``t`` s is stored as ``start_ns +
round(t * 1e9)``; a time with at most 9 decimals (every CSV time) comes back as the very same
float.  The writers close a chunk every :data:`~.writer.CHUNK_SPAN_S` of log time and sync it
to the disk (``fsync=False``: flush to the OS only, sync once at close).
"""

from __future__ import annotations

import os
from pathlib import Path
import struct
from typing import Any, Dict, Mapping, Optional
import warnings

import numpy as np

from vehicle_longdyn.interfaces import (ACCELERATION_M_PER_S2, BATTERY_POWER_W, BATTERY_SOC,
                                        channel_for, DISTANCE_M, FUEL_G, FUEL_RATE_G_PER_S,
                                        GEAR, INPUT_TOPICS, JOINT_NAMES, JOINT_STATE, NS_PER_S,
                                        ODOMETRY, RESULT_BAG_TOPICS, SPEED_M_PER_S, TIME_S)
from vehicle_longdyn.io.bags.reader import bag_info, bag_topics, read_bag
from vehicle_longdyn.io.bags.schemas import (BagError, BagWarning, CDR_LE, FLOAT64_LE, INT8_LE,
                                             joint_velocities, odom_x, Series, serialize,
                                             templates, topic_name)
from vehicle_longdyn.io.bags.writer import BagWriter
from vehicle_longdyn.io.csvio import (check_cycle_gears, read_pedal_csv, read_result_csv,
                                      write_pedal_csv, write_result_csv)
from vehicle_longdyn.physics.records import InputError, PedalCycle, SimResult

__all__ = ['PEDAL_DEFAULTS', 'is_bag_path', 'write_pedal_bag', 'read_pedal_bag',
           'write_result_bag', 'read_result_bag', 'read_pedal_cycle', 'write_pedal_cycle',
           'write_result', 'read_result']

PEDAL_DEFAULTS = {'throttle': 0.0, 'brake': 0.0, 'gear': 0, 'road_grade': 0.0}


def is_bag_path(path) -> bool:
    """A directory, or any path that does not end in ``.csv``, is a bag."""
    path = os.fspath(path)
    return os.path.isdir(path) or not path.lower().endswith('.csv')


def _to_ns(time_s: np.ndarray, start_ns: int) -> np.ndarray:
    return int(start_ns) + np.rint(np.asarray(time_s, dtype=np.float64) * NS_PER_S).astype(
        np.int64)


def write_pedal_bag(path, cycle: PedalCycle, *, namespace: str = '/', start_ns: int = 0,
                    overwrite: bool = False, metadata: Optional[Mapping[str, Any]] = None,
                    metadata_topic: str = '/pedal_cycle/metadata',
                    fsync='chunk') -> Dict[str, int]:
    """Write a pedal cycle: the four input topics at every sample, stamped start_ns + time.

    Returns the message count per topic.
    """
    names = {key: topic_name(key, namespace) for key in INPUT_TOPICS}
    times_ns = _to_ns(cycle.time_s, start_ns)
    columns = {key: np.asarray(getattr(cycle, key)).tolist() for key in INPUT_TOPICS}
    if len(set(times_ns.tolist())) != len(times_ns):
        raise BagError(path, 'pedal-cycle times closer than 1 ns cannot be stored')
    with BagWriter(path, overwrite=overwrite, fsync=fsync) as bag:
        if metadata is not None:
            bag.write_metadata(metadata, metadata_topic, int(times_ns[0]))
        for key, msgtype in INPUT_TOPICS.items():
            bag.add_topic(names[key], msgtype)
        for k, t_ns in enumerate(times_ns.tolist()):
            items = [(names[key], serialize(path, names[key], msgtype, columns[key][k]))
                     for key, msgtype in INPUT_TOPICS.items()]
            bag.write_raw_sample(t_ns, items)
        return dict(bag.counts)


def read_pedal_bag(path, *, namespace: str = '/', config=None,
                   defaults: Optional[Mapping[str, float]] = None,
                   start_ns: Optional[int] = None) -> PedalCycle:
    """Read a pedal-cycle bag into a :class:`PedalCycle` (zero-order hold, see module doc).

    Parameters
    ----------
    path : the bag.
    namespace : where the four topics live (``'/'`` -> /throttle, /brake, /gear, /road_grade).
    config : optional VehicleConfig; in manual mode every gear must exist on it.
    defaults : values before a topic's first message, replacing :data:`PEDAL_DEFAULTS`; a
        topic named here may be absent from the bag.
    start_ns : the log time of cycle time 0; by default the first pedal message (so a cycle
        written with a first sample at t0 > 0 comes back starting at 0 unless this is given).
    """
    path = Path(os.fspath(path))
    names = {key: topic_name(key, namespace) for key in INPUT_TOPICS}
    initial = dict(PEDAL_DEFAULTS)
    for key in defaults or {}:
        if key not in INPUT_TOPICS:
            raise BagError(path, f'unknown pedal topic {key!r} in defaults: allowed '
                           f'{", ".join(INPUT_TOPICS)}')
    initial.update(defaults or {})
    with warnings.catch_warnings():      # read_bag below says it, once
        warnings.simplefilter('ignore', BagWarning)
        info = bag_info(path)
    available = {t: msgtype for t, (msgtype, count) in info.topics.items() if count > 0}
    missing = [names[k] for k in INPUT_TOPICS
               if names[k] not in available and k not in (defaults or {})]
    if missing:
        have = ', '.join(sorted(available)) or 'none'
        raise BagError(path, f'not a pedal-cycle bag for namespace {namespace!r}: missing '
                       f'{", ".join(missing)} (topics: {have})')
    present = [k for k in INPUT_TOPICS if names[k] in available]
    if not present:
        raise BagError(path, 'no pedal-cycle topics in the bag')
    data = read_bag(path, [names[k] for k in present],
                    types={names[k]: INPUT_TOPICS[k] for k in present})
    union = np.unique(np.concatenate([data[names[k]].times_ns for k in present]))
    t0 = union[0] if start_ns is None else int(start_ns)
    if t0 > union[0]:
        raise BagError(path, f'start_ns = {t0} is after the first pedal message '
                       f'({int(union[0])} ns)')
    columns = {TIME_S: (union - t0).astype(np.float64) / NS_PER_S}
    for key in INPUT_TOPICS:
        if key not in present:
            columns[key] = np.full(len(union), initial[key])
            continue
        series = data[names[key]]
        idx = np.searchsorted(series.times_ns, union, side='right') - 1
        values = np.asarray(series.values)
        col = values[np.clip(idx, 0, None)].astype(values.dtype)
        col = np.where(idx >= 0, col, initial[key])
        columns[key] = col
    try:
        cycle = PedalCycle(**columns)
        if config is not None:
            check_cycle_gears(cycle, config)
    except InputError as exc:
        where = ''
        if exc.index is not None:
            where = f' (t = {columns[TIME_S][exc.index]:.3f} s)'
        raise BagError(path, f'{exc}{where}') from None
    return cycle


# -- simulator results ---------------------------------------------------------------------------
def _angles(time_s: np.ndarray, speed_rad_per_s: np.ndarray) -> np.ndarray:
    """Joint angle by trapezoidal integration of its speed, from 0 at the first sample."""
    dt = np.diff(time_s)
    inc = 0.5 * (speed_rad_per_s[1:] + speed_rad_per_s[:-1]) * dt
    return np.concatenate([[0.0], np.cumsum(inc)])


def write_result_bag(path, result: SimResult, *, namespace: str = '/', start_ns: int = 0,
                     overwrite: bool = False, metadata: Optional[Mapping[str, Any]] = None,
                     metadata_topic: str = '/replay/metadata',
                     fsync='chunk') -> Dict[str, int]:
    """Write a :class:`SimResult` as the sim's output topics, stamped with sim time.

    Returns the message count per topic.
    """
    time_s = np.asarray(result.time_s, dtype=np.float64)
    times_ns = _to_ns(time_s, start_ns)
    if len(times_ns) and (np.any(np.diff(times_ns) <= 0) or times_ns[0] < 0):
        raise BagError(path, 'result times must increase strictly and start at >= 0 s')
    wheel = np.asarray(result.wheel_speed_rad_per_s, dtype=np.float64)
    front, rear = (wheel if w is None else np.asarray(w) for w in
                   (result.front_wheel_speed_rad_per_s, result.rear_wheel_speed_rad_per_s))
    engine = np.asarray(result.engine_speed_rad_per_s, dtype=np.float64)
    positions = [_angles(time_s, front), _angles(time_s, rear), _angles(time_s, engine)]
    floats = {key: np.asarray(getattr(result, channel_for(key)), dtype=np.float64).tolist()
              for key in ('speed', 'wheel_speed', 'tractive_force', 'slip', 'engine_speed',
                          'acceleration')}
    gears = np.asarray(result.gear).astype(np.int64)
    if gears.size and (gears.min() < -128 or gears.max() > 127):
        raise BagError(path, 'gear out of Int8 range')
    gear_list = gears.tolist()
    distance = np.asarray(result.distance_m, dtype=np.float64).tolist()
    speed = floats['speed']
    joint_cols = [p.tolist() for p in positions] + [front.tolist(), rear.tolist(),
                                                    engine.tolist()]
    energy = {topic: np.asarray(getattr(result, channel), dtype=np.float64).tolist()
              for topic, channel in ENERGY_BAG_TOPICS.items()
              if getattr(result, channel) is not None}
    topics = {k: t for k, t in RESULT_BAG_TOPICS.items()
              if k not in ENERGY_BAG_TOPICS or k in energy}
    names = {key: topic_name(key, namespace) for key in topics}
    cdr = templates()
    odom_buf, odom_stamp, odom_off = cdr[ODOMETRY]
    js_buf, js_stamp, js_off = cdr[JOINT_STATE]
    pack_d = struct.Struct('<d').pack_into
    pack_stamp = struct.Struct('<iI').pack_into
    pack_f = FLOAT64_LE.pack
    pack_i = INT8_LE.pack
    order = ('speed', 'wheel_speed', 'tractive_force', 'slip', 'engine_speed')
    with BagWriter(path, overwrite=overwrite, fsync=fsync) as bag:
        if metadata is not None:
            bag.write_metadata(metadata, metadata_topic, int(times_ns[0]) if len(times_ns)
                               else int(start_ns))
        for key, msgtype in topics.items():
            bag.add_topic(names[key], msgtype)
        write = bag.write_raw_sample
        float_topics = [(names[key], floats[key]) for key in order]
        energy_topics = [(names[key], col) for key, col in energy.items()]
        gear_topic, odom_topic = names['current_gear'], names['odom']
        js_topic, acc_topic, acc = names['joint_states'], names['acceleration'], \
            floats['acceleration']
        for k, t_ns in enumerate(times_ns.tolist()):
            items = [(topic, pack_f(CDR_LE, col[k])) for topic, col in float_topics]
            items.append((gear_topic, pack_i(CDR_LE, gear_list[k])))
            sec, nsec = divmod(t_ns, NS_PER_S)
            pack_stamp(odom_buf, odom_stamp, sec, nsec)
            pack_d(odom_buf, odom_off[0], distance[k])
            pack_d(odom_buf, odom_off[1], speed[k])
            items.append((odom_topic, bytes(odom_buf)))
            pack_stamp(js_buf, js_stamp, sec, nsec)
            for off, col in zip(js_off, joint_cols):
                pack_d(js_buf, off, col[k])
            items.append((js_topic, bytes(js_buf)))
            items.append((acc_topic, pack_f(CDR_LE, acc[k])))
            items.extend((topic, pack_f(CDR_LE, col[k])) for topic, col in energy_topics)
            write(t_ns, items)
        return dict(bag.counts)


#: The result bag's energy topics -> the result channel each carries.
ENERGY_BAG_TOPICS = {'fuel_rate': FUEL_RATE_G_PER_S, 'fuel_used': FUEL_G,
                     'battery_power': BATTERY_POWER_W, 'battery_soc': BATTERY_SOC}


def _hold(series: Series, times_ns: np.ndarray) -> np.ndarray:
    idx = np.clip(np.searchsorted(series.times_ns, times_ns, side='right') - 1, 0, None)
    return np.asarray(series.values)[idx]


def read_result_bag(path, *, namespace: str = '/', start_ns: int = 0) -> SimResult:
    """Read the sim's output topics back into a :class:`SimResult` (time base: ``speed``).

    Other topics are sampled at the ``speed`` times (zero-order hold), distance comes from
    ``odom``, the wheel speeds from ``joint_states`` when present; without an ``acceleration``
    topic (a live recording of the sim) the acceleration is the gradient of the speed.  The
    energy channels come from their topics when present; without ``fuel_used`` (a live
    recording: the sim reports the cumulative fuel in /diagnostics) the fuel is the
    trapezoidal integral of ``fuel_rate`` from 0 at the first sample.
    """
    path = Path(os.fspath(path))
    names = {key: topic_name(key, namespace) for key in RESULT_BAG_TOPICS}
    available = bag_topics(path)
    required = ('speed', 'wheel_speed', 'tractive_force', 'slip', 'engine_speed',
                'current_gear', 'odom')
    missing = [names[k] for k in required if names[k] not in available]
    if missing:
        have = ', '.join(sorted(available)) or 'none'
        raise BagError(path, f'not a simulator output bag for namespace {namespace!r}: missing '
                       f'{", ".join(missing)} (topics: {have})')
    wanted = list(required) + [k for k in ('joint_states', 'acceleration', *ENERGY_BAG_TOPICS)
                               if names[k] in available]
    data = read_bag(path, [names[k] for k in wanted],
                    types={names[k]: RESULT_BAG_TOPICS[k] for k in wanted},
                    raw=[names['odom'], names['joint_states']])
    base = data[names['speed']]
    times_ns = base.times_ns
    cols = {TIME_S: (times_ns - int(start_ns)).astype(np.float64) / NS_PER_S,
            SPEED_M_PER_S: np.asarray(base.values, dtype=np.float64)}
    for key in ('wheel_speed', 'tractive_force', 'slip', 'engine_speed'):
        cols[channel_for(key)] = _hold(data[names[key]], times_ns).astype(np.float64)
    cols[GEAR] = _hold(data[names['current_gear']], times_ns).astype(np.int64)
    odom = data[names['odom']]
    distance = Series(odom.times_ns, odom_x(odom.values))
    cols[DISTANCE_M] = _hold(distance, times_ns)
    if 'acceleration' in wanted:
        cols[ACCELERATION_M_PER_S2] = _hold(data[names['acceleration']],
                                            times_ns).astype(np.float64)
    elif len(times_ns) > 1:
        cols[ACCELERATION_M_PER_S2] = np.gradient(cols[SPEED_M_PER_S], cols[TIME_S])
    else:
        cols[ACCELERATION_M_PER_S2] = np.zeros(len(times_ns))
    extra = {channel: _hold(data[names[key]], times_ns).astype(np.float64)
             for key, channel in ENERGY_BAG_TOPICS.items() if key in wanted}
    if FUEL_RATE_G_PER_S in extra and FUEL_G not in extra:
        rate, t = extra[FUEL_RATE_G_PER_S], cols[TIME_S]
        extra[FUEL_G] = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1])
                                                         * np.diff(t))])
    if 'joint_states' in wanted:
        js = data[names['joint_states']]
        velocities = joint_velocities(js.values, JOINT_NAMES[:2])
        if velocities is not None:
            extra.update(
                front_wheel_speed_rad_per_s=_hold(Series(js.times_ns, velocities[0]), times_ns),
                rear_wheel_speed_rad_per_s=_hold(Series(js.times_ns, velocities[1]), times_ns))
    return SimResult(**cols, **extra)


# -- either format -------------------------------------------------------------------------------
def read_pedal_cycle(path, *, config=None, namespace: str = '/') -> PedalCycle:
    """A pedal cycle from a CSV file (``*.csv``) or a bag (anything else). ValueError on error."""
    if is_bag_path(path):
        return read_pedal_bag(path, namespace=namespace, config=config)
    return read_pedal_csv(path, config=config)


def write_pedal_cycle(path, cycle: PedalCycle, *, namespace: str = '/',
                      overwrite: bool = False) -> None:
    """Write a pedal cycle to CSV (``*.csv``, replaced) or a bag (refused if it exists)."""
    if is_bag_path(path):
        write_pedal_bag(path, cycle, namespace=namespace, overwrite=overwrite)
    else:
        write_pedal_csv(path, cycle)


def write_result(path, result: SimResult, *, namespace: str = '/', overwrite: bool = False,
                 metadata: Optional[Mapping[str, Any]] = None) -> Dict[str, int]:
    """Write a result to CSV (``*.csv``) or a bag; returns messages (or rows) per topic."""
    if is_bag_path(path):
        return write_result_bag(path, result, namespace=namespace, overwrite=overwrite,
                                metadata=metadata)
    write_result_csv(path, result)
    return {'rows': len(result)}


def read_result(path, *, namespace: str = '/') -> SimResult:
    """A result from a CSV file or an output bag."""
    if is_bag_path(path):
        return read_result_bag(path, namespace=namespace)
    return read_result_csv(path)
