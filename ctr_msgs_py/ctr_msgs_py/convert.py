"""Plain arrays <-> the CDR bytes of standard ROS messages, fast.

The ``encode_*`` functions return the serialized message (CDR bytes) that
``publisher.publish(data)`` sends as it is (rclpy's ``Publisher.publish`` publishes a
``bytes`` argument raw; a bytearray or memoryview is refused). Building a 101-pose
nav_msgs/Path field by field costs milliseconds in rclpy because every setter checks
types; encoding it here costs tens of microseconds.

Format: what rmw_fastrtps (ROS 2 Jazzy) writes: the 4-byte encapsulation header
``00 01 00 00`` (plain CDR, little endian, XCDR1), then the fields in order. Offsets for
alignment count from the end of that header; every primitive is aligned to its size
(float64 to 8); a string is a uint32 length that counts the terminating NUL, the UTF-8
bytes and the NUL; a sequence is a uint32 count then the elements (no alignment padding
when the sequence is empty). Padding bytes are zero here (Fast DDS leaves them as
whatever was in its buffer; readers ignore them).

Stamps are (sec: int32, nanosec: uint32), e.g. ``clock.now().seconds_nanoseconds()``.
Positions m, quaternions (x, y, z, w), joint values rad or m. Values are written as given
(NaN included): validation is the caller's job.

Markers (visualization_msgs/MarkerArray) are described by :class:`MarkerSpec` (the fields
a marker of this project sets; every other field is empty or zero) and encoded by
:func:`encode_marker_array`, all markers sharing one header.

``decode_joint_state`` and ``decode_float64`` read commands from the bytes a raw
subscription takes, without building rclpy message objects.

Bytes only: no rclpy message type is imported here. The message objects for low-rate topics
(diagnostics, status) are built by ``ctr_msgs_py.messages``.
"""
from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np

_ENCAPSULATION = b'\x00\x01\x00\x00'
_POSE_BYTES = 7 * 8  # Point (x, y, z) + Quaternion (x, y, z, w), float64


def _pad(offset: int, alignment: int) -> int:
    return -offset % alignment


def _utf8(text: str, what: str) -> bytes:
    if not isinstance(text, str):
        raise TypeError(f'{what}: expected str, got {type(text).__name__}')
    if '\0' in text:
        raise ValueError(f'{what}: a ROS string cannot contain NUL characters')
    return text.encode('utf-8')


def _header(stamp_sec: int, stamp_nanosec: int, frame_id: str) -> bytes:
    """std_msgs/Header; valid at any 4-aligned offset (it holds no 8-byte field)."""
    try:
        stamp = struct.pack('<iI', stamp_sec, stamp_nanosec)
    except struct.error:
        raise ValueError(f'stamp: ({stamp_sec!r}, {stamp_nanosec!r}) is not an int32 sec and '
                         'uint32 nanosec') from None
    frame = _utf8(frame_id, 'frame_id')
    return stamp + struct.pack('<I', len(frame) + 1) + frame + b'\0'


def _poses(positions: Any, quaternions: Any) -> np.ndarray:
    """(N, 7) float64 rows x, y, z, qx, qy, qz, qw."""
    p = np.asarray(positions, dtype=np.float64)
    q = np.asarray(quaternions, dtype=np.float64)
    if p.size == 0 and q.size == 0:
        return np.empty((0, 7))
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f'positions: expected shape (N, 3), got {p.shape}')
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f'quaternions: expected shape (N, 4), got {q.shape}')
    if len(p) != len(q):
        raise ValueError(f'positions and quaternions: {len(p)} positions but {len(q)} quaternions')
    return np.concatenate((p, q), axis=1)


def encode_float64(value: float) -> bytes:
    """std_msgs/msg/Float64."""
    return _ENCAPSULATION + struct.pack('<d', value)


