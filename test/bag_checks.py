"""Checks of a bag written by the package, with the independent ``mcap`` reader.

:func:`check_bag` asserts what ``ros2 bag record`` gives and Foxglove / ``ros2 bag play`` rely
on: CRCs that hold (chunks validated by the mcap reader), every topic's log times in order, one
timeline (no gap longer than ``max_gap_s``, a span no longer than the recording), counts that
agree between the messages, the MCAP statistics and ``metadata.yaml``, the metadata topics'
last JSON in ``custom_data``, and ``ros_distro: jazzy``.
"""

from __future__ import annotations

import json
import os
from typing import Dict, Optional

from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import breakup_chunk, StreamReader
import yaml

NS = 1_000_000_000


def mcap_path(bag_dir: str) -> str:
    files = [f for f in os.listdir(bag_dir) if f.endswith('.mcap')]
    assert len(files) == 1, files
    return os.path.join(bag_dir, files[0])


def _ns(t: int) -> str:
    return f'{t / NS:.3f}'


def chunk_order_report(bag_dir: str, most: int = 3) -> str:
    """What puts the bag's chunks out of time order: for each chunk (up to ``most``) that
    starts before one written earlier, its number and log-time span, the latest start before
    it, and per topic the messages in it logged before that start (count, first..last log
    time, and the topic's newest log time in the chunks before: how late they came)."""
    topics: Dict[int, str] = {}
    chunks = []                 # [(start, end, [(log time, channel id)])]
    with open(mcap_path(bag_dir), 'rb') as stream:
        for record in StreamReader(stream, skip_magic=False, emit_chunks=True).records:
            if isinstance(record, Chunk):
                msgs = [(r.log_time, r.channel_id) for r in breakup_chunk(record)
                        if isinstance(r, Message)]
                chunks.append((record.message_start_time, record.message_end_time, msgs))
            elif isinstance(record, Channel):
                topics[record.id] = record.topic
    parts, newest, top = [], {}, None
    for k, (start, end, msgs) in enumerate(chunks):
        if top is not None and start < top[1] and len(parts) < most:
            early: Dict[int, list] = {}
            for t, cid in msgs:
                if t < top[1]:
                    early.setdefault(cid, []).append(t)
            what = '; '.join(
                f'{topics.get(cid, cid)} x{len(ts)} at {_ns(ts[0])}..{_ns(ts[-1])} s '
                f'(its newest before: {_ns(newest[cid]) + " s" if cid in newest else "none"})'
                for cid, ts in early.items())
            parts.append(f'chunk {k} [{_ns(start)}..{_ns(end)} s, {len(msgs)} messages] '
                         f'starts before chunk {top[0]} (at {_ns(top[1])} s); logged before '
                         f'that: {what}')
        if top is None or start >= top[1]:
            top = (k, start)
        for t, cid in msgs:
            newest[cid] = max(newest.get(cid, t), t)
    return ' | '.join(parts) or 'no chunk found out of order'


def check_bag(bag_dir: str, *, max_span_s: Optional[float] = None,
              max_gap_s: float = 5.0) -> Dict[str, int]:
    """Assert the bag is consistent (see the module docstring); returns counts per topic."""
    times: Dict[str, list] = {}
    last_json: Dict[str, str] = {}
    with open(mcap_path(bag_dir), 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary is not None, f'{bag_dir}: no MCAP summary'
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            times.setdefault(channel.topic, []).append(message.log_time)
            if channel.topic.endswith('/metadata') and schema.name == 'std_msgs/msg/String':
                # CDR string: 4-byte header, u32 length, text, NUL
                n = int.from_bytes(message.data[4:8], 'little')
                last_json[channel.topic] = message.data[8:8 + n - 1].decode()
        chunk_starts = [c.message_start_time for c in summary.chunk_indexes]
    assert chunk_starts == sorted(chunk_starts), \
        f'{bag_dir}: chunks out of time order: {chunk_order_report(bag_dir)}'
    counts = {topic: len(t) for topic, t in times.items()}
    stats = {summary.channels[cid].topic: n
             for cid, n in summary.statistics.channel_message_counts.items() if n}
    assert counts == stats, f'{bag_dir}: messages {counts} != MCAP statistics {stats}'
    every = sorted(t for ts in times.values() for t in ts)
    for topic, ts in times.items():
        assert ts == sorted(ts), f'{bag_dir}: {topic} log times go back'
    if every:
        span_s = (every[-1] - every[0]) / NS
        gap_s = max((b - a for a, b in zip(every, every[1:])), default=0) / NS
        assert gap_s <= max_gap_s, f'{bag_dir}: a gap of {gap_s:g} s in the timeline'
        if max_span_s is not None:
            assert span_s <= max_span_s, f'{bag_dir}: spans {span_s:g} s > {max_span_s:g} s'
        assert summary.statistics.message_start_time == every[0]
        assert summary.statistics.message_end_time == every[-1]
    with open(os.path.join(bag_dir, 'metadata.yaml'), encoding='utf-8') as stream:
        info = yaml.safe_load(stream)['rosbag2_bagfile_information']
    assert info['ros_distro'] == 'jazzy'
    assert info['relative_file_paths'] == [os.path.basename(mcap_path(bag_dir))]
    listed = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert {k: v for k, v in listed.items() if v} == counts
    assert info['message_count'] == sum(counts.values()) == info['files'][0]['message_count']
    if every:
        assert info['starting_time']['nanoseconds_since_epoch'] == every[0]
        assert info['duration']['nanoseconds'] == every[-1] - every[0]
    custom = info.get('custom_data') or {}
    for topic, text in last_json.items():
        assert json.loads(custom[f'vehicle_longdyn.metadata:{topic}']) == json.loads(text)
    return counts
