"""Plots of the ``performance`` analyses (matplotlib, Agg backend; one PNG per figure).

No physics here: every curve comes from :mod:`vehicle_longdyn.analysis.performance`.

* ``tractive_force.png`` - WOT tractive force per gear with the resistance at several grades
  and the balance / kinematic limit of each gear (3.7, 3.109-3.112).
* ``wot_acceleration.png`` - acceleration, speed and distance against time at WOT, shifts
  marked (3.7.3).
* ``power_split.png`` - tractive power split into accelerating and resisting power against
  speed, per gear (3.114-3.116).
* ``shift_speed.png`` - time to 100 km/h against the upshift engine speed, the best-shift
  point marked (3.7.5).
* ``equivalent_mass.png`` - equivalent-mass ratio m_eq / m per gear (3.130-3.132).
"""

from __future__ import annotations

import os
from typing import Dict, Sequence

import numpy as np

from vehicle_longdyn import analysis as perf
from vehicle_longdyn.interfaces import M_PER_S_TO_KM_PER_H, RAD_PER_S_TO_RPM
from vehicle_longdyn.physics.kernel import LIMITER_START
from vehicle_longdyn.physics.model import max_source_speed_rad_per_s
from vehicle_longdyn.physics.params import VehicleConfig

DEFAULT_GRADES = (0.0, 0.05, 0.10, 0.20)


def _figure(*args, **kwargs):
    import matplotlib
    matplotlib.use('Agg', force=True)
    from matplotlib.figure import Figure
    return Figure(*args, layout='constrained', **kwargs)


def plot_tractive_force(config: VehicleConfig, report: perf.PerformanceReport, path: str,
                        grades: Sequence[float] = DEFAULT_GRADES) -> str:
    """Tractive force per gear at WOT with the road load at ``grades`` (rise/run)."""
    fig = _figure(figsize=(10, 6))
    ax = fig.subplots()
    v_top = max(perf.kinematic_speed_m_per_s(config, g) for g in range(1, config.n_gears + 1))
    v_top = min(v_top, 1.3 * report.top_speed_m_per_s)
    for gear in range(1, config.n_gears + 1):
        v_kin = perf.kinematic_speed_m_per_s(config, gear)
        v = np.linspace(0.0, min(v_kin, v_top), 300)
        ax.plot(v * M_PER_S_TO_KM_PER_H, perf.tractive_force_n(config, gear, v), lw=1.6,
                label=f'gear {gear}')
    v = np.linspace(0.1, v_top, 300)   # moving: no rolling resistance at standstill
    for grade in grades:
        ax.plot(v * M_PER_S_TO_KM_PER_H, perf.resistance_n(config, v, grade), 'k--', lw=0.8)
        ax.annotate(f'{grade * 100:g} %', (v[-1] * M_PER_S_TO_KM_PER_H,
                                           float(perf.resistance_n(config, v[-1], grade))),
                    fontsize=8, ha='right', va='bottom')
    for g in report.gears:
        marker = 'o' if g.limit == 'balance' else 's'
        ax.plot(g.max_speed_m_per_s * M_PER_S_TO_KM_PER_H,
                float(perf.resistance_n(config, g.max_speed_m_per_s)), marker, color='k',
                ms=5)
    ax.set(xlabel='speed [km/h]', ylabel='force [N]', ylim=(0.0, None),
           title='WOT tractive force per gear and road load at several grades '
                 '(o balance, s kinematic limit)')
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=110)
    return path


def plot_wot_acceleration(config: VehicleConfig, run: perf.WotRun, path: str) -> str:
    """Acceleration, speed and distance against time of a WOT run, shifts marked."""
    fig = _figure(figsize=(10, 8))
    ax_a, ax_v, ax_s = fig.subplots(3, 1, sharex=True)
    ax_a.plot(run.time_s, run.acceleration_m_per_s2, lw=1.2)
    ax_v.plot(run.time_s, run.speed_m_per_s * M_PER_S_TO_KM_PER_H, lw=1.2)
    ax_s.plot(run.time_s, run.distance_m, lw=1.2)
    for t_shift, g_from, g_to in run.shifts:
        for ax in (ax_a, ax_v, ax_s):
            ax.axvline(t_shift, color='grey', lw=0.7, ls=':')
        ax_v.annotate(f'{g_from}-{g_to}', (t_shift, 0.0), fontsize=8, rotation=90,
                      va='bottom', ha='right')
    if run.time_to_target_s is not None:
        ax_v.axhline(run.target_speed_m_per_s * M_PER_S_TO_KM_PER_H, color='r', lw=0.7)
        ax_v.plot(run.time_to_target_s, run.target_speed_m_per_s * M_PER_S_TO_KM_PER_H, 'ro')
        ax_v.set_title(f'0-{run.target_speed_m_per_s * M_PER_S_TO_KM_PER_H:.0f} km/h in '
                       f'{run.time_to_target_s:.2f} s over {run.distance_to_target_m:.1f} m')
    ax_a.set(ylabel='acceleration [m/s^2]')
    ax_v.set(ylabel='speed [km/h]')
    ax_s.set(ylabel='distance [m]', xlabel='time [s]')
    for ax in (ax_a, ax_v, ax_s):
        ax.grid(alpha=0.3)
    fig.suptitle('WOT acceleration from rest (equivalent-mass model, shifts dotted)')
    fig.savefig(path, dpi=110)
    return path


