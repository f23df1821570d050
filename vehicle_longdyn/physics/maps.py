"""Load-time checks of the tables the energy components read (maps over two axes, curves):
the engine BSFC map, the motor efficiency map and the battery OCV curve (plain numpy, so a
config validates without loading the compiled kernel).

Every check raises :class:`~vehicle_longdyn.physics.params.ParameterError` with one line naming
the parameter, the offending value and what is allowed, e.g.::

    engine.bsfc_speeds_rpm = 3000 at index 2 is invalid: allowed strictly increasing values
    (previous 3500)
"""

from __future__ import annotations

import math

import numpy as np

from vehicle_longdyn.physics.errors import fail as _fail, ParameterError


def _range_text(lo, hi, unit, lo_open=False):
    parts = []
    if lo is not None:
        parts.append(('> ' if lo_open else '>= ') + f'{lo:g}')
    if hi is not None:
        parts.append(f'<= {hi:g}')
    return ' and '.join(parts) + (f' {unit}' if unit else '')


def _number(name, x, i):
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise ParameterError(f'{name} = {x!r} at index {i} is invalid: allowed finite numbers')
    return float(x)


def check_axis(name, values, *, lo=None, hi=None, unit='', lo_open=False, min_len=2):
    """A breakpoint axis: at least ``min_len`` finite values in range, strictly increasing."""
    values = tuple(values)
    if len(values) < min_len:
        raise ParameterError(f'{name} = {list(values)!r} is invalid: allowed at least {min_len} '
                             'breakpoints')
    prev = None
    for i, x in enumerate(values):
        x = _number(name, x, i)
        if (lo is not None and (x < lo or (lo_open and x <= lo))) or \
                (hi is not None and x > hi):
            raise ParameterError(f'{name} = {x:g} at index {i} is out of range: allowed '
                                 f'{_range_text(lo, hi, unit, lo_open)}')
        if prev is not None and x <= prev:
            raise ParameterError(f'{name} = {x:g} at index {i} is invalid: allowed strictly '
                                 f'increasing values (previous {prev:g})')
        prev = x


def check_values(name, values, n_rows, n_cols, *, lo=None, hi=None, unit='', lo_open=False,
                 layout='row-major'):
    """Map values: ``n_rows * n_cols`` finite numbers in range (``layout`` names the order)."""
    values = tuple(values)
    if len(values) != n_rows * n_cols:
        raise ParameterError(f'{name} has {len(values)} values: allowed {n_rows} x {n_cols} = '
                             f'{n_rows * n_cols} ({layout})')
    for k, x in enumerate(values):
        x = _number(name, x, k)
        if (lo is not None and (x < lo or (lo_open and x <= lo))) or \
                (hi is not None and x > hi):
            where = f'index {k}' if n_rows == 1 else '[{}][{}]'.format(*divmod(k, n_cols))
            raise ParameterError(f'{name} = {x:g} at {where} is out of range: allowed '
                                 f'{_range_text(lo, hi, unit, lo_open)}')


def check_curve(name_x, xs, name_y, ys, *, x_lo=None, x_hi=None, x_unit='', y_lo=None,
                y_hi=None, y_unit='', y_lo_open=False):
    """A curve y(x): a strictly increasing x axis and as many y values, each in range."""
    check_axis(name_x, xs, lo=x_lo, hi=x_hi, unit=x_unit)
    check_values(name_y, ys, 1, len(tuple(xs)), lo=y_lo, hi=y_hi, unit=y_unit,
                 lo_open=y_lo_open, layout=f'one per {name_x} breakpoint')


def check_bsfc_map(speeds_rpm, torques_nm, bsfc_g_per_kwh, wot_nm, idle_rpm: float,
                   max_rpm: float) -> None:
    """Load-time check of an engine BSFC map; one-line :class:`ParameterError` on failure.

    ``wot_nm(rpm)`` is the full-load curve (vectorised over an array of rpm): the map must
    cover it, speeds from idle to the
    maximum speed and torques up to the full-load torque at every speed.
    """
    check_axis('engine.bsfc_speeds_rpm', speeds_rpm, lo=0.0, hi=30000.0, unit='rpm')
    check_axis('engine.bsfc_torques_nm', torques_nm, lo=0.0, hi=1e5, unit='N·m',
               lo_open=True)
    check_values('engine.bsfc_g_per_kwh', bsfc_g_per_kwh, len(speeds_rpm), len(torques_nm),
                 lo=0.0, hi=1e5, unit='g/kWh', lo_open=True,
                 layout='row-major [speed][torque]')
    if speeds_rpm[0] > idle_rpm or speeds_rpm[-1] < max_rpm:
        _fail('engine.bsfc_speeds_rpm', f'{speeds_rpm[0]:g}..{speeds_rpm[-1]:g}',
              f'a range covering engine.idle_rpm..engine.max_rpm ({idle_rpm:g}..{max_rpm:g}) '
              'rpm')
    rpm = np.append(np.arange(idle_rpm, max_rpm, 1.0), max_rpm)   # every rpm
    wot = np.asarray(wot_nm(rpm), dtype=float)
    worst = int(np.argmax(wot))
    if wot[worst] > torques_nm[-1] * (1.0 + 1e-9):
        _fail('engine.bsfc_torques_nm', f'max {torques_nm[-1]:g}',
              f'a range up to the full-load torque ({wot[worst]:.1f} N·m at '
              f'{rpm[worst]:.0f} rpm): the map must cover the WOT curve')


