"""The coast-down test procedure as a pure state machine (no ROS): samples in, actions out.

Each run (SAE J2263 / UN GTR 15 practice):

1. ``PREPARE``: the run's direction is +1, or -1 on every second run with
   ``alternate_direction``; the grade command is ``direction * grade`` and a
   :class:`SetWind` asks the host to turn the wind round (a sim) -- it answers with
   :meth:`CoastdownProcedure.wind_set`.
2. ``ACCELERATE``: throttle, brake 0, a drive gear (the scripted gear for the speed with
   ``shift_speeds``, else gear 1) until ``start_speed + speed_margin``.
3. ``SETTLE`` then ``COAST``: neutral; the run starts (marker ``start``) ``settle_time_s``
   after the vehicle reports gear 0, and ends at ``speed <= end_speed`` (marker ``end``).
4. ``RECOVER``: brake ``recover_brake`` in neutral down to ``recover_speed``, then the next
   run; after the last run :class:`Finished`.

With ``watch_only`` nothing is commanded: a run starts when the vehicle is in neutral at
``speed >= start_speed - speed_margin`` (``WATCH_IDLE`` -> ``WATCH_COAST``) and ends at
``end_speed``; a gear engaged before that ends it as ``aborted``.

The host (the ``coastdown`` node, or a test) feeds :meth:`~CoastdownProcedure.on_speed` and
:meth:`~CoastdownProcedure.on_gear` in publication order and carries out the returned
actions: :class:`Command` (publish the pedals, gear and grade), :class:`Marker` (record a run
event), :class:`SetWind`, :class:`Finished`. Times are the host's clock in ns.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

from vehicle_longdyn.interfaces import NS_PER_S, RPM_TO_RAD_PER_S
from vehicle_longdyn.physics.params import GAS_CONSTANT_AIR_J_PER_KG_K
from vehicle_longdyn.physics.records import deprecated_aliases

#: The coast-down settings renamed to unit-bearing Python names in 0.2.0 (old -> new; the ROS
#: parameters keep the old names), deprecated aliases until 0.3.0.
SETTINGS_RENAMES = {
    'mass': 'mass_kg', 'wheel_radius': 'wheel_radius_m', 'start_speed': 'start_speed_m_per_s',
    'end_speed': 'end_speed_m_per_s', 'speed_margin': 'speed_margin_m_per_s',
    'recover_speed': 'recover_speed_m_per_s', 'shift_speeds': 'shift_speeds_m_per_s',
    'ambient_air_temperature': 'ambient_air_temperature_k',
    'ambient_air_pressure': 'ambient_air_pressure_pa',
    'ambient_wind_speed': 'ambient_wind_speed_m_per_s',
}


class Phase(enum.Enum):
    """Where the procedure is."""

    WAIT_SIM = 'wait_sim'          # the host is still reading the vehicle (sim parameters)
    WAIT_DATA = 'wait_data'        # ready; the first speed sample starts run 1
    PREPARE = 'prepare'            # direction set, waiting for the wind to be turned
    ACCELERATE = 'accelerate'
    SETTLE = 'settle'              # neutral, waiting for the transients
    COAST = 'coast'                # the run is being recorded
    RECOVER = 'recover'            # braking down between runs
    DONE = 'done'
    WATCH_IDLE = 'watch_idle'      # watch-only: waiting for a coast to start
    WATCH_COAST = 'watch_coast'    # watch-only: a coast is being recorded


# ---------------------------------------------------------------------------- actions
@dataclass(frozen=True)
class Command:
    """Publish these inputs (and keep publishing them)."""

    throttle: float
    brake: float
    gear: int
    road_grade: float


@dataclass(frozen=True)
class Marker:
    """A run event: ``start``, ``end`` (complete), ``partial`` or ``aborted``."""

    event: str
    run: 'RunRecord'
    time_ns: int
    speed_m_per_s: Optional[float]


@dataclass(frozen=True)
class SetWind:
    """Turn the (simulated) wind for a run in ``direction``; answer with ``wind_set``."""

    direction: int


@dataclass(frozen=True)
class Finished:
    """The test is over: ``ended_by`` is ``done`` or ``error: <reason>``."""

    ended_by: str
    failed: bool = False


@dataclass
class RunRecord:
    """One run as recorded: times (ns), direction, status."""

    run: int
    direction: int
    start_ns: Optional[int] = None
    end_ns: Optional[int] = None
    status: str = 'recording'     # recording | complete | partial | aborted

    def as_dict(self) -> Dict[str, Any]:
        return {'run': self.run, 'direction': self.direction,
                'start_ns': self.start_ns, 'end_ns': self.end_ns,
                'start_s': None if self.start_ns is None else self.start_ns / NS_PER_S,
                'end_s': None if self.end_ns is None else self.end_ns / NS_PER_S,
                'partial': self.status != 'complete', 'status': self.status}


@deprecated_aliases(renames=SETTINGS_RENAMES)
@dataclass(frozen=True)
class ProcedureSettings:
    """What the procedure needs (speeds m/s, grade rise/run, times s, pedals 0..1)."""

    runs: int = 4
    start_speed_m_per_s: float = 30.0
    end_speed_m_per_s: float = 10.0
    speed_margin_m_per_s: float = 1.0
    alternate_direction: bool = True
    grade: float = 0.0
    watch_only: bool = False
    throttle: float = 1.0
    shift_speeds_m_per_s: Tuple[float, ...] = field(default_factory=tuple)
    recover_brake: float = 0.3
    recover_speed_m_per_s: float = 5.0
    settle_time_s: float = 1.0
    accelerate_timeout_s: float = 600.0


# ---------------------------------------------------------------------------- pure helpers
def run_direction(run_index: int, alternate: bool) -> int:
    """Direction of run ``run_index`` (0-based): +1, or -1 on odd runs when alternating."""
    return -1 if alternate and run_index % 2 == 1 else 1


def wind_direction_for(base_deg: float, direction: int) -> float:
    """Return the sim's wind direction for a run: the base (+1) or turned round (-1)."""
    return float(base_deg % 360.0) if direction > 0 else float((base_deg + 180.0) % 360.0)


