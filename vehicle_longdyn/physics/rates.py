"""Step-rate rules shared by every entry point (the node, replay, cycle, the Python API).

:data:`MIN_PHYSICS_RATE_HZ` is 100 Hz: 10 ms is the longest step at which the model's numerics
are verified (``test/test_physics_core.py`` runs every stability, standstill, energy-balance
and closed-form test at 1 ms and 10 ms; the rev limiter bound and the slip transients are
checked there too). Longer steps are refused rather than silently inaccurate.
"""

import math

MIN_PHYSICS_RATE_HZ = 100.0
MAX_PHYSICS_RATE_HZ = 100000.0


def physics_rate_problem(rate_hz) -> str:
    """'' if ``rate_hz`` is an accepted physics rate, else the allowed range (for a message)."""
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float)) \
            or not math.isfinite(rate_hz) \
            or not MIN_PHYSICS_RATE_HZ <= rate_hz <= MAX_PHYSICS_RATE_HZ:
        return (f'>= {MIN_PHYSICS_RATE_HZ:g} and <= {MAX_PHYSICS_RATE_HZ:g} Hz (10 ms is the '
                'longest step the numerics are verified at)')
    return ''


def divisor_problem(rate_hz, physics_rate_hz: float) -> str:
    """'' if ``rate_hz`` is a whole divisor of ``physics_rate_hz``, else the allowed text."""
    ratio = physics_rate_hz / rate_hz if rate_hz else math.inf
    if not (math.isfinite(rate_hz) and 0.0 < rate_hz <= physics_rate_hz) \
            or abs(ratio - round(ratio)) > 1e-9:
        return f'a whole divisor of physics_rate_hz ({physics_rate_hz:g} Hz)'
    return ''


def check_physics_rate(rate_hz, name: str = 'physics_rate_hz') -> float:
    """Return ``rate_hz`` as a float or raise ValueError with one line."""
    problem = physics_rate_problem(rate_hz)
    if problem:
        raise ValueError(f'{name} = {rate_hz!r} is invalid: allowed {problem}')
    return float(rate_hz)


#: the longest error-controlled step (``max_step_s``, the driver's control period): a macro
#: step of the offline scheme (:mod:`~vehicle_longdyn.physics.stepper`) is accepted only where
#: nothing switches, the tyres stay near-linear and its local error estimate is within
#: ``stepper.SPEED_TOL_ACCEPT`` (the next step is sized for ``stepper.SPEED_TOL``); so the
#: scheme meets issue 13's accuracy criteria against the fixed
#: 1 kHz run on every vehicle and cycle of ``test/test_speed_scheme.py`` (with the rows inside
#: a macro step interpolated linearly in every channel, 40-50 ms steps did not: +0.11 to
#: +0.13 % positive tractive energy on UDDS, each pedal change's force step put on a ramp;
#: the forces are held at the step's end values now, ``stepper.HELD_CHANNELS``)
MAX_STEP_S = 0.1


def coarse_steps(max_step_s, physics_rate_hz: float) -> int:
    """Physics steps in the longest error-controlled step (0: fixed steps), or ValueError."""
    steps = max_step_s * physics_rate_hz if isinstance(max_step_s, (int, float)) else math.nan
    if isinstance(max_step_s, bool) or not (math.isfinite(steps) and
                                            0.0 <= max_step_s <= MAX_STEP_S + 1e-12
                                            and abs(steps - round(steps)) < 1e-9):
        raise ValueError(f'max_step_s = {max_step_s!r} is invalid: allowed 0 (fixed steps) or '
                         f'a whole number of physics steps up to {MAX_STEP_S:g} s')
    return int(round(steps))
