"""The command decoders (raw CDR -> fields) against rclpy's serializer, and their refusals."""
from __future__ import annotations

import math

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from ctr_msgs_py import contract, convert
from test_convert import JOINT_CASES, _joint_state


@pytest.mark.parametrize('frame', ['', 'a', 'abc', 'ctr_base', 'abcde', 'b\u00e4se'])
@pytest.mark.parametrize('names, positions, velocities, efforts', JOINT_CASES)
def test_joint_state_decodes_what_rclpy_serializes(frame, names, positions, velocities, efforts):
    data = serialize_message(_joint_state(3, 999999999, names, positions, velocities, efforts,
                                          frame))
    assert convert.decode_joint_state(data) == ((3, 999999999), frame, tuple(names),
                                                tuple(positions))
    ours = convert.encode_joint_state(-4, 5, names, positions, velocities, efforts, frame)
    assert convert.decode_joint_state(ours) == ((-4, 5), frame, tuple(names), tuple(positions))


@pytest.mark.parametrize('value', [0.0, -0.0, 1.5, -1e308, math.inf])
def test_float64_decodes_what_rclpy_serializes(value):
    assert convert.decode_float64(serialize_message(Float64(data=value))) == value
    assert math.isnan(convert.decode_float64(convert.encode_float64(math.nan)))


GOOD = convert.encode_joint_state(1, 2, contract.JOINT_NAMES, (0.5, 0.01))


@pytest.mark.parametrize('data, message', [
    (b'', 'JointState: not CDR data'),
    (b'\x00\x07\x00\x00' + GOOD[4:], 'JointState: not CDR data'),
    (GOOD[:10], 'JointState: cannot decode (unpack_from requires a buffer of at least 12 bytes '
                'for unpacking 8 bytes at offset 4 (actual buffer size is 10))'),
    (GOOD[:30], 'JointState: cannot decode (2 names cannot fit)'),
    (GOOD[:40], 'JointState: cannot decode (a string runs past the end of the data)'),
    (GOOD[:-16], 'JointState: cannot decode (2 positions cannot fit)'),   # velocity, effort not read
    (GOOD[:20] + b'\x00\x00\x10\x00' + GOOD[24:], 'JointState: cannot decode (1048576 names '
                                                   'cannot fit)'),
    (GOOD.replace(b'inner_rotation', b'inner_rotat\xff\xfeon'),
     "JointState: cannot decode ('utf-8' codec can't decode byte 0xff in position 11: invalid "
     "start byte)"),
])
def test_joint_state_refuses_what_is_not_one(data, message):
    with pytest.raises(ValueError) as info:
        convert.decode_joint_state(data)
    assert str(info.value) == message


def test_float64_refuses_short_data():
    with pytest.raises(ValueError) as info:
        convert.decode_float64(b'\x00\x01\x00\x00\x01')
    assert str(info.value) == 'Float64: cannot decode (8 bytes expected after the header)'