def upshift_speeds(ratios, final_drive: float, upshift_rpm: float,
                   wheel_radius_m: float) -> Tuple[float, ...]:
    """Vehicle speeds (m/s) at which the engine reaches ``upshift_rpm`` in gears 1..N-1."""
    return tuple(upshift_rpm * RPM_TO_RAD_PER_S * wheel_radius_m / (ratio * final_drive)
                 for ratio in list(ratios)[:-1])


def scripted_gear(speed_m_per_s: float, shift_speeds_m_per_s) -> int:
    """Gear 1 + the number of shift speeds the vehicle is at or above."""
    return 1 + sum(1 for v in shift_speeds_m_per_s if speed_m_per_s >= v)


def air_density(temperature_k: Optional[float], pressure_pa: Optional[float],
                density: Optional[float]) -> Optional[float]:
    """Return the given density, or the ideal-gas one from pressure and temperature."""
    if density:
        return density
    if temperature_k and pressure_pa:
        return pressure_pa / (GAS_CONSTANT_AIR_J_PER_KG_K * temperature_k)  # (3.30)
    return None


# ---------------------------------------------------------------------------- the machine
class CoastdownProcedure:
    """The coast-down procedure (module docstring). Every method returns a list of actions."""

    DRIVE_GEAR = 1      # the gear without a shift script (drive for an automatic box)

    def __init__(self, settings: ProcedureSettings):
        self.settings = settings
        self.phase = Phase.WAIT_SIM
        self.runs: List[RunRecord] = []
        self.completed = 0
        self.speed: Optional[float] = None
        self.gear: Optional[int] = None
        self.command = Command(0.0, 0.0, 0, 0.0)
        self.shift_speeds: Tuple[float, ...] = tuple(settings.shift_speeds_m_per_s)
        self._phase_ns = 0
        self._neutral_ns: Optional[int] = None

    # ------------------------------------------------------------------ inputs
    def ready(self, now_ns: int, shift_speeds: Optional[Sequence[float]] = None) -> list:
        """The vehicle is known (or there is no sim): wait for the first speed sample."""
        if shift_speeds is not None and not self.shift_speeds:
            self.shift_speeds = tuple(float(v) for v in shift_speeds)
        self._enter(Phase.WAIT_DATA, now_ns)
        return []

    def on_gear(self, gear: int) -> list:
        """The vehicle's reported gear (``current_gear``)."""
        self.gear = int(gear)
        return []

    def on_speed(self, now_ns: int, speed_m_per_s: float) -> list:
        """A speed sample at ``now_ns``: advance the procedure."""
        if not math.isfinite(speed_m_per_s):
            return []
        self.speed = v = float(speed_m_per_s)
        s, phase, out = self.settings, self.phase, []
        if phase is Phase.WAIT_DATA:
            out += self._begin_run(now_ns)
        elif phase is Phase.ACCELERATE:
            if v >= s.start_speed_m_per_s + s.speed_margin_m_per_s:
                out += self._command(0.0, 0.0, 0)
                self._neutral_ns = None
                self._enter(Phase.SETTLE, now_ns)
            else:
                gear = self.DRIVE_GEAR if not self.shift_speeds else max(
                    self.command.gear, scripted_gear(v, self.shift_speeds))
                out += self._command(s.throttle, 0.0, gear)
                if (now_ns - self._phase_ns) / NS_PER_S > s.accelerate_timeout_s:
                    out += self.fail(f'the vehicle did not reach start_speed + speed_margin = '
                                     f'{s.start_speed_m_per_s + s.speed_margin_m_per_s:g} m/s '
                                     f'within '
                                     f'accelerate_timeout_s = {s.accelerate_timeout_s:g} s '
                                     f'(speed {v:.2f} m/s)', now_ns)
        elif phase is Phase.SETTLE:
            if self.gear == 0 and self._neutral_ns is None:
                self._neutral_ns = now_ns
            settled = self._neutral_ns is not None and \
                (now_ns - self._neutral_ns) / NS_PER_S >= s.settle_time_s
            if settled or v <= s.end_speed_m_per_s + s.speed_margin_m_per_s:
                run = self.current_run()
                run.start_ns = now_ns
                out.append(self._marker('start', run, now_ns))
                self._enter(Phase.COAST, now_ns)
        elif phase is Phase.COAST:
            if v <= s.end_speed_m_per_s:
                out += self._end_run(now_ns, 'complete')
                if self.completed >= s.runs:
                    out += self._finish(now_ns)
                elif s.recover_speed_m_per_s < s.end_speed_m_per_s and v > s.recover_speed_m_per_s:
                    out += self._command(0.0, s.recover_brake, 0)
                    self._enter(Phase.RECOVER, now_ns)
                else:
                    out += self._begin_run(now_ns)
        elif phase is Phase.RECOVER:
            if v <= s.recover_speed_m_per_s:
                out += self._begin_run(now_ns)
        elif phase is Phase.WATCH_IDLE:
            if self.gear == 0 and v >= s.start_speed_m_per_s - s.speed_margin_m_per_s:
                record = RunRecord(len(self.runs) + 1,
                                   run_direction(self.completed, s.alternate_direction),
                                   start_ns=now_ns)
                self.runs.append(record)
                out.append(self._marker('start', record, now_ns))
                self._enter(Phase.WATCH_COAST, now_ns)
        elif phase is Phase.WATCH_COAST:
            if v <= s.end_speed_m_per_s:
                out += self._end_run(now_ns, 'complete')
                if self.completed >= s.runs:
                    out += self._finish(now_ns)
                else:
                    self._enter(Phase.WATCH_IDLE, now_ns)
            elif self.gear not in (None, 0):
                out += self._end_run(now_ns, 'aborted')
                self._enter(Phase.WATCH_IDLE, now_ns)
        return out

    def wind_set(self, now_ns: int) -> list:
        """The wind of the prepared run is set: accelerate."""
        if self.phase is not Phase.PREPARE:
            return []
        if self.speed is not None and self.shift_speeds:
            gear = scripted_gear(self.speed, self.shift_speeds)
        else:
            gear = self.DRIVE_GEAR
        out = self._command(self.settings.throttle, 0.0, gear)
        self._enter(Phase.ACCELERATE, now_ns)
        return out

    def fail(self, reason: str, now_ns: int) -> list:
        """The test cannot go on: the run in progress is partial, the vehicle coasts."""
        out = self._mark_partial(now_ns)
        if not self.settings.watch_only:
            out += self._command(0.0, 0.0, 0, 0.0)
        self._enter(Phase.DONE, now_ns)
        return out + [Finished('error: ' + ' '.join(str(reason).split()), failed=True)]

    def interrupt(self, now_ns: int, speed_m_per_s: Optional[float] = None) -> list:
        """Ctrl-C / SIGTERM: the run in progress is partial; nothing more is decided.

        ``speed_m_per_s``: the speed at ``now_ns`` when the caller has samples this machine
        did not see (the partial marker gives it with its time)."""
        if speed_m_per_s is not None:
            self.speed = float(speed_m_per_s)
        out = self._mark_partial(now_ns)
        self._enter(Phase.DONE, now_ns)
        return out

    # ------------------------------------------------------------------ state
    def current_run(self) -> Optional[RunRecord]:
        return self.runs[-1] if self.runs and self.runs[-1].status == 'recording' else None

    def _enter(self, phase: Phase, now_ns: int) -> None:
        if phase is Phase.WAIT_DATA and self.settings.watch_only:
            phase = Phase.WATCH_IDLE
        self.phase = phase
        self._phase_ns = now_ns

    def _command(self, throttle: float, brake: float, gear: int,
                 road_grade: Optional[float] = None) -> list:
        if road_grade is None:
            road_grade = self.command.road_grade
        new = Command(float(throttle), float(brake), int(gear), float(road_grade))
        if new == self.command:
            return []
        self.command = new
        return [] if self.settings.watch_only else [new]

    def _marker(self, event: str, run: RunRecord, now_ns: int) -> Marker:
        return Marker(event, run, int(now_ns), self.speed)

    def _mark_partial(self, now_ns: int) -> list:
        run = self.current_run()
        if run is None:
            return []
        run.status = 'partial'
        run.end_ns = now_ns
        return [self._marker('partial', run, now_ns)]

    def _end_run(self, now_ns: int, status: str) -> list:
        run = self.current_run()
        run.end_ns = now_ns
        run.status = status
        if status == 'complete':
            self.completed += 1
        return [self._marker('end' if status == 'complete' else status, run, now_ns)]

    def _begin_run(self, now_ns: int) -> list:
        s = self.settings
        direction = run_direction(self.completed, s.alternate_direction)
        self.runs.append(RunRecord(len(self.runs) + 1, direction))
        out = self._command(0.0, 0.0, 0, direction * s.grade)
        self._enter(Phase.PREPARE, now_ns)
        return out + [SetWind(direction)]

    def _finish(self, now_ns: int) -> list:
        out = self._command(0.0, 0.0, 0, 0.0)
        self._enter(Phase.DONE, now_ns)
        return out + [Finished('done')]


__all__ = ['Phase', 'Command', 'Marker', 'SetWind', 'Finished', 'RunRecord',
           'ProcedureSettings', 'CoastdownProcedure', 'run_direction', 'wind_direction_for',
           'upshift_speeds', 'scripted_gear', 'air_density']
