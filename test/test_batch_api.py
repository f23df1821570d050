"""Batches of the public API (issue 13): ``simulate_many`` and ``drive_cycles`` run many configs
or cycles on threads; the oracle is the serial ``simulate`` / ``drive_cycle`` call of each
pair, which every batch must equal bit for bit, in order, whatever the thread count."""

import numpy as np
import pytest

import vehicle_longdyn as vl


def sedan_variants(n):
    base = vl.load_config('sedan')
    return [vl.config_from_flat({'vehicle.mass': 1350.0 + 40.0 * i,
                                 'vehicle.drag_coefficient': 0.28 + 0.01 * i}, base=base)
            for i in range(n)]


def pedals(throttle, seconds=12.0):
    t = np.arange(0.0, seconds, 0.5)
    return vl.PedalCycle(time_s=t, throttle=np.where(t < seconds - 4.0, throttle, 0.0),
                         brake=np.where(t >= seconds - 3.0, 0.3, 0.0),
                         gear=np.where(t < 0.5, 0, 1), road_grade=np.full(t.size, 0.01))


def speed_cycle(peak_kmh, seconds=40.0):
    t = np.arange(0.0, seconds + 1.0)
    v = np.interp(t, [0.0, 3.0, 15.0, seconds - 12.0, seconds - 2.0, seconds],
                  [0.0, 0.0, peak_kmh / 3.6, peak_kmh / 3.6, 0.0, 0.0])
    return t, v


def assert_same_result(a, b):
    assert list(a.keys()) == list(b.keys())
    for channel in a.keys():
        np.testing.assert_array_equal(a[channel], b[channel], err_msg=channel)
    assert a.energy == b.energy


def assert_same_run(a, b):
    assert_same_result(a.result, b.result)
    for name in ('time_s', 'throttle', 'brake', 'gear', 'road_grade'):
        np.testing.assert_array_equal(getattr(a.pedals, name), getattr(b.pedals, name))
    np.testing.assert_array_equal(a.drive.speed_m_per_s, b.drive.speed_m_per_s)
    assert a.trace.rms_error_m_per_s == b.trace.rms_error_m_per_s
    assert a.drive.distance_m == b.drive.distance_m


@pytest.mark.parametrize('workers', [1, 2, 3])
def test_simulate_many_equals_the_serial_calls(workers):
    configs = sedan_variants(4)
    cycle = pedals(0.7)
    serial = [vl.simulate(config, cycle, 1000.0) for config in configs]
    batch = vl.simulate_many(configs, cycle, 1000.0, workers=workers)
    assert len(batch) == len(serial)
    for got, want in zip(batch, serial):
        assert_same_result(got, want)
    # the variants differ: the comparison can fail
    assert serial[0]['distance_m'][-1] != serial[3]['distance_m'][-1]


def test_simulate_many_one_config_many_inputs_and_paired_sequences(tmp_path):
    config = sedan_variants(1)[0]
    cycles = [pedals(0.3), pedals(0.9, seconds=8.0), pedals(0.6).as_dict()]
    batch = vl.simulate_many(config, cycles, output_rate_hz=50.0, workers=2)
    for got, cycle in zip(batch, cycles):     # the default (refined) steps, like simulate's
        assert_same_result(got, vl.simulate(config, cycle, output_rate_hz=50.0))
    assert batch[1]['time_s'][-1] == pytest.approx(7.5)

    configs = sedan_variants(3)
    paired = vl.simulate_many(configs, cycles, 1000.0, duration_s=5.0)
    for got, config, cycle in zip(paired, configs, cycles):
        assert_same_result(got, vl.simulate(config, cycle, 1000.0, duration_s=5.0))
    # a shipped config name is a single config, not a sequence of letters
    by_name = vl.simulate_many('sedan', [pedals(0.5)], 1000.0)
    assert_same_result(by_name[0], vl.simulate('sedan', pedals(0.5), 1000.0))


def test_drive_cycles_equal_the_serial_calls():
    configs = sedan_variants(3)
    cycles = [speed_cycle(50.0), speed_cycle(80.0), speed_cycle(30.0, seconds=30.0)]
    serial = [vl.drive_cycle(config, cycle) for config, cycle in zip(configs, cycles)]
    batch = vl.drive_cycles(configs, cycles, workers=2)
    for got, want in zip(batch, serial):
        assert isinstance(got, vl.CycleRun)
        assert_same_run(got, want)
    assert batch[1].result['speed_m_per_s'].max() > batch[0].result['speed_m_per_s'].max()

    # one (time, speed) pair of arrays is one cycle, run on every config (fixed 1 kHz)
    t, v = speed_cycle(60.0)
    fixed = vl.drive_cycles(configs, (t, v), physics_rate_hz=1000.0, output_rate_hz=10.0)
    assert len(fixed) == 3
    for got, config in zip(fixed, configs):
        assert_same_run(got, vl.drive_cycle(config, (t, v), physics_rate_hz=1000.0,
                                            output_rate_hz=10.0))
    named = vl.drive_cycles(configs[0], {'time_s': t, 'speed_m_per_s': v}, workers=1)
    assert_same_run(named[0], vl.drive_cycle(configs[0], (t, v)))


def test_batch_mistakes_are_one_line_naming_the_item():
    configs = sedan_variants(2)
    with pytest.raises(ValueError, match='configs has 2 items and inputs 3: allowed sequences '
                                         'of the same length'):
        vl.simulate_many(configs, [pedals(0.2)] * 3)
    with pytest.raises(vl.ConfigError, match=r'^item 1 of the batch: no_such_car\.yaml: no '
                                             'such params file'):
        vl.simulate_many([configs[0], 'no_such_car.yaml'], pedals(0.2))
    bad_gear = pedals(0.5)
    bad_gear = vl.PedalCycle(time_s=bad_gear.time_s, throttle=bad_gear.throttle,
                             brake=bad_gear.brake, gear=np.full(bad_gear.time_s.size, 9),
                             road_grade=bad_gear.road_grade)
    with pytest.raises(ValueError, match=r'^item 2 of the batch: .*gear'):
        vl.simulate_many(configs[0], [pedals(0.2), pedals(0.3), bad_gear], workers=2)
    with pytest.raises(ValueError, match='^item 0 of the batch: road_grade = 2.0 is invalid'):
        vl.drive_cycles(configs, speed_cycle(40.0), road_grade=2.0)
    with pytest.raises(TypeError, match='^item 1 of the batch: cycle = int is invalid'):
        vl.drive_cycles(configs[0], [speed_cycle(40.0), 7])
    for workers in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match=f'workers = {workers!r} is invalid: allowed an '
                                             'integer >= 1'):
            vl.simulate_many(configs, pedals(0.2), workers=workers)
    assert vl.simulate_many([], pedals(0.2)) == []
