"""Read recorded bags into numpy arrays for analysis.

``read_bag`` opens a complete rosbag2 bag (folder with ``metadata.yaml``, any storage
rosbags reads) with rosbags' AnyReader; message types come from the definitions
stored in the bag, falling back to the ROS 2 Jazzy typestore. Times are bag log
times: ns since the Unix epoch as ints, or s as float64 in the ``*_series`` helpers
(float64 resolves ~0.25 us at today's epoch values).

``recording`` says what the recording received and missed per topic: the recorder's own
count (``bag.loss``, stored in ``metadata.yaml``), or for a bag another tool recorded, the
message counts with ``lost`` unknown.

``read_mcap_tolerant`` reads what a killed recorder left behind: an MCAP file
without summary, footer and ``metadata.yaml``. It keeps every complete chunk and drops
the incomplete tail: the records are read by the official ``mcap`` reader and decoded by
rosbags with the definitions stored in the file, as ``read_bag`` decodes a complete bag.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
import json
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import breakup_chunk
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader
import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores
import yaml

from .loss import RECORDING_KEY

Bag = Mapping[str, list[tuple[int, Any]]]
"""Topic -> [(log time ns, deserialized message)] in log-time order."""

MCAP_MAGIC = b'\x89MCAP0\r\n'
_IDL_SEPARATOR = '=' * 80 + '\n'


def _typestore():
    return get_typestore(Stores.ROS2_JAZZY)


def read_bag(path: str | Path,
             topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """Read all messages of a rosbag2 bag, per topic: ``[(t_ns, msg), ...]`` in log-time order.

    Args:
        path: Bag folder (the one holding ``metadata.yaml``).
        topics: Only these topics; default all.
    """
    wanted = None if topics is None else set(topics)
    result: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([Path(path)], default_typestore=_typestore()) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for connection in connections:
            result.setdefault(connection.topic, [])
        for connection, t_ns, raw in reader.messages(connections=connections):
            result[connection.topic].append((t_ns, reader.deserialize(raw, connection.msgtype)))
    return result


def topic_counts(path: str | Path) -> dict[str, int]:
    """Count messages per topic, as the bag's metadata lists them."""
    with AnyReader([Path(path)], default_typestore=_typestore()) as reader:
        return {topic: info.msgcount for topic, info in reader.topics.items()}


def recorder_accounting(path: str | Path) -> dict | None:
    """What the project's recorder stored about the recording (``recording``: per topic
    received and lost, ``history_depth``, ``largest_backlog``, ``longest_wait_s``), or None
    for a bag without it (recorded by another tool, or not closed).
    """
    try:
        with open(Path(path) / 'metadata.yaml') as stream:
            meta = yaml.safe_load(stream)
        text = meta['rosbag2_bagfile_information']['custom_data'][RECORDING_KEY]
        stored = json.loads(text)
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError):
        return None
    if not isinstance(stored, dict) or not isinstance(stored.get('recording'), dict):
        return None
    return stored


def recording(path: str | Path) -> dict[str, dict] | None:
    """``{topic: {'received': n, 'lost': k}}`` of a bag; ``lost`` is None where unknown (every
    topic of a bag the project's recorder did not write), with the recorder's ``reason``
    where it gave one. None if the bag cannot be read.
    """
    stored = recorder_accounting(path)
    if stored is not None:
        result = {}
        for topic, entry in sorted(stored['recording'].items()):
            lost = None if entry.get('lost') is None else int(entry['lost'])
            result[topic] = {'received': int(entry.get('received', 0)), 'lost': lost}
            if lost is None and entry.get('reason'):
                result[topic]['reason'] = str(entry['reason'])
        return result
    try:
        counts = topic_counts(path)
    except Exception:   # rosbags raises several kinds for a missing or broken bag
        return None
    return {topic: {'received': count, 'lost': None} for topic, count in sorted(counts.items())}


def topic_types(path: str | Path) -> dict[str, str]:
    """Map each topic to its message type, e.g. ``{'/ctr/x': 'std_msgs/msg/Float64'}``."""
    with AnyReader([Path(path)], default_typestore=_typestore()) as reader:
        return {topic: info.msgtype for topic, info in reader.topics.items()}


def _as_bag(bag: Bag | str | Path, topic: str) -> Bag:
    return read_bag(bag, [topic]) if isinstance(bag, (str, Path)) else bag


