"""Engine fuel: fuel properties, the BSFC map and the Willans line, cut-off and idle flow.

Fuel properties (:data:`FUELS`)
-------------------------------
Lower heating value and CO2 per unit of energy are the IPCC defaults (2006 IPCC Guidelines for
National Greenhouse Gas Inventories, vol. 2 ch. 1, table 1.2 net calorific values and table
1.4 CO2 emission factors): motor gasoline 44.3 MJ/kg and 69 300 kg CO2/TJ, gas/diesel oil
43.0 MJ/kg and 74 100 kg CO2/TJ.  Densities at 15 degC are the middle of the ranges of the
European fuel standards (EN 228 petrol 720-775 kg/m^3, EN 590 diesel 820-845 kg/m^3).
CO2 per litre follows: ``density * LHV * CO2/MJ`` = 2.295 kg/L petrol, 2.653 kg/L diesel
(US EPA, 40 CFR 600.113, gives 2.35 and 2.69 kg/L for US fuels; the difference is the fuels).

Fuel mass flow ``mdot`` (g/s) at engine speed ``w`` (rad/s), torque ``T`` (N m), throttle
------------------------------------------------------------------------------------------
* Overrun cut-off: closed throttle (``throttle <= 0``) at or above ``fuel_cutoff_rpm``
  (> 0): ``mdot = 0``.
* Idle: closed throttle below the cut-off speed: ``mdot = idle_fuel_g_per_s``.
* Open throttle, with ``T+ = max(T, 0)`` (a fired engine delivering no net torque still burns
  its zero-load fuel):

  - ``bsfc_map``: the map ``BSFC_ij`` (g/kWh) over speeds ``w_i`` x torques ``T_j > 0`` is
    turned once into fuel flow at the breakpoints ``mdot_ij = BSFC_ij T_j w_i / 3.6e6``
    (g/s), a zero-torque column is added by extending each speed's first two torque points
    linearly to ``T = 0`` (the local Willans line; clamped >= 0), and ``mdot(w, T+)`` is
    interpolated **bilinearly** in (w, T) on that grid, clamped to the grid's edges.
    Interpolating the flow, not the BSFC, keeps the map finite towards zero load, and a
    constant BSFC gives exactly ``mdot = BSFC T w / 3.6e6`` everywhere on the map.
  - ``willans``: ``mdot = (T+ w + T_f w + P_0) / (e LHV)`` (the Willans line: fuel power
    linear in brake power, indicated efficiency ``e``, friction torque ``T_f``, offset
    ``P_0``), ``* 1000`` for g/s.
  - ``none``: no fuel (``mdot = 0``).

The tank side of the energy balance: fuel chemical power ``mdot LHV``; engine loss
= fuel chemical power - engine work ``T w`` (friction, heat and exhaust), booked per step.
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from vehicle_longdyn.interfaces import RPM_TO_RAD_PER_S
from vehicle_longdyn.physics import electrical as EL
from vehicle_longdyn.physics.state import W_STILL
from vehicle_longdyn.physics.layout import jit, jit_inline, PARAMS, STATE
from vehicle_longdyn.physics.packed_tables import exact_memo

G_PER_KWH_TO_G_PER_J = 1.0 / 3.6e6
FUEL_MODELS = ('none', 'bsfc_map', 'willans')
FUEL_MODEL_CODE = {'none': 0.0, 'bsfc_map': 1.0, 'willans': 2.0}


@dataclass(frozen=True)
class FuelProperties:
    """One fuel: density at 15 degC, lower heating value, CO2 per litre burnt."""

    density_kg_per_l: float
    lhv_j_per_kg: float
    co2_g_per_l: float

    @property
    def co2_g_per_g(self) -> float:
        return self.co2_g_per_l / (1000.0 * self.density_kg_per_l)


def _fuel(density_kg_per_l, lhv_mj_per_kg, co2_kg_per_tj):
    co2_g_per_l = density_kg_per_l * lhv_mj_per_kg * co2_kg_per_tj / 1000.0   # kg/TJ = g/GJ
    return FuelProperties(density_kg_per_l, lhv_mj_per_kg * 1e6, co2_g_per_l)


FUELS = {
    'petrol': _fuel(0.7475, 44.3, 69300.0),   # IPCC 2006 t1.2/t1.4; EN 228 mid-range density
    'diesel': _fuel(0.8325, 43.0, 74100.0),   # IPCC 2006 t1.2/t1.4; EN 590 mid-range density
}


def fuel_flow_grid(speeds_rpm, torques_nm, bsfc_g_per_kwh):
    """BSFC map -> (speeds rad/s, torques with a leading 0 N m, fuel flow g/s row-major)."""
    w = np.asarray(speeds_rpm, dtype=float) * RPM_TO_RAD_PER_S
    t = np.asarray(torques_nm, dtype=float)
    bsfc = np.asarray(bsfc_g_per_kwh, dtype=float).reshape(len(w), len(t))
    flow = bsfc * t[None, :] * w[:, None] * G_PER_KWH_TO_G_PER_J
    if len(t) >= 2:
        slope = (flow[:, 1] - flow[:, 0]) / (t[1] - t[0])
        zero = np.maximum(flow[:, 0] - slope * t[0], 0.0)
    else:
        zero = np.zeros(len(w))
    grid = np.column_stack([zero, flow])
    return w, np.concatenate([[0.0], t]), grid.ravel()


def pack_fuel_table(speeds_rpm, torques_nm, bsfc_g_per_kwh):
    """Flat table for :func:`bsfc_fuel_rate`: [ns, nt, speeds..., torques..., flow...]."""
    w, t, flow = fuel_flow_grid(speeds_rpm, torques_nm, bsfc_g_per_kwh)
    return np.concatenate([[len(w), len(t)], w, t, flow])


#: :func:`pack_fuel_table`'s values, built once per distinct map (the packing of a config)
packed_fuel_table = exact_memo(pack_fuel_table)


@jit
def bracket(tab, off, n, x):
    """Index i and weight u with tab[off+i] <= x <= tab[off+i+1], clamped to the ends."""
    return bracket_from(tab, off, n, x, -1)


@jit_inline
def bracket_from(tab, off, n, x, guess):
    """:func:`bracket`, first trying the interval ``guess`` (the one the last step found: a
    step moves the engine's speed and torque little): the same ``(i, u)`` on a strictly
    increasing axis, where only one interval holds ``x``; any other guess (-1, beyond the
    axis) bisects."""
    if n < 2 or x <= tab[off]:
        return 0, 0.0
    if x >= tab[off + n - 1]:
        return n - 2, 1.0
    if 0 <= guess <= n - 2 and tab[off + guess] < x <= tab[off + guess + 1]:
        i = guess
    else:
        # bisection (the maps have up to ~100 breakpoints per axis): the i with
        # tab[off+i] < x <= tab[off+i+1], the same interval a scan from the start finds
        i = 0
        hi = n - 1
        while hi - i > 1:
            mid = (i + hi) // 2
            if tab[off + mid] < x:
                i = mid
            else:
                hi = mid
    return i, (x - tab[off + i]) / (tab[off + i + 1] - tab[off + i])


@jit
def bilinear(tab, off, x, y):
    """Bilinear interpolation on a packed grid ``[nx, ny, xs..., ys..., z row-major]``
    at ``tab[off]``, clamped to the grid's edges."""
    return bilinear_from(tab, off, x, y, -1, -1)[0]


@jit_inline
def bilinear_from(tab, off, x, y, guess_i, guess_j):
    """:func:`bilinear` from the guessed intervals of x and y (:func:`bracket_from`): the
    value and the intervals found, ``(z, i, j)``."""
    nx = int(tab[off])
    ny = int(tab[off + 1])
    xs = off + 2
    ys = xs + nx
    zs = ys + ny
    i, u = bracket_from(tab, xs, nx, x, guess_i)
    j, q = bracket_from(tab, ys, ny, y, guess_j)
    if nx < 2:
        u = 0.0
        i = 0
    if ny < 2:
        q = 0.0
        j = 0
    j1 = j + 1 if ny > 1 else j
    i1 = i + 1 if nx > 1 else i
    z00 = tab[zs + i * ny + j]
    z01 = tab[zs + i * ny + j1]
    z10 = tab[zs + i1 * ny + j]
    z11 = tab[zs + i1 * ny + j1]
    return (1.0 - u) * ((1.0 - q) * z00 + q * z01) + u * ((1.0 - q) * z10 + q * z11), i, j


@jit
def bsfc_fuel_rate(tab, off, w, torque):
    """Fuel flow from the packed map (:func:`pack_fuel_table`), g/s, at ``T+ = max(T, 0)``."""
    return bilinear(tab, off, w, max(torque, 0.0))


@jit
def willans_fuel_rate(efficiency, friction_nm, offset_w, lhv_j_per_kg, w, torque):
    """Willans line: ``(T+ w + T_f w + P_0) / (e LHV)`` in g/s (>= 0)."""
    p_fuel = (max(torque, 0.0) * w + friction_nm * w + offset_w) / efficiency
    return max(p_fuel, 0.0) / lhv_j_per_kg * 1000.0


@jit
def fuel_rate(model, tab, off, willans_e, willans_tf, willans_p0, lhv_j_per_kg,
              cutoff_w, idle_g_per_s, throttle, w, torque):
    """Fuel mass flow, g/s: cut-off on overrun, idle flow, else the map or the line.

    ``model`` is the code of :data:`FUEL_MODEL_CODE`; ``cutoff_w`` <= 0 disables cut-off.
    """
    return fuel_rate_from(model, tab, off, willans_e, willans_tf, willans_p0, lhv_j_per_kg,
                          cutoff_w, idle_g_per_s, throttle, w, torque, -1, -1)[0]


@jit_inline
def fuel_rate_from(model, tab, off, willans_e, willans_tf, willans_p0, lhv_j_per_kg,
                   cutoff_w, idle_g_per_s, throttle, w, torque, guess_i, guess_j):
    """:func:`fuel_rate` with the map's intervals guessed (:func:`bilinear_from`):
    ``(rate, i, j)``, the intervals the map used (the guesses where it was not used)."""
    if model < 0.5:
        return 0.0, guess_i, guess_j
    if throttle <= 0.0:
        if cutoff_w > 0.0 and w >= cutoff_w:
            return 0.0, guess_i, guess_j
        return idle_g_per_s, guess_i, guess_j
    if model < 1.5:
        return bilinear_from(tab, off, w, max(torque, 0.0), guess_i, guess_j)
    return (willans_fuel_rate(willans_e, willans_tf, willans_p0, lhv_j_per_kg, w, torque),
            guess_i, guess_j)


# ---- the component: slots, packing, booking per step --------------------------------------
(MODEL, TABLE_OFF, LHV, WILLANS_E, WILLANS_TF, WILLANS_P0, CUTOFF_W, IDLE_G_PER_S) = \
    PARAMS.allocate('fuel', 'model', 'table_offset', 'lhv', 'willans_efficiency',
                    'willans_friction', 'willans_offset', 'cutoff_speed', 'idle_flow')
RATE_G_PER_S, MASS_G = STATE.allocate('fuel', 'rate_g_per_s', 'mass_g')
# the map's speed and torque intervals of the last step (a guess: any value is safe)
MAP_SPEED_INTERVAL, MAP_TORQUE_INTERVAL = STATE.allocate('fuel', 'map_speed_interval',
                                                         'map_torque_interval')
E_FUEL, L_ENGINE = STATE.allocate('energy', 'fuel', 'engine')


def pack(config, p, tab):
    """Fuel slots of an ``ice`` config (model 'none' for every other source)."""
    eng = config.engine
    model = eng.fuel_model if config.powertrain_type == 'ice' else 'none'
    p[MODEL] = FUEL_MODEL_CODE[model]
    p[LHV] = FUELS[eng.fuel_type].lhv_j_per_kg
    p[WILLANS_E] = eng.fuel_willans_efficiency
    p[WILLANS_TF] = eng.fuel_willans_friction_nm
    p[WILLANS_P0] = eng.fuel_willans_offset_w
    p[CUTOFF_W] = eng.fuel_cutoff_rpm * RPM_TO_RAD_PER_S
    p[IDLE_G_PER_S] = eng.idle_fuel_g_per_s
    p[TABLE_OFF] = len(tab)
    if model == 'bsfc_map':
        tab.extend(packed_fuel_table(eng.bsfc_speeds_rpm, eng.bsfc_torques_nm,
                                     eng.bsfc_g_per_kwh))


@jit_inline
def book(p, tab, s, throttle, w_mean, work_j, dt):
    """Fuel over one step: the engine did ``work_j`` at mean speed ``w_mean``.

    The torque is the step's mean, ``work / (w dt)``; the accessory load adds
    ``aux / (eta_alt w)`` while the engine is fuelled. Books the fuel rate and mass, the
    fuel's chemical energy, the accessory energy and the engine loss
    ``fuel - work - aux`` (so that fuel = engine work + aux + engine loss, per step).
    """
    if p[MODEL] < 0.5:
        return
    if w_mean <= W_STILL:
        rate = 0.0
        aux_w = 0.0
    else:
        aux_w = p[EL.AUX_SHAFT_W]
        torque = work_j / (w_mean * dt) + aux_w / w_mean
        rate, i, j = fuel_rate_from(p[MODEL], tab, int(p[TABLE_OFF]), p[WILLANS_E],
                                    p[WILLANS_TF], p[WILLANS_P0], p[LHV], p[CUTOFF_W],
                                    p[IDLE_G_PER_S], throttle, w_mean, torque,
                                    int(s[MAP_SPEED_INTERVAL]), int(s[MAP_TORQUE_INTERVAL]))
        s[MAP_SPEED_INTERVAL] = i
        s[MAP_TORQUE_INTERVAL] = j
        if rate <= 0.0:
            aux_w = 0.0   # fuel cut: the accessories are not charged (within the motoring drag)
    e_fuel = rate * dt * p[LHV] * 1e-3
    e_aux = aux_w * dt
    s[RATE_G_PER_S] = rate
    s[MASS_G] += rate * dt
    s[E_FUEL] += e_fuel
    s[EL.E_AUX] += e_aux
    s[L_ENGINE] += e_fuel - work_j - e_aux
