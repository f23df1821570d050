"""The kernel's table lookup (``physics.fuel.bracket``, used by the BSFC map, the motor-loss
map and the engine torque map) finds the interval a scan from the first breakpoint finds; the
engine's full-load curve is scipy's PCHIP; the engine torque of a step is the stateless one.

The oracle of the lookup is that scan, written out here, on seeded strictly increasing axes of
2 to 120 breakpoints, at random points, at every breakpoint and beyond both ends.
"""

import math
import pathlib

import numpy as np
import pytest

from vehicle_longdyn.physics.fuel import bracket


def _scan(xs, x):
    """Index i and weight u with xs[i] <= x <= xs[i+1], clamped: the first such i."""
    n = xs.size
    if x <= xs[0]:
        return 0, 0.0
    if x >= xs[-1]:
        return n - 2, 1.0
    i = 0
    while xs[i + 1] < x:
        i += 1
    return i, (x - xs[i]) / (xs[i + 1] - xs[i])


def test_bracket_is_the_scan_on_seeded_axes():
    rng = np.random.default_rng(20261216)
    checked = 0
    for _ in range(400):
        n = int(rng.integers(2, 121))
        xs = np.cumsum(rng.uniform(0.01, 5.0, n)) - 10.0
        off = int(rng.integers(0, 4))
        tab = np.concatenate([rng.normal(size=off), xs, rng.normal(size=2)])
        points = np.concatenate([rng.uniform(xs[0] - 2.0, xs[-1] + 2.0, 25), xs])
        for x in points:
            assert bracket(tab, off, n, float(x)) == _scan(xs, float(x)), (n, x)
            checked += 1
    assert checked > 10000


def test_bracket_of_a_single_breakpoint_is_its_value():
    tab = np.array([7.0, 3.0])
    assert bracket(tab, 1, 1, 5.0) == (0, 0.0)


def _packed_wot(speeds_rpm, torques_nm):
    """The parameter vector and table of the sedan with this full-load curve."""
    from vehicle_longdyn.io.config import config_from_flat, load_config
    from vehicle_longdyn.physics.model import pack
    root = pathlib.Path(__file__).resolve().parents[1]
    config = config_from_flat({'engine.wot_speeds_rpm': list(speeds_rpm),
                               'engine.wot_torques': list(torques_nm),
                               'engine.fuel_model': 'none'},
                              load_config(str(root / 'config' / 'sedan.yaml')))
    return pack(config)


def test_wot_torque_is_scipys_pchip_on_seeded_curves():
    """The kernel's full-load curve (the PCHIP cubic of each segment packed in powers of
    w - x_i, evaluated without a division) against scipy's PchipInterpolator: to 1e-12 of the
    curve's largest torque inside, every breakpoint exactly, held at the ends."""
    from scipy.interpolate import PchipInterpolator

    from vehicle_longdyn.interfaces import RPM_TO_RAD_PER_S
    from vehicle_longdyn.physics.sources import ice
    rng = np.random.default_rng(20261216)
    for case in range(12):
        n = int(rng.integers(2, 16))
        rpm = np.sort(rng.choice(np.arange(1000.0, 7000.0, 50.0), n, replace=False))
        torque = rng.uniform(60.0, 400.0, n)
        if case % 3 == 0:
            torque = np.sort(torque)                       # monotone stretches
        p, tab = _packed_wot(rpm, torque)
        x = rpm * RPM_TO_RAD_PER_S
        ref = PchipInterpolator(x, torque)
        at = np.concatenate([rng.uniform(x[0], x[-1], 200), x])
        for w in at:
            assert abs(ice.wot_torque(p, tab, float(w)) - float(ref(w))) \
                <= 1e-12 * torque.max(), (case, w)
        for xi, yi in zip(x, torque):
            assert ice.wot_torque(p, tab, float(xi)) == pytest.approx(yi, rel=1e-13)
        assert ice.wot_torque(p, tab, float(x[0]) - 10.0) == torque[0]
        assert ice.wot_torque(p, tab, float(x[-1]) + 10.0) == torque[-1]


def test_mt_factor_kept_in_the_state_gives_the_same_torque():
    """The step's engine torque (the mt factor of a throttle used again taken from the state)
    equals the stateless torque bit for bit: from a zero state (throttle 0 first: a zero
    state holds no factor), a throttle held, changed, back, and the memo follows it."""
    from vehicle_longdyn.physics import state as ST
    from vehicle_longdyn.physics.sources import ice
    p, tab = _packed_wot([1000.0, 3000.0, 5000.0, 6500.0], [150.0, 200.0, 190.0, 160.0])
    assert p[ice.PART_THROTTLE] == ice.MT
    s = ST.empty_state()
    for throttle in (0.0, 0.0, 0.3, 0.3, 0.3, 1.0, 0.3, 1e-300, 0.0, 0.75, 0.75):
        for w in (90.0, 250.0, 420.0, 680.0):
            got = ice.torque_in_step(p, tab, s, throttle, w)
            assert got == ice.torque(p, tab, throttle, w), (throttle, w)
        assert s[ice.MT_MEMO_THROTTLE] == throttle and s[ice.MT_MEMO_SET] == 1.0
        assert s[ice.MT_MEMO_LOG] == math.log1p(math.exp(p[ice.MT_A]
                                                         - p[ice.MT_B] * 100.0 * throttle))


