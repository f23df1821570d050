"""The study file: which configs, which parameter values, which tasks (validated up front).

::

    base: sedan                     # a shipped name or a params file; or a list of them
    set:                            # optional: the same override on every point
      physics_rate_hz: 500.0
    factors:                        # a grid (every combination), or ...
      vehicle.mass: [1200.0, 1400.0, 1600.0]
      gearbox.final_drive: [3.6, 4.1]
    samples:                        # ... random samples (not both)
      n: 50
      seed: 1
      method: lhs                   # Latin hypercube (default) or random
      ranges:
        vehicle.mass: [1200.0, 1800.0]             # uniform
        vehicle.drag_coefficient: {normal: [0.30, 0.02]}
        gearbox.final_drive: {choice: [3.6, 3.9, 4.1]}
    points:                         # optional: extra points, each a mapping of overrides
      - {vehicle.mass: 1400.0, gearbox.final_drive: 4.4}
    tasks:
      performance: {}
      drive_cycle: {cycles: [udds, wltc_class3b]}
      coastdown: {runs: 4, speed_sigma_m_per_s: 0.05, force_sigma_n: 10.0, seed: 3}
      replay: {inputs: [pedals.csv]}
    pareto: [performance.time_0_100_s, drive_cycle:udds.source_energy_j]   # both minimised

Parameter names are the dotted names of the params file, and nested mappings are accepted
(``vehicle: {mass: [...]}``). Every name, every value's type and range, every task option is
checked before anything runs (:class:`StudyError`, one line naming the key, the value and what
is allowed). Rules between parameters (a list per gear, ``initial.gear`` within the gearbox)
are checked per point when its config is built: a point that breaks one is an error row.
Paths (configs, cycles, pedal inputs) are relative to the study file. Points are numbered in
a fixed order (bases, then the grid with the last factor fastest, the samples, the extra
points), so the same file always gives the same points.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import statistics
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from vehicle_longdyn.io.config import (check_parameter, config_from_flat, ConfigError,
                                       flatten, parameter_specs, read_params_file,
                                       read_yaml, resolve_config_path)
from vehicle_longdyn.io.schema import SchemaError, upgrade
from vehicle_longdyn.io.node_settings import SIM_SETTINGS
from vehicle_longdyn.sweeps.tasks import is_kpi, TASK_OPTIONS

STUDY_KEYS = ('name', 'description', 'base', 'set', 'factors', 'samples', 'points', 'tasks',
              'pareto')
SAMPLE_KEYS = ('n', 'seed', 'method', 'ranges')
DISTRIBUTIONS = ('uniform', 'loguniform', 'normal', 'integer', 'choice')
MAX_POINTS = 10_000_000


class StudyError(ValueError):
    """A study file or value is invalid. The message is one line."""


@dataclass(frozen=True)
class Task:
    """One task of every point: ``kind`` (a key of ``tasks``), its row label and options."""

    kind: str
    name: str
    options: Mapping[str, Any]


@dataclass(frozen=True)
class Point:
    """One point: its number, its base config and the parameters it sets."""

    point_id: int
    base: str
    values: Tuple[Tuple[str, Any], ...]


@dataclass(frozen=True)
class Objective:
    """A KPI of a task for the Pareto front, minimised or maximised."""

    task: str
    kpi: str
    goal: str = 'min'

    @property
    def label(self) -> str:
        return f'{self.task}.{self.kpi}'


@dataclass(frozen=True)
class Study:
    """A validated study: configs, points and tasks (see the module docstring)."""

    name: str
    source: str
    bases: Mapping[str, Mapping[str, Any]]
    fixed: Mapping[str, Any]
    factors: Tuple[str, ...]
    points: Tuple[Point, ...]
    tasks: Tuple[Task, ...]
    pareto: Optional[Tuple[Objective, Objective]]
    signature: str

    def point_flat(self, point: Point) -> Dict[str, Any]:
        """The dotted parameters of ``point``: its base file, ``set``, then its own values."""
        flat = dict(self.bases[point.base])
        flat.update(self.fixed)
        flat.update(point.values)
        return flat

    def factor_values(self, point: Point) -> Dict[str, Any]:
        """The value of every factor at ``point`` (its own, else ``set``, the base, default)."""
        own = dict(point.values)
        out = {}
        for name in self.factors:
            if name in own:
                value = own[name]
            elif name in self.fixed:
                value = self.fixed[name]
            elif name in self.bases[point.base]:
                value = check_study_parameter(name, self.bases[point.base][name])
            else:
                value = _defaults()[name]
            out[name] = column_value(value)
        return out


def column_value(value: Any) -> Any:
    """A factor value as a table cell: lists become their JSON text."""
    if isinstance(value, (tuple, list)):
        return json.dumps([float(v) for v in value])
    return value


_DEFAULTS: Dict[str, Any] = {}


def _defaults() -> Dict[str, Any]:
    if not _DEFAULTS:
        _DEFAULTS.update((name, default) for name, default, _meta in parameter_specs())
        _DEFAULTS.update((name, default) for name, default, _meta in SIM_SETTINGS.specs())
    return _DEFAULTS


def check_study_parameter(name: str, value: Any) -> Any:
    """A vehicle parameter, or a setting of the sim node (``rate_hz``: the replay rate)."""
    if name in SIM_SETTINGS.names:
        return SIM_SETTINGS.to_flat(SIM_SETTINGS.from_flat({name: value}))[name]
    return check_parameter(name, value)


# -- helpers ---------------------------------------------------------------------------------
def _fail(where: str, message: str):
    raise StudyError(f'{where}: {message}')


def _param(where: str, name: str, value: Any) -> Any:
    """check_study_parameter with the study location in the message."""
    try:
        return check_study_parameter(name, value)
    except ConfigError as exc:
        _fail(where, str(exc))


def _mapping(where: str, value: Any, what: str) -> Mapping:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        _fail(where, f'{what} = {value!r} is invalid: expected a mapping')
    return value


def _number(where: str, key: str, value: Any, lo: float = -math.inf, hi: float = math.inf,
            *, lo_open: bool = False, integer: bool = False) -> float:
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not math.isfinite(value) \
            or value < lo or value > hi or (lo_open and value <= lo):
        kind = 'an integer' if integer else 'a number'
        rng = [f'{">" if lo_open else ">="} {lo:g}' if lo > -math.inf else '',
               f'<= {hi:g}' if hi < math.inf else '']
        allowed = ' and '.join(r for r in rng if r)
        _fail(where, f'{key} = {value!r} is invalid: allowed {kind}'
              + (f' {allowed}' if allowed else ''))
    return int(value) if integer else float(value)


def _current(where: str, flat: Mapping[str, Any]) -> Dict[str, Any]:
    """Renamed parameters -> their current names (one deprecation warning each)."""
    try:
        return upgrade(flat, where)
    except SchemaError as exc:
        _fail(where, str(exc))


def _names(where: str, tree: Mapping, what: str) -> Dict[str, Any]:
    """Nested mapping -> current dotted names (a list is a value, not a level of nesting)."""
    return _current(where, flatten(dict(_mapping(where, tree, what))))


def _local(root: str, name: str) -> str:
    path = name if os.path.isabs(name) else os.path.join(root, name)
    return path if os.path.exists(path) else name


# -- base, set, factors, samples, points ----------------------------------------------------
def _bases(where: str, value: Any, root: str) -> Dict[str, Dict[str, Any]]:
    names = value if isinstance(value, list) else [value]
    if value is None or not names or not all(isinstance(n, str) and n for n in names):
        _fail(where, f'base = {value!r} is invalid: expected a config name (sedan) or a '
                     'params file, or a list of them')
    bases: Dict[str, Dict[str, Any]] = {}
    for name in names:
        try:
            path = resolve_config_path(_local(root, name))
            flat = _current(path, read_params_file(path))
            config_from_flat(flat)
        except ConfigError as exc:
            _fail(where, f'base {name!r}: {exc}')
        label = os.path.splitext(os.path.basename(path))[0]
        if label in bases:
            _fail(where, f'base {name!r}: the name {label!r} is given twice')
        bases[label] = flat
    return bases


def _levels(where: str, name: str, value: Any) -> List[Any]:
    list_param = isinstance(_defaults().get(name), tuple)
    levels = value if isinstance(value, list) else [value]
    if list_param and levels and not all(isinstance(v, list) for v in levels):
        levels = [levels]          # one list value, e.g. gearbox.ratios: [3.5, 2.0, 1.3]
    if not levels:
        _fail(where, f'factors.{name} = [] is invalid: expected at least one value')
    return [_param(where, name, v) for v in levels]


def _distribution(where: str, name: str, spec: Any):
    """A range of ``samples.ranges`` -> (kind, args), its bounds checked."""
    key = f'samples.ranges.{name}'
    if isinstance(spec, list):
        spec = {'uniform': spec}
    if not (isinstance(spec, Mapping) and len(spec) == 1):
        _fail(where, f'{key} = {spec!r} is invalid: expected [low, high] or one of '
                     + ', '.join(f'{{{d}: [...]}}' for d in DISTRIBUTIONS))
    (kind, args), = spec.items()
    if kind not in DISTRIBUTIONS:
        _fail(where, f'{key}: unknown distribution {kind!r}: allowed {" | ".join(DISTRIBUTIONS)}')
    if not isinstance(args, list) or (kind != 'choice' and len(args) != 2) or not args:
        _fail(where, f'{key}.{kind} = {args!r} is invalid: expected '
                     + ('a list of values' if kind == 'choice' else 'a list of two numbers'))
    if kind == 'choice':
        return kind, [_param(where, name, v) for v in args]
    integer = kind == 'integer'
    a = _number(where, f'{key}.{kind}[0]', args[0], integer=integer)
    b = _number(where, f'{key}.{kind}[1]', args[1], integer=integer)
    if kind == 'normal':
        if b <= 0:
            _fail(where, f'{key}.normal[1] = {args[1]!r} is invalid: the standard deviation '
                         'must be > 0')
        _param(where, name, a)
    else:
        if b < a or (kind != 'integer' and b == a):
            _fail(where, f'{key}.{kind} = {args!r} is invalid: expected low < high')
        if kind == 'loguniform' and a <= 0:
            _fail(where, f'{key}.loguniform[0] = {args[0]!r} is invalid: allowed > 0')
        _param(where, name, a)
        _param(where, name, b)
    return kind, [a, b]


def _draw(kind: str, args: Sequence, u: np.ndarray) -> List[Any]:
    """Inverse CDF of the distribution at the uniform numbers ``u`` in [0, 1)."""
    if kind == 'uniform':
        return [float(args[0] + x * (args[1] - args[0])) for x in u]
    if kind == 'loguniform':
        lo, hi = math.log(args[0]), math.log(args[1])
        return [float(math.exp(lo + x * (hi - lo))) for x in u]
    if kind == 'normal':
        dist = statistics.NormalDist(args[0], args[1])
        return [float(dist.inv_cdf(min(max(x, 1e-12), 1.0 - 1e-12))) for x in u]
    if kind == 'integer':
        span = args[1] - args[0] + 1
        return [int(args[0] + min(int(x * span), span - 1)) for x in u]
    return [args[min(int(x * len(args)), len(args) - 1)] for x in u]      # choice


def _samples(where: str, value: Any) -> Tuple[List[str], List[Dict[str, Any]]]:
    spec = _mapping(where, value, 'samples')
    for key in spec:
        if key not in SAMPLE_KEYS:
            _fail(where, f'samples.{key}: unknown key: allowed {", ".join(SAMPLE_KEYS)}')
    if 'n' not in spec or 'ranges' not in spec:
        _fail(where, 'samples needs n (how many points) and ranges (name: [low, high])')
    n = _number(where, 'samples.n', spec['n'], 1, MAX_POINTS, integer=True)
    seed = _number(where, 'samples.seed', spec.get('seed', 0), 0, integer=True)
    method = spec.get('method', 'lhs')
    if method not in ('lhs', 'random'):
        _fail(where, f'samples.method = {method!r} is invalid: allowed lhs | random')
    ranges = _mapping(where, spec['ranges'], 'samples.ranges')
    # groups nest; at a parameter, {normal: ...} is a value (the distribution)
    flat_ranges = flatten(ranges, leaf=lambda name: name in _defaults())
    if not flat_ranges:
        _fail(where, 'samples.ranges is empty: name at least one parameter')
    dists = {name: _distribution(where, name, val)
             for name, val in _current(where, flat_ranges).items()}
    rng = np.random.default_rng(seed)
    names = list(dists)
    if method == 'lhs':               # one sample in each of n equal strata, per dimension
        u = np.column_stack([(rng.permutation(n) + rng.random(n)) / n for _ in names])
    else:
        u = rng.random((n, len(names)))
    columns = {name: _draw(*dists[name], u[:, j]) for j, name in enumerate(names)}
    return names, [{name: columns[name][i] for name in names} for i in range(n)]


def _extra_points(where: str, value: Any, bases) -> List[Tuple[Optional[str], Dict]]:
    if not isinstance(value, list):
        _fail(where, f'points = {value!r} is invalid: expected a list of mappings')
    out = []
    for i, item in enumerate(value):
        item = dict(_mapping(where, item, f'points[{i}]'))
        base = item.pop('base', None)
        if base is not None and base not in bases:
            _fail(where, f'points[{i}].base = {base!r} is invalid: allowed '
                         f'{" | ".join(bases)}')
        flat = _current(where, flatten(item))
        out.append((base, {name: _param(where, name, v) for name, v in flat.items()}))
    return out


# -- tasks ------------------------------------------------------------------------------------
def _label(path: str) -> str:
    base = os.path.basename(os.path.normpath(path))
    return os.path.splitext(base)[0].replace('.', '_')


def _as_list(where: str, key: str, value: Any) -> List[str]:
    items = value if isinstance(value, list) else [value]
    if value is None or not items or not all(isinstance(v, str) and v for v in items):
        _fail(where, f'{key} = {value!r} is invalid: expected a name or a list of names')
    return items


def _task_options(where: str, kind: str, raw: Any) -> Dict[str, Any]:
    opts = dict(_mapping(where, raw, f'tasks.{kind}'))
    allowed = TASK_OPTIONS[kind]
    for key in opts:
        if key not in allowed:
            _fail(where, f'tasks.{kind}.{key}: unknown option: allowed '
                         f'{", ".join(allowed) or "none"}')
    out = {}
    for key, option in allowed.items():
        if option is None:              # cycles, inputs: read by _tasks
            continue
        default, lo, hi, integer, lo_open = option
        out[key] = _number(where, f'tasks.{kind}.{key}', opts.get(key, default), lo, hi,
                           lo_open=lo_open, integer=integer)
    return out


def _tasks(where: str, value: Any, root: str) -> List[Task]:
    from vehicle_longdyn.io.bags import read_pedal_cycle
    from vehicle_longdyn.io.cycles import load_speed_cycle
    spec = _mapping(where, value, 'tasks')
    if not spec:
        _fail(where, f'tasks is empty: name at least one of {", ".join(TASK_OPTIONS)}')
    tasks: List[Task] = []
    for kind, raw in spec.items():
        if kind not in TASK_OPTIONS:
            _fail(where, f'tasks.{kind}: unknown task: allowed {" | ".join(TASK_OPTIONS)}')
        opts = _task_options(where, kind, raw)
        raw = raw or {}
        if kind == 'coastdown' and opts['end_speed_m_per_s'] >= opts['start_speed_m_per_s']:
            _fail(where, f'tasks.coastdown.end_speed_m_per_s = {opts["end_speed_m_per_s"]:g} '
                         'is invalid: allowed < start_speed_m_per_s '
                         f'({opts["start_speed_m_per_s"]:g})')
        if kind == 'drive_cycle':
            for name in _as_list(where, 'tasks.drive_cycle.cycles', raw.get('cycles')):
                try:
                    time_s, speed = load_speed_cycle(_local(root, name))
                except (ValueError, OSError) as exc:
                    _fail(where, f'tasks.drive_cycle.cycles: {name}: {exc}')
                tasks.append(Task(kind, f'drive_cycle:{_label(name)}', dict(
                    opts, cycle=_label(name), time_s=np.asarray(time_s, dtype=float),
                    speed_m_per_s=np.asarray(speed, dtype=float))))
        elif kind == 'replay':
            for name in _as_list(where, 'tasks.replay.inputs', raw.get('inputs')):
                path = _local(root, name)
                try:
                    cycle = read_pedal_cycle(path)
                except (ValueError, OSError) as exc:
                    _fail(where, f'tasks.replay.inputs: {name}: {exc}')
                tasks.append(Task(kind, f'replay:{_label(name)}', dict(opts, pedals=cycle)))
        else:
            tasks.append(Task(kind, kind, opts))
    seen = set()
    for task in tasks:
        if task.name in seen:
            _fail(where, f'tasks: {task.name} is named twice')
        seen.add(task.name)
    return tasks


def _pareto(where: str, value: Any, tasks: Sequence[Task]) -> Optional[Tuple[Objective, ...]]:
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 2:
        _fail(where, f'pareto = {value!r} is invalid: expected two KPIs, TASK.KPI each')
    by_name = {t.name: t for t in tasks}
    out = []
    for i, item in enumerate(value):
        goal = 'min'
        if isinstance(item, Mapping):
            goal = item.get('goal', 'min')
            item = item.get('kpi')
        if not isinstance(item, str) or '.' not in item:
            _fail(where, f'pareto[{i}] = {item!r} is invalid: expected TASK.KPI '
                         '(performance.time_0_100_s) or {kpi: TASK.KPI, goal: min|max}')
        task, kpi = item.rsplit('.', 1)
        if task not in by_name:
            _fail(where, f'pareto[{i}] = {item!r}: no task {task!r}: allowed '
                         f'{" | ".join(by_name)}')
        if not is_kpi(by_name[task].kind, kpi):
            _fail(where, f'pareto[{i}] = {item!r}: {by_name[task].kind} has no KPI {kpi!r}')
        if goal not in ('min', 'max'):
            _fail(where, f'pareto[{i}].goal = {goal!r} is invalid: allowed min | max')
        out.append(Objective(task, kpi, goal))
    return tuple(out)


# -- the study ----------------------------------------------------------------------------
def _digest(obj: Any) -> str:
    def default(o):
        if isinstance(o, np.ndarray):
            return hashlib.sha256(np.ascontiguousarray(o).tobytes()).hexdigest()
        if hasattr(o, 'as_dict'):
            return {k: default(v) for k, v in o.as_dict().items()}
        if isinstance(o, (np.integer, np.floating)):
            return o.item()
        return repr(o)
    text = json.dumps(obj, sort_keys=True, default=default, separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()


def load_study(source: Any) -> Study:
    """Read and validate a study (a YAML path or an equivalent mapping); raise StudyError."""
    if isinstance(source, Mapping):
        doc, where, root = dict(source), 'study', os.getcwd()
    else:
        where = os.fspath(source)
        root = os.path.dirname(os.path.abspath(where))
        if not os.path.isfile(where):
            raise StudyError(f'{where}: no such study file')
        doc = read_yaml(where, StudyError)
        if not isinstance(doc, dict):
            raise StudyError(f'{where}: expected a mapping with base, factors or samples, '
                             'and tasks')
    for key in doc:
        if key not in STUDY_KEYS:
            _fail(where, f'unknown key {key!r}: allowed {", ".join(STUDY_KEYS)}')
    if 'base' not in doc or 'tasks' not in doc:
        _fail(where, 'a study needs base (the config) and tasks')
    if 'factors' in doc and 'samples' in doc:
        _fail(where, 'give factors (a grid) or samples, not both')
    bases = _bases(where, doc['base'], root)
    fixed = {name: _param(where, name, v)
             for name, v in _names(where, doc.get('set'), 'set').items()}
    grid = {name: _levels(where, name, v)
            for name, v in _names(where, doc.get('factors'), 'factors').items()}
    combos: List[Dict[str, Any]] = []
    factors: List[str] = list(grid)
    if grid:
        total = math.prod(len(v) for v in grid.values()) * len(bases)
        if total > MAX_POINTS:
            _fail(where, f'the grid has {total} points: allowed <= {MAX_POINTS}')
        combos = [dict(zip(grid, values)) for values in itertools.product(*grid.values())]
    if 'samples' in doc:
        factors, combos = _samples(where, doc['samples'])
    extra = _extra_points(where, doc['points'], bases) if 'points' in doc else []
    for _base, values in extra:
        factors += [name for name in values if name not in factors]
    if not combos and not extra:
        combos = [{}]                        # no factors: each base once
    tasks = _tasks(where, doc['tasks'], root)
    pareto = _pareto(where, doc.get('pareto'), tasks)
    points: List[Point] = []
    for label in bases:
        for values in combos:
            points.append(Point(len(points), label, tuple(values.items())))
    for base, values in extra:
        for label in ([base] if base else bases):
            points.append(Point(len(points), label, tuple(values.items())))
    name = doc.get('name') or (os.path.splitext(os.path.basename(where))[0]
                               if where != 'study' else 'study')
    signature = _digest({'bases': bases, 'set': fixed, 'factors': factors,
                         'points': [(p.base, p.values) for p in points],
                         'tasks': [(t.kind, t.name, t.options) for t in tasks]})
    return Study(str(name), where, bases, fixed, tuple(factors), tuple(points), tuple(tasks),
                 pareto, signature)