def float64_series(bag: Bag | str | Path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """Extract a std_msgs/Float64 topic as ``(t_s, values)``, both (M,) float64.

    Args:
        bag: Result of ``read_bag`` (or ``read_mcap_tolerant``), or a bag folder.
        topic: Topic name.

    Returns:
        Log times in s since the epoch and the ``data`` values, in log-time order.
    """
    items = _as_bag(bag, topic).get(topic, [])
    t_s = np.array([t for t, _ in items], dtype=np.int64) * 1e-9
    values = np.array([m.data for _, m in items], dtype=np.float64)
    return t_s, values


def joint_state_series(bag: Bag | str | Path, topic: str, joint_names: Iterable[str],
                       use_header_stamp: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Extract the positions of named joints from a sensor_msgs/JointState topic.

    Args:
        bag: Result of ``read_bag`` (or ``read_mcap_tolerant``), or a bag folder.
        topic: Topic name.
        joint_names: k joint names, in the column order wanted.
        use_header_stamp: Time from ``header.stamp`` instead of the bag log time.

    Returns:
        ``(t_s, positions)``: (M,) s since the epoch, and (M, k) in the joints' units
        (rad or m); NaN where a message lacks the joint or its position.
    """
    names = list(joint_names)
    items = _as_bag(bag, topic).get(topic, [])
    t_s = np.empty(len(items))
    positions = np.full((len(items), len(names)), np.nan)
    for row, (t_ns, msg) in enumerate(items):
        if use_header_stamp:
            t_s[row] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        else:
            t_s[row] = t_ns * 1e-9
        index = {name: i for i, name in enumerate(msg.name)}
        for col, name in enumerate(names):
            i = index.get(name)
            if i is not None and i < len(msg.position):
                positions[row, col] = msg.position[i]
    return t_s, positions


# -- tolerant MCAP reading ----------------------------------------------------------------

@dataclass
class McapScan:
    """What ``scan_mcap`` found in a (possibly truncated) MCAP file."""

    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    chunks: int = 0
    """Complete chunks read."""
    complete: bool = False
    """Whether the file ends with a footer (its writer closed it)."""
    unread_bytes: int = 0
    """Bytes at the end that did not form a complete record (lost data)."""


def _mcap_file(path: Path) -> Path:
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if len(files) != 1:
            raise ValueError(f'{path}: expected one .mcap file, found {len(files)}')
        return files[0]
    return path


def _stored_types(schemas: Iterable[Schema]):
    """A typestore of the message definitions stored in the file (the Jazzy store if none)."""
    typs: dict[str, Any] = {}
    for schema in schemas:
        text = schema.data.decode()
        if schema.encoding == 'ros2msg':
            typs.update(get_types_from_msg(text, schema.name))
        elif schema.encoding == 'ros2idl':
            parts = text.split(_IDL_SEPARATOR)[1:] if text.startswith(_IDL_SEPARATOR) else [text]
            for part in parts:
                typs.update(get_types_from_idl(part.split('\n', 1)[1] if part.startswith('IDL: ')
                                               else part))
    typestore = get_typestore(Stores.EMPTY)
    typestore.register(typs or dict(_typestore().fielddefs))
    return typestore


def scan_mcap(path: str | Path) -> McapScan:
    """Read every complete record of an MCAP file, stopping at a truncated tail.

    Args:
        path: The ``.mcap`` file, or a bag folder holding exactly one.

    An empty file (recorder killed before anything was flushed) gives an empty scan.
    """
    path = _mcap_file(Path(path))
    size = path.stat().st_size
    scan = McapScan()
    if size < len(MCAP_MAGIC):
        scan.unread_bytes = size  # nothing had left the writer's buffers yet
        return scan
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    raw: list[Message] = []
    good = 0
    with open(path, 'rb') as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise ValueError(f'{path}: not an MCAP file')
        stream.seek(0)
        try:
            for record in StreamReader(stream, emit_chunks=True).records:
                items = breakup_chunk(record) if isinstance(record, Chunk) else [record]
                scan.chunks += isinstance(record, Chunk)
                for item in items:
                    if isinstance(item, Schema):
                        schemas[item.id] = item
                    elif isinstance(item, Channel):
                        channels[item.id] = item
                    elif isinstance(item, Message):
                        raw.append(item)
                good = stream.tell()
                if isinstance(record, Footer):
                    scan.complete = True
        except (McapError, EOFError, ValueError):
            pass  # the tail a killed writer left: keep what came before it
    scan.unread_bytes = 0 if scan.complete else size - good
    typestore = _stored_types(schemas.values())
    for channel in channels.values():
        schema = schemas.get(channel.schema_id)
        scan.types[channel.topic] = schema.name if schema else ''
        scan.messages.setdefault(channel.topic, [])
    for message in raw:
        channel = channels.get(message.channel_id)
        if channel is None:
            continue  # a channel record always precedes its messages
        msg = typestore.deserialize_cdr(message.data, scan.types[channel.topic])
        scan.messages[channel.topic].append((message.log_time, msg))
    for items in scan.messages.values():
        items.sort(key=lambda item: item[0])
    return scan


def read_mcap_tolerant(path: str | Path) -> dict[str, list[tuple[int, Any]]]:
    """Like ``read_bag`` for a bag whose recorder was killed: what was flushed, per topic."""
    return scan_mcap(path).messages