def encode_path(stamp_sec: int, stamp_nanosec: int, frame_id: str,
                positions: Any, quaternions: Any) -> bytes:
    """nav_msgs/msg/Path of N poses, each PoseStamped carrying the Path's header.

    positions: (N, 3) m; quaternions: (N, 4) x, y, z, w.
    """
    poses = _poses(positions, quaternions)
    n = len(poses)
    head = _header(stamp_sec, stamp_nanosec, frame_id)
    count_at = len(head) + _pad(len(head), 4)
    first = count_at + 4                           # PoseStamped 0, 4-aligned
    first_pose = first + len(head) + _pad(first + len(head), 8)
    # Every later PoseStamped starts 8-aligned (after 8-byte doubles): one fixed stride.
    pose_at = len(head) + _pad(len(head), 8)
    stride = pose_at + _POSE_BYTES
    size = first_pose + _POSE_BYTES + (n - 1) * stride if n else first
    out = np.zeros(4 + size, dtype=np.uint8)
    out[:4] = np.frombuffer(_ENCAPSULATION, np.uint8)
    body = out[4:]
    hb = np.frombuffer(head, np.uint8)
    body[:len(head)] = hb
    body[count_at:first] = np.frombuffer(struct.pack('<I', n), np.uint8)
    if n:
        body[first:first + len(head)] = hb
        body[first_pose:first_pose + _POSE_BYTES] = np.frombuffer(poses[0].tobytes(), np.uint8)
        rows = body[first_pose + _POSE_BYTES:].reshape(n - 1, stride)
        rows[:, :len(head)] = hb
        rows[:, pose_at:].view('<f8')[:] = poses[1:]
    return out.tobytes()


def encode_pose_array(stamp_sec: int, stamp_nanosec: int, frame_id: str,
                      positions: Any, quaternions: Any) -> bytes:
    """geometry_msgs/msg/PoseArray of N poses. positions: (N, 3) m; quaternions: (N, 4) xyzw."""
    poses = _poses(positions, quaternions)
    head = _header(stamp_sec, stamp_nanosec, frame_id)
    count_at = len(head) + _pad(len(head), 4)
    parts = [_ENCAPSULATION, head, bytes(count_at - len(head)), struct.pack('<I', len(poses))]
    if len(poses):
        parts += [bytes(_pad(count_at + 4, 8)), poses.astype('<f8').tobytes()]
    return b''.join(parts)


def _float64_sequence(parts: list, offset: int, values: Any, what: str) -> int:
    array = np.asarray(values, dtype='<f8')
    if array.ndim != 1:
        raise ValueError(f'{what}: expected a 1-D sequence, got shape {array.shape}')
    pad = _pad(offset, 4)
    parts += [bytes(pad), struct.pack('<I', len(array))]
    offset += pad + 4
    if len(array):
        pad = _pad(offset, 8)
        parts += [bytes(pad), array.tobytes()]
        offset += pad + array.nbytes
    return offset


def _names_into(parts: list, names: Sequence[str], offset: int) -> int:
    """A JointState's name sequence, starting at ``offset``; the offset after it."""
    pad = _pad(offset, 4)
    parts += [bytes(pad), struct.pack('<I', len(names))]
    offset += pad + 4
    for name in names:
        data = _utf8(name, 'names')
        pad = _pad(offset, 4)
        parts += [bytes(pad), struct.pack('<I', len(data) + 1), data, b'\0']
        offset += pad + 4 + len(data) + 1
    return offset


@lru_cache(maxsize=64)
def _names(names: tuple, offset: int) -> tuple[bytes, int]:
    parts: list[bytes] = []
    end = _names_into(parts, names, offset)
    return b''.join(parts), end


def encode_joint_state(stamp_sec: int, stamp_nanosec: int, names: Sequence[str],
                       positions: Any, velocities: Any = (), efforts: Any = (),
                       frame_id: str = '') -> bytes:
    """sensor_msgs/msg/JointState. positions rad or m per joint; velocities, efforts optional.

    Lengths are written as given (ROS allows empty velocity/effort arrays).
    """
    head = _header(stamp_sec, stamp_nanosec, frame_id)
    if isinstance(names, tuple):   # a node's own names, the same every message: encoded once
        encoded, offset = _names(names, len(head))
        parts: list[bytes] = [_ENCAPSULATION, head, encoded]
    else:
        parts = [_ENCAPSULATION, head]
        offset = _names_into(parts, names, len(head))
    offset = _float64_sequence(parts, offset, positions, 'positions')
    offset = _float64_sequence(parts, offset, velocities, 'velocities')
    _float64_sequence(parts, offset, efforts, 'efforts')
    return b''.join(parts)


def encode_wrench_stamped(stamp_sec: int, stamp_nanosec: int, frame_id: str, force: Any,
                          moment: Any) -> bytes:
    """geometry_msgs/msg/WrenchStamped: force (N) and torque (N m), x y z each."""
    head = _header(stamp_sec, stamp_nanosec, frame_id)
    values = [float(v) for v in force] + [float(v) for v in moment]
    if len(values) != 6:
        raise ValueError(f'wrench: expected 3 force and 3 torque components, got {len(values)}')
    return b''.join((_ENCAPSULATION, head, bytes(_pad(len(head), 8)), struct.pack('<6d', *values)))


