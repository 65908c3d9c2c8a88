"""The CDR encoders against rclpy's own serialization, byte for byte, and over a real topic.

rmw_fastrtps' ``serialize_message`` leaves alignment padding uninitialised (whatever was in
its buffer: seen as e.g. ``ab 02`` after a name) and may return a few bytes past the end of
the data (its buffer-size estimate). So each comparison goes through `reference`: a plain,
field-by-field CDR writer driven by the message's own type description that also marks
its padding bytes. Encoder output must equal `reference` exactly (zero padding), and
`reference` must equal ``serialize_message`` at every byte that is not padding, with only
trailing bytes beyond that. Both byte strings must deserialize to the original message.
"""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ctr_msgs_py import contract, convert, messages

_PRIMITIVES = {'double': 'd', 'float': 'f', 'int32': 'i', 'uint32': 'I', 'int8': 'b',
               'uint8': 'B', 'octet': 'c', 'boolean': '?', 'int64': 'q', 'uint64': 'Q',
               'int16': 'h', 'uint16': 'H'}


class _Ref:
    """Field-by-field CDR writer (XCDR1, little endian) that records padding offsets."""

    def __init__(self):
        self.data = bytearray(b'\x00\x01\x00\x00')
        self.padding: set[int] = set()

    def align(self, n):
        while (len(self.data) - 4) % n:
            self.padding.add(len(self.data))
            self.data.append(0)

    def primitive(self, kind, value):
        code = _PRIMITIVES[kind]
        self.align(struct.calcsize(code))
        self.data += struct.pack('<' + code, value)

    def string(self, text):
        raw = text.encode('utf-8')
        self.primitive('uint32', len(raw) + 1)
        self.data += raw + b'\0'

    def value(self, kind, value):
        if kind.startswith('sequence<'):
            inner = kind[len('sequence<'):-1]
            self.primitive('uint32', len(value))
            for item in value:
                self.value(inner, item)
        elif kind == 'string':
            self.string(value)
        elif kind in _PRIMITIVES:
            self.primitive(kind, value)
        else:
            self.message(value)

    def message(self, msg):
        for name, kind in msg.get_fields_and_field_types().items():
            self.value(kind, getattr(msg, name))


def reference(msg) -> tuple[bytes, set[int]]:
    ref = _Ref()
    ref.message(msg)
    return bytes(ref.data), ref.padding


def assert_encodes(encoded: bytes, msg) -> None:
    """``encoded`` is exactly the reference CDR of ``msg`` and agrees with rclpy's."""
    expected, padding = reference(msg)
    assert encoded == expected
    theirs = serialize_message(msg)
    assert len(theirs) >= len(expected)
    assert len(theirs) - len(expected) <= 8  # trailing buffer slack only (seen: 0, 4, 8)
    differ = [i for i in range(len(expected)) if theirs[i] != expected[i]]
    assert set(differ) <= padding, f'bytes differ outside padding at {differ}'
    assert deserialize_message(encoded, type(msg)) == msg
    assert deserialize_message(theirs, type(msg)) == msg


def _rng_poses(n, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True) if n else 1.0
    return rng.normal(scale=0.1, size=(n, 3)), q


def _pose_list(positions, quaternions):
    from geometry_msgs.msg import Pose
    poses = []
    for p, q in zip(positions, quaternions):
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = (float(v) for v in p)
        (pose.orientation.x, pose.orientation.y, pose.orientation.z,
         pose.orientation.w) = (float(v) for v in q)
        poses.append(pose)
    return poses


def path_msg(sec, nsec, frame, positions, quaternions) -> Path:
    msg = Path()
    msg.header.stamp = Time(sec=sec, nanosec=nsec)
    msg.header.frame_id = frame
    for pose in _pose_list(positions, quaternions):
        stamped = PoseStamped()
        stamped.header.stamp = Time(sec=sec, nanosec=nsec)
        stamped.header.frame_id = frame
        stamped.pose = pose
        msg.poses.append(stamped)
    return msg


