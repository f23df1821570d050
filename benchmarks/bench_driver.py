"""Driver-model benchmark: drive the five standard cycles on the sedan, closed loop at 10 Hz
control over 1 kHz physics, and print the real-time factor and the trace figures.

Prints figures, asserts nothing about time.
"""

import time

from vehicle_longdyn.driver import drive_cycle, DriverParams
from vehicle_longdyn.io.config import load_config, resolve_config_path
from vehicle_longdyn.io.cycles import load_speed_cycle

CYCLES = ('wltc_class3b', 'nedc', 'udds', 'hwfet', 'us06')
MS_TO_KMH = 3.6


def main():
    config = load_config(resolve_config_path('sedan'))
    params = DriverParams()
    t, v = load_speed_cycle('nedc')
    drive_cycle(config, t[:20], v[:20], params=params)          # load the compiled kernel
    print(f'{"cycle":<14}{"sim s":>8}{"wall s":>8}{"RTF":>8}{"ctrl steps/s":>14}'
          f'{"RMS km/h":>10}{"max km/h":>10}{"viol":>6}')
    for name in CYCLES:
        t, v = load_speed_cycle(name)
        wall = time.perf_counter()
        res = drive_cycle(config, t, v, params=params)
        wall = time.perf_counter() - wall
        sim_s = float(res.time_s[-1])
        steps = len(res.time_s) - 1
        rep = res.report
        print(f'{name:<14}{sim_s:>8.0f}{wall:>8.2f}{sim_s / wall:>8.0f}{steps / wall:>14.0f}'
              f'{rep.rms_error_m_per_s * MS_TO_KMH:>10.3f}'
              f'{rep.max_error_m_per_s * MS_TO_KMH:>10.2f}{rep.violation_count:>6d}')


if __name__ == '__main__':
    main()
