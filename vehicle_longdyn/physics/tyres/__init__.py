"""Tyre models: the registry and the one dispatch point of the kernel.

A tyre model is a module with ``NAME`` (the ``tyre.model`` value), ``SLIPS`` (False only for
the rigid tyre, which the kernel steps without slip), ``pack(config, p, tab)`` (fills the slots
it allocated from :data:`~vehicle_longdyn.physics.layout.PARAMS`), ``check(config)`` (refuses
parameter combinations that break it, one line), and two compiled functions of ONE tyre:
``force_slope(p, slip, fz) -> (F, dF/dS)`` and ``peak(p, fz) -> F_max``.

:data:`MODELS` is the registry: the model id packed into the parameter vector is the
position in it. numba cannot call through a table of functions without losing the speed of
inlined calls, so :func:`tyre_force_slope` and :func:`tyre_peak` branch over the ids, right
here next to the registry; ``test/test_tyre_models.py`` checks that every registered model is
reached. An axle of ``n`` tyres applies ``n F(S, Fz_axle / n)`` (:func:`axle_force_slope`,
:func:`axle_peak`): the coefficients describe one tyre.
"""

from vehicle_longdyn.physics.layout import jit_inline
from vehicle_longdyn.physics.tyres import brush, common, magic_formula, rigid

MODELS = (rigid, magic_formula, brush)
NAMES = tuple(m.NAME for m in MODELS)
MODEL_IDS = {m.NAME: float(i) for i, m in enumerate(MODELS)}
RIGID_ID = MODEL_IDS[rigid.NAME]
_MF = MODEL_IDS[magic_formula.NAME]
_BRUSH = MODEL_IDS[brush.NAME]


def model_of(config):
    """The registered module of ``config.tyre.model``."""
    return MODELS[int(MODEL_IDS[config.tyre.model])]


def pack(config, p, tab):
    common.pack(config, p, tab)
    p[common.MODEL] = MODEL_IDS[config.tyre.model]
    for model in MODELS:
        model.pack(config, p, tab)


@jit_inline
def tyre_force_slope(p, slip, fz):
    """Force (N) and slope dF/dS of one tyre of the packed model."""
    model = p[common.MODEL]
    if model == _MF:
        return magic_formula.force_slope(p, slip, fz)
    if model == _BRUSH:
        return brush.force_slope(p, slip, fz)
    return rigid.force_slope(p, slip, fz)


@jit_inline
def tyre_peak(p, fz):
    """Peak force of one tyre of the packed model, N."""
    model = p[common.MODEL]
    if model == _MF:
        return magic_formula.peak(p, fz)
    if model == _BRUSH:
        return brush.peak(p, fz)
    return rigid.peak(p, fz)


@jit_inline
def tyre_load(fz_axle, n_tyres):
    """``fz_axle / n_tyres``, the load of one tyre, N: two tyres (every shipped axle) as the
    product with 0.5, the same number to the bit (halving is exact in binary floating point:
    both round the exact half) without a division on the step's critical path (issue 13)."""
    if n_tyres == 2.0:
        return fz_axle * 0.5
    return fz_axle / n_tyres


@jit_inline
def axle_force_slope(p, slip, fz_axle, n_tyres):
    """Force and slope of an axle of ``n_tyres`` tyres sharing the load ``fz_axle``."""
    f, k = tyre_force_slope(p, slip, tyre_load(fz_axle, n_tyres))
    return n_tyres * f, n_tyres * k


@jit_inline
def axle_pair_force_slope(p, slip_f, fz_axle_f, n_f, slip_r, fz_axle_r, n_r):
    """:func:`axle_force_slope` of the front and the rear axle, ``(F_f, k_f, F_r, k_r)``: the
    Magic Formula's two axles interleaved (:func:`magic_formula.force_slope_pair`, the same
    numbers), any other model one axle after the other."""
    fz_f = tyre_load(fz_axle_f, n_f)
    fz_r = tyre_load(fz_axle_r, n_r)
    if p[common.MODEL] == _MF:
        f_f, k_f, f_r, k_r = magic_formula.force_slope_pair(p, slip_f, fz_f, slip_r, fz_r)
    else:
        f_f, k_f = tyre_force_slope(p, slip_f, fz_f)
        f_r, k_r = tyre_force_slope(p, slip_r, fz_r)
    return n_f * f_f, n_f * k_f, n_r * f_r, n_r * k_r


@jit_inline
def axle_peak(p, fz_axle, n_tyres):
    """Peak force of an axle of ``n_tyres`` tyres, N."""
    return n_tyres * tyre_peak(p, tyre_load(fz_axle, n_tyres))
