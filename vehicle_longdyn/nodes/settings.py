"""Which parameter sets each node declares (the sets themselves: ``io.node_settings``).

Pure Python (no rclpy), so the offline tools and the docs use it too:

* ``sim``: :data:`~vehicle_longdyn.io.config.VEHICLE_PARAMETERS` +
  :data:`~vehicle_longdyn.io.node_settings.SIM_SETTINGS` +
  :data:`~vehicle_longdyn.io.node_settings.SENSOR_SETTINGS` (``sensors.*``);
* ``coastdown``: :data:`~vehicle_longdyn.io.node_settings.COASTDOWN_SETTINGS` (and it tolerates
  the sim's names, so one ``/**`` params file can serve both nodes);
* ``cruise``: :data:`~vehicle_longdyn.io.node_settings.CRUISE_SETTINGS` (it tolerates the
  sim's and the coastdown's names; the vehicle comes from the sim's parameter services).
"""

from __future__ import annotations

from vehicle_longdyn.io.config import VEHICLE_PARAMETERS
from vehicle_longdyn.io.node_settings import (COASTDOWN_SETTINGS, CRUISE_SETTINGS,
                                              SENSOR_SETTINGS, SIM_SETTINGS)
from vehicle_longdyn.nodes.help import specs_of


SIM_PARAMETERS = (VEHICLE_PARAMETERS, SIM_SETTINGS, SENSOR_SETTINGS)
"""Everything the ``sim`` node declares, in reference order."""
COASTDOWN_PARAMETERS = (COASTDOWN_SETTINGS,)
"""What the ``coastdown`` node declares (it tolerates the sim's names in a shared file)."""
CRUISE_PARAMETERS = (CRUISE_SETTINGS,)
"""What the ``cruise`` node declares (it tolerates the sim's and the coastdown's names)."""


def sim_parameter_specs():
    """The sim's parameters as (name, default, metadata) triples (for --help and the docs)."""
    return specs_of(SIM_PARAMETERS)


__all__ = ['SIM_PARAMETERS', 'COASTDOWN_PARAMETERS', 'CRUISE_PARAMETERS',
           'sim_parameter_specs']
