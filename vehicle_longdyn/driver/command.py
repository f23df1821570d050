"""The speed target of a cruise controller: commands held, clamped and timed out (pure Python).

The ``cruise`` node (``vehicle_longdyn.nodes.cruise``) turns ``cmd_speed`` (and, optionally,
``cmd_accel``) into the target that :meth:`vehicle_longdyn.driver.controller.Driver.control`
tracks, one control period at a time:

* a speed command is held until the next one, and the target moves to it along a ramp of
  ``accel_limit_m_per_s2`` (up) or ``decel_limit_m_per_s2`` (down) from the target of the
  moment (from the measured speed at the start): a step command becomes a feasible profile
  whose slope is the controller's feedforward (and chooses the gear), not a wound-up error.
  The ramp waits while the vehicle lags it by more than ``lead_m_per_s`` (the launch, a
  shift, full load), so the error stays small all along and the approach does not overshoot;
* with a fresh acceleration command the target is the commanded profile itself,
  ``v(t) = v_cmd + a_cmd (t - t_accel)`` (a planner's speed and acceleration), clamped to
  ``0 .. max_speed``;
* a command outside the vehicle's ability is clamped, and the caller is told so in one line
  (negative speed -> 0, above the top speed -> the top speed; an acceleration beyond what the
  powertrain or the brakes can do -> that limit); a non-finite value is dropped;
* without a speed command for ``timeout_s`` (or before the first one) the target ramps from
  its value at that moment down to 0 at ``stop_decel_m_per_s2``: the controller releases the
  throttle and brakes to a stop, then holds the vehicle in neutral with the brake.

Times are seconds of the caller's clock (the node clock: sim time with ``use_sim_time``).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, Optional, Tuple

import numpy as np

__all__ = ['CommandLimits', 'SpeedCommand']


@dataclass(frozen=True)
class CommandLimits:
    """What the vehicle can do, for clamping commands (m/s, m/s^2; decel is positive)."""

    max_speed_m_per_s: float
    max_accel_m_per_s2: float
    max_decel_m_per_s2: float


class SpeedCommand:
    """The latest speed (and acceleration) command and the target it makes (module docstring).

    ``timeout_s = 0`` means a command never times out (but before the first one the vehicle
    is still braked to a stop).
    """

    def __init__(self, limits: CommandLimits, timeout_s: float, *, accel_limit_m_per_s2: float,
                 decel_limit_m_per_s2: float, stop_decel_m_per_s2: float,
                 lead_m_per_s: float = 1.0):
        self.limits = limits
        self.timeout_s = float(timeout_s)
        self.accel_limit_m_per_s2 = float(accel_limit_m_per_s2)
        self.decel_limit_m_per_s2 = float(decel_limit_m_per_s2)
        self.stop_decel_m_per_s2 = float(stop_decel_m_per_s2)
        self.lead_m_per_s = float(lead_m_per_s)
        self.speed_m_per_s: Optional[float] = None
        self.speed_time_s: Optional[float] = None
        self.accel_m_per_s2: Optional[float] = None
        self.accel_time_s: Optional[float] = None
        self._ramp: Optional[Tuple[float, float]] = None   # (time, target) of the ramp
        self._stopping = False
        self.timeouts = 0

    # -- commands ----------------------------------------------------------------------------
    def set_speed(self, value: float, t: float) -> Optional[Tuple[str, str]]:
        """Take a speed command; return ``(key, warning)`` when it was clamped or dropped."""
        if not math.isfinite(value):
            return ('cmd_speed.nonfinite', f'cmd_speed = {value!r} dropped: not a finite number '
                                           '(the last valid command is held)')
        top = self.limits.max_speed_m_per_s
        warning = None
        if value < 0.0:
            warning = ('cmd_speed.low', f'cmd_speed = {value:g} m/s is out of range 0..{top:g} '
                                        'm/s (no reverse): clamped to 0')
            value = 0.0
        elif value > top:
            warning = ('cmd_speed.high', f'cmd_speed = {value:g} m/s is out of range '
                                         f'0..{top:g} m/s (above the top speed of the '
                                         f'vehicle): clamped to {top:g}')
            value = top
        self.speed_m_per_s, self.speed_time_s = float(value), float(t)
        return warning

    def set_accel(self, value: float, t: float) -> Optional[Tuple[str, str]]:
        """Take an acceleration command; return ``(key, warning)`` when clamped or dropped."""
        if not math.isfinite(value):
            return ('cmd_accel.nonfinite', f'cmd_accel = {value!r} dropped: not a finite '
                                           'number (the last valid command is held)')
        lo, hi = -self.limits.max_decel_m_per_s2, self.limits.max_accel_m_per_s2
        warning = None
        if not lo <= value <= hi:
            clamped = min(max(value, lo), hi)
            what = 'the brakes' if value < lo else 'the powertrain'
            warning = (f'cmd_accel.{"low" if value < lo else "high"}',
                       f'cmd_accel = {value:g} m/s^2 is out of range {lo:.3g}..{hi:.3g} m/s^2 '
                       f'(beyond what {what} can do): clamped to {clamped:.3g}')
            value = clamped
        self.accel_m_per_s2, self.accel_time_s = float(value), float(t)
        return warning

    # -- the target --------------------------------------------------------------------------
    def fresh(self, t: float) -> bool:
        """True when a speed command is held and younger than the timeout."""
        if self.speed_time_s is None:
            return False
        return self.timeout_s <= 0.0 or t - self.speed_time_s <= self.timeout_s

    def _accel_fresh(self, t: float) -> bool:
        if self.accel_time_s is None:
            return False
        return self.timeout_s <= 0.0 or t - self.accel_time_s <= self.timeout_s

    def _ramp_to(self, t: float, speed_m_per_s: float, goal: float, up: float, down: float):
        """The ramp from the target at ``t`` to ``goal`` at ``up`` / ``down`` m/s^2."""
        if self._ramp is None:
            self._ramp = (float(t), max(float(speed_m_per_s), 0.0))
        t_r, v_r = self._ramp
        v_now = _towards(v_r, goal, up, down, t - t_r)
        # the ramp waits for a vehicle that lags it (launch, shifts, full load): it never
        # leads the measured speed by more than `lead`, so no error winds up along the way
        lead = self.lead_m_per_s
        if v_now > v_r:
            v_now = max(v_r, min(v_now, speed_m_per_s + lead))
        elif v_now < v_r:
            v_now = min(v_r, max(v_now, speed_m_per_s - lead))
        self._ramp = (float(t), v_now)

        def ref(time):
            return _towards(v_now, goal, up, down, time - t)

        def refs(times):
            dt = np.maximum(np.asarray(times, dtype=np.float64) - t, 0.0)
            if goal >= v_now:
                return np.minimum(v_now + up * dt, goal)
            return np.maximum(v_now - down * dt, goal)
        return ref, refs

    def target(self, t: float, speed_m_per_s: float) -> Tuple[
            Callable[[float], float], Callable[[np.ndarray], np.ndarray], bool]:
        """``(ref, refs, commanded)`` for the control period starting at ``t``.

        ``ref(time)`` / ``refs(times)`` are the target speed (scalar / array) at control
        times; ``commanded`` is False while the vehicle is being braked to a stop (no fresh
        command). A new speed command is approached along a ramp of ``accel_limit`` /
        ``decel_limit`` from the target of the moment (from the measured ``speed_m_per_s``
        at the start); with a fresh acceleration command the target follows the commanded
        profile instead. A timeout is counted once (:attr:`timeouts`).
        """
        top = self.limits.max_speed_m_per_s
        if self.fresh(t):
            self._stopping = False
            v0 = self.speed_m_per_s
            if self._accel_fresh(t) and self.accel_m_per_s2 != 0.0:
                a, t0 = self.accel_m_per_s2, self.accel_time_s

                def ref(time):
                    return min(max(v0 + a * (time - t0), 0.0), top)

                def refs(times):
                    return np.clip(v0 + a * (np.asarray(times) - t0), 0.0, top)
                self._ramp = (float(t), ref(t))
                return ref, refs, True
            ref, refs = self._ramp_to(t, speed_m_per_s, v0, self.accel_limit_m_per_s2,
                                      self.decel_limit_m_per_s2)
            return ref, refs, True
        if not self._stopping:
            self._stopping = True
            if self.speed_time_s is not None:
                self.timeouts += 1
        ref, refs = self._ramp_to(t, speed_m_per_s, 0.0, self.accel_limit_m_per_s2,
                                  self.stop_decel_m_per_s2)
        return ref, refs, False

    def restart(self) -> None:
        """Forget the commands and the ramp (the clock jumped back)."""
        self.speed_m_per_s = self.speed_time_s = None
        self.accel_m_per_s2 = self.accel_time_s = None
        self._ramp = None
        self._stopping = False


def _towards(v: float, goal: float, up: float, down: float, dt: float) -> float:
    """``v`` moved towards ``goal`` for ``dt`` s at ``up`` (rising) or ``down`` m/s^2."""
    dt = max(dt, 0.0)
    if goal >= v:
        return min(v + up * dt, goal)
    return max(v - down * dt, goal)
