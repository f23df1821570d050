"""Traction battery: open-circuit voltage against SOC, internal resistance, limits.

Equivalent circuit: an open-circuit voltage ``V_oc(SOC)`` (a table, interpolated linearly in
SOC and held at its end values) behind an internal resistance ``R``.  For a terminal power
``P`` (W, positive = discharge) the current solves ``P = (V_oc - I R) I``::

    I = 2 P / (V_oc + sqrt(V_oc^2 - 4 R P))

(the root that tends to ``P / V_oc`` as ``R -> 0``; the same expression for charging,
``P < 0``).  The most a battery can deliver is ``V_oc^2 / (4 R)`` (at ``I = V_oc / (2 R)``).

State of charge is on an energy basis: ``SOC = chemical energy left / capacity`` with the
capacity in kWh, so ``dSOC/dt = -V_oc I / E_cap``.  The chemical power ``V_oc I`` is the
terminal power plus the resistive loss ``I^2 R`` (the battery side of the energy balance).

Limits (``power_limits``): the discharge current is capped by ``max_discharge_current_a``
and no discharge at or below ``soc_min``; the charge current by ``max_charge_current_a``
and no charge at or above ``soc_max``.  The motor's torque is capped so the battery stays
within them (regeneration first, then drive torque).
"""

from __future__ import annotations

import math

import numpy as np

from vehicle_longdyn.physics import electrical as EL
from vehicle_longdyn.physics.state import W_STILL
from vehicle_longdyn.physics.layout import jit, PARAMS, STATE
from vehicle_longdyn.physics.motor_loss import (LOSS_MODEL_CODE, motor_loss, pack_loss_table,
                                                torque_limits)
from vehicle_longdyn.physics.packed_tables import exact_memo

J_PER_KWH = 3.6e6


def pack_ocv_table(soc, ocv_v):
    """Flat table for :func:`open_circuit_voltage`: [n, soc..., ocv...]."""
    return np.concatenate([[len(soc)], np.asarray(soc, float), np.asarray(ocv_v, float)])


@jit
def open_circuit_voltage(tab, off, soc):
    """V_oc(SOC), V: linear between breakpoints, the end values outside."""
    n = int(tab[off])
    xs = off + 1
    ys = xs + n
    if n < 2 or soc <= tab[xs]:
        return tab[ys]
    if soc >= tab[xs + n - 1]:
        return tab[ys + n - 1]
    i = 0
    while tab[xs + i + 1] < soc:
        i += 1
    u = (soc - tab[xs + i]) / (tab[xs + i + 1] - tab[xs + i])
    return tab[ys + i] + u * (tab[ys + i + 1] - tab[ys + i])


@jit
def current_for_power(p_w, v_oc, r_ohm):
    """Battery current, A, for a terminal power ``p_w`` (W): the root of
    ``P = (V_oc - I R) I`` nearest ``P / V_oc``; beyond ``V_oc^2 / (4 R)`` the current of
    maximum power ``V_oc / (2 R)``."""
    disc = v_oc * v_oc - 4.0 * r_ohm * p_w
    if disc <= 0.0:
        return v_oc / (2.0 * r_ohm)
    return 2.0 * p_w / (v_oc + math.sqrt(disc))


@jit
def power_limits(soc, v_oc, r_ohm, i_discharge_max, i_charge_max, soc_min, soc_max):
    """(most terminal power out >= 0, most terminal power in >= 0), W, at this SOC."""
    p_out = 0.0
    if soc > soc_min:
        i = i_discharge_max
        if r_ohm > 0.0:
            i = min(i, v_oc / (2.0 * r_ohm))
        p_out = v_oc * i - i * i * r_ohm
    p_in = 0.0
    if soc < soc_max:
        i = i_charge_max
        p_in = v_oc * i + i * i * r_ohm
    return p_out, p_in


@jit
def battery_step(tab, off, capacity_j, r_ohm, soc, p_w, dt):
    """One step at terminal power ``p_w``: (new SOC, current A, chemical power W,
    resistive loss W).  SOC is energy-based: ``dSOC = -V_oc I dt / E_cap``."""
    v_oc = open_circuit_voltage(tab, off, soc)
    i = current_for_power(p_w, v_oc, r_ohm)
    p_chem = v_oc * i
    return soc - p_chem * dt / capacity_j, i, p_chem, i * i * r_ohm