def test_bracket_from_any_guess_is_the_bracket():
    """The lookup that tries the last step's interval first (``bracket_from``) finds what the
    bisection finds whatever the guess: the right one, a neighbour, far off, -1, beyond the
    axis."""
    from vehicle_longdyn.physics.fuel import bracket_from
    rng = np.random.default_rng(20261217)
    for _ in range(150):
        n = int(rng.integers(2, 60))
        xs = np.cumsum(rng.uniform(0.01, 5.0, n))
        tab = np.concatenate([[9.0], xs, [-3.0]])
        for x in np.concatenate([rng.uniform(xs[0] - 1.0, xs[-1] + 1.0, 12), xs]):
            want = _scan(xs, float(x))
            for guess in (want[0], want[0] - 1, want[0] + 1, 0, n - 2, n - 1, n + 7, -1, -5,
                          int(rng.integers(0, n))):
                assert bracket_from(tab, 1, n, float(x), guess) == want, (n, x, guess)


def test_wot_torque_from_any_segment_guess_is_the_torque():
    from vehicle_longdyn.interfaces import RPM_TO_RAD_PER_S
    from vehicle_longdyn.physics.sources import ice
    rpm = np.array([1000.0, 1800.0, 2500.0, 4000.0, 5200.0, 6500.0])
    p, tab = _packed_wot(rpm, [140.0, 185.0, 200.0, 205.0, 190.0, 150.0])
    x = rpm * RPM_TO_RAD_PER_S
    for w in np.concatenate([np.linspace(x[0] - 20.0, x[-1] + 20.0, 301), x]).tolist():
        want = ice.wot_torque(p, tab, w)
        for guess in range(-2, len(x) + 2):
            got, seg = ice.wot_torque_from(p, tab, w, guess)
            assert got == want, (w, guess)
            if x[0] < w < x[-1]:
                assert x[seg] < w <= x[seg + 1]             # the segment that holds w
            else:
                assert seg == guess                         # held ends: no segment used


def test_step_torque_and_fuel_with_the_last_intervals_are_the_stateless_ones():
    """The step's engine torque (the full-load segment guessed from the last step) and fuel
    booking (the BSFC map's intervals guessed) equal the stateless functions bit for bit
    along a speed sweep up and down and jumps, linear and mt part throttle."""
    from vehicle_longdyn.io.config import config_from_flat, load_config
    from vehicle_longdyn.physics import fuel
    from vehicle_longdyn.physics import state as ST
    from vehicle_longdyn.physics.model import pack
    from vehicle_longdyn.physics.sources import ice
    root = pathlib.Path(__file__).resolve().parents[1]
    sedan = load_config(str(root / 'config' / 'sedan.yaml'))
    speeds = np.concatenate([np.linspace(60.0, 700.0, 90), np.linspace(700.0, 60.0, 90),
                             [80.0, 650.0, 300.0, 301.0, 90.0]]).tolist()
    for part in ('mt', 'linear'):
        p, tab = pack(config_from_flat({'engine.part_throttle': part}, sedan))
        s = ST.empty_state()
        for k, w in enumerate(speeds):
            throttle = (0.0, 0.35, 1.0)[k % 3]
            assert ice.torque_in_step(p, tab, s, throttle, w) == ice.torque(p, tab, throttle, w)
            for torque in (-20.0, 0.0, 3.0, 60.0, 140.0, 260.0):
                args = (p[fuel.MODEL], tab, int(p[fuel.TABLE_OFF]), p[fuel.WILLANS_E],
                        p[fuel.WILLANS_TF], p[fuel.WILLANS_P0], p[fuel.LHV], p[fuel.CUTOFF_W],
                        p[fuel.IDLE_G_PER_S], throttle, w, torque)
                rate, i, j = fuel.fuel_rate_from(*args, int(s[fuel.MAP_SPEED_INTERVAL]),
                                                 int(s[fuel.MAP_TORQUE_INTERVAL]))
                assert rate == fuel.fuel_rate(*args), (part, w, throttle, torque)
                s[fuel.MAP_SPEED_INTERVAL] = i
                s[fuel.MAP_TORQUE_INTERVAL] = j
