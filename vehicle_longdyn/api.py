"""The public Python API, re-exported (lazily) by :mod:`vehicle_longdyn`.

These names are a promise: they keep their meaning and their signatures (new keyword
arguments may be added). Everything else in the package may move. Nothing here imports ROS.

>>> import vehicle_longdyn as vl
>>> config = vl.load_config('sedan')
>>> run = vl.drive_cycle(config, 'wltc_class3b')
>>> run.trace.rms_error_m_per_s, run.result['speed_m_per_s'].max()

This module sits at the top of the layers (with ``nodes`` and ``cli``): it wires the physics,
the analyses, the driver model, the coast-down fit and the file I/O together, and every import
is made inside the function that needs it, so ``import vehicle_longdyn`` stays cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from typing import Any, Mapping, Optional, Sequence, TYPE_CHECKING, Union

if TYPE_CHECKING:  # pragma: no cover - names for the annotations only
    from vehicle_longdyn.coastdown import CoastdownFit
    from vehicle_longdyn.driver import DriveResult, DriverParams, TraceReport
    from vehicle_longdyn.physics.params import VehicleConfig
    from vehicle_longdyn.physics.records import PedalCycle, SimResult

__all__ = ['load_config', 'config_from_flat', 'simulate', 'drive_cycle', 'CycleRun',
           'performance', 'fit_coastdown']

PathLike = Union[str, os.PathLike]
REFERENCE_HZ = 1000.0         # drive_cycle without a physics rate: refined steps at this rate
DEFAULT_MAX_STEP_S = 0.01     # ... and macro steps up to this long


def _shipped_configs():
    from vehicle_longdyn.io.config import shipped_configs
    return shipped_configs()


def load_config(name_or_path: PathLike) -> 'VehicleConfig':
    """A vehicle config from a shipped name (``'sedan'``, ``'ev.yaml'``) or a params file path.

    Raises
    ------
    ConfigError
        One line: the file is missing (with the shipped names), not a params file, or a
        value is unknown, of the wrong type or out of range.
    """
    from vehicle_longdyn.io.config import ConfigError, load_config as load, resolve_config_path
    text = os.fspath(name_or_path)
    path = resolve_config_path(text)
    if not os.path.isfile(path):
        raise ConfigError(f'{text}: no such params file or shipped config: allowed a path or '
                          f'one of {" | ".join(_shipped_configs())}')
    return load(path)


def config_from_flat(mapping: Mapping[str, Any],
                     base: Optional['VehicleConfig'] = None) -> 'VehicleConfig':
    """A config from dotted names (``{'vehicle.mass': 1400.0}``), validated like a params file.

    Names that are not given keep the values of ``base`` (default: the package defaults).
    """
    from vehicle_longdyn.io.config import config_from_flat as build
    return build(dict(mapping), base)


def _config(config) -> 'VehicleConfig':
    from vehicle_longdyn.physics.params import VehicleConfig
    if isinstance(config, VehicleConfig):
        return config
    if isinstance(config, (str, os.PathLike)):
        return load_config(config)
    raise TypeError(f'config = {config!r} is invalid: allowed a VehicleConfig, a shipped '
                    'config name or a params file path')


def _pedal_cycle(inputs, config) -> 'PedalCycle':
    from vehicle_longdyn.physics.records import PedalCycle
    if isinstance(inputs, PedalCycle):
        return inputs
    if isinstance(inputs, CycleRun):
        return inputs.pedals
    if isinstance(inputs, (str, os.PathLike)):
        from vehicle_longdyn.io.bags import read_pedal_cycle
        return read_pedal_cycle(os.fspath(inputs), config=config)
    if isinstance(inputs, Mapping):
        from vehicle_longdyn.interfaces import BRAKE, GEAR, ROAD_GRADE, THROTTLE, TIME_S
        time_s = inputs[TIME_S] if TIME_S in inputs else inputs['time']
        n = len(time_s)
        return PedalCycle(time=time_s, throttle=inputs.get(THROTTLE, [0.0] * n),
                          brake=inputs.get(BRAKE, [0.0] * n), gear=inputs.get(GEAR, [0] * n),
                          road_grade=inputs.get(ROAD_GRADE, [0.0] * n))
    raise TypeError(f'inputs = {type(inputs).__name__} is invalid: allowed a PedalCycle, a '
                    'CSV or bag path, or a mapping of arrays (time_s, throttle, brake, gear, '
                    'road_grade)')


def simulate(config, inputs, physics_rate_hz: Optional[float] = None, *,
             output_rate_hz: Optional[float] = None,
             duration_s: Optional[float] = None) -> 'SimResult':
    """Run the model over a pedal cycle, as fast as the CPU allows.

    Parameters
    ----------
    config : VehicleConfig, or a shipped config name or params file path.
    inputs : a :class:`PedalCycle`; a pedal-cycle CSV file or bag directory; the result of
        :func:`drive_cycle`; or a mapping of arrays ``time_s`` (required), ``throttle``,
        ``brake``, ``gear``, ``road_grade`` (missing ones are 0). Inputs are held between
        samples.
    physics_rate_hz : fixed physics step rate, Hz. Not given: steps of up to 10 ms refined
        to 1 kHz at every launch, shift, lock-up, stop and slip event (as :func:`drive_cycle`).
    output_rate_hz : output sample rate, a whole divisor of ``physics_rate_hz``
        (default: the sim node's default ``rate_hz``, 100 Hz).
    duration_s : run length (default: until the last input sample).

    Returns
    -------
    SimResult
        numpy arrays per channel, ``result['speed_m_per_s']`` (the channel names of
        ``docs/interfaces.md#csv``), and ``result.energy``, the energy terms in J.
    """
    from vehicle_longdyn.physics.model import simulate as run
    config = _config(config)
    cycle = _pedal_cycle(inputs, config)
    from vehicle_longdyn.io.node_settings import SimSettings
    rate = SimSettings().rate_hz if output_rate_hz is None else output_rate_hz
    if physics_rate_hz is None:
        return run(config, cycle, physics_rate_hz=REFERENCE_HZ, output_rate_hz=rate,
                   duration_s=duration_s, max_step_s=DEFAULT_MAX_STEP_S)
    return run(config, cycle, physics_rate_hz=physics_rate_hz, output_rate_hz=rate,
               duration_s=duration_s)


@dataclass(frozen=True)
class CycleRun:
    """A driven speed cycle (:func:`drive_cycle`).

    Attributes
    ----------
    pedals : the pedal cycle the driver model produced (throttle, brake, gear at its rate).
    result : the simulation of ``pedals`` at the output rate (the same run the driver saw).
    trace : the trace report: RMS and maximum speed error, WLTP-style violations.
    drive : the driver model's own record at its control instants (target and actual speed).
    """

    pedals: 'PedalCycle'
    result: 'SimResult'
    trace: 'TraceReport'
    drive: 'DriveResult'


def _speed_cycle(cycle):
    import numpy as np
    if isinstance(cycle, (str, os.PathLike)):
        from vehicle_longdyn.io.cycles import load_speed_cycle
        return load_speed_cycle(os.fspath(cycle))
    if isinstance(cycle, Mapping):
        from vehicle_longdyn.interfaces import SPEED_M_PER_S, TIME_S
        return (np.asarray(cycle[TIME_S], dtype=float),
                np.asarray(cycle[SPEED_M_PER_S], dtype=float))
    try:
        time_s, speed = cycle
    except (TypeError, ValueError):
        raise TypeError(f'cycle = {type(cycle).__name__} is invalid: allowed a shipped cycle '
                        'name, a CSV path (time_s,speed_m_per_s) or (time_s, speed_m_per_s) '
                        'arrays') from None
    return np.asarray(time_s, dtype=float), np.asarray(speed, dtype=float)


def drive_cycle(config, cycle, *, physics_rate_hz: Optional[float] = None,
                control_rate_hz: float = 10.0, road_grade: float = 0.0,
                params: Optional['DriverParams'] = None,
                output_rate_hz: Optional[float] = None) -> CycleRun:
    """Drive a speed cycle with the driver model, closed loop on the simulator.

    Parameters
    ----------
    config : VehicleConfig, or a shipped config name or params file path.
    cycle : a shipped speed cycle (``'wltc_class3b'``, ``'nedc'``, ``'udds'``, ``'hwfet'``,
        ``'us06'``), a CSV file ``time_s,speed_m_per_s``, ``(time_s, speed_m_per_s)`` arrays,
        or a mapping with those two keys.
    physics_rate_hz : the simulator's fixed step rate, Hz. Not given: steps of up to 10 ms,
        refined to 1 kHz at every launch, shift, lock-up, stop and slip event (the same
        results as fixed 1 kHz steps within the tolerances of ``docs/model.md``, several times
        faster; ``DriverParams.max_step_s``).
    control_rate_hz : the driver's pedal rate, Hz.
    road_grade : constant grade of the road, rise/run.
    params : the driver's tuning (:class:`~vehicle_longdyn.driver.DriverParams`); its rates
        win over the two arguments above.
    output_rate_hz : sample rate of ``.result`` (default: the config's ``rate_hz``).
    """
    from vehicle_longdyn.driver import drive_cycle as drive, DriverParams
    config = _config(config)
    time_s, speed = _speed_cycle(cycle)
    if params is None:
        if physics_rate_hz is None:
            params = DriverParams(control_rate_hz=control_rate_hz, physics_rate_hz=REFERENCE_HZ,
                                  max_step_s=DEFAULT_MAX_STEP_S)
        else:
            params = DriverParams(control_rate_hz=control_rate_hz,
                                  physics_rate_hz=physics_rate_hz)
    from vehicle_longdyn.io.node_settings import SimSettings
    rate = SimSettings().rate_hz if output_rate_hz is None else output_rate_hz
    # the driver loop writes the simulator's output rows as it drives (the same run)
    record = drive(config, time_s, speed, params=params, road_grade=road_grade,
                   output_rate_hz=rate)
    return CycleRun(pedals=record.pedals, result=record.result, trace=record.report,
                    drive=record)


def performance(config):
    """The textbook performance report of a config (what the ``performance`` tool prints).

    Per-gear limits and gradeability, top speed, 0-100 km/h with the best shifts;
    ``.to_json()`` gives the keys of ``docs/interfaces.md#performance-json``.
    """
    from vehicle_longdyn.analysis import performance_report
    return performance_report(_config(config))


def fit_coastdown(bags_or_runs, *, mass_kg: Optional[float] = None,
                  wheel_radius_m: Optional[float] = None,
                  rotating_inertia_kg_m2: Optional[float] = None,
                  methods: Optional[Sequence[str]] = None,
                  force_signal: str = 'road') -> 'CoastdownFit':
    """Fit ``F0 + f1 v + c v^2`` and the rotating inertia to coast-down bags or runs.

    Parameters
    ----------
    bags_or_runs : a bag directory, a :class:`~vehicle_longdyn.coastdown.CoastRun`, or a
        sequence of them (mixed). Bags are cut into their coast segments; their metadata
        supplies the mass and wheel radius unless given here.
    mass_kg, wheel_radius_m, rotating_inertia_kg_m2 : as the ``coastdown_fit`` flags.
    methods : the speed-only estimators to run besides the primary one (default: all).
    force_signal : what ``tractive_force`` is, as ``coastdown_fit --force-signal``.
    """
    from vehicle_longdyn.coastdown import CoastRun, fit_coastdown as fit
    items = [bags_or_runs] if isinstance(bags_or_runs, (str, os.PathLike, CoastRun)) \
        else list(bags_or_runs)
    runs = []
    radius = wheel_radius_m
    for item in items:
        if isinstance(item, CoastRun):
            runs.append(item)
            continue
        from vehicle_longdyn.cli.coastdown_fit import runs_from_bag
        bag_runs, _, bag_radius = runs_from_bag(os.fspath(item), mass_kg=mass_kg,
                                                wheel_radius_m=wheel_radius_m)
        if radius is None and bag_radius is not None:
            radius = float(bag_radius)
        runs.extend(bag_runs)
    kwargs = {} if methods is None else {'methods': tuple(methods)}
    return fit(runs, mass_kg=mass_kg, wheel_radius_m=radius,
               rotating_inertia_kg_m2=rotating_inertia_kg_m2, force_signal=force_signal,
               **kwargs)
