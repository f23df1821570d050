"""Writing bags: :class:`BagWriter`, a crash-safe incremental rosbag2 (MCAP) writer.

A bag is a directory with ``metadata.yaml`` and one ``<name>.mcap`` (CDR, Jazzy types), what
``ros2 bag record -s mcap`` writes.  The MCAP file is written here record by record:

* **bounded loss**: a chunk is closed when its messages span :data:`CHUNK_SPAN_S` of log time
  (or reach :data:`CHUNK_BYTES`), then written, flushed and synced to the disk
  (``fsync='chunk'``, the default: in the writing thread; ``'background'``: by a helper
  thread, so a slow disk does not stall a live recorder - the chunk is on the disk one
  ``fsync`` later; ``False``: flushed to the OS only, synced at close).  What a SIGKILL can
  lose is the open chunk: less than :data:`CHUNK_SPAN_S` of log time, at any real-time factor;
  a power cut the same with ``'chunk'``, plus what was written during one ``fsync`` with
  ``'background'``.  Schemas and channels are written
  (and flushed) before the first chunk that uses them, so a streaming read of a killed
  recording finds every complete chunk (``bag_repair`` rebuilds the rest).
* **CRCs**: every chunk carries the CRC-32 of its records, the DataEnd record the CRC of the
  whole data section and the footer the CRC of the summary, as rosbag2's MCAP writer does;
  the readers verify them.
* ``close()`` writes the summary (schemas, channels, statistics, chunk indexes, summary
  offsets), the footer and ``metadata.yaml`` (``ros_distro: jazzy``).
* **a removed bag**: before every chunk the writer checks that its file is still linked; when
  the bag directory (or the file) was removed while recording, it creates them again, copies
  what it had written from its still-open descriptor into the new file and goes on (one
  ``notify`` line says so); a write that fails (a full disk, a file-size limit) raises a
  one-line :class:`BagError` and leaves every chunk written before it readable
  (``bag_repair``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import shutil
import threading
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import yaml

from vehicle_longdyn.interfaces import (METADATA_QOS, METADATA_TOPIC_SUFFIX, NS_PER_S,
                                        OUTPUT_QOS, QosSpec, STRING)
from vehicle_longdyn.io.bags import index as mc
from vehicle_longdyn.io.bags.schemas import (BagError, infer_type, message_definition,
                                             qos_profile_dict, serialize, typestore)

__all__ = ['BagWriter', 'CHUNK_SPAN_S', 'CHUNK_BYTES', 'CUSTOM_DATA_PREFIX', 'ROS_DISTRO',
           'write_metadata_yaml']

CHUNK_SPAN_S = 0.5              # log time one chunk may span: the most a crash can lose
CHUNK_BYTES = 1 << 20           # and its size (rosbag2's and rosbags' default)
CUSTOM_DATA_PREFIX = 'vehicle_longdyn.metadata:'
ROS_DISTRO = 'jazzy'
LIBRARY = 'vehicle_longdyn'
_MAX_TIME_NS = 2**63 - 1


def looks_like_bag_dir(path: Path) -> bool:
    allowed = ('.mcap', '.db3', '.yaml', '.tmp', '.zstd')
    entries = list(path.iterdir())
    return all(e.is_file() and e.name.endswith(allowed) for e in entries) and (
        not entries or (path / 'metadata.yaml').exists()
        or any(e.name.endswith('.mcap') for e in entries))


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def write_metadata_yaml(bag_dir: Path, mcap_name: str,
                        topics: List[Tuple[str, str, str, int, List[dict]]],
                        start_ns: int, end_ns: int, custom: Mapping[str, str]) -> None:
    """Write ``metadata.yaml`` (rosbag2 version 9) atomically.

    ``topics`` is ``[(name, msgtype, RIHS01 hash, message count, offered QoS dicts)]``.
    """
    count = sum(t[3] for t in topics)
    start = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    info = {
        'version': 9, 'storage_identifier': 'mcap', 'relative_file_paths': [mcap_name],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start}, 'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': name, 'type': msgtype, 'serialization_format': 'cdr',
                                'offered_qos_profiles': qos, 'type_description_hash': digest},
             'message_count': n}
            for name, msgtype, digest, n, qos in topics],
        'compression_format': '', 'compression_mode': '',
        'files': [{'path': mcap_name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': dict(custom) or None, 'ros_distro': ROS_DISTRO,
    }
    text = yaml.safe_dump({'rosbag2_bagfile_information': info}, default_flow_style=False,
                          sort_keys=False)
    tmp = bag_dir / 'metadata.yaml.tmp'
    with open(tmp, 'w', encoding='utf-8') as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(tmp, bag_dir / 'metadata.yaml')


class _Syncer:
    """A helper thread that fsyncs a file descriptor when asked (errors re-raised later)."""

    def __init__(self, fd: int):
        self._fd = fd
        self._wake = threading.Event()
        self._done = False
        self._error: Optional[OSError] = None
        self._thread = threading.Thread(target=self._run, name='bag-fsync', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            try:
                os.fsync(self._fd)
            except OSError as exc:
                self._error = exc
            if self._done:
                return

    def request(self) -> None:
        self._wake.set()

    def check(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def stop(self) -> None:
        self._done = True
        self._wake.set()
        self._thread.join()
        self.check()


class BagWriter:
    """Incremental rosbag2 (MCAP) writer for Float64, Int8, String and any Jazzy message.

    Parameters
    ----------
    path : the bag directory to create (must not exist, unless ``overwrite`` and it is a bag).
    overwrite : replace an existing bag directory (never a directory that is not a bag).
    fsync : ``'chunk'`` (or True) syncs every chunk to the disk as it is written;
        ``'background'`` has a helper thread do it (a live recorder is not stalled by a slow
        disk); False flushes to the OS only (SIGKILL safe) and syncs once at close.
    chunk_span_s, chunk_bytes : when a chunk is closed (see the module docstring).

    Use as a context manager, or ``open()`` / ``write()`` ... / ``close()``.  Topics are
    registered on first write: ``float`` -> Float64, ``int`` -> Int8, ``str`` -> String, a
    rosbags message object -> its own type; or explicitly with ``msgtype`` / :meth:`add_topic`.
    """

    def __init__(self, path, *, overwrite: bool = False, fsync='chunk',
                 chunk_span_s: float = CHUNK_SPAN_S, chunk_bytes: int = CHUNK_BYTES,
                 mcap_name: Optional[str] = None,
                 notify: Optional[Callable[[str], None]] = None):
        self.path = Path(os.fspath(path))
        self._mcap_name = mcap_name or self.path.name + '.mcap'
        self.overwrite = overwrite
        if fsync not in (True, False, 'chunk', 'background'):
            raise ValueError(f'fsync = {fsync!r}: allowed chunk, background, True, False')
        self.fsync = 'chunk' if fsync is True else fsync
        self._syncer: Optional[_Syncer] = None
        self._span_ns = int(round(chunk_span_s * NS_PER_S))
        self._chunk_bytes = int(chunk_bytes)
        self._file = None
        self._channels: Dict[str, int] = {}
        self._types: Dict[str, str] = {}
        self._schemas: Dict[str, int] = {}
        self._topic_info: Dict[str, Tuple[str, str, List[dict]]] = {}
        self._summary_records: List[bytes] = []
        self._metadata: Dict[str, str] = {}
        self._pending_metadata: List[Tuple[str, str]] = []
        self.counts: Dict[str, int] = {}
        self.first_ns: Optional[int] = None
        self.last_ns: Optional[int] = None
        self.notify = notify
        self.recreated = 0

    # -- lifecycle --------------------------------------------------------------------------
    def open(self) -> 'BagWriter':  # noqa: A003 - the rosbags/file idiom
        if self._file is not None:
            return self
        if self.path.exists() or self.path.is_symlink():
            if not self.overwrite:
                raise BagError(self.path, 'exists already; not overwriting')
            if not self.path.is_dir() or not looks_like_bag_dir(self.path):
                raise BagError(self.path, 'exists and is not a bag directory; not replacing it')
            shutil.rmtree(self.path)
        if not self.path.parent.is_dir():
            raise BagError(self.path, f'cannot create: directory {self.path.parent} does not '
                           'exist')
        try:
            self.path.mkdir()
            self._file = open(self.path / self._mcap_name, 'xb')
        except OSError as exc:
            raise BagError(self.path, f'cannot create bag: {_reason(exc)}') from None
        self._crc = 0
        self._offset = 0
        self._chunk = bytearray()
        self._chunk_index: Dict[int, List[Tuple[int, int]]] = {}
        self._chunk_min = self._chunk_max = None
        self._chunk_indexes: List[bytes] = []
        self._cid_counts: Dict[int, int] = {}
        self._n_chunks = 0
        if self.fsync == 'background':
            self._syncer = _Syncer(self._file.fileno())
        self._emit(mc.MAGIC + mc.header_record('ros2', LIBRARY), sync=False)
        return self

    def _emit(self, data: bytes, sync: bool) -> None:
        try:
            if self._syncer is not None:
                self._syncer.check()
            self._file.write(data)
            self._crc = mc.crc32(data, self._crc)
            self._offset += len(data)
            self._file.flush()
            if sync and self._syncer is not None:
                self._syncer.request()
            elif sync:
                os.fsync(self._file.fileno())
        except OSError as exc:
            raise BagError(self.path, f'cannot write: {_reason(exc)}') from None

    def _stop_syncer(self) -> None:
        syncer, self._syncer = self._syncer, None
        if syncer is not None:
            syncer.stop()

    def _close_chunk(self) -> None:
        if not self._chunk:
            return
        records = bytes(self._chunk)
        chunk = mc.chunk_record(self._chunk_min, self._chunk_max, records, mc.crc32(records))
        chunk_at = self._offset
        index_at = chunk_at + len(chunk)
        indexes, offsets = [], {}
        for cid, entries in self._chunk_index.items():
            offsets[cid] = index_at + sum(len(r) for r in indexes)
            indexes.append(mc.message_index_record(cid, entries))
        index_bytes = b''.join(indexes)
        self._chunk_indexes.append(mc.chunk_index_record(
            self._chunk_min, self._chunk_max, chunk_at, len(chunk), offsets, len(index_bytes),
            len(records)))
        self._n_chunks += 1
        self._chunk = bytearray()
        self._chunk_index = {}
        self._chunk_min = self._chunk_max = None
        self._check_linked()
        self._emit(chunk + index_bytes, sync=bool(self.fsync))

    def _check_linked(self) -> None:
        """The bag was removed while recording: create it again with what was written."""
        try:
            if os.fstat(self._file.fileno()).st_nlink > 0:
                return
            self._stop_syncer()
            self.path.mkdir(exist_ok=True)
            fresh = open(self.path / self._mcap_name, 'xb')
            try:
                with open(f'/proc/self/fd/{self._file.fileno()}', 'rb') as written:
                    shutil.copyfileobj(written, fresh)
                fresh.flush()
                os.fsync(fresh.fileno())
            except OSError:
                fresh.close()
                raise
        except OSError as exc:
            raise BagError(self.path, 'was removed while recording and cannot be created '
                           f'again: {_reason(exc)}') from None
        old, self._file = self._file, fresh
        old.close()
        if self.fsync == 'background':
            self._syncer = _Syncer(self._file.fileno())
        self.recreated += 1
        if self.notify is not None:
            self.notify(f'bag {self.path} was removed while recording: created again with '
                        f'the {self._offset} bytes written so far; recording goes on')

    def close(self) -> None:
        """Write the last chunk, the summary, the footer and metadata.yaml. Safe to call twice."""
        if self._file is None:
            return
        try:
            for topic, text in self._pending_metadata:      # nothing else was ever written
                self._write_now(topic, 0, text)
            self._pending_metadata = []
            self._close_chunk()
            self._check_linked()
            self._emit(mc.data_end_record(self._crc), sync=False)
            summary_start = self._offset
            groups = []
            for opcode, recs in ((mc.OP_SCHEMA, [r for r in self._summary_records
                                                 if r[0] == mc.OP_SCHEMA]),
                                 (mc.OP_CHANNEL, [r for r in self._summary_records
                                                  if r[0] == mc.OP_CHANNEL]),
                                 (mc.OP_STATISTICS, [self._statistics()]),
                                 (mc.OP_CHUNK_INDEX, self._chunk_indexes)):
                if recs:
                    groups.append((opcode, b''.join(recs)))
            summary, offsets, at = b'', b'', summary_start
            for opcode, data in groups:
                offsets += mc.summary_offset_record(opcode, at, len(data))
                summary += data
                at += len(data)
            footer_head = mc.RECORD_HEAD.pack(mc.OP_FOOTER, 20) + mc.U64.pack(summary_start) \
                + mc.U64.pack(at)
            summary_crc = mc.crc32(summary + offsets + footer_head)
            self._stop_syncer()
            self._emit(summary + offsets + footer_head + mc.U32.pack(summary_crc) + mc.MAGIC,
                       sync=True)
            self._file.close()
            self._file = None
            write_metadata_yaml(self.path, self._mcap_name, [
                (topic, msgtype, digest, self.counts[topic], qos)
                for topic, (msgtype, digest, qos) in self._topic_info.items()],
                self.first_ns or 0, self.last_ns or 0,
                {CUSTOM_DATA_PREFIX + t: text for t, text in self._metadata.items()})
        except (BagError, OSError) as exc:
            self.abort()
            message = str(exc).split(': ', 1)[-1] if isinstance(exc, BagError) else \
                _reason(exc)
            raise BagError(self.path, f'cannot finish bag: {message}') from None

    def _statistics(self) -> bytes:
        count = sum(self._cid_counts.values())
        return mc.statistics_record(count, len(self._schemas), len(self._channels),
                                    self._n_chunks, self.first_ns or 0 if count else 0,
                                    self.last_ns or 0 if count else 0, self._cid_counts)

    def abort(self) -> None:
        """Stop without writing the summary (what was flushed stays; bag_repair finishes it)."""
        try:
            self._stop_syncer()
        except OSError:
            pass
        file, self._file = self._file, None
        if file is not None:
            try:
                file.close()
            except OSError:
                pass

    @property
    def is_open(self) -> bool:
        return self._file is not None

    def __enter__(self) -> 'BagWriter':
        return self.open()

    def __exit__(self, exc_type, exc, tb):
        self.close()  # keep what was written, also on Ctrl-C
        return False

    # -- topics -----------------------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, qos: Optional[QosSpec] = None) -> None:
        """Register ``topic`` with ``msgtype`` (e.g. ``'std_msgs/msg/Float64'``)."""
        if self._file is None:
            raise BagError(self.path, 'bag is not open')
        if not topic.startswith('/'):
            raise BagError(self.path, f'topic {topic!r} must be absolute (start with /)')
        if topic in self._channels:
            if self._types[topic] != msgtype:
                raise BagError(self.path, f'topic {topic} is {self._types[topic]}, cannot also '
                               f'write {msgtype}')
            return
        if msgtype not in typestore().types:
            raise BagError(self.path, f'unknown message type {msgtype!r} for {topic}')
        if qos is None:
            is_meta = topic.rsplit('/', 1)[-1] == METADATA_TOPIC_SUFFIX and msgtype == STRING
            qos = METADATA_QOS if is_meta else OUTPUT_QOS
        encoding, text, digest = message_definition(msgtype)
        self.add_channel(topic, msgtype, encoding, text, digest, [qos_profile_dict(qos)])

    def add_channel(self, topic: str, msgtype: str, encoding: str, text: str, digest: str,
                    profiles: List[dict]) -> None:
        """Register a topic with its own schema (``bag_repair`` copies a bag's channels)."""
        if self._file is None:
            raise BagError(self.path, 'bag is not open')
        records = b''
        if msgtype not in self._schemas:
            self._schemas[msgtype] = len(self._schemas) + 1
            schema = mc.schema_record(self._schemas[msgtype], msgtype, encoding, text.encode())
            self._summary_records.append(schema)
            records += schema
        cid = len(self._channels) + 1
        channel = mc.channel_record(cid, self._schemas[msgtype], topic, 'cdr', {
            'offered_qos_profiles': yaml.safe_dump(profiles, default_flow_style=False).strip()})
        self._summary_records.append(channel)
        self._emit(records + channel, sync=False)
        self._channels[topic] = cid
        self._types[topic] = msgtype
        self._topic_info[topic] = (msgtype, digest, profiles)
        self.counts[topic] = 0
        self._cid_counts[cid] = 0

    @property
    def topics(self) -> Dict[str, str]:
        return dict(self._types)

    # -- writing ----------------------------------------------------------------------------
    def write(self, topic: str, time_ns: int, value, msgtype: Optional[str] = None) -> None:
        """Write one message at log time ``time_ns`` (int ns, >= 0)."""
        if self._file is None:
            raise BagError(self.path, 'bag is not open')
        if topic not in self._channels:
            self.add_topic(topic, msgtype or infer_type(self.path, topic, value))
        msgtype = self._types[topic]
        time_ns = int(time_ns)
        if not 0 <= time_ns <= _MAX_TIME_NS:
            raise BagError(self.path, f'time {time_ns} ns on {topic} is out of range: '
                           f'allowed 0..{_MAX_TIME_NS}')
        self.write_raw_sample(time_ns, ((topic, serialize(self.path, topic, msgtype, value)),))

    def write_raw(self, topic: str, time_ns: int, data: bytes) -> None:
        """Write an already CDR-serialised message on a registered topic."""
        self.write_raw_sample(time_ns, ((topic, data),))

    def write_raw_sample(self, time_ns: int, items) -> None:
        """Write serialised messages ``[(topic, data), ...]`` that share one log time."""
        if self._file is None:
            raise BagError(self.path, 'bag is not open')
        if not items:
            return
        if self._pending_metadata:
            pending, self._pending_metadata = self._pending_metadata, []
            for topic, text in pending:             # stamped at the first recorded time
                self._write_now(topic, time_ns, text)
        lo, hi = self._chunk_min, self._chunk_max
        if lo is not None and max(hi, time_ns) - min(lo, time_ns) >= self._span_ns:
            self._close_chunk()
        buf = self._chunk
        index = self._chunk_index
        pack = mc.MESSAGE_HEAD.pack
        counts = self.counts
        cid_counts = self._cid_counts
        channels = self._channels
        for topic, data in items:
            cid = channels[topic]
            seq = cid_counts[cid]
            offset = len(buf)
            buf += pack(mc.OP_MESSAGE, mc.MESSAGE_FIXED + len(data), cid, seq, time_ns, time_ns)
            buf += data
            entries = index.get(cid)
            if entries is None:
                index[cid] = entries = []
            entries.append((time_ns, offset))
            cid_counts[cid] = seq + 1
            counts[topic] += 1
        if self._chunk_min is None:
            self._chunk_min = self._chunk_max = time_ns
        else:
            self._chunk_min = min(self._chunk_min, time_ns)
            self._chunk_max = max(self._chunk_max, time_ns)
        if self.first_ns is None or time_ns < self.first_ns:
            self.first_ns = time_ns
        if self.last_ns is None or time_ns > self.last_ns:
            self.last_ns = time_ns
        if len(buf) >= self._chunk_bytes:
            self._close_chunk()

    def _write_now(self, topic: str, time_ns: int, text: str) -> None:
        if topic not in self._channels:
            self.add_topic(topic, STRING)
        self.write_raw_sample(time_ns, ((topic, serialize(self.path, topic, STRING, text)),))

    def set_custom_data(self, topic: str, text: str) -> None:
        """Copy a metadata topic's JSON into metadata.yaml ``custom_data`` (as the writer does)."""
        self._metadata[topic] = text

    def flush(self) -> None:
        """Close the open chunk now (write, flush, sync): e.g. at the end of a run."""
        if self._file is not None:
            self._close_chunk()

    def write_json(self, topic: str, time_ns: Optional[int], obj) -> None:
        """Write ``obj`` as JSON in a std_msgs/msg/String (``time_ns`` None: see
        :meth:`write_metadata`)."""
        try:
            text = json.dumps(obj, sort_keys=True, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise BagError(self.path, f'{topic}: not JSON-serialisable: {exc}') from None
        if topic not in self._channels:
            self.add_topic(topic, STRING)
        if self._types[topic] != STRING:
            raise BagError(self.path, f'topic {topic} is {self._types[topic]}, cannot also '
                           f'write {STRING}')
        if time_ns is None:
            if self.first_ns is None:
                self._pending_metadata.append((topic, text))
                return
            time_ns = self.first_ns
        self.write(topic, time_ns, text, STRING)

    def write_metadata(self, metadata: Mapping[str, Any], topic: str,
                       time_ns: Optional[int] = None) -> None:
        """Write bag metadata (a JSON object) on ``topic`` (last name ``metadata``).

        ``time_ns`` None stamps it at the bag's first recorded time (held back until the
        first message when nothing was written yet), so every log time is on one clock.
        """
        if topic.rsplit('/', 1)[-1] != METADATA_TOPIC_SUFFIX:
            raise BagError(self.path, f'metadata topic {topic!r} must end in '
                           f'/{METADATA_TOPIC_SUFFIX}')
        if not isinstance(metadata, Mapping):
            raise BagError(self.path, f'{topic}: metadata must be a mapping, got '
                           f'{type(metadata).__name__}')
        self.write_json(topic, time_ns, dict(metadata))
        self._metadata[topic] = json.dumps(dict(metadata), sort_keys=True)
