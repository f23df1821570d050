"""The rigid tyre: no slip, ``v = r w`` (the textbook model of Mashadi & Crolla 3.5-3.9).

The kernel runs a one-degree-of-freedom step for it (``kernel._rigid_step``); the force
functions exist so that the dispatch is total: no slip force, and no adhesion limit.
"""

import math

from vehicle_longdyn.physics.layout import jit_inline

NAME = 'rigid'
SLIPS = False       # the kernel's rigid step: wheels turn at v / r, no tyre force model


def pack(config, p, tab):
    """No parameters of its own."""


@jit_inline
def force_slope(p, slip, fz):
    """No slip force (the rigid step does not use it)."""
    return 0.0, 0.0


@jit_inline
def peak(p, fz):
    """Unlimited adhesion."""
    return math.inf


def check(config):
    """Nothing to check."""
