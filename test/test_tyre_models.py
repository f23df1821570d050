"""Tyre models behind the registry: the dispatch reaches each one, the brush model against its
closed forms (Pacejka's parabolic-pressure brush model), the per-tyre split of an axle.

Oracles are written out here by hand (the brush polynomial, the Magic Formula), never the
functions under test.
"""

import cmath
import math
import pathlib

import numpy as np
import pytest

from vehicle_longdyn.io.config import config_from_flat, load_config
from vehicle_longdyn.physics import tyres
from vehicle_longdyn.physics.model import (axle_peak_force_n, axle_tyre_force_n, pack,
                                           tyre_force_n, tyre_peak_force_n)
from vehicle_longdyn.physics.params import Tyre


def cfg(**flat):
    base = load_config(str(pathlib.Path(__file__).resolve().parents[1] / 'config' / 'sedan.yaml'))
    return config_from_flat(flat, base) if flat else base


def brush_config(mu=0.9, c=25.0, friction=1.0):
    return cfg(**{'tyre.model': 'brush', 'tyre.brush_mu': mu, 'tyre.brush_slip_stiffness': c,
                  'road.friction_scale': friction})


# ---- the registry ----------------------------------------------------------------------
def test_every_registered_model_is_a_choice_and_reached_by_the_dispatch():
    names = [f.metadata['choices'] for f in Tyre.param_fields() if f.name == 'model'][0]
    assert tuple(names) == tyres.NAMES == tuple(m.NAME for m in tyres.MODELS)
    for model in tyres.MODELS:
        p, _ = pack(cfg(**{'tyre.model': model.NAME}))
        for slip in (-1.0, -0.3, -0.02, 0.0, 0.01, 0.08, 0.5, 1.0):
            for fz in (0.0, 1500.0, 4000.0):
                assert tyres.tyre_force_slope(p, slip, fz) == model.force_slope(p, slip, fz)
                assert tyres.tyre_peak(p, fz) == model.peak(p, fz)


# ---- brush model closed forms ----------------------------------------------------------
@pytest.mark.parametrize('fz', [800.0, 3500.0, 9000.0])
@pytest.mark.parametrize('mu, c, friction', [(0.9, 25.0, 1.0), (1.1, 40.0, 0.5)])
def test_brush_model_closed_forms(fz, mu, c, friction):
    config = brush_config(mu, c, friction)
    p, _ = pack(config)
    mu_eff = mu * friction
    c_x = c * fz                                 # slip stiffness of the tyre, N per unit slip
    sigma_sl = 3.0 * mu_eff * fz / c_x           # full sliding from here on
    force = lambda s: tyres.tyre_force_slope(p, s, fz)[0]   # noqa: E731
    slope = lambda s: tyres.tyre_force_slope(p, s, fz)[1]   # noqa: E731
    # slope C_x at zero slip, by a central difference (curvature error theta h) and as returned
    h = 1e-9
    assert abs((force(h) - force(-h)) / (2 * h) - c_x) / c_x < 1e-6
    assert abs(slope(0.0) - c_x) / c_x < 1e-12
    # 0.875 mu Fz at half the sliding slip: C_x s (1 - 1/2 + 1/12) with s = sigma_sl / 2
    assert abs(force(sigma_sl / 2) - 0.875 * mu_eff * fz) / (mu_eff * fz) < 1e-12
    # mu Fz with zero slope at sigma_sl, and mu Fz beyond
    assert abs(force(sigma_sl) - mu_eff * fz) / (mu_eff * fz) < 1e-12
    assert abs(slope(sigma_sl * (1 - 1e-9))) < 1e-6 * c_x
    for s in (1.01 * sigma_sl, 2 * sigma_sl, 1.0):
        assert force(s) == pytest.approx(mu_eff * fz, rel=1e-15)
        assert slope(s) == 0.0
    # braking: the kernel slip S = kappa, theoretical slip sigma = kappa / (1 + kappa)
    kappa = (-sigma_sl / 2) / (1 + sigma_sl / 2)            # gives sigma = -sigma_sl / 2
    assert abs(force(kappa) + 0.875 * mu_eff * fz) / (mu_eff * fz) < 1e-12
    assert force(-1.0) == -mu_eff * fz                      # locked wheel: full sliding
    assert tyres.tyre_peak(p, fz) == pytest.approx(mu_eff * fz, rel=1e-15)


def test_brush_slope_is_the_derivative_of_the_force_everywhere():
    p, _ = pack(brush_config())
    fz, h = 3000.0, 1e-7
    for s in np.concatenate([np.linspace(-0.6, -0.001, 23), np.linspace(0.001, 0.09, 23)]):
        f_hi = tyres.tyre_force_slope(p, s + h, fz)[0]
        f_lo = tyres.tyre_force_slope(p, s - h, fz)[0]
        k = tyres.tyre_force_slope(p, s, fz)[1]
        assert abs((f_hi - f_lo) / (2 * h) - k) <= 1e-5 * 25.0 * fz, s


