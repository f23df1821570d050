"""The demo's plot: speed against the cycle's target, gear, engine speed and slip (one PNG).

Headless (matplotlib's Agg backend); no physics here, only a :class:`SimResult` and the target
speed trace.
"""

from __future__ import annotations

import os
from typing import Optional

import numpy as np

from vehicle_longdyn.interfaces import M_PER_S_TO_KM_PER_H, RAD_PER_S_TO_RPM
from vehicle_longdyn.physics.records import SimResult


def plot_demo(path: str, result: SimResult, target_time_s: Optional[np.ndarray] = None,
              target_speed_m_per_s: Optional[np.ndarray] = None, *, title: str = '') -> str:
    """Write the four-panel demo plot to ``path`` (PNG) and return ``path``.

    Parameters
    ----------
    path : the PNG file to write (its directory must exist).
    result : the recorded simulator outputs (time in s, SI units).
    target_time_s, target_speed_m_per_s : the speed cycle the driver followed (optional);
        drawn over the time span of ``result``.
    title : figure title.
    """
    import matplotlib
    matplotlib.use('Agg', force=True)
    import matplotlib.pyplot as plt

    time_s = np.asarray(result.time_s, dtype=np.float64)
    fig, axes = plt.subplots(4, 1, figsize=(12, 9), sharex=True,
                             gridspec_kw={'height_ratios': [3, 1, 1.5, 1.5]})
    ax_v, ax_g, ax_e, ax_s = axes
    if target_time_s is not None and target_speed_m_per_s is not None:
        t_target = np.asarray(target_time_s, dtype=np.float64)
        in_span = t_target <= (time_s[-1] if time_s.size else t_target[-1])
        ax_v.plot(t_target[in_span],
                  np.asarray(target_speed_m_per_s)[in_span] * M_PER_S_TO_KM_PER_H,
                  color='0.55', lw=2.5, label='cycle target')
    ax_v.plot(time_s, np.asarray(result.speed_m_per_s) * M_PER_S_TO_KM_PER_H, color='C0', lw=1.0,
              label='sim speed')
    ax_v.set_ylabel('speed [km/h]')
    ax_v.legend(loc='upper left')
    ax_g.step(time_s, result.gear, where='post', color='C1', lw=1.0)
    ax_g.set_ylabel('gear')
    if len(result.gear):
        ax_g.set_yticks(range(0, int(np.max(result.gear)) + 1))
    ax_e.plot(time_s, np.asarray(result.engine_speed_rad_per_s) * RAD_PER_S_TO_RPM, color='C2',
              lw=0.8)
    ax_e.set_ylabel('engine [rpm]')
    ax_s.plot(time_s, result.slip, color='C3', lw=0.8)
    ax_s.set_ylabel('slip [-]')
    ax_s.set_xlabel('sim time [s]')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(os.fspath(path), dpi=110)
    plt.close(fig)
    return os.fspath(path)
