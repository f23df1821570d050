"""A pedal cycle's checks (``PedalCycle.__post_init__``): the compiled pass that accepts valid
columns when numba's code is in use (issue 13: a driven cycle's columns are checked on every
``drive_cycle``) accepts exactly what the numpy checks accept, and a bad cycle gets the numpy
checks' one-line error either way."""

import numpy as np
import pytest

from vehicle_longdyn.physics import layout, records
from vehicle_longdyn.physics.records import InputError, PedalCycle

N = 50
FLOAT_COLUMNS = ('time_s', 'throttle', 'brake', 'road_grade')


def _good(rng):
    return {'time_s': np.cumsum(rng.uniform(0.01, 1.0, N)) - 0.01,
            'throttle': rng.uniform(0.0, 1.0, N), 'brake': rng.uniform(0.0, 1.0, N),
            'gear': rng.integers(0, 7, N), 'road_grade': rng.uniform(-1.0, 1.0, N)}


def _defects(rng):
    """(name, columns) of single defects at a random sample, and edge values that are valid."""
    yield 'valid', _good(rng)
    for name in FLOAT_COLUMNS:
        for value in (np.nan, np.inf, -np.inf):
            cols = _good(rng)
            cols[name][rng.integers(0, N)] = value
            yield f'{name}={value}', cols
    for name, lo, hi in (('throttle', 0.0, 1.0), ('brake', 0.0, 1.0),
                         ('road_grade', -records.MAX_ABS_GRADE, records.MAX_ABS_GRADE)):
        for value in (lo, hi, -0.0, np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)):
            cols = _good(rng)
            cols[name][rng.integers(0, N)] = value
            yield f'{name}={value!r}', cols
    for k, value in ((0, -0.0), (0, 0.0), (0, -1e-300), (0, 5.0)):
        cols = _good(rng)
        cols['time_s'][k] = value
        yield f'time_s[{k}]={value!r}', cols
    for kind in ('repeat', 'back'):
        cols = _good(rng)
        k = int(rng.integers(1, N))
        cols['time_s'][k] = cols['time_s'][k - 1] - (0.0 if kind == 'repeat' else 0.5)
        yield f'time {kind} at {k}', cols
    cols = _good(rng)
    cols['gear'][rng.integers(0, N)] = -1
    yield 'gear=-1', cols
    one = {name: col[:1].copy() for name, col in _good(rng).items()}
    yield 'one sample', one


def _numpy_outcome(cols, monkeypatch):
    """The error message of the numpy checks alone, or None."""
    with monkeypatch.context() as m:
        m.setattr(records, '_columns_valid', lambda arrays: False)
        try:
            PedalCycle(**cols)
        except InputError as exc:
            return str(exc)
    return None


