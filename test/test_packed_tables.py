"""The tables of a config packed once per distinct inputs (physics/packed_tables.py, issue 13).

The oracle is the table builder itself, called without the memo: the memoized values must be
its numbers to the bit, for every input the memo has seen before or not, and a config must
pack to the same bits from a full cache and from an empty one.
"""

import json
import pathlib

import numpy as np
import pytest

import vehicle_longdyn as vl
from vehicle_longdyn.io.config import shipped_configs
from vehicle_longdyn.physics import battery, components, fuel, packed_tables
from vehicle_longdyn.physics.motor_loss import pack_loss_table
from vehicle_longdyn.physics.sources import ice

DATA = pathlib.Path(__file__).parent / 'data'
MEMOS = (fuel.packed_fuel_table, battery._packed_loss_table, ice.packed_wot_table)


def _config(name):
    if name in ('fusion', 'zoe'):
        return vl.config_from_flat(json.loads((DATA / f'fastsim_{name}.json').read_text()))
    return vl.load_config(name)


def _bits(values):
    return np.asarray(values, dtype=np.float64).view(np.int64)


@pytest.mark.parametrize('name', sorted(shipped_configs()) + ['fusion', 'zoe'])
def test_a_config_packs_to_the_same_bits_from_a_full_and_an_empty_cache(name):
    config = _config(name)
    warm = [components.pack(config) for _ in range(2)]
    for memo in MEMOS:
        memo.cache_clear()
    cold = components.pack(config)
    for p, tab in warm:
        assert np.array_equal(p.view(np.int64), cold[0].view(np.int64))
        assert np.array_equal(tab.view(np.int64), cold[1].view(np.int64))
    eng, mot = config.engine, config.motor
    # each memoized table is its builder's output to the bit
    assert np.array_equal(_bits(fuel.packed_fuel_table(
        eng.bsfc_speeds_rpm, eng.bsfc_torques_nm, eng.bsfc_g_per_kwh)), _bits(
        fuel.pack_fuel_table(eng.bsfc_speeds_rpm, eng.bsfc_torques_nm, eng.bsfc_g_per_kwh))) \
        if eng.bsfc_g_per_kwh else True
    if mot.efficiency:
        assert np.array_equal(
            _bits(battery._packed_loss_table(mot.efficiency_speeds_rpm,
                                             mot.efficiency_torques_nm, mot.efficiency)),
            _bits(pack_loss_table(mot.efficiency_speeds_rpm, mot.efficiency_torques_nm,
                                  mot.efficiency)))
    if eng.wot_speeds_rpm:
        x = np.asarray(eng.wot_speeds_rpm) * ice.RPM_TO_RAD_PER_S
        y = np.asarray(eng.wot_torques_nm)
        want = np.concatenate([x, y, ice.wot_cubic_coefficients(x, y)])
        assert np.array_equal(
            _bits(ice.packed_wot_table(eng.wot_speeds_rpm, eng.wot_torques_nm)), _bits(want))


def test_another_table_is_packed_again_and_the_last_ones_are_kept():
    config = _config('fusion')
    eng = config.engine
    bsfc = list(eng.bsfc_g_per_kwh)
    bsfc[40] *= 1.01
    other = vl.config_from_flat({'engine.bsfc_g_per_kwh': bsfc}, config)
    tab_a = components.pack(config)[1]
    tab_b = components.pack(other)[1]
    start = int(components.pack(config)[0][fuel.TABLE_OFF])
    want = fuel.pack_fuel_table(eng.bsfc_speeds_rpm, eng.bsfc_torques_nm, bsfc)
    assert np.array_equal(tab_b[start:start + want.size].view(np.int64), want.view(np.int64))
    assert not np.array_equal(tab_a, tab_b)
    for k in range(packed_tables.KEPT + 5):
        fuel.packed_fuel_table((1000.0, 2000.0), (10.0, 20.0), (300.0 + k, 310.0, 320.0, 330.0))
    assert fuel.packed_fuel_table.cache_size() == packed_tables.KEPT


def test_the_memo_keys_on_the_exact_bits():
    """-0.0 and 0.0 are other inputs; numbers of another type but the same float64 bits are
    the same; arguments that are not tuples or lists of numbers (a scalar, an array, a
    string in the table) run the builder unmemoized."""
    calls = []

    def signs(values):
        calls.append(values)
        return np.copysign(1.0, np.atleast_1d(np.asarray(values, dtype=float)))

    memo = packed_tables.exact_memo(signs)

    def call(*args):
        got = memo(*args)
        assert got.dtype == np.float64 and got.ndim == 1 and not got.flags.writeable
        return tuple(got)
    assert call((0.0, 2.0)) == (1.0, 1.0)
    assert call((-0.0, 2.0)) == (-1.0, 1.0)
    assert call((0.0, 2.0)) == (1.0, 1.0) and len(calls) == 2
    assert call((0, 2)) == (1.0, 1.0) and len(calls) == 2       # ints: the same float64 bits
    assert call(3.0) == (1.0,) and call(3.0) == (1.0,) and len(calls) == 4
    assert call(np.array([-0.0])) == (-1.0,) and len(calls) == 5
    with pytest.raises(ValueError):
        memo(('x', 1.0))
    with pytest.raises(ValueError):            # the stored values stay as they were built
        memo((0.0, 2.0))[0] = 5.0
    assert call((0.0, 2.0)) == (1.0, 1.0) and len(calls) == 6      # (the str ran it)