def pose_array_msg(sec, nsec, frame, positions, quaternions) -> PoseArray:
    msg = PoseArray()
    msg.header.stamp = Time(sec=sec, nanosec=nsec)
    msg.header.frame_id = frame
    msg.poses = _pose_list(positions, quaternions)
    return msg


# Frame ids of every length mod 8 (header alignment), empty, non-ASCII (UTF-8 length).
FRAMES = ['', 'a', 'ab', 'abc', 'ctr_base', 'ctr_base1', 'ctr_bas', 'frame_x', 'b\u00e4se',
          'x' * 257]


@pytest.mark.parametrize('n', [0, 1, 2, 3, 101])
@pytest.mark.parametrize('frame', FRAMES)
def test_path_matches_rclpy(n, frame):
    positions, quaternions = _rng_poses(n, seed=n)
    encoded = convert.encode_path(1700000000, 123456789, frame, positions, quaternions)
    assert_encodes(encoded, path_msg(1700000000, 123456789, frame, positions, quaternions))


@pytest.mark.parametrize('n', [0, 1, 2, 3, 101])
@pytest.mark.parametrize('frame', FRAMES)
def test_pose_array_matches_rclpy(n, frame):
    positions, quaternions = _rng_poses(n, seed=n + 7)
    encoded = convert.encode_pose_array(-5, 4294967295, frame, positions, quaternions)
    assert_encodes(encoded, pose_array_msg(-5, 4294967295, frame, positions, quaternions))


def test_path_round_trip_values_exact():
    positions, quaternions = _rng_poses(101, seed=3)
    positions[5] = [math.nan, math.inf, -0.0]  # written as given, bit for bit
    msg = deserialize_message(convert.encode_path(12, 34, 'ctr_base', positions, quaternions),
                              Path)
    assert len(msg.poses) == 101
    got = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z,
                     p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z,
                     p.pose.orientation.w] for p in msg.poses])
    np.testing.assert_array_equal(got, np.hstack([positions, quaternions]))
    assert math.copysign(1.0, got[5, 2]) == -1.0
    assert {(p.header.stamp.sec, p.header.stamp.nanosec, p.header.frame_id)
            for p in msg.poses} == {(12, 34, 'ctr_base')}


def test_path_accepts_lists_and_float32():
    positions = np.zeros((2, 3), dtype=np.float32)
    quaternions = [[0, 0, 0, 1], [0, 0, 0, 1]]
    msg = deserialize_message(convert.encode_path(0, 0, 'f', positions, quaternions), Path)
    assert [p.pose.orientation.w for p in msg.poses] == [1.0, 1.0]


@pytest.mark.parametrize('value', [0.0, -0.0, 1.5707963267948966, -1e308, 5e-324,
                                   math.inf, -math.inf])
def test_float64_matches_rclpy(value):
    assert_encodes(convert.encode_float64(value), Float64(data=value))


def test_float64_nan():
    encoded = convert.encode_float64(math.nan)
    assert encoded[:4] == b'\x00\x01\x00\x00' and len(encoded) == 12
    assert math.isnan(deserialize_message(encoded, Float64).data)


def _joint_state(sec, nsec, names, positions, velocities=(), efforts=(), frame=''):
    msg = JointState()
    msg.header.stamp = Time(sec=sec, nanosec=nsec)
    msg.header.frame_id = frame
    msg.name = list(names)
    msg.position = list(positions)
    msg.velocity = list(velocities)
    msg.effort = list(efforts)
    return msg


