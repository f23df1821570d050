"""The sim node's tick in one compiled call: the physics steps, the outputs, the messages.

What a tick cost in Python at ``real_time_factor: 0`` (issue 13: >= 200x real time at
100 Hz) was mostly glue: checking the inputs again, a ``SimState`` of 21 fields, a finite
check per value, a dict for the sensor model and ~25 ``struct.pack_into`` calls into the
preserialized messages (nodes/raw_output.py). :class:`OutputFrame` keeps every message of
the node in one byte buffer, and :func:`tick` runs the physics steps, records the tick's
values (:func:`~vehicle_longdyn.physics.kernel.record`, the one mapping of state to
channels) and copies each value's bytes to its fields, in one call. Python then only
publishes the bytes.

The copy is a table of ``(source, source byte, buffer byte, size)`` rows built once from
the offsets :class:`~vehicle_longdyn.nodes.raw_output.RawMessage` found by serializing
probe values; a value is stored in a native ``float64`` or ``int64`` slot and its bytes are
copied as they are (the serializer writes native byte order, which :class:`OutputFrame`
checks), the low-order ones for a narrower integer field. Nothing is allocated per tick.
"""

from __future__ import annotations

import sys
from typing import Dict, List, Sequence, Tuple

import numpy as np

from vehicle_longdyn.physics import kernel as K
from vehicle_longdyn.physics import state as ST
from vehicle_longdyn.physics.layout import guard_cache, jit

#: The float values of a tick, in :func:`tick`'s order (SI units, the channel names).
FLOAT_VALUES = ('speed', 'wheel_speed', 'tractive_force', 'slip', 'engine_speed', 'distance',
                'acceleration', 'front_wheel_speed', 'rear_wheel_speed', 'front_wheel_angle',
                'rear_wheel_angle', 'engine_angle', 'fuel_rate', 'battery_power',
                'battery_soc')
#: The integer values: the tick's stamp (``sec``, ``nanosec``) and the engaged gear.
INT_VALUES = ('sec', 'nanosec', 'gear')
#: The published float values that must be finite for a tick to be published.
N_CHECKED = len(FLOAT_VALUES)

_FLOAT, _INT = 0, 1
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
    values[0] = row[0, 1]
    values[1] = row[0, 2]
    values[2] = row[0, 3]
    values[3] = row[0, 4]
    values[4] = row[0, 5]
    values[5] = row[0, 7]
    values[6] = row[0, 8]
    values[7] = s[ST.WF]
    values[8] = s[ST.WR]
    values[9] = s[ST.ANG_F]
    values[10] = s[ST.ANG_R]
    values[11] = s[ST.ANG_E]
    values[12] = row[0, 11]
    values[13] = row[0, 13]
    values[14] = row[0, 14]
    ivalues[2] = int(row[0, 6])
    for i in range(N_CHECKED):
        v = values[i]
        if v != v or v - v != 0.0:          # NaN, or +-inf
            return False
    for j in range(table.shape[0]):
        start = table[j, 1]
        at = table[j, 2]
        if table[j, 0] == _FLOAT:
            for b in range(table[j, 3]):
                buffer[at + b] = fbytes[start + b]
        else:
            for b in range(table[j, 3]):
                buffer[at + b] = ibytes[start + b]
    return True


guard_cache()   # tick embeds the kernel: drop its cached code when the physics changed


class OutputFrame:
    """Every preserialized message of one node in one buffer, and the copy table of
    :func:`tick`.

    ``bindings``: per :class:`~vehicle_longdyn.nodes.raw_output.RawOutput`, the value name
    (of :data:`FLOAT_VALUES` or :data:`INT_VALUES`) of each of its fields in order, or None
    for a field that Python patches itself (a sensed value with a sensor model on).
    """

    def __init__(self, bindings: Sequence[Tuple[object, Sequence]]):
        messages = [output.message for output, _ in bindings]
        self.buffer = np.zeros(sum(len(m.data) for m in messages), dtype=np.uint8)
        self.values = np.zeros(len(FLOAT_VALUES))
        self.ivalues = np.zeros(len(INT_VALUES), dtype=np.int64)
        self.inputs = np.zeros(STEPS + 1)
        self.row = np.zeros((1, K.N_OUT))
        self._fbytes = self.values.view(np.uint8)
        self._ibytes = self.ivalues.view(np.uint8)
        view = memoryview(self.buffer).cast('B')
        rows: List[Tuple[int, int, int, int]] = []
        at = 0
        for (output, names), message in zip(bindings, messages):
            size = len(message.data)
            message.relocate(view[at:at + size])
            layout = message.layout()
            if len(names) != len(layout):
                raise ValueError(f'{len(names)} values bound to the {len(layout)} fields '
                                 f'{message.fields}')
            for name, (offset, code, native) in zip(names, layout):
                if name is None:
                    continue
                if not native:
                    raise ValueError('the serializer did not write native byte order: '
                                     'publish through RawMessage.set instead')
                rows.append(_row(name, code, at + offset))
            at += size
        self.table = np.array(rows, dtype=np.int64).reshape(-1, 4)

    def index(self) -> Dict[str, int]:
        """The position of each float value in :attr:`values`."""
        return {name: i for i, name in enumerate(FLOAT_VALUES)}

    def tick(self, p, tab, s, dt) -> bool:
        """:func:`tick` on this frame (the caller set :attr:`inputs` and the stamp)."""
        return tick(p, tab, s, self.inputs, dt, self.row, self.values, self.ivalues,
                    self._fbytes, self._ibytes, self.buffer, self.table)

    def set_stamp(self, sec: int, nanosec: int) -> None:
        self.ivalues[0] = sec
        self.ivalues[1] = nanosec


def _row(name: str, code: str, at: int) -> Tuple[int, int, int, int]:
    """The copy-table row of value ``name`` into a field of struct code ``code`` at ``at``."""
    if name in FLOAT_VALUES:
        if code != 'd':
            raise ValueError(f'{name} is a double; the field is {code!r}')
        return _FLOAT, 8 * FLOAT_VALUES.index(name), at, 8
    if name not in INT_VALUES:
        raise ValueError(f'unknown value {name!r}: one of {FLOAT_VALUES + INT_VALUES}')
    size = {'b': 1, 'B': 1, 'h': 2, 'H': 2, 'i': 4, 'I': 4, 'q': 8, 'Q': 8}.get(code)
    if size is None:
        raise ValueError(f'{name} is an integer; the field is {code!r}')
    start = 8 * INT_VALUES.index(name)
    # the low-order bytes of the native int64 slot
    return _INT, start if sys.byteorder == 'little' else start + 8 - size, at, size


__all__ = ['OutputFrame', 'tick', 'FLOAT_VALUES', 'INT_VALUES']