# --- decoding commands ------------------------------------------------------------------------


class JointStateFields(NamedTuple):
    """What a command reads of a sensor_msgs/JointState: header stamp (sec, nanosec),
    frame_id, and the names and positions (velocity and effort are not read).
    """

    stamp: tuple[int, int]
    frame_id: str
    name: tuple
    position: tuple


_ORDERS = {1: '<', 0: '>'}   # CDR encapsulation byte 1: little or big endian
_U32 = {k: struct.Struct(o + 'I') for k, o in _ORDERS.items()}
_STAMP = {k: struct.Struct(o + 'iI') for k, o in _ORDERS.items()}


def _encapsulation(data: Any, what: str) -> int:
    if not isinstance(data, bytes) or len(data) < 4 or data[0] != 0 or data[1] not in _ORDERS:
        raise ValueError(f'{what}: not CDR data')
    return data[1]


def _string(data: bytes, offset: int, u32: struct.Struct) -> tuple[str, int]:
    """(the string at ``offset``, the offset after it); offsets from the buffer's start."""
    offset += -offset % 4          # the body starts 4-aligned after the 4-byte header
    (size,) = u32.unpack_from(data, offset)
    start, end = offset + 4, offset + 4 + size
    if size == 0 or end > len(data):
        raise struct.error('a string runs past the end of the data')
    return data[start:end - 1].split(b'\0', 1)[0].decode('utf-8'), end   # C string: to its NUL


def decode_joint_state(data: bytes) -> JointStateFields:
    """sensor_msgs/msg/JointState from its CDR bytes (what a raw subscription takes), as
    rclpy would read it, for the fields a command uses. ValueError ``JointState: reason``
    for bytes that are not one (truncated, not UTF-8, ...).
    """
    order = _encapsulation(data, 'JointState')
    u32 = _U32[order]
    try:
        stamp = _STAMP[order].unpack_from(data, 4)
        frame, offset = _string(data, 12, u32)
        offset += -offset % 4
        (count,) = u32.unpack_from(data, offset)
        offset += 4
        if 5 * count > len(data) - offset:
            raise struct.error(f'{count} names cannot fit')
        names = []
        for _ in range(count):
            name, offset = _string(data, offset, u32)
            names.append(name)
        offset += -offset % 4
        (count,) = u32.unpack_from(data, offset)
        offset += 4
        positions = ()
        if count:
            offset += -(offset - 4) % 8     # alignment counts from the end of the header
            if 8 * count > len(data) - offset:
                raise struct.error(f'{count} positions cannot fit')
            positions = struct.unpack_from(f'{_ORDERS[order]}{count}d', data, offset)
    except (struct.error, UnicodeDecodeError) as exc:
        raise ValueError(f'JointState: cannot decode ({exc})') from None
    return JointStateFields(stamp, frame, tuple(names), positions)


class WrenchStampedFields(NamedTuple):
    """A geometry_msgs/WrenchStamped: header stamp (sec, nanosec), frame_id, force and torque."""

    stamp: tuple[int, int]
    frame_id: str
    force: tuple
    torque: tuple


def decode_wrench_stamped(data: bytes) -> WrenchStampedFields:
    """geometry_msgs/msg/WrenchStamped from its CDR bytes (a raw subscription's); ValueError
    ``WrenchStamped: reason`` for bytes that are not one.
    """
    order = _encapsulation(data, 'WrenchStamped')
    u32 = _U32[order]
    try:
        stamp = _STAMP[order].unpack_from(data, 4)
        frame, offset = _string(data, 12, u32)
        offset += -(offset - 4) % 8     # alignment counts from the end of the encapsulation
        if offset + 48 > len(data):
            raise struct.error('the wrench runs past the end of the data')
        values = struct.unpack_from(f'{_ORDERS[order]}6d', data, offset)
    except (struct.error, UnicodeDecodeError) as exc:
        raise ValueError(f'WrenchStamped: cannot decode ({exc})') from None
    return WrenchStampedFields(stamp, frame, values[:3], values[3:])


def decode_float64(data: bytes) -> float:
    """std_msgs/msg/Float64 from its CDR bytes; ValueError ``Float64: reason``."""
    order = _encapsulation(data, 'Float64')
    if len(data) < 12:
        raise ValueError('Float64: cannot decode (8 bytes expected after the header)')
    return struct.unpack_from(_ORDERS[order] + 'd', data, 4)[0]


