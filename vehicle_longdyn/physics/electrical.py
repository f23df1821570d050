"""Auxiliary electrical load (HVAC, accessories): a component shared by the sources.

Parameter group ``electrical``. The load ``aux_power_w`` is drawn from the battery of an
electric powertrain (:mod:`~vehicle_longdyn.physics.battery`), or from the engine through the
alternator, ``aux_power_w / alternator_efficiency`` of shaft power
(:mod:`~vehicle_longdyn.physics.fuel`). The energy it takes is the term ``aux`` (J).
"""

from vehicle_longdyn.physics.layout import PARAMS, STATE

AUX_W, ALTERNATOR_EFFICIENCY, AUX_SHAFT_W = PARAMS.allocate(
    'electrical', 'aux_power_w', 'alternator_efficiency', 'aux_shaft_power_w')
E_AUX = STATE.allocate('energy', 'aux')


def pack(config, p, tab):
    p[AUX_W] = config.electrical.aux_power_w
    p[ALTERNATOR_EFFICIENCY] = config.electrical.alternator_efficiency
    # the shaft power the engine gives the load, divided once per config, not in every step
    # (issue 13: the fuel booking's one division of two parameters; the same number)
    p[AUX_SHAFT_W] = p[AUX_W] / p[ALTERNATOR_EFFICIENCY]
