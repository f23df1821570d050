"""The sim node's tick in one compiled call: the physics steps, the outputs, the messages.

What a tick cost in Python at ``real_time_factor: 0`` (issue 13: >= 200x real time at
100 Hz) was mostly glue: checking the inputs again, a ``SimState`` of 21 fields, a finite
check per value, a dict for the sensor model and ~25 ``struct.pack_into`` calls into the
preserialized messages (nodes/raw_output.py). :class:`OutputFrame` keeps every message of
the node in one byte buffer, and :func:`tick` runs the physics steps, records the tick's
values (:func:`~vehicle_longdyn.physics.kernel.record`, the one mapping of state to
channels) and copies each value's bytes to its fields, in one call. Python then only
publishes the bytes. :func:`tick` itself is
:func:`vehicle_longdyn.physics.frame_tick.tick` (numbers and bytes only, so one of the
ahead-of-time compiled entries: a fresh build's first ``sim`` does not wait for numba).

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
from vehicle_longdyn.physics.frame_tick import (BRAKE, FLOAT, FLOAT_VALUES, GEAR, GRADE, INT,
                                                INT_VALUES, STEPS, THROTTLE, tick)
from vehicle_longdyn.physics.layout import direct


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
        self.row = np.zeros((K.N_OUT, 1))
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
        self._bound = (None, None, None)
        self._tick = tick

    def index(self) -> Dict[str, int]:
        """The position of each float value in :attr:`values`."""
        return {name: i for i, name in enumerate(FLOAT_VALUES)}

    def tick(self, p, tab, s, dt) -> bool:
        """:func:`tick` on this frame (the caller set :attr:`inputs` and the stamp)."""
        if p is not self._bound[0] or tab is not self._bound[1] or s is not self._bound[2] \
                or type(dt) is not float:
            self._bind(p, tab, s, dt)
        return self._tick(p, tab, s, self.inputs, dt, self.row, self.values, self.ivalues,
                          self._fbytes, self._ibytes, self.buffer, self.table)

    def _bind(self, p, tab, s, dt) -> None:
        """Choose what runs :func:`tick` on these arrays, once per ``(p, tab, s)`` (a new
        tuple after a reset or a run-time change): the ahead-of-time compiled entry when they
        match its signature, else numba's code (:func:`~vehicle_longdyn.physics.layout.direct`;
        checking the twelve arguments every tick would cost more than a tick's physics)."""
        self._tick = direct(tick, p, tab, s, self.inputs, dt, self.row, self.values,
                            self.ivalues, self._fbytes, self._ibytes, self.buffer, self.table)
        self._bound = (p, tab, s) if type(dt) is float else (None, None, None)

    def set_stamp(self, sec: int, nanosec: int) -> None:
        self.ivalues[0] = sec
        self.ivalues[1] = nanosec


def _row(name: str, code: str, at: int) -> Tuple[int, int, int, int]:
    """The copy-table row of value ``name`` into a field of struct code ``code`` at ``at``."""
    if name in FLOAT_VALUES:
        if code != 'd':
            raise ValueError(f'{name} is a double; the field is {code!r}')
        return FLOAT, 8 * FLOAT_VALUES.index(name), at, 8
    if name not in INT_VALUES:
        raise ValueError(f'unknown value {name!r}: one of {FLOAT_VALUES + INT_VALUES}')
    size = {'b': 1, 'B': 1, 'h': 2, 'H': 2, 'i': 4, 'I': 4, 'q': 8, 'Q': 8}.get(code)
    if size is None:
        raise ValueError(f'{name} is an integer; the field is {code!r}')
    start = 8 * INT_VALUES.index(name)
    # the low-order bytes of the native int64 slot
    return INT, start if sys.byteorder == 'little' else start + 8 - size, at, size


__all__ = ['OutputFrame', 'tick', 'FLOAT_VALUES', 'INT_VALUES', 'THROTTLE', 'BRAKE', 'GEAR',
           'GRADE', 'STEPS']