def plot_power_split(config: VehicleConfig, path: str) -> str:
    """Accelerating and resisting power against speed per gear at WOT (3.114-3.116)."""
    fig = _figure(figsize=(10, 6))
    ax = fig.subplots()
    colors = [f'C{k % 10}' for k in range(config.n_gears)]
    v_all = []
    for gear, color in zip(range(1, config.n_gears + 1), colors):
        split = perf.power_split(config, gear)
        v = split.speed_m_per_s * M_PER_S_TO_KM_PER_H
        ax.plot(v, split.tractive_power_w / 1e3, color=color, lw=1.6, label=f'gear {gear}: P_T')
        ax.plot(v, split.accelerating_power_w / 1e3, color=color, lw=1.0, ls='--')
        v_all.append(split.speed_m_per_s[-1])
    v = np.linspace(0.0, max(v_all), 300)
    ax.plot(v * M_PER_S_TO_KM_PER_H, perf.resistance_n(config, v) * v / 1e3, 'k', lw=1.4,
            label='P_R (level road)')
    ax.set(xlabel='speed [km/h]', ylabel='power [kW]', ylim=(0.0, None),
           title='WOT power at the wheels: P_T (solid) = accelerating (dashed) + resisting')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    return path


def plot_shift_speed(config: VehicleConfig, report: perf.PerformanceReport, path: str) -> str:
    """Time to 100 km/h against a common upshift engine speed; the best shifts marked."""
    fig = _figure(figsize=(9, 5))
    ax = fig.subplots()
    if config.n_gears < 2:
        ax.text(0.5, 0.5, 'single-speed drive: no shifts', ha='center', va='center',
                transform=ax.transAxes)
    else:
        fractions, times = perf.shift_speed_sweep(config)
        w_top = LIMITER_START * max_source_speed_rad_per_s(config)
        ax.plot(fractions * w_top * RAD_PER_S_TO_RPM, times, 'o-', ms=3,
                label='all upshifts at this engine speed')
        if report.time_0_100_s is not None:
            ax.axhline(report.time_0_100_s, color='r', lw=0.8,
                       label=f'best shifts (3.7.5): {report.time_0_100_s:.2f} s')
        ax.legend()
    ax.set(xlabel='upshift engine speed [rpm]', ylabel='time 0-100 km/h [s]',
           title='effect of the shift speed on the 0-100 km/h time')
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    return path


def plot_equivalent_mass(config: VehicleConfig, path: str) -> str:
    """Bar chart of m_eq / m per gear (neutral first) (3.130-3.132)."""
    fig = _figure(figsize=(8, 4.5))
    ax = fig.subplots()
    masses = perf.equivalent_masses(config)
    labels = ['N'] + [str(m.gear) for m in masses[1:]]
    ratios = [m.ratio for m in masses]
    ax.bar(labels, ratios, color='C0')
    for k, ratio in enumerate(ratios):
        ax.annotate(f'{ratio:.3f}', (k, ratio), ha='center', va='bottom', fontsize=8)
    y_lim = (min(1.0, min(ratios)) * 0.98, max(ratios) * 1.03)
    ax.set(xlabel='gear', ylabel='m_eq / m', ylim=y_lim, title='equivalent-mass ratio per gear')
    ax.grid(alpha=0.3, axis='y')
    fig.savefig(path, dpi=110)
    return path


PLOT_FILES = ('tractive_force.png', 'wot_acceleration.png', 'power_split.png',
              'shift_speed.png', 'equivalent_mass.png')
"""The files :func:`write_performance_plots` writes into its folder."""


def write_performance_plots(config: VehicleConfig, report: perf.PerformanceReport,
                            directory: str) -> Dict[str, str]:
    """Write all five PNGs into ``directory`` (created if missing); name -> path."""
    os.makedirs(directory, exist_ok=True)
    run = perf.wot_run(config, shift_speeds_m_per_s=[s.speed_m_per_s
                                                     for s in report.shift_points],
                       duration_s=max(2.0 * (report.time_0_100_s or 15.0), 15.0))
    paths = {
        'tractive_force': plot_tractive_force(
            config, report, os.path.join(directory, 'tractive_force.png')),
        'wot_acceleration': plot_wot_acceleration(
            config, run, os.path.join(directory, 'wot_acceleration.png')),
        'power_split': plot_power_split(config, os.path.join(directory, 'power_split.png')),
        'shift_speed': plot_shift_speed(
            config, report, os.path.join(directory, 'shift_speed.png')),
        'equivalent_mass': plot_equivalent_mass(
            config, os.path.join(directory, 'equivalent_mass.png')),
    }
    return paths
