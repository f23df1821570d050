"""Brush tyre model with a parabolic pressure distribution, one tyre (Pacejka, ch. 3).

With the theoretical slip ``sigma = kappa / (1 + kappa)`` (``kappa`` the practical slip
``(r w - v) / v``), the slip stiffness ``C_x = c Fz`` and ``theta = C_x / (3 mu Fz)``::

    F = C_x sigma (1 - theta |sigma| + theta^2 sigma^2 / 3)   |sigma| <= sigma_sl = 1 / theta
    F = mu Fz sgn(sigma)                                       beyond (full sliding)

so the slope at zero slip is ``C_x``, the force at ``sigma_sl / 2`` is ``0.875 mu Fz`` and at
``sigma_sl = 3 mu Fz / C_x`` it reaches ``mu Fz`` with zero slope. ``mu`` is
``tyre.brush_mu`` times ``road.friction_scale``; ``c`` is ``tyre.brush_slip_stiffness``.

The kernel's slip ``S`` (3.10-3.11) is ``(r w - v) / (r w)`` in traction, which is ``sigma``
itself, and ``(r w - v) / v`` braking, which is ``kappa``: so ``sigma = S`` for ``S >= 0`` and
``S / (1 + S)`` below (``-inf`` for a locked wheel, full sliding).
"""

from vehicle_longdyn.physics.layout import jit_inline, PARAMS
from vehicle_longdyn.physics.tyres.common import FRICTION_SCALE

NAME = 'brush'
SLIPS = True
MU, STIFFNESS = PARAMS.allocate('tyre.brush', 'mu', 'slip_stiffness')


def pack(config, p, tab):
    p[MU] = config.tyre.brush_mu
    p[STIFFNESS] = config.tyre.brush_slip_stiffness


@jit_inline
def force_sigma(mu, c, sigma, fz):
    """Force and slope dF/dsigma of one tyre at theoretical slip ``sigma``, N."""
    a = abs(sigma)
    if c * a >= 3.0 * mu:
        # full sliding from sigma_sl = 3 mu / c on (compared without dividing by mu, which
        # may be as small as the friction range allows)
        return (mu * fz if sigma > 0.0 else -mu * fz), 0.0
    ta = c * a / (3.0 * mu)                  # theta |sigma| < 1, theta = C_x / (3 mu Fz)
    q = 1.0 - ta
    force = c * fz * sigma * (1.0 - ta + ta * ta / 3.0)
    return force, c * fz * q * q


@jit_inline
def force_slope(p, slip, fz):
    """Force of one tyre, N, and its slope dF/dS, at the kernel's slip ``S`` and load ``fz``."""
    if fz <= 0.0:
        return 0.0, 0.0
    mu = p[MU] * p[FRICTION_SCALE]
    c = p[STIFFNESS]
    if slip >= 0.0:
        return force_sigma(mu, c, slip, fz)
    den = 1.0 + slip
    if den <= 1e-12:
        return -mu * fz, 0.0                 # locked wheel: full sliding
    f, k = force_sigma(mu, c, slip / den, fz)
    return f, k / (den * den)                # d sigma / dS = 1 / (1 + S)^2


@jit_inline
def peak(p, fz):
    """Peak force mu Fz of one tyre, N."""
    if fz <= 0.0:
        return 0.0
    return p[MU] * p[FRICTION_SCALE] * fz


def check(config):
    """Nothing beyond the field ranges."""
