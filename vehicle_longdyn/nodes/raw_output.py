"""Cheap publishing of the sim's outputs: preserialized messages and subscriber counts by event.

What a tick cost on ROS was mostly the publishing: rclpy converts every Python message to its
C struct before it serialises it (15 us for a Float64, 70 us for an Odometry on a loaded
2-core machine), and ``get_subscription_count`` asks the middleware each time (9 us).

* :class:`RawMessage`: a message of fixed layout kept as its CDR bytes (serialised once by
  rclpy's own serializer). The byte offset of every field that changes per tick is found by
  serialising the template with two values of the field that differ in every byte: the bytes
  that change are the field's. A tick packs the new values in place (``struct.pack_into``)
  and publishes the bytes raw (rcl's serialized publish, what ``ros2 bag play`` does): about
  4 us. The strings, names and constant fields stay as they were in the template, so a field
  that decides the layout (a string, a sequence length) can never be patched.
* :class:`RawOutput`: a publisher with its :class:`RawMessage`. ``on_demand`` ones publish
  only while the topic has a subscriber (a volatile message nobody has matched goes nowhere);
  the count comes from the publisher's matched event (no per-tick middleware query) and is
  read again by :meth:`RawOutput.refresh` (the sim calls it once per second) in case the
  middleware misses an event. The publishers have no default incompatible-QoS/type event
  handlers (each is an entity the executor waits on in every round, ~50 for the sim): a
  subscriber with an incompatible QoS or type is warned by its own node. (Every output on
  demand was tried in session 4: a play -> sim loop at real time then had its inputs land a
  tick late on 40-60 % of the ticks instead of 0 %, A B A B, cause not found; reverted.)
"""

from __future__ import annotations

import re
import struct
import sys
from typing import List, Sequence, Tuple

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.serialization import serialize_message

#: struct codes of the ROS IDL primitive types that can be patched
_CODES = {'double': 'd', 'float': 'f', 'int8': 'b', 'uint8': 'B', 'int16': 'h',
          'uint16': 'H', 'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q',
          'boolean': '?', 'octet': 'B', 'char': 'B'}
_INDEXED = re.compile(r'^(\w+)\[(\d+)\]$')
_ELEMENT = re.compile(r'^sequence<(\w+)(?:, \d+)?>$|^(\w+)\[\d+\]$')


def _resolve(msg, path: str):
    """(the object holding the field, its name, its index or None, its IDL type) of ``path``."""
    obj = msg
    parts = path.split('.')
    for depth, part in enumerate(parts):
        match = _INDEXED.match(part)
        name, index = (match.group(1), int(match.group(2))) if match else (part, None)
        types = obj.get_fields_and_field_types()
        if name not in types:
            raise ValueError(f'{type(msg).__name__} has no field {path!r}')
        idl = types[name]
        if depth < len(parts) - 1:
            if index is not None:
                raise ValueError(f'{path!r}: only the last part may be indexed')
            obj = getattr(obj, name)
            continue
        if index is not None:
            element = _ELEMENT.match(idl)
            if element is None:
                raise ValueError(f'{path!r}: {idl} is not an array')
            idl = element.group(1) or element.group(2)
        if idl not in _CODES:
            raise ValueError(f'{path!r} is a {idl}: only numeric fields can be patched')
        return obj, name, index, idl
    raise ValueError(f'empty field path {path!r}')


def _get(obj, name, index):
    return getattr(obj, name) if index is None else getattr(obj, name)[index]


def _set(obj, name, index, value) -> None:
    if index is None:
        setattr(obj, name, value)
    else:
        getattr(obj, name)[index] = value


def _probe_values(code: str) -> Tuple[object, ...]:
    """Three values of a struct code with distinct byte patterns (00.., 11.. or ff.., 5a..)."""
    size = struct.calcsize('<' + code)
    if code in 'df':
        return tuple(struct.unpack('<' + code, bytes([b]) * size)[0] for b in (0x00, 0x11, 0x5a))
    if code == '?':
        return False, True
    pattern = 0x5a5a5a5a5a5a5a5a & ((1 << (8 * size)) - 1)
    return (0, (1 << (8 * size)) - 1, pattern) if code.isupper() else (0, -1, pattern)


