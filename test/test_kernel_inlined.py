"""The kernel's inlined copies equal its compiled calls to the bit (issue 13).

``kernel.run`` inlines the step's body (``kernel._step_inline``) where every other caller
calls ``kernel.step`` or ``kernel.step_on`` (the grade's road terms taken once); the slip
step's first solve is inlined (``_solve_driven_inline``) where
its other solves call ``_solve_driven``; the tyres' forces at a step's start are evaluated
ahead of the drive (``slip_step.tyre_start``). The oracle of each: the same run stepped one
``kernel.step`` call at a time from Python, recording a row every ``every`` steps with
``kernel.record``, over every drive layout, tyre model and powertrain, a launch, braking to
a stop and a held stop. The Magic Formula of two tyres at once
(``magic_formula.force_slope_pair``, the axles interleaved) against two single calls.
"""

import math
import os

import numpy as np
import pytest

from vehicle_longdyn.io.config import config_from_flat, load_config
from vehicle_longdyn.physics import kernel as K
from vehicle_longdyn.physics import tyres as TY
from vehicle_longdyn.physics.tyres import magic_formula as MF
from vehicle_longdyn.physics.model import initial_state, pack

from conftest import CONFIG_DIR

CASES = (
    ('sedan', {'gearbox.mode': 'auto'}),
    ('sedan', {'vehicle.driven_axle': 'rear', 'tyre.model': 'brush'}),
    ('sedan', {'vehicle.driven_axle': 'all', 'vehicle.tyres_per_axle': [3, 4]}),
    ('sedan', {'tyre.model': 'rigid'}),
    ('ev', {}),
    ('diesel_van', {}),
    ('textbook_cpp', {}),
)


def _cycle():
    """Launch, cruise, a light lift, braking to a stop, a held stop, on changing grades."""
    t = np.array([0.0, 1.5, 4.0, 6.0, 8.0, 10.5, 12.0])
    throttle = np.array([0.9, 0.5, 0.2, 0.0, 0.0, 0.6, 0.6])
    brake = np.array([0.0, 0.0, 0.0, 0.5, 0.3, 0.0, 0.0])
    gear = np.array([1, 2, 2, 2, 1, 1, 1])
    grade = np.array([0.0, 0.03, -0.02, 0.0, 0.05, 0.05, 0.0])
    return t, throttle, brake, gear, grade


DT, EVERY, N_STEPS = 1e-3, 10, 13000
N_ROWS = N_STEPS // EVERY + 1


def _kernel_run(name, flat):
    """The packed config and ``kernel.run``'s final state and rows over :func:`_cycle`."""
    config = config_from_flat(flat, load_config(os.path.join(CONFIG_DIR, f'{name}.yaml')))
    p, tab = pack(config)
    t, throttle, brake, gear, grade = _cycle()
    s_run = initial_state(p, tab)
    out_run = np.zeros((K.N_OUT, N_ROWS))
    assert K.run(p, tab, s_run, t, throttle, brake, gear, grade, DT, N_STEPS, EVERY,
                 out_run) == N_ROWS
    return p, tab, s_run, out_run


