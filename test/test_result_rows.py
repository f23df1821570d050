"""The simulator's output rows as a result: the output grid's times (issue 13).

``result_from_rows`` takes the times of rows that fall on the output grid (every
``out_every`` physics steps from step 0, what the kernel's, the stepper's and the driver's
loops write) from the grid instead of from a pass over the rows' time channel; the
times must be exactly those of the rows, ``rint(t * rate) / rate``, the hand figure of each
row's step count over the rate, for fixed and refined steps alike. The block is
channel-major (``out[channel, row]``): every field but the time and the gear is a contiguous
view of it (a drive's result, ``driver.controller.rows_result``, forms those two in the block's
own time and gear channels: then every field is).
"""

import dataclasses

import numpy as np
import pytest

import vehicle_longdyn as vl
from vehicle_longdyn.io.cycles import load_speed_cycle
from vehicle_longdyn.physics import kernel as K
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics import stepper
from vehicle_longdyn.physics import vehicle as VH
from vehicle_longdyn.physics.model import constant_inputs, initial_state, pack, result_from_rows

RATE_HZ = 1000.0


def _udds_start(seconds=120.0):
    t, v = load_speed_cycle('udds')
    keep = t <= seconds
    return t[keep], v[keep]


def _rows(n, every, noise=0.0):
    """Rows on the grid (step k * every) whose time channel carries ``n * dt`` noise."""
    out = np.zeros((K.N_OUT, n))
    dt = 1.0 / RATE_HZ
    out[0] = (np.arange(n) * every) * dt * (1.0 + noise)
    out[6] = 2.0
    return out


def test_grid_times_are_the_step_count_over_the_rate():
    res = result_from_rows(_rows(401, 10, noise=1e-15), RATE_HZ, {}, 10)
    # row k is step 10 k: 10 k / 1000 s, the double nearest (hand figures)
    assert res.time_s[0] == 0.0 and res.time_s[1] == 0.01 and res.time_s[3] == 0.03
    assert res.time_s[400] == 4.0 and res.time_s[123] == 1.23
    assert res.gear.dtype == np.int64 and np.all(res.gear == 2)


@pytest.mark.parametrize('every', [1, 10, 40])
def test_grid_times_equal_the_rows_times_bit_for_bit(every):
    out = _rows(5000, every, noise=3e-16)
    np.testing.assert_array_equal(result_from_rows(out, RATE_HZ, {}, every).time_s,
                                  result_from_rows(out, RATE_HZ, {}).time_s)


def test_rows_off_the_grid_keep_their_own_times():
    out = _rows(300, 10)
    # a block that does not start at step 0, one whose last row is off the grid: the rows'
    # own times
    for block in (out[:, 5:], np.concatenate([out[:, :-1], out[:, -1:] + 0.0005], axis=1)):
        got = result_from_rows(block, RATE_HZ, {}, 10).time_s
        np.testing.assert_array_equal(got, np.rint(block[0] * RATE_HZ) / RATE_HZ)
    gap = np.delete(out, 100, axis=1)     # a row missing inside: the last row is off the grid
    np.testing.assert_array_equal(result_from_rows(gap, RATE_HZ, {}, 10).time_s,
                                  np.rint(gap[0] * RATE_HZ) / RATE_HZ)


def test_every_field_is_a_contiguous_view_of_its_channel():
    out = _rows(300, 10)
    out[1:] += np.arange(1, K.N_OUT)[:, None]     # channel c holds c (time and gear aside)
    res = result_from_rows(out[:, :250], RATE_HZ, {}, 10)
    for name, channel in (('speed_m_per_s', 1), ('slip', 4), ('distance_m', 7),
                          ('battery_soc', 14), ('rear_normal_load_n', 20)):
        field = getattr(res, name)
        assert field.flags.c_contiguous and field.dtype == np.float64 and field.size == 250
        assert np.shares_memory(field, out) and np.all(field == channel), name
    assert res.gear.dtype == np.int64 and res.gear.flags.c_contiguous and np.all(res.gear == 8)


@pytest.mark.parametrize('shape', [(300, K.N_OUT), (K.N_OUT - 1, 300), (K.N_OUT,)])
def test_a_block_of_another_shape_is_one_line(shape):
    with pytest.raises(ValueError, match=r'output block of shape .* is invalid: allowed '
                       rf'\({K.N_OUT}, rows\), channel-major'):
        result_from_rows(np.zeros(shape), RATE_HZ, {}, 10)