# --- visualization_msgs/MarkerArray ---------------------------------------------------------

_IDENTITY_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class MarkerSpec:
    """One visualization_msgs/Marker: what a marker of this project sets.

    ns, id: the marker's identity (a later marker with the same pair replaces it).
    type, action: the Marker constants (e.g. LINE_STRIP = 4, ADD = 0, DELETEALL = 3).
    pose: (x, y, z, qx, qy, qz, qw), m; scale: (x, y, z), m (meaning depends on the type);
    color: (r, g, b, a) in [0, 1]; points: (N, 3) m or empty; text: UTF-8.
    lifetime (0: forever), frame_locked, per-point colors, textures, UV coordinates and
    meshes are left empty.
    """

    ns: str
    id: int
    type: int
    action: int = 0
    pose: tuple = _IDENTITY_POSE
    scale: tuple = (1.0, 1.0, 1.0)
    color: tuple = (1.0, 1.0, 1.0, 1.0)
    points: Any = ()
    text: str = ''


class _Cdr:
    """Plain CDR writer: parts and the offset from the end of the encapsulation header."""

    __slots__ = ('parts', 'offset')

    def __init__(self):
        self.parts: list[bytes] = [_ENCAPSULATION]
        self.offset = 0

    def put(self, alignment: int, data: bytes) -> None:
        pad = -self.offset % alignment
        if pad:
            self.parts.append(bytes(pad))
        self.parts.append(data)
        self.offset += pad + len(data)

    def string(self, data: bytes) -> None:
        self.put(4, struct.pack('<I', len(data) + 1) + data + b'\0')


_MARKER_FIXED = struct.Struct('<3i')          # id, type, action
_MARKER_GEOMETRY = struct.Struct('<10d4f')   # pose (7), scale (3); color (4 float32)
# After the color (offset 4-aligned): lifetime (int32, uint32), frame_locked (bool).
_MARKER_LIFETIME = struct.pack('<iI', 0, 0) + b'\0'
_EMPTY_STRING = struct.pack('<I', 1) + b'\0'


def _marker(out: _Cdr, head: bytes, marker: MarkerSpec) -> None:
    out.put(4, head)
    out.string(_utf8(marker.ns, 'ns'))
    try:
        out.put(4, _MARKER_FIXED.pack(marker.id, marker.type, marker.action))
        geometry = _MARKER_GEOMETRY.pack(*marker.pose, *marker.scale, *marker.color)
    except struct.error as exc:
        raise ValueError(f'marker {marker.ns!r} {marker.id!r}: {exc}') from None
    out.put(8, geometry[:80])                # pose and scale, float64
    out.put(4, geometry[80:])                # color, float32
    out.put(4, _MARKER_LIFETIME)
    points = np.asarray(marker.points, dtype='<f8')
    if points.size == 0:
        out.put(4, b'\0\0\0\0')
    else:
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f'points: expected shape (N, 3), got {points.shape}')
        out.put(4, struct.pack('<I', len(points)))
        out.put(8, points.tobytes())
    out.put(4, b'\0\0\0\0')                  # colors: empty
    out.put(4, _EMPTY_STRING)                 # texture_resource
    # texture (sensor_msgs/CompressedImage): header (stamp 0, frame ''), format '', no data
    out.put(4, b'\0' * 8 + _EMPTY_STRING)
    out.put(4, _EMPTY_STRING)
    out.put(4, b'\0\0\0\0')                  # texture data: empty
    out.put(4, b'\0\0\0\0')                  # uv_coordinates: empty
    out.string(_utf8(marker.text, 'text'))
    out.put(4, _EMPTY_STRING)                 # mesh_resource
    out.put(4, _EMPTY_STRING)                 # mesh_file.filename
    out.put(4, b'\0\0\0\0')                  # mesh_file.data: empty
    out.put(1, b'\0')                         # mesh_use_embedded_materials


def encode_marker_array(stamp_sec: int, stamp_nanosec: int, frame_id: str,
                        markers: Sequence[MarkerSpec]) -> bytes:
    """visualization_msgs/msg/MarkerArray; every marker carries this header."""
    head = _header(stamp_sec, stamp_nanosec, frame_id)
    out = _Cdr()
    out.put(4, struct.pack('<I', len(markers)))
    for marker in markers:
        _marker(out, head, marker)
    return b''.join(out.parts)