JOINT_CASES = [
    ([], [], [], []),
    (list(contract.JOINT_NAMES), [1.0, 0.02], [], []),
    (list(contract.JOINT_NAMES), [1.0, 0.02], [0.1, 0.0], [3.0, -4.0]),
    ([contract.DISK_READING_JOINT], [0.5], [], []),
    (['x'], [1.0], [], []),
    (['x', 'yy', 'zzz', ''], [1.0, 2.0, 3.0, 4.0], [1.0], []),
    (['', ''], [], [], [7.0]),  # lengths need not agree in a ROS message
    (['j' * 10000], [2.0], [], []),
    (['gel\u00e4nk', 'k'], [1.0, 2.0], [], [5.0, 6.0]),
]


@pytest.mark.parametrize('frame', ['', 'a', 'abc', 'ctr_base'])
@pytest.mark.parametrize('names, positions, velocities, efforts', JOINT_CASES)
def test_joint_state_matches_rclpy(frame, names, positions, velocities, efforts):
    encoded = convert.encode_joint_state(3, 999999999, names, np.array(positions),
                                         velocities, efforts, frame_id=frame)
    assert_encodes(encoded, _joint_state(3, 999999999, names, positions, velocities, efforts,
                                         frame))
    # a tuple of names (a node's own, encoded once and kept): the same bytes, every time
    for _ in range(2):
        assert convert.encode_joint_state(3, 999999999, tuple(names), np.array(positions),
                                          velocities, efforts, frame_id=frame) == encoded


def test_publisher_accepts_encoded_bytes(ros_client):
    """Encoded bytes published raw arrive as an intact nav_msgs/Path and PoseArray."""
    node = ros_client.node
    topic = f'/ctr_test_{ros_client.context.get_domain_id()}/centerline'
    received = ros_client.collect(Path, topic, qos=contract.PREDICTION_QOS)
    frames = ros_client.collect(PoseArray, topic + '_frames', qos=contract.PREDICTION_QOS)
    pub = node.create_publisher(Path, topic, contract.PREDICTION_QOS)
    pub_frames = node.create_publisher(PoseArray, topic + '_frames', contract.PREDICTION_QOS)
    assert ros_client.wait_for_subscriber(pub) and ros_client.wait_for_subscriber(pub_frames)
    positions, quaternions = _rng_poses(101, seed=11)
    pub.publish(convert.encode_path(42, 7, 'ctr_base', positions, quaternions))
    pub_frames.publish(convert.encode_pose_array(42, 7, 'ctr_bas', positions, quaternions))
    assert ros_client.wait_for(lambda: received and frames, timeout=10.0)
    assert received[0] == path_msg(42, 7, 'ctr_base', positions, quaternions)
    assert frames[0] == pose_array_msg(42, 7, 'ctr_bas', positions, quaternions)


@pytest.mark.parametrize('call, message', [
    (lambda: convert.encode_path(0, 0, 'f', np.zeros((2, 3)), np.zeros((3, 4))),
     'positions and quaternions: 2 positions but 3 quaternions'),
    (lambda: convert.encode_path(0, 0, 'f', np.zeros((2, 2)), np.zeros((2, 4))),
     'positions: expected shape (N, 3), got (2, 2)'),
    (lambda: convert.encode_pose_array(0, 0, 'f', np.zeros((2, 3)), np.zeros(8)),
     'quaternions: expected shape (N, 4), got (8,)'),
    (lambda: convert.encode_path(2**31, 0, 'f', np.zeros((0, 3)), np.zeros((0, 4))),
     'stamp: (2147483648, 0) is not an int32 sec and uint32 nanosec'),
    (lambda: convert.encode_pose_array(0, -1, 'f', np.zeros((0, 3)), np.zeros((0, 4))),
     'stamp: (0, -1) is not an int32 sec and uint32 nanosec'),
    (lambda: convert.encode_joint_state(0, 0, ['a\0b'], [1.0]),
     'names: a ROS string cannot contain NUL characters'),
    (lambda: convert.encode_joint_state(0, 0, ['a'], [[1.0]]),
     'positions: expected a 1-D sequence, got shape (1, 1)'),
])
def test_encoder_rejects_bad_input(call, message):
    with pytest.raises(ValueError) as info:
        call()
    assert str(info.value) == message


