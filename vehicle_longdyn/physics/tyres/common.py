"""Slots every tyre model shares: the model id, the road friction scale, the relaxation length.

The tyre models (``rigid``, ``magic_formula``, ``brush``) read ``friction_scale`` as a factor
on their peak force; ``relaxation_length`` belongs to the kernel's transient slip, which works
with any slip model.
"""

from vehicle_longdyn.physics.layout import PARAMS

MODEL, FRICTION_SCALE, RELAXATION_LENGTH = PARAMS.allocate(
    'tyre', 'model', 'friction_scale', 'relaxation_length')


def pack(config, p, tab):
    p[FRICTION_SCALE] = config.road.friction_scale
    p[RELAXATION_LENGTH] = config.tyre.relaxation_length_m
