"""Read recorded bags into numpy arrays for analysis.

``read_bag`` opens a complete rosbag2 bag (folder with ``metadata.yaml``, any storage
rosbags reads) with rosbags' AnyReader; message types come from the definitions
stored in the bag, falling back to the ROS 2 Jazzy typestore. Times are bag log
times: ns since the Unix epoch as ints, or s as float64 in the ``*_series`` helpers
(float64 resolves ~0.25 us at today's epoch values).

``read_mcap_tolerant`` reads what a killed recorder left behind: an MCAP file
without summary, footer and ``metadata.yaml``. It keeps every complete record and
drops the incomplete tail (see ``ctr_rig_driver.recorder`` for how much that is).
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
import struct
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores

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
    """Whether the file ends with a footer and the closing magic."""
    unread_bytes: int = 0
    """Bytes at the end that did not form a complete record (lost data)."""


def _string(bio: BytesIO) -> str:
    (size,) = struct.unpack('<I', bio.read(4))
    return bio.read(size).decode()


def _records(data: memoryview, start: int) -> Iterable[tuple[int, memoryview, int]]:
    """(opcode, body, end offset) of each complete record from ``start``."""
    pos = start
    while pos + 9 <= len(data):
        opcode = data[pos]
        (size,) = struct.unpack_from('<Q', data, pos + 1)
        end = pos + 9 + size
        if end > len(data):
            return
        yield opcode, data[pos + 9:end], end
        pos = end


def _decompress(payload: bytes, compression: str) -> bytes:
    if compression == '':
        return payload
    if compression == 'zstd':
        try:
            from compression import zstd  # Python >= 3.14
        except ImportError:
            from backports import zstd
        return zstd.decompress(payload)
    if compression == 'lz4':
        from lz4.frame import decompress
        return decompress(payload)
    raise ValueError(f'unsupported MCAP chunk compression {compression!r}')


def scan_mcap(path: str | Path) -> McapScan:
    """Read every complete record of an MCAP file, stopping at a truncated tail.

    Args:
        path: The ``.mcap`` file, or a bag folder holding exactly one.

    An empty file (recorder killed before anything was flushed) gives an empty scan.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if len(files) != 1:
            raise ValueError(f'{path}: expected one .mcap file, found {len(files)}')
        path = files[0]
    data = memoryview(path.read_bytes())
    scan = McapScan()
    if len(data) < len(MCAP_MAGIC):
        # Nothing had left the writer's buffers yet (killed before the first flush).
        scan.unread_bytes = len(data)
        return scan
    if bytes(data[:8]) != MCAP_MAGIC:
        raise ValueError(f'{path}: not an MCAP file')

    schemas: dict[int, tuple[str, str, str]] = {}
    channels: dict[int, tuple[str, int]] = {}
    raw: list[tuple[int, int, bytes]] = []  # (channel, log time, data) in file order

    def handle(opcode: int, body: memoryview) -> None:
        bio = BytesIO(body)
        if opcode == 0x03:
            (sid,) = struct.unpack('<H', bio.read(2))
            name, encoding = _string(bio), _string(bio)
            (size,) = struct.unpack('<I', bio.read(4))
            schemas[sid] = (name, encoding, bio.read(size).decode())
        elif opcode == 0x04:
            cid, sid = struct.unpack('<HH', bio.read(4))
            channels[cid] = (_string(bio), sid)
        elif opcode == 0x05:
            cid, _, log_time, _ = struct.unpack_from('<HIQQ', body, 0)
            raw.append((cid, log_time, bytes(body[22:])))

    end = len(data)
    pos = 8
    for opcode, body, pos in _records(data, 8):
        if opcode == 0x06:
            _, _, size, _ = struct.unpack_from('<QQQI', body, 0)
            bio = BytesIO(body[28:])
            compression = _string(bio)
            (length,) = struct.unpack('<Q', bio.read(8))
            inner = memoryview(_decompress(bio.read(length), compression))
            for inner_op, inner_body, _ in _records(inner, 0):
                handle(inner_op, inner_body)
            scan.chunks += 1
        elif opcode == 0x02:
            scan.complete = bytes(data[pos:pos + 8]) == MCAP_MAGIC
            pos += 8 if scan.complete else 0
            break
        else:
            handle(opcode, body)
    scan.unread_bytes = end - pos

    typestore = get_typestore(Stores.EMPTY)
    typs: dict[str, Any] = {}
    for name, encoding, text in schemas.values():
        if encoding == 'ros2msg':
            typs.update(get_types_from_msg(text, name))
        elif encoding == 'ros2idl':
            parts = text.split(_IDL_SEPARATOR)[1:] if text.startswith(_IDL_SEPARATOR) else [text]
            for part in parts:
                typs.update(get_types_from_idl(part.split('\n', 1)[1] if part.startswith('IDL: ')
                                               else part))
    if not typs:
        typs = dict(_typestore().fielddefs)
    typestore.register(typs)

    for cid, (topic, sid) in channels.items():
        scan.types[topic] = schemas[sid][0] if sid in schemas else ''
        scan.messages.setdefault(topic, [])
    for cid, log_time, payload in raw:
        if cid not in channels:
            continue  # a channel record always precedes its messages; never seen
        topic, _ = channels[cid]
        msg = typestore.deserialize_cdr(payload, scan.types[topic])
        scan.messages[topic].append((log_time, msg))
    for items in scan.messages.values():
        items.sort(key=lambda item: item[0])
    return scan


def read_mcap_tolerant(path: str | Path) -> dict[str, list[tuple[int, Any]]]:
    """Like ``read_bag`` for a bag whose recorder was killed: what was flushed, per topic."""
    return scan_mcap(path).messages
