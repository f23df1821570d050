"""The same answers two ways: ``performance`` (analysis) against WOT runs of the simulator.

For every shipped vehicle the 0-100 km/h time and each gear's maximum speed from
:func:`vehicle_longdyn.analysis.performance_report` (what ``performance --json`` writes) are
reproduced by :class:`vehicle_longdyn.physics.model.Simulator` at WOT, with the simulated
driver shifting where the analysis shifts (at the same engine speed).

Why the tolerances (the analysis is the textbook model: rigid tyre, no load transfer):

* With the Magic Formula tyre the driven wheel slips by S = (r w - v) / (r w): about 2.5 %
  at the sedan's full first-gear force, 1 % in the higher gears, 0.5 % at cruise (the MF slip
  stiffness BCD is ~1.3-1.8 kN per % of slip at these axle loads). The engine therefore
  reaches a given speed at a vehicle speed lower by S, so
  - a kinematically limited gear tops out at ``LIMITER_START * v_kin * (1 - S)``: checked to
    0.2 % against the slip the simulator itself reports, and the slip below 3 %;
  - the 0-100 km/h run is slower by about the mean slip over the run: the simulator must be
    slower, by less than 3 % (observed 0.8-1.5 %). A real modelling error is far larger: a
    missing engine inertia is 27 % of the first-gear mass of the sedan, a forgotten
    driveline efficiency 5-8 %.
  - a balance point moves only through the torque slope at the slipping engine speed: 1 %
    (observed < 0.2 %).
* The textbook configs (rigid tyre) must agree to the step size: 0.1 %.
* An adhesion-limited grade is bracketed: at 95 % of it some throttle still gains speed in
  the simulator, at 105 % no throttle holds the speed (the wheel spins past the MF peak).
"""

import dataclasses
import os

import numpy as np
import pytest

from vehicle_longdyn.analysis import balance_points, gradeability, performance_report
from vehicle_longdyn.io.config import load_config
from vehicle_longdyn.physics.kernel import LIMITER_START
from vehicle_longdyn.physics.model import max_source_speed_rad_per_s, Simulator

CONFIG_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')
SHIPPED = ['sedan.yaml', 'diesel_van.yaml', 'ev.yaml']
TEXTBOOK = ['textbook_cpp.yaml', 'textbook_ctp.yaml']
PHYSICS_RATE_HZ = 1000.0
SPEED_100_KMH = 100.0 / 3.6

MF_TIME_TOL = 0.03          # 0-100 km/h: slower by the slip, see the module docstring
MF_SLIP_MAX = 0.03          # driven-tyre slip at a gear's rev limit
KIN_EXPLAINED_TOL = 0.002   # kinematic top speed once the reported slip is accounted for
BALANCE_TOL = 0.01          # balance points
RIGID_TOL = 0.001           # textbook configs, rigid tyre


def manual(config, **initial):
    """Return the config with the gears chosen by the test's driver (and an initial state)."""
    config = dataclasses.replace(config, gearbox=dataclasses.replace(config.gearbox,
                                                                     mode='manual'))
    if initial:
        config = dataclasses.replace(config, initial=dataclasses.replace(config.initial,
                                                                         **initial))
    return config


def sim_0_100(config, report):
    """WOT from rest; upshift when the engine reaches the analysis's shift speed."""
    sim = Simulator(manual(config), PHYSICS_RATE_HZ)
    shift_w = [s.engine_speed_before_rad_per_s for s in report.shift_points]
    gear = 1
    while sim.time_s < 120.0:
        sim.advance(1, 1.0, 0.0, gear, 0.0)
        st = sim.state
        if st.speed_m_per_s >= SPEED_100_KMH:
            return st.time_s, st.distance_m
        if gear < config.n_gears and st.gear == gear and st.engine_speed_rad_per_s >= shift_w[gear
                                                                                              - 1]:
            gear += 1
    raise AssertionError('the simulator did not reach 100 km/h within 120 s')


