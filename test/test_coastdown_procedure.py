"""The coast-down procedure as a pure state machine: samples in, commands and markers out.

No ROS: the test is the vehicle. Oracles are the procedure's own rules written out by hand
(the speeds at which it must switch, the directions of the runs) for a scripted speed trace.
"""

from __future__ import annotations

import math

import pytest

from vehicle_longdyn.coastdown.procedure import (air_density, CoastdownProcedure, Command,
                                                 Finished, Marker, Phase, ProcedureSettings,
                                                 run_direction, scripted_gear, SetWind,
                                                 upshift_speeds, wind_direction_for)

S = 1_000_000_000


def of(kind, actions):
    return [a for a in actions if isinstance(a, kind)]


def test_directions_alternate_and_turn_the_wind_round():
    assert [run_direction(k, True) for k in range(4)] == [1, -1, 1, -1]
    assert [run_direction(k, False) for k in range(3)] == [1, 1, 1]
    assert wind_direction_for(0.0, 1) == 0.0 and wind_direction_for(0.0, -1) == 180.0
    assert wind_direction_for(270.0, -1) == 90.0 and wind_direction_for(-90.0, 1) == 270.0


def test_upshift_speeds_closed_form():
    # sedan: 5800 rpm in 1st (3.45 x 4.1) at r = 0.31 m -> 5800 * 2 pi / 60 * 0.31 / 14.145
    speeds = upshift_speeds([3.45, 1.94, 1.29, 0.97, 0.78], 4.1, 5800.0, 0.31)
    assert len(speeds) == 4
    assert math.isclose(speeds[0], 5800.0 * 2.0 * math.pi / 60.0 * 0.31 / (3.45 * 4.1),
                        rel_tol=1e-12)
    assert list(speeds) == sorted(speeds)
    assert [scripted_gear(v, speeds) for v in (0.0, speeds[0], 30.0, 60.0)] == [1, 2, 3, 5]


def test_air_density_from_pressure_and_temperature():
    assert math.isclose(air_density(288.15, 101325.0, None), 1.2250, rel_tol=1e-4)
    assert air_density(288.15, 101325.0, 1.1) == 1.1
    assert air_density(None, None, None) is None


def drive(proc, t_s, speed, gear=None):
    """One sample: the reported gear first (as the sim publishes it), then the speed."""
    if gear is not None:
        proc.on_gear(gear)
    return proc.on_speed(int(round(t_s * S)), speed)


def test_two_runs_accelerate_settle_coast_recover_and_finish():
    settings = ProcedureSettings(runs=2, start_speed_m_per_s=20.0, end_speed_m_per_s=10.0,
                                 speed_margin_m_per_s=1.0,
                                 grade=0.01, throttle=0.8, shift_speeds_m_per_s=(8.0, 15.0),
                                 recover_brake=0.4, recover_speed_m_per_s=5.0, settle_time_s=1.0)
    proc = CoastdownProcedure(settings)
    assert proc.phase is Phase.WAIT_SIM
    assert proc.ready(0) == [] and proc.phase is Phase.WAIT_DATA

    # Run 1 (+1): the first sample prepares it: grade +0.01, neutral, ask for the wind.
    out = drive(proc, 0.0, 0.0, gear=0)
    assert out == [Command(0.0, 0.0, 0, 0.01), SetWind(1)]
    assert proc.command.road_grade == 0.01 and proc.phase is Phase.PREPARE
    assert proc.runs[0].direction == 1
    assert drive(proc, 0.1, 0.0) == []          # waiting for the wind: nothing
    assert proc.wind_set(int(0.2 * S)) == [Command(0.8, 0.0, 1, 0.01)]
    # accelerate through the scripted shifts: 2nd at 8 m/s, 3rd at 15 m/s, never down
    assert of(Command, drive(proc, 1.0, 8.0)) == [Command(0.8, 0.0, 2, 0.01)]
    assert of(Command, drive(proc, 2.0, 15.5)) == [Command(0.8, 0.0, 3, 0.01)]
    assert of(Command, drive(proc, 2.1, 14.9)) == []       # no downshift on a dip
    # start_speed + margin = 21: neutral; the vehicle reports neutral at 3.1 s
    assert of(Command, drive(proc, 3.0, 21.0)) == [Command(0.0, 0.0, 0, 0.01)]
    assert proc.phase is Phase.SETTLE
    assert drive(proc, 3.1, 20.9, gear=0) == []
    assert drive(proc, 4.0, 20.5) == []                    # 0.9 s after neutral: settling
    (start,) = drive(proc, 4.1, 20.4)                      # 1.0 s: the run starts
    assert start == Marker('start', proc.runs[0], 4_100_000_000, 20.4)
    assert proc.phase is Phase.COAST and proc.runs[0].start_ns == 4_100_000_000
    assert drive(proc, 10.0, 10.01) == []
    out = drive(proc, 10.1, 10.0)                          # <= end_speed: complete
    assert of(Marker, out)[0].event == 'end' and proc.runs[0].status == 'complete'
    assert of(Command, out) == [Command(0.0, 0.4, 0, 0.01)] and proc.phase is Phase.RECOVER
    assert drive(proc, 11.0, 5.01) == []
    # run 2 (-1): grade flipped, wind turned round
    out = drive(proc, 12.0, 5.0)
    assert out == [Command(0.0, 0.0, 0, -0.01), SetWind(-1)]
    assert proc.runs[1].direction == -1 and proc.completed == 1
    # from 5 m/s the scripted gear is 1 again
    assert proc.wind_set(int(12.1 * S)) == [Command(0.8, 0.0, 1, -0.01)]
    drive(proc, 13.0, 21.5)
    drive(proc, 13.1, 21.4, gear=0)
    assert of(Marker, drive(proc, 14.1, 21.0))[0].event == 'start'
    out = drive(proc, 20.0, 9.0)
    assert [m.event for m in of(Marker, out)] == ['end']
    assert out[-2:] == [Command(0.0, 0.0, 0, 0.0), Finished('done')]
    assert proc.phase is Phase.DONE and proc.completed == 2
    assert [r.as_dict()['status'] for r in proc.runs] == ['complete', 'complete']
    assert proc.runs[1].as_dict()['start_s'] == 14.1


