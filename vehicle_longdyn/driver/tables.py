"""The driver's tables of the vehicle: the source's torque over speed x throttle, its
full-load curve and the road load over speed (:func:`~vehicle_longdyn.driver.compiled.
pack_driver` packs them for the control law).

The source tables are a function of the source's own parameter slots, the packed tables and
the speed grid only, so :func:`source_tables` computes them once per distinct exact bits of
those (:class:`~vehicle_longdyn.physics.packed_tables.BitsCache`, the package's one
exact-bits cache) and hands each driver a copy of its own.
"""

import functools

import numpy as np

from vehicle_longdyn.physics import road_load
from vehicle_longdyn.physics.layout import jit, PARAMS
from vehicle_longdyn.physics.packed_tables import BitsCache
from vehicle_longdyn.physics.sources import (common, ELECTRIC_ID, full_load_torque, ice,
                                             source_torque)

THROTTLE_GRID = np.linspace(0.0, 1.0, 101)
N_SPEEDS = 131          # engine speed grid of the torque tables, 0..max speed
N_ROAD = 200            # vehicle speed grid of the road-load table


@jit
def fill_source_tables(p, tab, w_grid, thr_grid, torque, wot, log_factor):
    """Source torque over (speed, throttle) and the full-load torque over speed, N m
    (``log_factor``: scratch of the throttle grid's size).

    The engine's cells are :func:`~vehicle_longdyn.physics.sources.source_torque`'s numbers
    (:func:`~vehicle_longdyn.physics.sources.ice.torque`) without its work repeated per
    cell: the mt part-throttle factor of each throttle taken once per column, not once per
    cell, and the full-load table's segment of a speed found once per row
    (:func:`~vehicle_longdyn.physics.sources.ice.torque_from` from the last cell's segment:
    one segment holds the speed, so the same torque). 2.2x (mt) and 1.7x (linear) faster."""
    if p[common.KIND] == ELECTRIC_ID:
        for i in range(w_grid.shape[0]):
            w = w_grid[i]
            for j in range(thr_grid.shape[0]):
                torque[i, j] = source_torque(p, tab, thr_grid[j], 0.0, w, 0.0, 0.0)
            wot[i] = full_load_torque(p, tab, w)
        return
    mt = p[ice.PART_THROTTLE] == ice.MT
    for j in range(thr_grid.shape[0]):
        log_factor[j] = ice.mt_log_factor(p, thr_grid[j]) if mt else 0.0
    segment = -1
    for i in range(w_grid.shape[0]):
        w = w_grid[i]
        for j in range(thr_grid.shape[0]):
            t, segment = ice.torque_from(p, tab, thr_grid[j], w, log_factor[j], segment)
            torque[i, j] = t
        wot[i] = full_load_torque(p, tab, w)


def table_is_monotone(torque) -> bool:
    """True if every speed row of the torque table is non-decreasing in throttle (NaN: no)."""
    return bool(_rows_non_decreasing(np.ascontiguousarray(torque, dtype=np.float64)))


@jit
def _rows_non_decreasing(table):
    """``np.all(np.diff(table, axis=1) >= 0.0)`` of a 2-D table, in one pass that stops at
    the first step down (or NaN)."""
    for i in range(table.shape[0]):
        for j in range(table.shape[1] - 1):
            if not table[i, j + 1] - table[i, j] >= 0.0:
                return False
    return True


#: the parameter groups whose slots the source's torque reads (:func:`source_tables`)
SOURCE_SLOT_OWNERS = ('source', 'engine', 'motor')
#: source tables by their inputs' bits (:func:`source_tables`), the last few kept
SOURCE_TABLES = BitsCache(kept=8)


@functools.lru_cache(maxsize=1)
def source_slots() -> np.ndarray:
    """The indices of the packed parameters of :data:`SOURCE_SLOT_OWNERS` (asked with a
    packed config at hand: the layout is complete once the components pack one)."""
    return np.array([i for i, name in enumerate(PARAMS.names)
                     if name.split('.', 1)[0] in SOURCE_SLOT_OWNERS], dtype=np.int64)


def source_tables(p, tab, w_grid):
    """``(torque, wot, monotone)``: :func:`fill_source_tables` on ``w_grid`` x
    :data:`THROTTLE_GRID` and :func:`table_is_monotone` of its torque table.

    The tables are a function of the source's own parameter slots (:func:`source_slots`),
    the packed tables ``tab`` and the speed grid only (tested: no other slot moves a cell),
    so they are computed once per distinct bits of those (:data:`SOURCE_TABLES`) and copied
    from then on (a run of the same vehicle with another mass, 72 -> 8 us on FASTSim's
    Fusion); each call gets its own arrays."""
    def fill():
        torque = np.empty((w_grid.size, THROTTLE_GRID.size))
        wot = np.empty(w_grid.size)
        fill_source_tables(p, tab, w_grid, THROTTLE_GRID, torque, wot,
                           np.empty(THROTTLE_GRID.size))
        return torque, wot, table_is_monotone(torque)
    key = (p[source_slots()].tobytes(), tab.tobytes(), w_grid.tobytes(),
           THROTTLE_GRID.tobytes())
    torque, wot, monotone = SOURCE_TABLES.get(key, fill)
    return torque.copy(), wot.copy(), monotone


@jit
def fill_road_table(p, v_grid, road):
    """The road load at each speed of ``v_grid`` on a flat road, N (3.37)."""
    for i in range(v_grid.shape[0]):
        road[i] = road_load.total(p, v_grid[i], 0.0)
