"""The compiled control law's lookups against numpy itself (issue 13).

``interp_at`` replaces ``np.interp`` for one point inside the control law (numba's
``np.interp`` allocates two arrays per call) and ``throttle_for`` inverts the throttle map by
bisection on the blended row instead of building the row: both must give numpy's number to the
bit, so the oracle is ``np.interp`` on the row the old code built (blend, running maximum).
"""

import numpy as np
import pytest

import vehicle_longdyn as vl
from vehicle_longdyn.driver import compiled as C
from vehicle_longdyn.driver import interp as IP
from vehicle_longdyn.driver import tables as T
from vehicle_longdyn.driver import Driver, DriverParams


def _bits_equal(got, want):
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape
    same = (got == want) | (np.isnan(got) & np.isnan(want))
    assert np.all(same), (got[~same][:5], want[~same][:5])


@pytest.mark.parametrize('n', [1, 2, 3, 4, 5, 9, 10, 11, 40, 200])
def test_interp_at_is_numpy_s_interp_to_the_bit(n):
    rng = np.random.default_rng(n)
    for trial in range(20):
        xp = np.sort(rng.uniform(-5.0, 5.0, n))
        if n > 3 and trial % 2:
            xp[n // 3:n // 3 + 2] = xp[n // 3]            # a tie (a flat stretch)
            xp = np.sort(xp)
        fp = rng.uniform(-10.0, 10.0, n)
        if trial % 3 == 0:
            fp = np.cumsum(np.abs(fp))                   # the maps' case: non-decreasing
        x = np.concatenate([rng.uniform(-6.0, 6.0, 60), xp, [xp[0] - 1.0, xp[-1] + 1.0],
                            np.nextafter(xp, np.inf), np.nextafter(xp, -np.inf),
                            [np.nan, np.inf, -np.inf]])
        got = [IP.interp_at(float(v), xp, fp) for v in x]
        _bits_equal(got, np.interp(x, xp, fp))


def _throttle_by_numpy(d, w_grid, torque, thr_grid, torque_nm, w):
    """What throttle_for computed before its bisection: the blended row made non-decreasing
    and inverted with np.interp."""
    w = min(max(w, 0.0), d[C.W_MAX])
    j = min(int(w / w_grid[1]), w_grid.shape[0] - 2)
    q = (w - w_grid[j]) / w_grid[1]
    row = (1.0 - q) * torque[j] + q * torque[j + 1]
    return float(np.interp(torque_nm, np.maximum.accumulate(row), thr_grid))


def _check_throttle(d, w_grid, torque, seed):
    rng = np.random.default_rng(seed)
    thr = T.THROTTLE_GRID
    scratch = np.zeros(thr.size)
    speeds = np.concatenate([rng.uniform(0.0, d[C.W_MAX], 40), w_grid[::13], [
        -1.0, 0.0, d[C.W_MAX], d[C.W_MAX] * 1.5, np.nextafter(w_grid[5], 0.0)]])
    lo, hi = np.nanmin(torque), np.nanmax(torque)
    for w in speeds:
        j = min(int(min(max(w, 0.0), d[C.W_MAX]) / w_grid[1]), w_grid.size - 2)
        torques = np.concatenate([rng.uniform(lo - 20.0, hi + 20.0, 30), torque[j, ::7],
                                  torque[j + 1, ::11], [np.nan, lo - 1.0, hi + 1.0]])
        got = [C.throttle_for(d, w_grid, torque, thr, float(t), float(w), scratch)
               for t in torques]
        want = [_throttle_by_numpy(d, w_grid, torque, thr, t, w) for t in torques]
        _bits_equal(got, want)


@pytest.mark.parametrize('name', ['sedan', 'diesel_van', 'ev'])
def test_throttle_for_on_the_shipped_maps_is_the_old_inversion_to_the_bit(name):
    drv = Driver(vl.load_config(name))
    assert drv._d[C.MONOTONE] == 1.0         # the shipped maps take the bisection
    _check_throttle(drv._d, drv.w_grid, drv.torque_table, 7)


def test_throttle_for_on_a_table_with_plateaus_and_a_dip():
    """A handmade table: rows flat over part of the throttle (ties: np.interp takes the last
    breakpoint of a plateau) on the bisection path; a row that dips (the running maximum
    matters) on the row-building path."""
    drv = Driver(vl.load_config('sedan'))
    d = drv._d.copy()
    w_grid = drv.w_grid
    thr = T.THROTTLE_GRID
    flat = np.minimum(np.outer(1.0 + w_grid / w_grid[-1], 300.0 * thr), 150.0) - 20.0
    assert T.table_is_monotone(flat)
    d[C.MONOTONE] = 1.0
    _check_throttle(d, w_grid, flat, 11)
    dip = flat.copy()
    dip[:, 40:45] -= 60.0                     # torque falls, then recovers
    assert not T.table_is_monotone(dip)
    d[C.MONOTONE] = 0.0
    _check_throttle(d, w_grid, dip, 12)
    nan = flat.copy()
    nan[3, 7] = np.nan
    assert not T.table_is_monotone(nan)


@pytest.mark.parametrize('n', [1, 2, 3, 5, 40])
def test_interp_walk_is_numpy_s_interp_to_the_bit(n):
    """An array of points (sorted, unsorted, with NaN and the ends) interpolated in place
    and into another array: numpy's numbers to the bit either way."""
    rng = np.random.default_rng(200 + n)
    for trial in range(10):
        xp = np.sort(rng.uniform(-5.0, 5.0, n))
        if n > 3 and trial % 2:
            xp[1:3] = xp[1]                                   # a tie
        fp = rng.uniform(-10.0, 10.0, n)
        x = np.concatenate([rng.uniform(-6.0, 6.0, 80), xp, np.nextafter(xp, np.inf),
                            np.nextafter(xp, -np.inf), [-np.inf, np.inf, np.nan]])
        if trial % 3:
            x = np.sort(x)                                    # (NaN sorts last)
        with np.errstate(divide='ignore', invalid='ignore'):     # (the tie: numpy's too)
            slopes = (fp[1:] - fp[:-1]) / (xp[1:] - xp[:-1]) if n > 1 else np.zeros(0)
        want = np.interp(x, xp, fp)
        out = np.full(x.size, 99.0)
        IP.interp_walk(x, xp, fp, slopes, out)
        _bits_equal(out, want)
        inplace = x.copy()
        IP.interp_walk(inplace, xp, fp, slopes, inplace)
        _bits_equal(inplace, want)


@pytest.mark.parametrize('name', ['sedan', 'ev'])
@pytest.mark.parametrize('start_s', [0.0, 5.3])
def test_ref_rows_are_numpy_s_interp_of_the_control_times_to_the_bit(name, start_s):
    """The target samples of every control period (the look-ahead runs past the cycle's end)
    against np.interp of the times the old code formed with numpy; the upshift look-ahead only
    for the manual gearbox (the sedan), the automatic (the ev) reads none."""
    from vehicle_longdyn.io.cycles import load_speed_cycle
    drv = Driver(vl.load_config(name))
    d = drv._d
    tt, vt = load_speed_cycle('udds')
    tt = tt + start_s
    vt = vt.copy()
    vt[100:103] = vt[100]                                    # a flat stretch
    n_ctrl = int((tt[-1] - tt[0]) * 10.0)
    refs, times, target, times_ok = C.ref_rows(d, tt, vt, n_ctrl + 1)
    n_look = int(d[C.N_LOOK]) if drv.manual else 0
    assert refs.shape == (C.REF_LOOK + n_look, n_ctrl + 1) and refs.flags.c_contiguous
    assert times_ok
    assert n_look == (5 if name == 'sedan' else 0)
    t = np.arange(n_ctrl + 1) * d[C.DT_CTRL]
    assert times.dtype == np.float64 and np.array_equal(times.view(np.int64), t.view(np.int64))
    assert target.flags.c_contiguous
    _bits_equal(target, np.interp(t + tt[0], tt, vt))
    times = [t + tt[0], t + d[C.LAUNCH_PREVIEW] + tt[0], t + d[C.PREVIEW] + tt[0],
             t + d[C.PREVIEW] + d[C.DT_CTRL] + tt[0]]
    times += [t + i * 0.5 + tt[0] for i in range(n_look)]
    _bits_equal(refs, np.interp(np.stack(times), tt, vt))


def test_ref_rows_with_a_preview_interpolate_its_own_times():
    """With preview_s > 0 the preview's column is not the current target's copy."""
    from vehicle_longdyn.io.cycles import load_speed_cycle
    drv = Driver(vl.load_config('sedan'), DriverParams(preview_s=0.35))
    d = drv._d
    tt, vt = load_speed_cycle('nedc')
    n = int(tt[-1] * 10.0) + 1
    refs = C.ref_rows(d, tt, vt, n)[0]
    t = np.arange(n) * d[C.DT_CTRL]
    _bits_equal(refs[C.REF_PRE0], np.interp(t + 0.35 + tt[0], tt, vt))
    _bits_equal(refs[C.REF_PRE1], np.interp(t + 0.35 + d[C.DT_CTRL] + tt[0], tt, vt))
    assert not np.array_equal(refs[C.REF_PRE0], refs[C.REF_NOW])


@pytest.mark.parametrize('name', ['sedan', 'diesel_van', 'ev', 'textbook_ctp', 'fusion'])
def test_source_tables_are_source_torque_of_every_cell_to_the_bit(name):
    """The driver's torque table (per-column mt factor, per-row full-load segment) against
    the source's torque called for each cell, as the table was filled before."""
    import json
    import pathlib
    from vehicle_longdyn.physics.model import pack
    from vehicle_longdyn.physics.sources import full_load_torque, source_torque
    if name == 'fusion':
        data = pathlib.Path(__file__).parent / 'data' / 'fastsim_fusion.json'
        config = vl.config_from_flat(json.loads(data.read_text()))
    else:
        config = vl.load_config(name)
    drv = Driver(config)
    p, tab = pack(config)
    want = np.array([[source_torque(p, tab, float(th), 0.0, float(w), 0.0, 0.0)
                      for th in T.THROTTLE_GRID] for w in drv.w_grid])
    _bits_equal(drv.torque_table, want)
    _bits_equal(drv.wot_table, [full_load_torque(p, tab, float(w)) for w in drv.w_grid])
    assert drv.torque_table.shape == (T.N_SPEEDS, T.THROTTLE_GRID.size)
    assert np.ptp(drv.torque_table) > 10.0                 # a real map, not a constant


def _config(name):
    import json
    import pathlib
    if name in ('fusion', 'zoe'):
        data = pathlib.Path(__file__).parent / 'data' / f'fastsim_{name}.json'
        return vl.config_from_flat(json.loads(data.read_text()))
    return vl.load_config(name)


def _filled(p, tab, w_grid):
    """The source tables filled afresh (no cache)."""
    torque = np.empty((w_grid.size, T.THROTTLE_GRID.size))
    wot = np.empty(w_grid.size)
    T.fill_source_tables(p, tab, w_grid, T.THROTTLE_GRID, torque, wot,
                         np.empty(T.THROTTLE_GRID.size))
    return torque, wot


@pytest.mark.parametrize('name', ['sedan', 'diesel_van', 'ev', 'textbook_ctp', 'fusion', 'zoe'])
def test_source_tables_read_no_slot_outside_their_cache_key(name):
    """The source tables are cached by the bits of the source's own slots, the packed tables
    and the grid: every other packed parameter changed (each alone), the tables filled
    afresh are the same to the bit; the source's own slots are those of its groups."""
    from vehicle_longdyn.physics.layout import PARAMS
    from vehicle_longdyn.physics.model import pack
    config = _config(name)
    p, tab = pack(config)
    w_grid = Driver(config).w_grid
    torque, wot = _filled(p, tab, w_grid)
    own = set(T.source_slots().tolist())
    assert {PARAMS.names[i].split('.')[0] for i in own} == set(T.SOURCE_SLOT_OWNERS)
    others = [i for i in range(p.size) if i not in own]
    assert len(others) > 50
    for i in others:
        q = p.copy()
        q[i] = p[i] * 1.37 + 0.11
        got_torque, got_wot = _filled(q, tab, w_grid)
        assert np.array_equal(got_torque, torque, equal_nan=True), PARAMS.names[i]
        assert np.array_equal(got_wot, wot, equal_nan=True), PARAMS.names[i]


def test_cached_source_tables_follow_the_engine_and_are_each_driver_s_own():
    """Another mass: the same tables (a cache hit), equal to a fresh fill, in arrays of its
    own (writing one driver's table changes no other's); another engine friction: other
    tables, again equal to a fresh fill."""
    from vehicle_longdyn.physics.model import pack
    base = vl.load_config('sedan')
    heavier = vl.config_from_flat({'vehicle.mass': base.vehicle.mass_kg * 1.01}, base)
    stronger = vl.config_from_flat(
        {'engine.friction_k0': base.engine.friction_k0_nm * 0.5}, base)
    tables = []
    for config in (base, heavier, stronger):
        drv = Driver(config)
        p, tab = pack(config)
        torque, wot = _filled(p, tab, drv.w_grid)
        _bits_equal(drv.torque_table, torque)
        _bits_equal(drv.wot_table, wot)
        tables.append(drv.torque_table)
    assert tables[0] is not tables[1] and np.array_equal(tables[0], tables[1])
    tables[1][:] = 0.0
    _bits_equal(Driver(base).torque_table, tables[0])
    assert not np.array_equal(tables[2], tables[0])


def test_road_table_is_the_road_load_at_each_speed():
    """The road-load table against the road load by hand: F0 + F1 v + F2 v^2 in still air
    on a flat road (road_load.mode coefficients)."""
    config = vl.load_config('sedan')
    drv = Driver(config)
    f0, f1, f2 = (config.road_load_f0_n, config.road_load_f1_n_per_m_per_s,
                  config.road_load_f2_n_per_m2_per_s2)
    v = drv.v_grid
    assert config.environment.wind_speed_m_per_s == 0.0
    assert np.allclose(drv.road_table[1:], f0 + f1 * v[1:] + f2 * v[1:] ** 2, rtol=1e-12)


def test_speed_cycle_check_is_the_numpy_condition():
    """The drive's one-pass check of a speed cycle against the numpy expression it replaced,
    on cycles with NaN, inf, negative and repeated values in either column."""
    rng = np.random.default_rng(7)
    specials = [np.nan, np.inf, -np.inf, -0.0, -1e-300, 0.0]
    verdicts = set()
    for trial in range(400):
        n = int(rng.integers(2, 8))
        tt = np.cumsum(rng.uniform(0.0, 2.0, n)) * (1 if trial % 5 else -1)
        vt = rng.uniform(-0.2, 30.0, n)
        for arr in (tt, vt):
            if rng.random() < 0.5:
                arr[rng.integers(n)] = specials[rng.integers(len(specials))]
        if trial % 7 == 0:
            tt[1] = tt[0]
        with np.errstate(invalid='ignore'):
            want = not (np.any(np.diff(tt) <= 0) or not np.all(np.isfinite(tt))
                        or not np.all(np.isfinite(vt)) or np.any(vt < 0))
        assert C.speed_cycle_ok(tt, vt) == want, (tt, vt)
        verdicts.add(want)
    assert verdicts == {True, False}


@pytest.mark.parametrize('tt, vt', [
    ([0.0, 1.0, 2.0], [0.0, np.nan, 1.0]), ([0.0, 1.0, 2.0], [0.0, -0.5, 1.0]),
    ([0.0, 1.0, 2.0], [0.0, np.inf, 1.0]), ([0.0, 1.0, 1.0], [0.0, 1.0, 1.0]),
    ([0.0, 2.0, 1.0], [0.0, 1.0, 1.0]), ([0.0, 1.0, np.nan], [0.0, 1.0, 2.0]),
    ([0.0, 1.0, np.inf], [0.0, 1.0, 2.0])])
def test_a_bad_speed_cycle_is_refused_in_one_line(tt, vt):
    with pytest.raises(ValueError, match='^speed cycle must have increasing time and finite '
                                         'speeds >= 0$'):
        Driver(vl.load_config('ev')).drive(np.array(tt), np.array(vt))


@pytest.mark.parametrize('duration_s', [0.05, 0.0999])
def test_a_speed_cycle_shorter_than_one_control_period_is_refused_in_one_line(duration_s):
    """Two valid samples closer than one control period (0.1 s at 10 Hz) leave no period to
    drive: one line naming the duration and the allowed minimum (was a bare IndexError)."""
    with pytest.raises(ValueError, match=r'^speed cycle duration = .* s is invalid: allowed '
                                         r'>= 0\.1 s \(one control period at control_rate_hz '
                                         r'10\)$'):
        Driver(vl.load_config('ev')).drive(np.array([0.0, duration_s]), np.array([0.0, 1.0]))


def test_the_driver_s_grids_are_numpy_s_linspace_to_the_bit():
    """The speed grids of pack_driver against np.linspace itself: random, whole, tiny
    (a zero step: denormal stops), zero and huge stops, every grid size from 2."""
    rng = np.random.default_rng(3)
    tiny = np.finfo(float).smallest_subnormal
    stops = np.concatenate([rng.uniform(0.0, 2000.0, 200), np.arange(0.0, 50.0),
                            [tiny, 3 * tiny, 1e-310, 1e-300, 1e300, 1.7e308, -0.0, -5.0]])
    for num in (2, 3, 7, C.N_SPEEDS, C.N_ROAD, 1000):
        for stop in stops:
            got = C._linspace_from_zero(float(stop), num)
            want = np.linspace(0.0, float(stop), num)
            assert got.dtype == want.dtype and got.shape == want.shape
            assert got.tobytes() == want.tobytes(), (stop, num)