def test_slow_vehicle_fails_after_the_accelerate_timeout():
    proc = CoastdownProcedure(ProcedureSettings(runs=1, accelerate_timeout_s=10.0))
    proc.ready(0)
    drive(proc, 0.0, 0.0)
    proc.wind_set(0)
    assert drive(proc, 10.0, 5.0) == []                    # 10 s is not yet > 10 s
    out = drive(proc, 10.5, 5.1)
    (partial,) = of(Marker, out)
    assert partial.event == 'partial' and proc.runs[0].status == 'partial'
    assert of(Command, out) == [Command(0.0, 0.0, 0, 0.0)]
    (done,) = of(Finished, out)
    assert done.failed and 'did not reach start_speed + speed_margin = 31 m/s' in done.ended_by
    assert proc.phase is Phase.DONE and drive(proc, 11.0, 40.0) == []


def test_watch_only_commands_nothing_and_aborts_on_a_gear():
    proc = CoastdownProcedure(ProcedureSettings(runs=2, start_speed_m_per_s=20.0,
                                                end_speed_m_per_s=15.0,
                                                watch_only=True))
    proc.ready(0)
    assert proc.phase is Phase.WATCH_IDLE
    assert drive(proc, 0.0, 22.0, gear=3) == []            # in gear: not a coast
    (start,) = drive(proc, 1.0, 19.5, gear=0)              # >= 20 - 1 in neutral
    assert start.event == 'start' and proc.phase is Phase.WATCH_COAST
    (aborted,) = drive(proc, 2.0, 18.0, gear=2)            # a gear before the end
    assert aborted.event == 'aborted' and proc.runs[0].status == 'aborted'
    drive(proc, 3.0, 21.0, gear=0)
    assert drive(proc, 4.0, 15.0)[0].event == 'end'
    assert proc.completed == 1 and proc.runs[1].direction == 1   # completed runs alternate
    drive(proc, 5.0, 21.0)
    assert proc.runs[2].direction == -1
    out = drive(proc, 6.0, 14.0)
    assert out[-1] == Finished('done') and not of(Command, out)


def test_interrupt_and_fail_mark_the_open_run_partial():
    proc = CoastdownProcedure(ProcedureSettings())
    proc.ready(0)
    drive(proc, 0.0, 0.0)
    (marker,) = proc.interrupt(5)
    assert marker.event == 'partial' and marker.time_ns == 5 and proc.runs[0].end_ns == 5
    assert proc.interrupt(6) == []                         # nothing open any more
    other = CoastdownProcedure(ProcedureSettings())
    out = other.fail('sim gone', 7)
    assert out == [Finished('error: sim gone', failed=True)]


def test_an_interrupt_gives_the_partial_marker_the_speed_of_its_instant():
    # the node hands over its last speed sample (one it recorded but did not decide on)
    proc = CoastdownProcedure(ProcedureSettings())
    proc.ready(0)
    drive(proc, 0.0, 0.0)
    (marker,) = proc.interrupt(9, 17.25)
    assert (marker.time_ns, marker.speed_m_per_s) == (9, 17.25)
    assert proc.runs[0].end_ns == 9


@pytest.mark.parametrize('value', [math.nan, math.inf])
def test_a_non_finite_speed_is_ignored(value):
    proc = CoastdownProcedure(ProcedureSettings())
    proc.ready(0)
    assert proc.on_speed(1, value) == [] and proc.phase is Phase.WAIT_DATA
