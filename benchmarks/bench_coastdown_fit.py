"""Benchmark: coast-down fit of 10 runs of 150 s at 50 Hz (simulator truth, MF tyre).

Prints the wall time of the whole fit and of each estimator, and each estimator's error
against the truth, noise-free and with sensor noise (speed sigma 0.05 m/s, force sigma 10 N,
fixed seed). Runs alternate direction on a 0.3 % grade. No asserts on time.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from vehicle_longdyn.coastdown import CoastRun, fit_coastdown  # noqa: E402
from vehicle_longdyn.coastdown.methods import SPEED_METHODS  # noqa: E402
from vehicle_longdyn.io.config import config_from_flat, load_config, resolve_config_path  # noqa
from vehicle_longdyn.physics.model import constant_inputs, simulate  # noqa: E402

N_RUNS = 10
DURATION_S = 150.0
RATE_HZ = 50.0
GRADE = 0.003
SPEED_SIGMA_M_PER_S = 0.05
FORCE_SIGMA_N = 10.0
SEED = 2026


def make_runs(cfg, noise: bool):
    rng = np.random.default_rng(SEED)
    runs = []
    for k in range(N_RUNS):
        direction = 1 if k % 2 == 0 else -1
        res = simulate(cfg, constant_inputs(DURATION_S, gear=0, road_grade=GRADE * direction),
                       physics_rate_hz=1000.0, output_rate_hz=RATE_HZ)
        v, w, f = res.speed_m_per_s.copy(), res.wheel_speed_rad_per_s.copy(), \
            res.tractive_force_n.copy()
        if noise:
            v += rng.normal(0.0, SPEED_SIGMA_M_PER_S, v.size)
            w += rng.normal(0.0, SPEED_SIGMA_M_PER_S / cfg.vehicle.wheel_radius_m, w.size)
            f += rng.normal(0.0, FORCE_SIGMA_N, f.size)
        runs.append(CoastRun(res.time_s, v, mass_kg=cfg.vehicle.mass_kg, direction=direction,
                             wheel_speed_rad_per_s=w, tractive_force_n=f,
                             label=f'run {k + 1}'))
    return runs


def pct(value, ref):
    return 100.0 * (value - ref) / ref


def main():
    cfg = config_from_flat({'initial.speed': 33.0, 'initial.gear': 0},
                           load_config(resolve_config_path('sedan.yaml')))
    g, m = cfg.environment.gravity_m_per_s2, cfg.vehicle.mass_kg
    f0, f1 = cfg.rolling_resistance.f0 * m * g, cfg.rolling_resistance.f1_s_per_m * m * g
    c = cfg.aero_coefficient
    inertia = (cfg.wheels.front_axle_inertia_kg_m2 + cfg.wheels.rear_axle_inertia_kg_m2
               + cfg.gearbox.output_inertia_kg_m2 * cfg.gearbox.final_drive ** 2)
    print(f'truth: F0 {f0:.3f} N, f1 {f1:.4f} N s/m, c {c:.5f} N s^2/m^2, '
          f'I_rot {inertia:.4f} kg m^2 (sedan, MF tyre)')
    print(f'data: {N_RUNS} runs x {DURATION_S:g} s at {RATE_HZ:g} Hz '
          f'({int(DURATION_S * RATE_HZ) + 1} samples each), grade +-{100 * GRADE:g} %')
    for noise in (False, True):
        runs = make_runs(cfg, noise)
        label = (f'noisy (speed {SPEED_SIGMA_M_PER_S} m/s, force {FORCE_SIGMA_N:g} N, '
                 f'seed {SEED})' if noise else 'noise-free')
        t0 = time.perf_counter()
        res = fit_coastdown(runs, wheel_radius_m=cfg.vehicle.wheel_radius_m)
        wall = time.perf_counter() - t0
        print(f'\n== {label}: fit_coastdown wall time {wall:.3f} s '
              f'({1e3 * wall / N_RUNS:.1f} ms per run), method {res.method}')
        print(f'{"estimator":<24}{"time [ms]":>10}{"F0 err %":>11}{"f1 err %":>11}'
              f'{"c err %":>10}')
        for name, coef in res.by_method.items():
            t1 = time.perf_counter()
            for run in runs:
                SPEED_METHODS[name](run)
            dt_ms = 1e3 * (time.perf_counter() - t1)
            f1_err = pct(coef.f1_n_s_per_m, f1) if coef.f1_n_s_per_m else float('nan')
            print(f'{name:<24}{dt_ms:>10.1f}{pct(coef.f0_n, f0):>11.3f}{f1_err:>11.2f}'
                  f'{pct(coef.c_n_s2_per_m2, c):>10.3f}')
        for name, value in res.inertia_by_method.items():
            print(f'inertia ({name}): {value:.4f} kg m^2, error {pct(value, inertia):.3f} %')
        lo, hi = res.ci95['rotating_inertia']
        print(f'reported inertia {res.rotating_inertia_kg_m2:.4f} kg m^2, 95 % CI '
              f'[{lo:.4f}, {hi:.4f}]; F0 CI [{res.ci95["f0"][0]:.2f}, {res.ci95["f0"][1]:.2f}]')
        prec = res.precision
        worst = max(prec.gtr15.values()) if prec.gtr15 else float('nan')
        print('precision: coefficient ' + ', '.join(
            f'{k} {100 * v:.2f} %' for k, v in prec.coefficient.items())
            + f'; GTR 15 max p_j {100 * worst:.2f} % ({"pass" if prec.passed else "fail"})')


if __name__ == '__main__':
    main()