@pytest.mark.parametrize('name, flat', CASES)
def test_run_with_the_inlined_step_equals_step_calls_to_the_bit(name, flat):
    p, tab, s_run, out_run = _kernel_run(name, flat)
    t, throttle, brake, gear, grade = _cycle()
    dt, every, n_steps, n_rows = DT, EVERY, N_STEPS, N_ROWS
    s = initial_state(p, tab)
    out = np.zeros((K.N_OUT, n_rows))
    K.record(p, s, dt, out, 0)
    j = 0
    for i in range(n_steps):
        while j + 1 < len(t) and t[j + 1] <= i * dt + 1e-9:
            j += 1
        K.step(p, tab, s, throttle[j], brake[j], gear[j], grade[j], dt)
        if (i + 1) % every == 0:
            K.record(p, s, dt, out, (i + 1) // every)
    assert np.array_equal(out_run, out)
    assert np.array_equal(s_run, s)
    # the run went through what it should: a launch, a stop and rolling again
    assert out[1].max() > 3.0 and out[1].min() == 0.0 and out[1, -1] > 0.0


@pytest.mark.parametrize('name, flat, coarse', [
    ('sedan', {}, 1),
    ('ev', {}, 1),
    ('diesel_van', {}, 0),
    ('sedan', {'tyre.model': 'rigid', 'vehicle.driven_axle': 'rear'}, 1),
    # actuator dynamics count their dead time in fine steps: fixed steps at any coarse
    ('sedan', {'engine.torque_dead_time': 0.02, 'brakes.dead_time': 0.01}, 100),
])
def test_the_stepper_s_fixed_steps_are_the_kernel_s_run_to_the_bit(name, flat, coarse):
    """The stepper steps through ``kernel.step_on`` (``kernel.run`` has the step's body inlined);
    at fixed steps (``coarse <= 1``, or actuator dynamics on) its rows and state are
    ``kernel.run``'s."""
    from vehicle_longdyn.physics import stepper
    p, tab, s_run, out_run = _kernel_run(name, flat)
    t, throttle, brake, gear, grade = _cycle()
    dt, every, n_steps, n_rows = DT, EVERY, N_STEPS, N_ROWS
    s = initial_state(p, tab)
    out = np.zeros((K.N_OUT, n_rows))
    ctl = stepper.control_memory(max(coarse, 1))
    rows = stepper.run(p, tab, s, np.empty_like(s), ctl, t, throttle, brake, gear, grade, dt,
                       n_steps, every, coarse, out)
    assert rows == n_rows
    assert np.array_equal(out, out_run)
    assert np.array_equal(s, s_run)
    assert stepper.step_counts(ctl) == {'macro': 0, 'rejected': 0, 'fine': n_steps}
    # a launch, a stop (within 1 cm/s: the lagged brakes let it roll back on the grade) and
    # rolling again
    v = out[1]
    assert v.max() > 3.0 and np.abs(v[v.argmax():]).min() < 1e-2 and v[-1] > 0.0


@pytest.mark.parametrize('n', [1.0, 2.0, 3.0, 4.0, 6.0])
def test_the_load_of_one_tyre_is_the_quotient_to_the_bit(n):
    rng = np.random.default_rng(13)
    loads = np.concatenate([rng.uniform(0.0, 2e4, 2000), 10.0 ** rng.uniform(-320, 300, 2000),
                            [0.0, -0.0, 5e-324, 1e-310, 1.7976931348623157e308, -3.5e3,
                             math.inf, -math.inf]])
    for fz in loads:
        expected = fz / n
        got = TY.tyre_load(fz, n)
        assert got == expected and math.copysign(1.0, got) == math.copysign(1.0, expected)
    assert math.isnan(TY.tyre_load(math.nan, n))


def test_the_magic_formula_of_two_tyres_at_once_is_each_tyre_s_to_the_bit():
    config = load_config(os.path.join(CONFIG_DIR, 'sedan.yaml'))
    p, _ = pack(config)
    rng = np.random.default_rng(14)
    slips = np.concatenate([rng.uniform(-1.0, 1.0, 300), 10.0 ** rng.uniform(-12, 0, 100),
                            [0.0, -0.0, 1.0, -1.0, 1e-300]])
    loads = np.concatenate([rng.uniform(-500.0, 2e4, 300), 10.0 ** rng.uniform(-30, 6, 100),
                            [0.0, -1.0, 5e-324, 1e5, 4e4]])
    pairs = 0
    for i in range(len(slips)):
        sa, fa = slips[i], loads[i]
        sb, fb = slips[-1 - i], loads[(7 * i) % len(loads)]
        got = MF.force_slope_pair(p, sa, fa, sb, fb)
        want = MF.force_slope(p, sa, fa) + MF.force_slope(p, sb, fb)
        assert got == want, (sa, fa, sb, fb)
        pairs += fa > 0.0 and fb > 0.0 and got[0] != 0.0
    assert pairs > 100          # most pairs carry a force: the formula ran, not the guard
    # a load beyond the peak's zero (D <= 0: no force) on one tyre only
    d_zero = -p[MF.A2] / p[MF.A1] * 1000.0
    got = MF.force_slope_pair(p, 0.1, 2.0 * d_zero, 0.1, 4000.0)
    assert got[:2] == (0.0, 0.0) and got[2:] == MF.force_slope(p, 0.1, 4000.0) and got[2] > 0.0