# ---- the component: slots, packing, torque limits, booking per step -----------------------
(ACTIVE, OCV_OFF, CAPACITY_J, R_OHM, I_DISCHARGE, I_CHARGE, SOC_MIN, SOC_MAX, SOC0,
 LOSS_MODEL, LOSS_OFF, KC, KI, KW, KCONST) = PARAMS.allocate(
    'battery', 'active', 'ocv_offset', 'capacity', 'resistance', 'max_discharge_current',
    'max_charge_current', 'soc_min', 'soc_max', 'initial_soc', 'loss_model', 'loss_offset',
    'loss_kc', 'loss_ki', 'loss_kw', 'loss_c')
SOC, CURRENT_A, POWER_W = STATE.allocate('battery', 'soc', 'current_a', 'power_w')
E_BATTERY, L_RESISTIVE, L_MOTOR, E_REGEN = STATE.allocate(
    'energy', 'battery', 'battery_resistive', 'motor', 'regen')


def pack(config, p, tab):
    """Battery and motor-loss slots (active only for an electric powertrain)."""
    bat, mot = config.battery, config.motor
    p[ACTIVE] = 1.0 if config.powertrain_type == 'electric' else 0.0
    p[CAPACITY_J] = bat.capacity_kwh * J_PER_KWH
    p[R_OHM] = bat.resistance_ohm
    p[I_DISCHARGE] = bat.max_discharge_current_a
    p[I_CHARGE] = bat.max_charge_current_a
    p[SOC_MIN] = bat.soc_min
    p[SOC_MAX] = bat.soc_max
    p[SOC0] = bat.initial_soc
    p[OCV_OFF] = len(tab)
    tab.extend(pack_ocv_table(bat.ocv_soc, bat.ocv_v))
    p[LOSS_MODEL] = LOSS_MODEL_CODE[mot.loss_model]
    p[KC], p[KI], p[KW], p[KCONST] = (mot.loss_kc_w_per_nm2, mot.loss_ki_w_per_rad_per_s,
                                      mot.loss_kw_w_per_rad2_per_s2, mot.loss_c_w)
    p[LOSS_OFF] = len(tab)
    if mot.loss_model == 'map':
        tab.extend(_packed_loss_table(mot.efficiency_speeds_rpm, mot.efficiency_torques_nm,
                                      mot.efficiency))


#: :func:`~vehicle_longdyn.physics.motor_loss.pack_loss_table`'s values, built once per
#: distinct map (the packing of a config)
_packed_loss_table = exact_memo(pack_loss_table)


def init_state(p, s):
    # a powertrain without a traction battery reports SOC 0 (nothing stored), not the
    # unused battery.initial_soc
    s[SOC] = p[SOC0] if p[ACTIVE] > 0.5 else 0.0


@jit
def limit_torque(p, tab, s, torque, w, t_env):
    """The motor torque within what the battery can deliver and take at its SOC."""
    if p[ACTIVE] < 0.5:
        return torque
    v_oc = open_circuit_voltage(tab, int(p[OCV_OFF]), s[SOC])
    p_out, p_in = power_limits(s[SOC], v_oc, p[R_OHM], p[I_DISCHARGE], p[I_CHARGE],
                               p[SOC_MIN], p[SOC_MAX])
    aux = p[EL.AUX_W]
    t_max, t_min = torque_limits(p[LOSS_MODEL], tab, int(p[LOSS_OFF]), p[KC], p[KI], p[KW],
                                 p[KCONST], w, t_env, p_out - aux, p_in + aux)
    return min(max(torque, t_min), t_max)


@jit
def book(p, tab, s, torque, w_mean, work_j, dt):
    """The battery over one step: the motor did ``work_j`` at mean speed ``w_mean``.

    Terminal power = motor work / dt + motor loss + accessories; the battery step gives the
    current, the chemical power and the resistive loss; SOC falls by chemical energy /
    capacity. Books: battery (chemical energy drawn), battery_resistive, motor, aux, regen
    (energy returned to the battery terminals).
    """
    if p[ACTIVE] < 0.5:
        return
    t_mean = work_j / (w_mean * dt) if abs(w_mean) > W_STILL else torque
    loss = motor_loss(p[LOSS_MODEL], tab, int(p[LOSS_OFF]), p[KC], p[KI], p[KW], p[KCONST],
                      t_mean, w_mean)
    p_term = work_j / dt + loss + p[EL.AUX_W]
    soc, i, p_chem, p_res = battery_step(tab, int(p[OCV_OFF]), p[CAPACITY_J], p[R_OHM],
                                         s[SOC], p_term, dt)
    s[SOC] = soc
    s[CURRENT_A] = i
    s[POWER_W] = p_term
    s[E_BATTERY] += p_chem * dt
    s[L_RESISTIVE] += p_res * dt
    s[L_MOTOR] += loss * dt
    s[EL.E_AUX] += p[EL.AUX_W] * dt
    if p_term < 0.0:
        s[E_REGEN] -= p_term * dt
