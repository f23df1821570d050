"""Friction brakes: capacity per axle from the pedal, Coulomb locking (3.8).

Parameter group ``brakes``: ``max_torque`` of all wheels at full pedal, ``front_bias`` the
front share. A wheel group that would cross zero speed under braking locks; a locked group
stays locked while the torque that holds it is within the capacity (:func:`hold_locked`).
"""

from vehicle_longdyn.physics.layout import jit, PARAMS

MAX_TORQUE, FRONT_BIAS = PARAMS.allocate('brakes', 'max_torque', 'front_bias')


def pack(config, p, tab):
    p[MAX_TORQUE] = config.brakes.max_torque_nm
    p[FRONT_BIAS] = config.brakes.front_bias


@jit
def axle_capacities(p, brake):
    """(front, rear) brake torque capacity at pedal 0..1, N m."""
    return split(p, brake * p[MAX_TORQUE])


@jit
def split(p, total_nm):
    """(front, rear) shares of a total brake torque capacity, N m (``front_bias``)."""
    front = total_nm * p[FRONT_BIAS]
    return front, total_nm - front


@jit
def hold_locked(tb_required, capacity):
    """A locked wheel group: (still locked, brake torque). The brake gives the torque that
    holds the wheel up to its capacity; beyond it the wheel turns under the full (Coulomb)
    brake torque opposing the push."""
    if abs(tb_required) > capacity:
        return False, capacity * (1.0 if tb_required > 0.0 else -1.0)
    return True, tb_required