def check_efficiency_map(speeds_rpm, torques_nm, efficiency, max_torque_nm, max_rpm,
                         regen: bool) -> None:
    """Load-time check of a motor efficiency map; must cover the envelope (and regen)."""
    check_axis('motor.efficiency_speeds_rpm', speeds_rpm, lo=0.0, hi=50000.0, unit='rpm')
    check_axis('motor.efficiency_torques_nm', torques_nm, lo=-1e5, hi=1e5, unit='N·m')
    # >= 0.01 like every efficiency of the package: 5e-324 made the loss P (1/eta - 1) inf
    check_values('motor.efficiency', efficiency, len(speeds_rpm), len(torques_nm), lo=0.01,
                 hi=1.0, layout='row-major [speed][torque]')
    if speeds_rpm[0] > 0.0 or speeds_rpm[-1] < max_rpm:
        _fail('motor.efficiency_speeds_rpm', f'{speeds_rpm[0]:g}..{speeds_rpm[-1]:g}',
              f'a range covering 0..motor.max_rpm ({max_rpm:g}) rpm')
    low = -max_torque_nm if regen else 0.0
    if torques_nm[0] > low or torques_nm[-1] < max_torque_nm:
        _fail('motor.efficiency_torques_nm', f'{torques_nm[0]:g}..{torques_nm[-1]:g}',
              f'a range covering {low:g}..{max_torque_nm:g} N·m (the motor envelope'
              + (', both quadrants with motor.regen)' if regen else ')'))


def check_ocv_curve(soc, ocv_v) -> None:
    """Load-time check of the OCV table (SOC 0..1 increasing, voltages >= 1 V: 5e-324 V
    made the current of a power P / V_oc infinite)."""
    check_curve('battery.ocv_soc', soc, 'battery.ocv_v', ocv_v, x_lo=0.0, x_hi=1.0,
                y_lo=1.0, y_hi=2000.0, y_unit='V')


def _pchip_end(h0, h1, m0, m1):
    """The end slope of a PCHIP curve: the one-sided three-point estimate, shape-preserving."""
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(d) > 3.0 * abs(m0):
        return 3.0 * m0
    return d


def pchip_slopes(x, y) -> np.ndarray:
    """The slopes dy/dx at the breakpoints of the monotone cubic (PCHIP, Fritsch-Carlson) of
    ``(x, y)``, as scipy's ``PchipInterpolator(x, y).derivative()(x)`` gives them, to the bit:
    0 at a local extremum or beside a flat segment, else the weighted harmonic mean of the
    neighbouring secants; the ends by the one-sided three-point estimate; the last value is
    the derivative of the last segment's cubic evaluated at its right end, as scipy evaluates
    it there. Plain numpy, so packing a config does not load scipy."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    h = x[1:] - x[:-1]
    m = (y[1:] - y[:-1]) / h
    d = np.empty_like(y)
    if y.size == 2:
        d[:] = m[0]
    else:
        w1 = 2.0 * h[1:] + h[:-1]
        w2 = h[1:] + 2.0 * h[:-1]
        flat = (np.sign(m[1:]) != np.sign(m[:-1])) | (m[1:] == 0.0) | (m[:-1] == 0.0)
        with np.errstate(divide='ignore', invalid='ignore'):
            mean = (w1 / m[:-1] + w2 / m[1:]) / (w1 + w2)
            d[1:-1] = np.where(flat, 0.0, 1.0 / mean)
        d[0] = _pchip_end(h[0], h[1], m[0], m[1])
        d[-1] = _pchip_end(h[-1], h[-2], m[-1], m[-2])
    # the cubic of the last segment (scipy's CubicHermiteSpline coefficients), its derivative
    # 3 c0 s^2 + 2 c1 s + c2 summed in scipy's order at s = h
    t = (d[-2] + d[-1] - 2.0 * m[-1]) / h[-1]
    c0 = t / h[-1]
    c1 = (m[-1] - d[-2]) / h[-1] - t
    s = h[-1]
    out = d.copy()
    out[-1] = d[-2] * 1.0 * 1.0 + (c1 * 2.0) * s * 1.0 + (c0 * 3.0) * (s * s) * 1.0
    return out


def pchip_curve(x, y, at) -> np.ndarray:
    """The PCHIP curve of ``(x, y)`` at the points ``at`` (held at its end values outside
    ``x``), in the kernel's Hermite form (``sources.ice.wot_torque``); equal to scipy's
    ``PchipInterpolator`` to round-off."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    d = pchip_slopes(x, y)
    w = np.clip(np.asarray(at, dtype=np.float64), x[0], x[-1])
    i = np.clip(np.searchsorted(x, w, side='right') - 1, 0, x.size - 2)
    h = x[i + 1] - x[i]
    u = (w - x[i]) / h
    h00 = (1.0 + 2.0 * u) * (1.0 - u) ** 2
    h10 = u * (1.0 - u) ** 2
    h01 = u * u * (3.0 - 2.0 * u)
    h11 = u * u * (u - 1.0)
    return h00 * y[i] + h10 * h * d[i] + h01 * y[i + 1] + h11 * h * d[i + 1]