def _offset(template, obj, name, index, packer: struct.Struct) -> int:
    """The byte offset of a field in the serialized template: the one place where every probe
    value appears packed (padding bytes are not initialised by the serializer, so the images
    are not compared with each other)."""
    original = _get(obj, name, index)
    candidates = None
    length = None
    for value in _probe_values(packer.format[-1]):
        _set(obj, name, index, value)
        image = serialize_message(template)
        if length is not None and len(image) != length:
            candidates = set()
            break
        length = len(image)
        packed = packer.pack(value)
        here = {i for i in range(len(image) - packer.size + 1)
                if image[i:i + packer.size] == packed}
        candidates = here if candidates is None else candidates & here
    _set(obj, name, index, original)
    if not candidates or len(candidates) != 1:
        raise ValueError(f'{type(template).__name__}: field not at one fixed place in the '
                         'serialized message')
    return candidates.pop()


class RawMessage:
    """``template`` (a ROS message) as CDR bytes, with ``fields`` (dotted paths, ``a.b[2]``
    for an array element) patched by :meth:`set` in that order."""

    def __init__(self, template, fields: Sequence[str]):
        base = serialize_message(template)
        if base[1] not in (0, 1):
            raise ValueError(f'unknown CDR encapsulation {base[:2]!r}')
        order = '<' if base[1] == 1 else '>'        # CDR_LE / CDR_BE
        self.fields = tuple(fields)
        self._packers: List[Tuple[struct.Struct, int]] = []
        for path in self.fields:
            obj, name, index, idl = _resolve(template, path)
            packer = struct.Struct(order + _CODES[idl])
            try:
                self._packers.append((packer, _offset(template, obj, name, index, packer)))
            except ValueError as exc:
                raise ValueError(f'{exc} ({path})') from None
        base = serialize_message(template)
        self._native = order == ('<' if sys.byteorder == 'little' else '>')
        self._buffer = bytearray(base)

    def set(self, *values) -> None:
        """Patch the fields (in the order given at construction) with ``values``."""
        buffer = self._buffer
        for (packer, offset), value in zip(self._packers, values):
            packer.pack_into(buffer, offset, value)

    @property
    def data(self) -> bytes:
        """The serialized message as it stands."""
        return bytes(self._buffer)

    def layout(self) -> List[Tuple[int, str, bool]]:
        """Per field: (byte offset, struct code, True when in the machine's byte order)."""
        return [(offset, packer.format[-1], self._native) for packer, offset in self._packers]

    def relocate(self, view: memoryview) -> None:
        """Keep the message in ``view`` (writable, its size) from now on, a copy of it."""
        if len(view) != len(self._buffer) or view.readonly:
            raise ValueError(f'a writable view of {len(self._buffer)} bytes is needed')
        view[:] = self._buffer
        self._buffer = view


class RawOutput:
    """A publisher of ``msg_type`` on ``topic`` with a :class:`RawMessage` of ``fields``.

    ``on_demand``: publish only while a subscriber is matched (see the module docstring);
    otherwise every :meth:`publish` publishes.
    """

    def __init__(self, node, msg_type, topic: str, qos, template=None,
                 fields: Sequence[str] = ('data',), on_demand: bool = False):
        self._matched = 1
        self.on_demand = on_demand
        events = PublisherEventCallbacks(matched=self._on_matched if on_demand else None,
                                         use_default_callbacks=False)
        self.publisher = node.create_publisher(msg_type, topic, qos, event_callbacks=events)
        # rcl's serialized publish without rclpy's type dispatch (the node's executor thread
        # is the only one that publishes, and the publisher is destroyed with the node)
        self._publish_raw = self.publisher.handle.publish_raw
        self.message = RawMessage(msg_type() if template is None else template, fields)
        self.refresh()

    def _on_matched(self, status) -> None:
        self._matched = int(status.current_count)

    def refresh(self) -> None:
        """On demand: read the subscriber count from the middleware (once a second is plenty)."""
        if self.on_demand:
            self._matched = self.publisher.get_subscription_count()

    @property
    def listened(self) -> bool:
        return self._matched > 0

    def publish(self, *values) -> None:
        """Patch the fields with ``values`` and publish (on demand: if anyone listens)."""
        if self._matched > 0:
            self.message.set(*values)
            self._publish_raw(self.message.data)

    def send(self) -> None:
        """Publish the message as it stands (its fields patched elsewhere; on demand: if
        anyone listens)."""
        if self._matched > 0:
            self._publish_raw(self.message.data)


__all__ = ['RawMessage', 'RawOutput']
