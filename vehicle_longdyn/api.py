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
import functools
import os
from typing import Any, Mapping, Optional, Sequence, TYPE_CHECKING, Union

if TYPE_CHECKING:  # pragma: no cover - names for the annotations only
    from vehicle_longdyn.coastdown import CoastdownFit
    from vehicle_longdyn.driver import DriveResult, DriverParams, TraceReport
    from vehicle_longdyn.physics.params import VehicleConfig
    from vehicle_longdyn.physics.records import PedalCycle, SimResult

__all__ = ['load_config', 'config_from_flat', 'simulate', 'drive_cycle', 'CycleRun',
           'simulate_many', 'drive_cycles', 'performance', 'fit_coastdown']

PathLike = Union[str, os.PathLike]
REFERENCE_HZ = 1000.0         # drive_cycle without a physics rate: refined steps at this rate
DEFAULT_MAX_STEP_S = 0.1    # ... and macro steps up to this long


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
        return PedalCycle(time_s=time_s, throttle=inputs.get(THROTTLE, [0.0] * n),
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
    physics_rate_hz : fixed physics step rate, Hz. Not given: steps of up to 100 ms refined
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


def _driver_params(control_rate_hz, physics_rate_hz) -> 'DriverParams':
    """The driver's tuning of :func:`drive_cycle` for its two rates (no physics rate: refined
    steps). A frozen dataclass, built and checked once per pair of rates and process (an
    invalid rate raises, its error is not kept; rates that cannot be a key are not kept)."""
    try:
        return _cached_driver_params(control_rate_hz, physics_rate_hz)
    except TypeError:                   # unhashable (a 0-d array): built, checked, not kept
        return _cached_driver_params.__wrapped__(control_rate_hz, physics_rate_hz)


@functools.lru_cache(maxsize=64, typed=True)
def _cached_driver_params(control_rate_hz, physics_rate_hz) -> 'DriverParams':
    from vehicle_longdyn.driver import DriverParams
    if physics_rate_hz is None:
        return DriverParams(control_rate_hz=control_rate_hz, physics_rate_hz=REFERENCE_HZ,
                            max_step_s=DEFAULT_MAX_STEP_S)
    return DriverParams(control_rate_hz=control_rate_hz, physics_rate_hz=physics_rate_hz)


@functools.lru_cache(maxsize=1)
def _default_output_rate_hz() -> float:
    """The sim node's default output rate (``SimSettings().rate_hz``), read once."""
    from vehicle_longdyn.io.node_settings import SimSettings
    return SimSettings().rate_hz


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
    physics_rate_hz : the simulator's fixed step rate, Hz. Not given: steps of up to 100 ms,
        refined to 1 kHz at every launch, shift, lock-up, stop and slip event (the same
        results as fixed 1 kHz steps within the tolerances of ``docs/model.md``, several times
        faster; ``DriverParams.max_step_s``).
    control_rate_hz : the driver's pedal rate, Hz.
    road_grade : constant grade of the road, rise/run.
    params : the driver's tuning (:class:`~vehicle_longdyn.driver.DriverParams`); its rates
        win over the two arguments above.
    output_rate_hz : sample rate of ``.result`` (default: the config's ``rate_hz``).
    """
    from vehicle_longdyn.driver import drive_cycle as drive
    config = _config(config)
    time_s, speed = _speed_cycle(cycle)
    if params is None:
        params = _driver_params(control_rate_hz, physics_rate_hz)
    rate = _default_output_rate_hz() if output_rate_hz is None else output_rate_hz
    # the driver loop writes the simulator's output rows as it drives (the same run)
    record = drive(config, time_s, speed, params=params, road_grade=road_grade,
                   output_rate_hz=rate)
    return CycleRun(pedals=record.pedals, result=record.result, trace=record.report,
                    drive=record)


# ---- batches: many runs at once on every core (issue 13) ---------------------------------
def _workers(workers: Optional[int], n_runs: int) -> int:
    """The thread count of a batch: ``workers``, else one per core this process may use."""
    if workers is None:
        try:
            cores = len(os.sched_getaffinity(0))
        except AttributeError:     # not on Linux
            cores = os.cpu_count() or 1
        return max(1, min(cores, n_runs))
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f'workers = {workers!r} is invalid: allowed an integer >= 1 or None '
                         '(one per core)')
    return min(workers, max(n_runs, 1))


def _pairs(what_a: str, a, single_a, what_b: str, b, single_b) -> list:
    """(a, b) pairs of a batch: a sequence against one item, or two sequences item by item."""
    many_a = not single_a(a)
    many_b = not single_b(b)
    if many_a:
        a = list(a)
    if many_b:
        b = list(b)
    if many_a and many_b:
        if len(a) != len(b):
            raise ValueError(f'{what_a} has {len(a)} items and {what_b} {len(b)}: allowed '
                             'sequences of the same length (paired item by item), or one '
                             'item against a sequence')
        return list(zip(a, b))
    if many_a:
        return [(item, b) for item in a]
    if many_b:
        return [(a, item) for item in b]
    return [(a, b)]


def _single_config(config) -> bool:
    from vehicle_longdyn.physics.params import VehicleConfig
    return isinstance(config, (VehicleConfig, str, os.PathLike))


def _single_inputs(inputs) -> bool:
    from vehicle_longdyn.physics.records import PedalCycle
    return isinstance(inputs, (PedalCycle, CycleRun, str, os.PathLike, Mapping))


def _single_cycle(cycle) -> bool:
    """A name, path or mapping, or a ``(time_s, speed_m_per_s)`` pair of number arrays."""
    if isinstance(cycle, (str, os.PathLike, Mapping)):
        return True
    import numpy as np
    try:
        first = np.asarray(cycle[0], dtype=float)
    except (TypeError, ValueError, IndexError, KeyError):
        return False
    return first.ndim == 1


def _run_batch(fn, jobs: list, workers: Optional[int]) -> list:
    """``fn(*job)`` for every job, in order, on ``workers`` threads (the compiled loops release
    the GIL, so the threads run on every core; :mod:`~vehicle_longdyn.batch_threads`); the
    first failure is raised naming its item.
    """
    def one(index, job):
        try:
            return fn(*job)
        except Exception as exc:          # noqa: BLE001 - re-raised below, naming the item
            return _Failure(index, exc)

    n_threads = _workers(workers, len(jobs))
    if n_threads == 1:
        results = [one(i, job) for i, job in enumerate(jobs)]
    else:
        from vehicle_longdyn.batch_threads import run_jobs
        from vehicle_longdyn.physics.layout import materialize
        materialize()     # numba's code releases the GIL; the precompiled entries do not
        # the calling thread and n_threads - 1 workers kept between batches
        results = run_jobs(lambda i: one(i, jobs[i]), len(jobs), n_threads)
    for result in results:
        if isinstance(result, _Failure):
            result.throw()
    return results


@dataclass(frozen=True)
class _Failure:
    index: int
    exc: BaseException

    def throw(self):
        message = f'item {self.index} of the batch: {self.exc}'
        try:
            again = type(self.exc)(message)
        except Exception:                  # noqa: BLE001 - an exception type of other arguments
            again = RuntimeError(message)
        raise again from self.exc


def simulate_many(configs, inputs, physics_rate_hz: Optional[float] = None, *,
                  output_rate_hz: Optional[float] = None, duration_s: Optional[float] = None,
                  workers: Optional[int] = None) -> list:
    """:func:`simulate` over many configs or many input cycles at once, on every core.

    ``configs`` is one config (as :func:`simulate` takes it) or a sequence of them; ``inputs``
    one input cycle or a sequence. One config runs every input; one input runs on every
    config; two sequences of the same length run item by item (for every config on every
    cycle, pass the pairs, e.g. from ``itertools.product``). The other arguments are those of
    :func:`simulate`, the same for every run; ``workers`` is the number of threads (default:
    one per core; 1 runs one after the other in the calling thread).

    The runs are in-process threads: the compiled kernel releases the GIL, so they use every
    core. The results are those of the serial :func:`simulate` calls, bit for bit, in the
    order of the pairs. Configs and input files are read (and checked) before the first run
    starts; a bad item raises the error of :func:`simulate` prefixed with its index.
    """
    jobs = _pairs('configs', configs, _single_config, 'inputs', inputs, _single_inputs)
    prepared = []
    for index, (config, cycle) in enumerate(jobs):
        try:
            config = _config(config)
            prepared.append((config, _pedal_cycle(cycle, config)))
        except Exception as exc:           # noqa: BLE001 - re-raised naming the item
            _Failure(index, exc).throw()

    def one(config, cycle):
        return simulate(config, cycle, physics_rate_hz, output_rate_hz=output_rate_hz,
                        duration_s=duration_s)
    return _run_batch(one, prepared, workers)


def drive_cycles(configs, cycles, *, physics_rate_hz: Optional[float] = None,
                 control_rate_hz: float = 10.0, road_grade: float = 0.0,
                 params: Optional['DriverParams'] = None,
                 output_rate_hz: Optional[float] = None,
                 workers: Optional[int] = None) -> list:
    """:func:`drive_cycle` over many configs or many speed cycles at once, on every core.

    ``configs`` is one config or a sequence; ``cycles`` one speed cycle (as
    :func:`drive_cycle` takes it: a name, a CSV path, a mapping, or one ``(time_s,
    speed_m_per_s)`` pair of arrays) or a sequence of them. The pairing, ``workers``, the
    order and the errors are those of :func:`simulate_many`; the other arguments are those of
    :func:`drive_cycle`, the same for every run. Returns the :class:`CycleRun` of each pair,
    equal to the serial :func:`drive_cycle` calls bit for bit.
    """
    jobs = _pairs('configs', configs, _single_config, 'cycles', cycles, _single_cycle)
    prepared = []
    read = {}       # a cycle given for many runs is read once (the calling thread's, serial)
    for index, (config, cycle) in enumerate(jobs):
        try:
            if id(cycle) not in read:
                read[id(cycle)] = _speed_cycle(cycle)
            prepared.append((_config(config), read[id(cycle)]))
        except Exception as exc:           # noqa: BLE001 - re-raised naming the item
            _Failure(index, exc).throw()

    def one(config, cycle):
        return drive_cycle(config, cycle, physics_rate_hz=physics_rate_hz,
                           control_rate_hz=control_rate_hz, road_grade=road_grade,
                           params=params, output_rate_hz=output_rate_hz)
    return _run_batch(one, prepared, workers)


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