def sim_kinematic_top(config, gear, v_kin):
    """WOT in ``gear`` from half its top speed until the rev limiter starts."""
    sim = Simulator(manual(config, speed_m_per_s=0.5 * v_kin, gear=gear), PHYSICS_RATE_HZ)
    w_lim = LIMITER_START * max_source_speed_rad_per_s(config)
    while sim.time_s < 200.0:
        sim.advance(1, 1.0, 0.0, gear, 0.0)
        st = sim.state
        if st.engine_speed_rad_per_s >= w_lim:
            return st.speed_m_per_s, st.slip
    raise AssertionError(f'gear {gear}: the engine never reached its speed limit')


def sim_balance(config, gear, v_start):
    """WOT in ``gear`` for 200 s from ``v_start``: the speed the simulator settles at."""
    sim = Simulator(manual(config, speed_m_per_s=v_start, gear=gear), PHYSICS_RATE_HZ)
    sim.advance(int(200.0 * PHYSICS_RATE_HZ), 1.0, 0.0, gear, 0.0)
    st = sim.state
    assert abs(st.acceleration_m_per_s2) < 1e-3, 'not settled'
    return st.speed_m_per_s


@pytest.mark.parametrize('name', SHIPPED + TEXTBOOK)
def test_0_100_kmh_agrees_with_the_simulator(name):
    config = load_config(os.path.join(CONFIG_DIR, name))
    report = performance_report(config)
    t_sim, s_sim = sim_0_100(config, report)
    t_ana, s_ana = report.time_0_100_s, report.distance_0_100_m
    if config.tyre.model == 'rigid':
        assert abs(t_sim - t_ana) / t_ana < RIGID_TOL
        assert abs(s_sim - s_ana) / s_ana < RIGID_TOL
    else:
        assert 0.0 < (t_sim - t_ana) / t_ana < MF_TIME_TOL
        assert abs(s_sim - s_ana) / s_ana < MF_TIME_TOL


@pytest.mark.parametrize('name', SHIPPED + TEXTBOOK)
def test_gear_top_speeds_agree_with_the_simulator(name):
    config = load_config(os.path.join(CONFIG_DIR, name))
    rigid = config.tyre.model == 'rigid'
    for lim in balance_points(config):
        if lim.limit == 'kinematic':
            v_sim, slip = sim_kinematic_top(config, lim.gear, lim.kinematic_speed_m_per_s)
            v_ana = LIMITER_START * lim.max_speed_m_per_s
            if rigid:
                assert abs(v_sim - v_ana) / v_ana < RIGID_TOL
            else:
                assert 0.0 < slip < MF_SLIP_MAX, f'gear {lim.gear}'
                assert abs(v_sim - v_ana * (1.0 - slip)) / v_ana < KIN_EXPLAINED_TOL, \
                    f'gear {lim.gear}'
        else:
            v_sim = sim_balance(config, lim.gear, lim.max_speed_m_per_s)
            tol = RIGID_TOL if rigid else BALANCE_TOL
            assert abs(v_sim - lim.max_speed_m_per_s) / lim.max_speed_m_per_s < tol, \
                f'gear {lim.gear}'


def test_adhesion_limited_grade_is_bracketed_by_the_simulator():
    config = load_config(os.path.join(CONFIG_DIR, 'sedan.yaml'))
    best = gradeability(config, 1)
    assert best.limit == 'adhesion'
    v0 = best.speed_m_per_s
    sim_cfg = manual(config, speed_m_per_s=v0, gear=1)

    def best_speed_gain(grade):
        gains = []
        for throttle in np.linspace(0.3, 1.0, 36):
            sim = Simulator(sim_cfg, PHYSICS_RATE_HZ)
            sim.advance(3000, throttle, 0.0, 1, grade)    # 3 s
            gains.append(sim.state.speed_m_per_s - v0)
        return max(gains)
    assert best_speed_gain(0.95 * best.max_grade) > 0.0
    assert best_speed_gain(1.05 * best.max_grade) < 0.0