def test_the_packed_tables_are_numpy_s_conversion_of_the_numbers_in_order():
    """components.Tables against the list it replaced: numbers, numpy scalars, ints,
    generators and float64 arrays (read-only ones too) in any order, -0.0 and a NaN's bits
    kept; the array is new memory each time."""
    nan = np.frombuffer(np.int64(0x7ff8000000000123).tobytes(), dtype=np.float64)[0]
    frozen = np.array([4.0, -0.0, nan])
    frozen.flags.writeable = False
    pieces = [[1.0, 2], (np.float64(3.5), -0.0), frozen, (x * 0.5 for x in range(3)),
              np.arange(3.0), [], np.array([7.0]), [np.int64(8), True]]
    tables, plain = components.Tables(), []
    for piece in pieces:
        piece = list(piece) if not isinstance(piece, (list, tuple, np.ndarray)) else piece
        tables.extend(piece)
        plain.extend(piece)
        assert len(tables) == len(plain)
    got, want = tables.array(), np.asarray(plain, dtype=np.float64)
    assert got.dtype == np.float64 and got.flags.writeable and got.flags.c_contiguous
    assert got.tobytes() == want.tobytes()
    assert not np.shares_memory(got, frozen) and tables.array() is not got
    assert components.Tables().array().shape == (0,)


def test_the_bits_cache_builds_once_per_key_and_keeps_the_last_ones():
    """A key built once, then served; past ``kept`` keys the oldest goes first (built
    again when asked); ``kept`` must be a whole number >= 1, named in one line."""
    built = []

    def builder(key):
        def build():
            built.append(key)
            return ('value', key)
        return build

    cache = packed_tables.BitsCache(kept=3)
    assert cache.get(b'a', builder(b'a')) == ('value', b'a')
    assert cache.get(b'a', builder(b'a')) == ('value', b'a') and built == [b'a']
    for key in (b'b', b'c', b'd'):
        cache.get(key, builder(key))
    assert len(cache) == 3 and built == [b'a', b'b', b'c', b'd']
    cache.get(b'b', builder(b'b'))                  # still kept
    assert built == [b'a', b'b', b'c', b'd']
    cache.get(b'a', builder(b'a'))                  # dropped first: built again
    assert built == [b'a', b'b', b'c', b'd', b'a']
    cache.clear()
    assert len(cache) == 0
    for bad in (0, -1, 2.0, True, None):
        with pytest.raises(ValueError, match=r'^kept = .* is invalid: allowed an integer >= 1$'):
            packed_tables.BitsCache(kept=bad)


def test_the_bits_cache_stores_none_and_a_rebuilt_key_drops_no_other():
    """``None`` is a value like any other (built once, then served), and a key stored again
    (two threads that both missed it build it both) replaces its own value without dropping
    another key's, even when the cache is full."""
    calls = []

    def none():
        calls.append(1)
        return None

    cache = packed_tables.BitsCache(kept=2)
    assert cache.get(b'n', none) is None and cache.get(b'n', none) is None
    assert calls == [1]
    cache.get(b'x', lambda: 'x')
    assert len(cache) == 2
    # the race, in one thread: a miss of b'x' builds while another build stores it first
    order = []

    def slow_x():
        cache.get(b'x', lambda: 'x, stored first')      # the other thread's store
        order.append('built')
        return 'x, second'

    cache.clear()
    cache.get(b'n', none)
    cache.get(b'y', lambda: 'y')
    cache._values.pop(b'y')                               # b'x' missing, b'n' kept
    assert cache.get(b'x', slow_x) == 'x, second' and order == ['built']
    assert cache.get(b'n', none) is None and len(calls) == 2     # b'n' not dropped for b'x'
    assert cache.get(b'x', lambda: 'rebuilt') == 'x, second'


def test_a_forked_child_does_not_inherit_a_held_cache_lock():
    """A fork while another thread stores a value (the cache's lock held) leaves the child a
    lock of its own: its next ``get`` returns (before, it waited forever on the copied lock).
    The child reports by its exit status; an alarm ends it if it hangs."""
    from conftest import forked_child_status
    cache = packed_tables.BitsCache(kept=2)
    cache.get(b'a', lambda: 'a')

    def child():
        return cache.get(b'a', lambda: 'built') == 'a' and cache.get(b'b', lambda: 'b') == 'b'

    # "another thread" storing a value
    assert forked_child_status(cache._lock, child) == 0
