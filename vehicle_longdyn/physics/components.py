"""The physics components in packing order, and :func:`pack` of a config for the kernel.

Importing this module imports every component, which fixes the slot layout of the packed
vectors (:mod:`~vehicle_longdyn.physics.layout`); the order below is the layout order.
"""

import numpy as np

# the import order below is the slot layout: first the components others read slots of
from vehicle_longdyn.physics import layout, road_load, vehicle  # noqa: I100
from vehicle_longdyn.physics import tyres  # noqa: I100
from vehicle_longdyn.physics import driveline, sources  # noqa: I100
from vehicle_longdyn.physics import brakes, gearbox  # noqa: I100
from vehicle_longdyn.physics import electrical  # noqa: I100
from vehicle_longdyn.physics import battery, fuel  # noqa: I100
from vehicle_longdyn.physics import actuators  # noqa: I100

COMPONENTS = (road_load, vehicle, tyres, sources, gearbox, driveline, brakes, electrical,
              fuel, battery, actuators)


def pack(config):
    """Config -> (p, tab) arrays for the kernel. All conversions to SI happen here."""
    p = np.zeros(layout.PARAMS.size)
    tab = Tables()
    for component in COMPONENTS:
        component.pack(config, p, tab)
    if tyres.model_of(config).SLIPS:
        # with their own slip, wheel groups need some inertia: floor, used consistently
        p[vehicle.INERTIA_FRONT] = max(p[vehicle.INERTIA_FRONT], vehicle.J_MIN)
        p[vehicle.INERTIA_REAR] = max(p[vehicle.INERTIA_REAR], vehicle.J_MIN)
    return p, tab.array()


class Tables:
    """The packed tables as the components append them: ``len`` and ``extend`` as the list
    they were (``np.asarray(list, float64)`` of it was :meth:`array`), float64 arrays (the
    memoized tables, :func:`~vehicle_longdyn.physics.packed_tables.exact_memo`) kept as they
    are and joined once. Written for speed: FASTSim's Fusion packs ~900 numbers, ~800 of them
    the fuel map's, which as a list of numpy scalars took 17 us of pack's ~100 to convert."""

    __slots__ = ('_chunks', '_numbers', '_size')

    def __init__(self):
        self._chunks = []        # float64 arrays, and lists of numbers in between
        self._numbers = []       # the list being extended
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def extend(self, values) -> None:
        if isinstance(values, np.ndarray) and values.dtype == np.float64 and values.ndim == 1:
            if self._numbers:
                self._chunks.append(self._numbers)
                self._numbers = []
            self._chunks.append(values)
            self._size += values.size
            return
        size = len(self._numbers)
        self._numbers.extend(values)
        self._size += len(self._numbers) - size

    def array(self) -> np.ndarray:
        """The tables as one new float64 array (each number as ``np.asarray`` converts it)."""
        parts = [np.asarray(chunk, dtype=np.float64) for chunk in self._chunks]
        parts.append(np.asarray(self._numbers, dtype=np.float64))
        return np.concatenate(parts)
