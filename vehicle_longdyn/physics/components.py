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
    tab = []
    for component in COMPONENTS:
        component.pack(config, p, tab)
    if tyres.model_of(config).SLIPS:
        # with their own slip, wheel groups need some inertia: floor, used consistently
        p[vehicle.INERTIA_FRONT] = max(p[vehicle.INERTIA_FRONT], vehicle.J_MIN)
        p[vehicle.INERTIA_REAR] = max(p[vehicle.INERTIA_REAR], vehicle.J_MIN)
    return p, np.asarray(tab, dtype=np.float64)