@pytest.mark.parametrize('coarse', [1, 100])
def test_a_block_shorter_than_the_run_takes_its_first_rows(coarse):
    """The writers stop at the block's end (every row inside a macro step included): a block
    of 157 samples gets the first 157 of the same run's full block, to the bit."""
    config = vl.load_config('sedan')
    cycle = constant_inputs(6.0, throttle=0.4, gear=1)
    blocks = []
    for size in (601, 157):
        p, tab = pack(config)
        s = initial_state(p, tab)
        out = np.full((K.N_OUT, size), np.nan)
        rows = stepper.run(p, tab, s, np.empty_like(s), stepper.control_memory(coarse),
                           cycle.time_s, cycle.throttle, cycle.brake, cycle.gear,
                           cycle.road_grade, 1.0 / RATE_HZ, 6000, 10, coarse, out)
        assert rows == size
        blocks.append(out)
    full, short = blocks
    assert not np.isnan(full).any()
    np.testing.assert_array_equal(short, full[:, :157])
    # 100 Hz samples: sample k is step 10 k
    np.testing.assert_array_equal(np.rint(full[0] * RATE_HZ), np.arange(601) * 10.0)


@pytest.mark.parametrize('axle, clutch, gear', [
    ('front', ST.CLUTCH_LOCKED, 3.0), ('rear', ST.CLUTCH_SLIP, 1.0), ('all', ST.CLUTCH_OPEN, 0.0)])
def test_rows_inside_a_macro_step_hold_or_interpolate_each_channel(axle, clutch, gear):
    """``stepper._rows_inside`` alone on a macro step of 97 fine steps from step 1,003, a row
    every 10 steps, 5 rows written before: rows 1,010 .. 1,090 inside, then the end (1,100) on
    the grid. Each row inside holds the end's :data:`~stepper.HELD_CHANNELS`, takes the
    :data:`~stepper.LINEAR_CHANNELS` from the start's value to the end's at (step - 1,003) /
    97 (numpy here, to the bit), its own time and the start's gear (0 with the clutch open);
    the end row is the end's record. The two states hold distinct random values, so a channel
    read from the wrong slot or the wrong end shows. A block that ends inside the step takes
    the rows that fit and no more."""
    p, _ = pack(vl.load_config('sedan'))
    p[VH.DRIVEN] = VH.DRIVEN_CODES[axle]
    rng = np.random.default_rng(13)
    c, s = rng.uniform(-40.0, 40.0, (2, initial_state(*pack(vl.load_config('sedan'))).size))
    c[ST.NSTEP], s[ST.NSTEP] = 1003.0, 1100.0
    for state in (c, s):
        state[ST.GEAR], state[ST.CLUTCH] = 3.0 if gear == 0.0 else gear, clutch
    dt = 1.0 / RATE_HZ
    ends = np.zeros((K.N_OUT, 2))
    K.record(p, c, dt, ends, 0)
    K.record(p, s, dt, ends, 1)
    steps = np.arange(1010, 1100, 10)
    frac = (steps - 1003) / 97
    out = np.full((K.N_OUT, 20), np.nan)
    assert stepper._rows_inside(p, c, s, dt, 1003, 97, 10, out, 5) == 15
    inside = out[:, 5:14]
    for ch in stepper.LINEAR_CHANNELS:
        np.testing.assert_array_equal(inside[ch], ends[ch, 0] + frac * (ends[ch, 1] - ends[ch, 0]),
                                      err_msg=f'channel {ch}')
    for ch in stepper.HELD_CHANNELS:
        np.testing.assert_array_equal(inside[ch], np.full(9, ends[ch, 1]), err_msg=f'channel {ch}')
    np.testing.assert_array_equal(inside[0], steps * dt)
    np.testing.assert_array_equal(inside[6], np.full(9, gear))
    np.testing.assert_array_equal(out[:, 14], ends[:, 1])
    assert np.isnan(out[:, :5]).all() and np.isnan(out[:, 15:]).all()
    short = np.full((K.N_OUT, 9), np.nan)
    assert stepper._rows_inside(p, c, s, dt, 1003, 97, 10, short, 5) == 9
    np.testing.assert_array_equal(short[:, 5:], inside[:, :4])
    assert np.isnan(short[:, :5]).all()


