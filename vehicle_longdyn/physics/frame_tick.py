"""The sim node's tick as one compiled function: the physics steps, the values, their bytes.

:func:`tick` runs the physics steps of one tick with the held inputs, records the tick's
values (:func:`~vehicle_longdyn.physics.kernel.record`, the one mapping of state to
channels) and copies each value's bytes into a byte buffer by a table of
``(source, source byte, buffer byte, size)`` rows. The buffer and the table are the node's
(:class:`~vehicle_longdyn.nodes.compiled_tick.OutputFrame`: every preserialized message in
one buffer); here there are only numbers and bytes, so the function sits in the physics
package: its sources are in the digest of the ahead-of-time compiled entries
(:mod:`.precompiled`, one of which it is) and of numba's cache guard, so an edit can never
run stale, and a fresh build's first ``sim`` does not compile it.
"""

from vehicle_longdyn.physics import kernel as K
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics.layout import jit

#: The float values of a tick, in :func:`tick`'s order (SI units, the channel names).
FLOAT_VALUES = ('speed', 'wheel_speed', 'tractive_force', 'slip', 'engine_speed', 'distance',
                'acceleration', 'front_wheel_speed', 'rear_wheel_speed', 'front_wheel_angle',
                'rear_wheel_angle', 'engine_angle', 'fuel_rate', 'battery_power',
                'battery_soc')
#: The integer values: the tick's stamp (``sec``, ``nanosec``) and the engaged gear.
INT_VALUES = ('sec', 'nanosec', 'gear')
#: The published float values that must be finite for a tick to be published.
N_CHECKED = len(FLOAT_VALUES)

FLOAT, INT = 0, 1   # the source column of a copy-table row
#: ``inputs`` slots of :func:`tick`
THROTTLE, BRAKE, GEAR, GRADE, STEPS = range(5)


@jit
def tick(p, tab, s, inputs, dt, row, values, ivalues, fbytes, ibytes, buffer, table):
    """Advance ``inputs[STEPS]`` steps with the held inputs; fill the tick's values and, if
    they are finite, copy them into ``buffer`` by ``table``. Return True when finite.

    ``ivalues`` holds the stamp the caller set (``sec``, ``nanosec``); ``fbytes``/``ibytes``
    are the bytes of ``values``/``ivalues``.
    """
    throttle = inputs[THROTTLE]
    brake = inputs[BRAKE]
    gear = int(inputs[GEAR])
    grade = inputs[GRADE]
    K.advance(p, tab, s, throttle, brake, gear, grade, dt, int(inputs[STEPS]))
    K.record(p, s, dt, row, 0)
    values[0] = row[1, 0]
    values[1] = row[2, 0]
    values[2] = row[3, 0]
    values[3] = row[4, 0]
    values[4] = row[5, 0]
    values[5] = row[7, 0]
    values[6] = row[8, 0]
    values[7] = s[ST.WF]
    values[8] = s[ST.WR]
    values[9] = s[ST.ANG_F]
    values[10] = s[ST.ANG_R]
    values[11] = s[ST.ANG_E]
    values[12] = row[11, 0]
    values[13] = row[13, 0]
    values[14] = row[14, 0]
    ivalues[2] = int(row[6, 0])
    for i in range(N_CHECKED):
        v = values[i]
        if v != v or v - v != 0.0:          # NaN, or +-inf
            return False
    for j in range(table.shape[0]):
        start = table[j, 1]
        at = table[j, 2]
        if table[j, 0] == FLOAT:
            for b in range(table[j, 3]):
                buffer[at + b] = fbytes[start + b]
        else:
            for b in range(table[j, 3]):
                buffer[at + b] = ibytes[start + b]
    return True


__all__ = ['tick', 'FLOAT_VALUES', 'INT_VALUES', 'N_CHECKED', 'FLOAT', 'INT', 'THROTTLE',
           'BRAKE', 'GEAR', 'GRADE', 'STEPS']