def test_joint_state_msg():
    msg = messages.joint_state_msg((5, 6), contract.JOINT_NAMES, np.array([1.0, 0.01]))
    assert msg == _joint_state(5, 6, contract.JOINT_NAMES, [1.0, 0.01])
    msg = messages.joint_state_msg(Time(sec=1, nanosec=2), ['disk_reading'], [0.25],
                                  velocities=[0.5], frame_id='ctr_base')
    assert msg == _joint_state(1, 2, ['disk_reading'], [0.25], [0.5], frame='ctr_base')
    # the builder and the encoder agree
    assert_encodes(convert.encode_joint_state(1, 2, ['disk_reading'], [0.25], [0.5],
                                              frame_id='ctr_base'), msg)


def test_diagnostic_array_msg():
    msg = messages.diagnostic_array_msg((10, 20), [
        ('ctr_model: solver', 0, 'ok', 'ctr_model', {'solve_time_ms': 1.25, 'stable': True}),
        ('ctr_model: commands', 'warn', '3 rejected', '', {}),
        ('ctr_rig: disk', DiagnosticStatus.ERROR, 'no reading', 'rig', {'last': 'never'}),
    ])
    assert isinstance(msg, DiagnosticArray)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (10, 20)
    assert [s.level for s in msg.status] == [DiagnosticStatus.OK, DiagnosticStatus.WARN,
                                             DiagnosticStatus.ERROR]
    assert [(kv.key, kv.value) for kv in msg.status[0].values] == [
        ('solve_time_ms', '1.25'), ('stable', 'True')]
    assert msg.status[1].message == '3 rejected' and msg.status[2].hardware_id == 'rig'
    assert deserialize_message(serialize_message(msg), DiagnosticArray) == msg
    encoded, _ = reference(msg)  # the reference writer handles bytes/nested types too
    assert deserialize_message(encoded, DiagnosticArray) == msg


def test_diagnostic_status_bad_level():
    with pytest.raises(ValueError) as info:
        messages.diagnostic_status_msg('x', 4, '')
    assert str(info.value) == 'level: 4 is not one of 0 (OK), 1 (WARN), 2 (ERROR), 3 (STALE)'


@pytest.mark.parametrize('frame', ['', 'ctr_base', 'a', 'seven77'])
def test_wrench_stamped_matches_rclpy_both_ways(frame):
    from geometry_msgs.msg import WrenchStamped
    msg = WrenchStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1700000000, 123456789
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = 0.1, -0.25, 3.0
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = -1e-3, 0.0, 2e-3
    raw = serialize_message(msg)
    encoded = convert.encode_wrench_stamped(1700000000, 123456789, frame, (0.1, -0.25, 3.0),
                                            (-1e-3, 0.0, 2e-3))
    # equal but in the padding before the doubles (rclpy leaves it unset; ours is zero)
    head_end = 4 + 12 + len(frame.encode()) + 1
    aligned = 4 + -(-(head_end - 4) // 8) * 8
    assert encoded[:head_end] == raw[:head_end] and encoded[aligned:] == raw[aligned:len(encoded)]
    assert set(encoded[head_end:aligned]) <= {0}
    assert deserialize_message(encoded, WrenchStamped) == msg
    fields = convert.decode_wrench_stamped(raw)
    assert fields == ((1700000000, 123456789), frame, (0.1, -0.25, 3.0), (-1e-3, 0.0, 2e-3))


def test_truncated_wrench_stamped_is_one_clear_error():
    raw = convert.encode_wrench_stamped(1, 2, 'ctr_base', (1, 2, 3), (4, 5, 6))
    with pytest.raises(ValueError, match='^WrenchStamped: cannot decode'):
        convert.decode_wrench_stamped(raw[:-8])
    with pytest.raises(ValueError, match='^WrenchStamped: not CDR data'):
        convert.decode_wrench_stamped(b'\x07')