# ---- an axle is n tyres sharing its load -----------------------------------------------
def _mf_by_hand(t, slip, fz_n, mu=1.0):
    """The Magic Formula of one tyre (Bakker, Nyborg & Pacejka 1987), written out."""
    fz = fz_n / 1000.0
    d = (t.mf_a1 * fz ** 2 + t.mf_a2 * fz) * mu
    b = (t.mf_a3 * fz ** 2 + t.mf_a4 * fz) * math.exp(-t.mf_a5 * fz) / (t.mf_c * d)
    e = t.mf_a6 * fz ** 2 + t.mf_a7 * fz + t.mf_a8
    x = 100.0 * slip
    phi = (1 - e) * x + e / b * math.atan(b * x)
    return d * math.sin(t.mf_c * math.atan(b * phi))


def _mf_complex(t, slip, fz_n, mu=1.0):
    """:func:`_mf_by_hand` in complex arithmetic, for the complex-step derivative."""
    fz = fz_n / 1000.0
    d = (t.mf_a1 * fz ** 2 + t.mf_a2 * fz) * mu
    b = (t.mf_a3 * fz ** 2 + t.mf_a4 * fz) * math.exp(-t.mf_a5 * fz) / (t.mf_c * d)
    e = t.mf_a6 * fz ** 2 + t.mf_a7 * fz + t.mf_a8
    x = 100.0 * slip
    phi = (1 - e) * x + e / b * cmath.atan(b * x)
    return d * cmath.sin(t.mf_c * cmath.atan(b * phi))


@pytest.mark.parametrize('flat', [
    {},                                                     # the sedan's tyre
    {'road.friction_scale': 0.3},                           # wet: D scaled, B = BCD / (C D)
    {'tyre.mf_c': 1.3, 'tyre.mf_a8': -0.8, 'tyre.mf_a5': 0.0},   # E < 0, no exp fall-off
    {'tyre.mf_c': 1.9, 'tyre.mf_a6': 0.0, 'tyre.mf_a7': 0.0, 'tyre.mf_a8': 0.9},
])
def test_magic_formula_force_and_slope_are_the_formula_by_hand(flat):
    """The compiled Magic Formula (written with B phi = (1 - E) B X + E atan(B X) and
    D C B = BCD, one division for the slope) against the textbook form by hand: the force
    to 1e-12, the slope to the complex-step derivative of the by-hand force (exact to
    rounding, no finite-difference error) at every slip sign, near zero, at and past the
    peak, and loads from light to heavy."""
    config = cfg(**flat)
    p, _ = pack(config)
    t = config.tyre
    mu = config.road.friction_scale
    h = 1e-30
    for fz in (400.0, 1500.0, 3531.6, 6000.0, 9000.0):
        scale = fz                  # forces are of order the load
        for slip in (-1.0, -0.4, -0.11, -0.02, -1e-5, 0.0, 1e-7, 0.003, 0.05, 0.1, 0.35, 1.0):
            f, k = tyres.tyre_force_slope(p, slip, fz)
            assert f == pytest.approx(_mf_by_hand(t, slip, fz, mu), rel=1e-12,
                                      abs=1e-12 * scale), (fz, slip)
            k_ref = _mf_complex(t, complex(slip, h), fz, mu).imag / h
            assert k == pytest.approx(k_ref, rel=1e-11, abs=1e-11 * 100.0 * scale), (fz, slip)


@pytest.mark.parametrize('per_axle', [(2, 2), (2, 4), (1, 1)])
def test_axle_force_and_peak_are_n_tyres_at_a_share_of_the_load(per_axle):
    config = cfg(**{'vehicle.tyres_per_axle': list(per_axle)})
    t = config.tyre
    for axle, n in zip(('front', 'rear'), per_axle):
        for slip in (-0.4, -0.05, 0.03, 0.11, 0.7):
            for load in (3000.0, 8000.0, 14000.0):
                expected = n * _mf_by_hand(t, slip, load / n)
                assert axle_tyre_force_n(config, axle, slip, load) \
                    == pytest.approx(expected, rel=1e-12)
            d_one = t.mf_a1 * (load / n / 1e3) ** 2 + t.mf_a2 * (load / n / 1e3)
            assert axle_peak_force_n(config, axle, load) == pytest.approx(n * d_one, rel=1e-12)
    assert tyre_force_n(config, 0.1, 3531.6) == pytest.approx(_mf_by_hand(t, 0.1, 3531.6))
    assert tyre_peak_force_n(config, 3531.6) < 1.1 * 3531.6


def test_tyres_per_axle_must_be_whole_numbers():
    with pytest.raises(ValueError, match=r'vehicle.tyres_per_axle = \[2.0, 2.5\] is invalid'):
        cfg(**{'vehicle.tyres_per_axle': [2, 2.5]})
    with pytest.raises(ValueError, match='vehicle.tyres_per_axle'):
        cfg(**{'vehicle.tyres_per_axle': [2]})
