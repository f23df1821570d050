"""Magic Formula tyre, one tyre (Mashadi & Crolla 3.13-3.16; Bakker, Nyborg & Pacejka 1987).

``F = D sin(C atan(B phi))``, ``phi = (1 - E) X + (E / B) atan(B X)``, ``X`` the slip in
percent; ``D = (a1 Fz^2 + a2 Fz) mu_road``, ``BCD = (a3 Fz^2 + a4 Fz) exp(-a5 Fz)``,
``E = a6 Fz^2 + a7 Fz + a8`` with ``Fz`` in kN per tyre. Parameters ``tyre.mf_*``.
"""

import math

import numpy as np

from vehicle_longdyn.physics.errors import fail
from vehicle_longdyn.physics.layout import jit_inline, PARAMS
from vehicle_longdyn.physics.tyres.common import FRICTION_SCALE

NAME = 'magic_formula'
SLIPS = True
# Largest slip stiffness per unit load C_x / Fz = 100 BCD / Fz (per unit slip) accepted: real
# tyres have 10-50; an exp(-a5 Fz) of exp(190) gave 1e86 and cancelled the body's inertia in
# the implicit step (a division by zero in the compiled kernel).
MAX_SLIP_STIFFNESS = 1000.0
A1, A2, A3, A4, A5, A6, A7, A8, SHAPE_C = PARAMS.allocate(
    'tyre.magic_formula', 'a1', 'a2', 'a3', 'a4', 'a5', 'a6', 'a7', 'a8', 'c')


def pack(config, p, tab):
    t = config.tyre
    (p[A1], p[A2], p[A3], p[A4], p[A5], p[A6], p[A7], p[A8]) = (
        t.mf_a1, t.mf_a2, t.mf_a3, t.mf_a4, t.mf_a5, t.mf_a6, t.mf_a7, t.mf_a8)
    p[SHAPE_C] = t.mf_c


BX_MAX = 1e100    # |B X| beyond this changes no bit of the force (atan is pi / 2 from 1e17)


@jit_inline
def force_slope(p, slip, fz):
    """Force of one tyre, N, and its slope dF/dS, at slip -1..1 and tyre load ``fz`` (N)."""
    valid, d, bcd, e, bx = _coefficients(p, slip, fz)
    if not valid:
        return 0.0, 0.0
    bphi = _b_phi(e, bx)
    return _force_slope_of(d, bcd, e, bx, bphi, _angle(p, bphi))


@jit_inline
def force_slope_pair(p, slip_a, fz_a, slip_b, fz_b):
    """:func:`force_slope` of two tyres (the step's two axles) at once, ``(F_a, dF_a/dS,
    F_b, dF_b/dS)``: the same operations on the same numbers, each stage of the formula
    taken for both tyres before the next, so the two chains of libm calls (exp, atan, atan,
    sincos: the step's longest path) overlap instead of following each other (issue 13:
    bench_physics 1.12x)."""
    valid_a, d_a, bcd_a, e_a, bx_a = _coefficients(p, slip_a, fz_a)
    valid_b, d_b, bcd_b, e_b, bx_b = _coefficients(p, slip_b, fz_b)
    bphi_a = _b_phi(e_a, bx_a)
    bphi_b = _b_phi(e_b, bx_b)
    angle_a = _angle(p, bphi_a)
    angle_b = _angle(p, bphi_b)
    f_a, k_a = _force_slope_of(d_a, bcd_a, e_a, bx_a, bphi_a, angle_a) if valid_a \
        else (0.0, 0.0)
    f_b, k_b = _force_slope_of(d_b, bcd_b, e_b, bx_b, bphi_b, angle_b) if valid_b \
        else (0.0, 0.0)
    return f_a, k_a, f_b, k_b


@jit_inline
def _coefficients(p, slip, fz):
    """The formula's first stage: ``(valid, D, BCD, E, B X)``; not valid (no force) without
    a load or a peak (then ``B X`` = 0, so the later stages take nothing long)."""
    if fz <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    fzk = fz * 0.001
    c = p[SHAPE_C]
    d0 = p[A1] * fzk * fzk + p[A2] * fzk
    if d0 <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    bcd = (p[A3] * fzk * fzk + p[A4] * fzk) * math.exp(-p[A5] * fzk)
    d = d0 * p[FRICTION_SCALE]
    b = bcd / (c * d)
    e = p[A6] * fzk * fzk + p[A7] * fzk + p[A8]
    # |B X| held within BX_MAX: with a peak far below the slope (B = BCD / CD of 1e181 under a
    # tyre load of 1e-24 N) q = 1 + (B X)^2 overflowed and the slope was inf / inf, a NaN that
    # took every state with it (the kernel fuzz); atan(B X) is pi / 2 to the last bit long
    # before, so the force is unchanged and the slope (~1 / (B X)^2) stays ~0
    bx = min(max(b * (100.0 * slip), -BX_MAX), BX_MAX)
    return True, d, bcd, e, bx