@pytest.mark.parametrize('physics_rate_hz', [None, 1000.0, 100.0])
def test_driven_and_replayed_rows_fall_on_the_output_grid(physics_rate_hz):
    config = vl.load_config('sedan')
    run = vl.drive_cycle(config, _udds_start(), physics_rate_hz=physics_rate_hz)
    again = vl.simulate(config, run, physics_rate_hz)
    for res in (run.result, again):
        t = res.time_s
        k = np.arange(t.size)
        # 100 Hz outputs: row k at k / 100 s exactly, from 0 to the last control instant
        np.testing.assert_array_equal(t, k / 100.0)
        assert t[-1] == pytest.approx(120.0)


@pytest.mark.parametrize('every, rate_hz, n', [(10, 1000.0, 136901), (1, 1000.0, 5001),
                                               (7, 999.0, 3000), (3, 50.0, 10)])
def test_the_driver_s_time_and_gear_pass_is_numpy_s(every, rate_hz, n):
    """The driver's one pass over the rows for the time and gear columns against numpy's
    formulas (the grid's ``arange * every / rate``, the gear's astype), to the bit."""
    from vehicle_longdyn.driver.compiled import grid_columns
    gear_channel = np.random.default_rng(n).integers(0, 9, n).astype(np.float64)
    time_s, gear = np.full(n, np.nan), np.full(n, -1, dtype=np.int64)
    grid_columns(gear_channel, every, rate_hz, time_s, gear)
    want = np.arange(n, dtype=np.float64)
    want *= every
    want /= rate_hz
    np.testing.assert_array_equal(time_s.view(np.int64), want.view(np.int64))
    np.testing.assert_array_equal(gear, gear_channel.astype(np.int64))
    assert time_s[-1] == (n - 1) * every / rate_hz


@pytest.mark.parametrize('physics_rate_hz', [None, 1000.0])
def test_a_drive_s_result_is_result_from_rows_of_its_rows(physics_rate_hz):
    """The driver's result (time and gear from its own pass) equals result_from_rows of the
    same rows field by field, to the bit, and its arrays are writeable views of the one block,
    none sharing another's memory; a block off the grid gets the rows' own times, as
    result_from_rows gives them."""
    from vehicle_longdyn.driver.controller import rows_result
    run = vl.drive_cycle(vl.load_config('sedan'), _udds_start(60.0),
                         physics_rate_hz=physics_rate_hz)
    res = run.result
    block = np.stack([getattr(res, name).astype(np.float64)
                      for name in _block_fields()])
    block[0] = np.arange(block.shape[1]) * 10 * 1e-3      # the rows' own (noisy) n dt
    again = result_from_rows(block, RATE_HZ, res.energy, 10)
    for name in _block_fields() + ('gear',):
        got, want = getattr(res, name), getattr(again, name)
        assert got.dtype == want.dtype and np.array_equal(got, want), name
        assert got.flags.writeable
    arrays = [(f.name, getattr(res, f.name)) for f in dataclasses.fields(res)
              if isinstance(getattr(res, f.name), np.ndarray)]
    assert len(arrays) == K.N_OUT
    for i, (name, a) in enumerate(arrays):       # views of one block, none of another's
        for other, b in arrays[i + 1:]:
            assert not np.shares_memory(a, b), (name, other)
    # the block handed over: its time and gear channels become the result's
    off = block[:, 3:].copy()
    mine = rows_result(block, RATE_HZ, res.energy, 10)
    assert np.array_equal(mine.time_s, again.time_s) and np.array_equal(mine.gear, again.gear)
    assert mine.gear.dtype == np.int64 and np.shares_memory(mine.gear, block)
    assert np.shares_memory(mine.time_s, block[0])
    np.testing.assert_array_equal(rows_result(off, RATE_HZ, {}, 10).time_s,
                                  np.rint(off[0] * RATE_HZ) / RATE_HZ)


def _block_fields():
    """The result's fields in the block's channel order (kernel.record)."""
    return ('time_s', 'speed_m_per_s', 'wheel_speed_rad_per_s', 'tractive_force_n', 'slip',
            'engine_speed_rad_per_s', 'gear', 'distance_m', 'acceleration_m_per_s2',
            'front_wheel_speed_rad_per_s', 'rear_wheel_speed_rad_per_s', 'fuel_rate_g_per_s',
            'fuel_g', 'battery_power_w', 'battery_soc', 'front_slip', 'rear_slip',
            'front_tyre_force_n', 'rear_tyre_force_n', 'front_normal_load_n',
            'rear_normal_load_n')