@pytest.mark.skipif(not layout.JIT_ENABLED, reason='the compiled pass needs numba')
@pytest.mark.parametrize('seed', range(3))
def test_the_compiled_pass_accepts_what_the_numpy_checks_accept(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    layout.materialize()
    assert layout.numba_in_use()
    for case, cols in _defects(rng):
        expected = _numpy_outcome(cols, monkeypatch)
        arrays = {name: np.ascontiguousarray(col, dtype=np.int64 if name == 'gear'
                                             else np.float64) for name, col in cols.items()}
        assert records._columns_valid(arrays) == (expected is None), case
        if expected is None:
            PedalCycle(**cols)
        else:
            with pytest.raises(InputError) as exc:
                PedalCycle(**cols)
            assert str(exc.value) == expected and '\n' not in expected, case


def test_read_only_columns_take_the_numpy_checks(monkeypatch):
    cols = _good(np.random.default_rng(7))
    for col in cols.values():
        col.flags.writeable = False
    arrays = {name: np.asarray(col) for name, col in cols.items()}
    assert not records._columns_valid(arrays)
    cycle = PedalCycle(**cols)
    assert all(getattr(cycle, name) is col for name, col in cols.items())


def test_a_checked_pedal_cycle_is_the_constructor_s():
    """``checked_pedal_cycle`` (columns the producer checked: the driver's) is the object
    ``PedalCycle(...)`` makes of the same columns, their arrays its fields."""
    cols = _good(np.random.default_rng(8))
    cols['gear'] = cols['gear'].astype(np.int64)
    made, checked = PedalCycle(**cols), records.checked_pedal_cycle(**cols)
    assert type(checked) is PedalCycle and vars(checked).keys() == vars(made).keys()
    for name, col in cols.items():
        assert getattr(checked, name) is col and getattr(made, name) is col


def test_the_driver_s_pedal_checks_are_the_pedal_cycle_s():
    """The driver's columns skip the second pass only when they pass the cycle's checks: its
    control instants (``ref_rows``' ``times_ok``: from >= 0, finite, increasing strictly; an
    interval of 0 is refused) and the loop's own checks of the pedals it writes."""
    import vehicle_longdyn as vl
    from vehicle_longdyn.driver import compiled as C
    from vehicle_longdyn.driver.controller import Driver
    from vehicle_longdyn.io.cycles import load_speed_cycle
    drv = Driver(vl.load_config('sedan'))
    tt, vt = load_speed_cycle('nedc')
    d = drv._d.copy()
    _, times, _, ok = C.ref_rows(d, tt, vt, 50)
    assert ok and times[0] == 0.0
    d[C.DT_CTRL] = 0.0
    assert not C.ref_rows(d, tt, vt, 50)[3]
    d[C.DT_CTRL] = np.inf
    assert not C.ref_rows(d, tt, vt, 50)[3]
    run = vl.drive_cycle('sedan', 'nedc')
    again = PedalCycle(**run.pedals.as_dict())
    for name in records.INPUT_COLUMNS:
        assert getattr(again, name) is getattr(run.pedals, name)


@pytest.mark.parametrize('hold, expected', [
    (1.5, 'brake = 1.5 at sample 0 is out of range: allowed 0..1'),
    (-0.25, 'brake = -0.25 at sample 0 is out of range: allowed 0..1'),
    (np.nan, 'brake is not finite at sample 0')])
def test_a_bad_pedal_the_drive_loop_writes_gets_the_pedal_cycle_s_error(
        hold, expected, monkeypatch):
    """The drive loop's own check of the pedals it writes (``drive_loop``'s ``pedals_ok``):
    a bad brake written by the loop clears it, and ``Driver.drive`` then raises the pedal
    cycle's one-line error for that column (not a cycle made without its checks). The bad
    pedal: the brake held at standstill (the packed ``HOLD_BRAKE``, which ``DriverParams``
    keeps within 0..1) set out of range on the driver, written from the first period (the
    cycle starts at rest)."""
    import inspect

    import vehicle_longdyn as vl
    from vehicle_longdyn.driver import compiled as C
    from vehicle_longdyn.driver import controller
    from vehicle_longdyn.io.cycles import load_speed_cycle
    tt, vt = load_speed_cycle('nedc')
    loop = C.drive_loop
    names = inspect.signature(getattr(loop, 'py_func', loop)).parameters
    seen = []

    def spy(*args):
        rows, ok = loop(*args)
        seen.append((ok, dict(zip(names, args))))
        return rows, ok

    monkeypatch.setattr(controller.C, 'drive_loop', spy)
    good = controller.Driver(vl.load_config('sedan'))
    good.drive(tt, vt)
    assert seen.pop()[0] is True
    drv = controller.Driver(vl.load_config('sedan'))
    drv._d[C.HOLD_BRAKE] = hold
    with pytest.raises(InputError) as exc:
        drv.drive(tt, vt)
    (ok, args), = seen
    assert ok is False
    assert str(exc.value) == expected and '\n' not in str(exc.value)
    # the same line PedalCycle's own checks give for the columns the loop wrote
    cols = {'time_s': np.arange(args['brk'].size) * 0.1, 'throttle': args['thr'],
            'brake': args['brk'], 'gear': args['gears'],
            'road_grade': np.zeros(args['brk'].size)}
    with pytest.raises(InputError) as again:
        PedalCycle(**cols)
    assert str(again.value) == expected
