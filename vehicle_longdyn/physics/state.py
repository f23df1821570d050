"""The kernel's state vector ``s``: slots and their meaning (SI units).

Motion: step count, speed, distance, wheel-group and engine speeds, gear and clutch, the
transient slip states, standstill flag, applied tyre forces and slips, source torque, wheel
and engine angles, axle loads. Energy: the cumulative terms of the balance
(``E_*`` supplied, ``L_*`` lost, ``E_POT`` potential), see ``physics/model.py``.
"""

import numpy as np

from vehicle_longdyn.physics.layout import STATE

(NSTEP, V, X, WF, WR, WE, GEAR, TARGET, SHIFT_LEFT, CLUTCH, STF, STR, ACCEL, STUCK, FXF, FXR,
 SLIPF, SLIPR, TE, ANG_F, ANG_R, ANG_E, FZF, FZR) = STATE.allocate(
    'motion', 'nstep', 'speed', 'distance', 'wheel_speed_front', 'wheel_speed_rear',
    'engine_speed', 'gear', 'target_gear', 'shift_left', 'clutch', 'transient_slip_front',
    'transient_slip_rear', 'acceleration', 'stuck', 'force_front', 'force_rear', 'slip_front',
    'slip_rear', 'source_torque', 'angle_front', 'angle_rear', 'angle_engine',
    'load_front', 'load_rear')
(E_SRC, L_DL, L_CL, L_TY, L_BR, L_RR, L_AERO, E_POT, L_STOP) = STATE.allocate(
    'energy', 'source', 'driveline', 'clutch', 'tyre', 'brake', 'rolling', 'aero',
    'potential', 'stop')

CLUTCH_OPEN, CLUTCH_SLIP, CLUTCH_LOCKED = 0.0, 1.0, 2.0
NO_TARGET = -1.0
# rad/s: a shaft slower than this over a step is still for the energy books (its mean torque
# work / (w dt) would divide by an underflowed product: a start at 5e-324 m/s did)
W_STILL = 1e-6


def empty_state():
    """A zero state vector of the current layout."""
    return np.zeros(STATE.size)