@jit_inline
def _b_phi(e, bx):
    """``B phi = (1 - E) B X + E atan(B X)``: no E / B (and D C B = BCD below: no division
    on the chain exp -> atan -> atan -> sincos)."""
    return (1.0 - e) * bx + e * math.atan(bx)


@jit_inline
def _angle(p, bphi):
    """``C atan(B phi)``."""
    return p[SHAPE_C] * math.atan(bphi)


@jit_inline
def _force_slope_of(d, bcd, e, bx, bphi, angle):
    """``(D sin(angle), dF/dS)``, ``dphi/dX = 1 - E + E / q``: one division for the slope."""
    q = 1.0 + bx * bx
    slope = 100.0 * bcd * math.cos(angle) * ((1.0 - e) * q + e) / (q * (1.0 + bphi * bphi))
    return d * math.sin(angle), slope


@jit_inline
def peak(p, fz):
    """Peak force D of one tyre (scaled by road friction) at tyre load ``fz``, N."""
    if fz <= 0.0:
        return 0.0
    fzk = fz / 1000.0
    return max(p[A1] * fzk * fzk + p[A2] * fzk, 0.0) * p[FRICTION_SCALE]


def check(config):
    """Refuse coefficients that break the formula at a load the vehicle can put on a tyre.

    The loads checked run up to the whole weight on one axle (full load transfer), shared by
    that axle's tyres. Inside that range D must stay > 0 (else the force would vanish or turn
    round), BCD > 0 (B = 0 divides by zero), the slip stiffness per unit load
    ``100 BCD / Fz <= MAX_SLIP_STIFFNESS`` and E <= 1 (the curve folds back).
    """
    t = config.tyre
    weight = config.vehicle.mass_kg * config.environment.gravity_m_per_s2
    for axle, n in zip(('front', 'rear'), config.vehicle.tyres_per_axle):
        fz_max = weight / n
        fz = np.linspace(fz_max / 4000.0, fz_max, 4000) / 1000.0        # kN
        d = t.mf_a1 * fz * fz + t.mf_a2 * fz
        if np.any(d <= 0.0):
            fail('vehicle.mass', config.vehicle.mass_kg,
                 f"a {axle}-axle tyre load within the Magic Formula's valid range "
                 f'{_d_range(t)} (here up to {fz_max:.0f} N: the weight on {n:g} tyres)')
        with np.errstate(over='ignore', invalid='ignore'):
            bcd = (t.mf_a3 * fz * fz + t.mf_a4 * fz) * np.exp(-t.mf_a5 * fz)
            stiffness = 0.1 * bcd / fz                  # 100 BCD / (1000 Fz_kN)
        if np.any(bcd <= 0.0):
            k = int(np.argmax(bcd <= 0.0))
            fail('tyre.mf_a4', t.mf_a4,
                 f'BCD = (a3 Fz^2 + a4 Fz) exp(-a5 Fz) > 0 at every tyre load up to '
                 f'{fz_max:.0f} N (the {axle} axle; BCD = {bcd[k]:.4g} at {fz[k] * 1e3:.0f} N)')
        if not np.all(stiffness <= MAX_SLIP_STIFFNESS):
            k = int(np.argmax(~(stiffness <= MAX_SLIP_STIFFNESS)))
            # named by the cause: a growing exp(-a5 Fz), else the polynomial (a3 Fz + a4)
            by_a5 = t.mf_a5 < 0.0 and -t.mf_a5 * fz[k] > math.log(10.0)
            fail('tyre.mf_a5' if by_a5 else 'tyre.mf_a4', t.mf_a5 if by_a5 else t.mf_a4,
                 f'a slip stiffness 100 BCD / Fz <= {MAX_SLIP_STIFFNESS:g} at every tyre load '
                 f'up to {fz_max:.0f} N (real tyres 10-50; the {axle} axle: '
                 f'{stiffness[k]:.4g} at {fz[k] * 1e3:.0f} N)')
        e = t.mf_a6 * fz * fz + t.mf_a7 * fz + t.mf_a8
        if np.any(e > 1.0):
            k = int(np.argmax(e > 1.0))
            fail('tyre.mf_a8', t.mf_a8,
                 f'E = a6 Fz^2 + a7 Fz + a8 <= 1 at every tyre load up to {fz_max:.0f} N '
                 f'(the {axle} axle; E = {e[k]:.4g} at {fz[k] * 1e3:.0f} N)')


def _d_range(t) -> str:
    """The tyre loads with D = a1 Fz^2 + a2 Fz > 0, as text."""
    if t.mf_a2 <= 0.0:
        return 'none (a2 <= 0)'
    if t.mf_a1 >= 0.0:
        return '> 0 N'
    return f'0..{-t.mf_a2 / t.mf_a1 * 1000.0:.0f} N'
