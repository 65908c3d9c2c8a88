"""Message objects for low-rate topics (diagnostics, status) and header stamps: the rclpy side
of the conversions (``convert`` writes and reads the CDR bytes of the high-rate ones).
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState

__all__ = ['stamp_ns', 'joint_state_msg', 'diagnostic_status_msg', 'diagnostic_array_msg']

def stamp_ns(stamp: Any) -> int:
    """A header stamp (``builtin_interfaces/Time``) as integer ns, to compare stamps exactly."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _time(stamp: Any) -> Time:
    if isinstance(stamp, Time):
        return stamp
    sec, nanosec = stamp
    return Time(sec=int(sec), nanosec=int(nanosec))


def joint_state_msg(stamp: Any, names: Sequence[str], positions: Any, velocities: Any = (),
                    efforts: Any = (), frame_id: str = '') -> JointState:
    """sensor_msgs/msg/JointState; stamp: builtin_interfaces/Time or (sec, nanosec)."""
    msg = JointState()
    msg.header.stamp = _time(stamp)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in np.ravel(positions)]
    msg.velocity = [float(v) for v in np.ravel(velocities)]
    msg.effort = [float(v) for v in np.ravel(efforts)]
    return msg


_LEVELS = {'OK': 0, 'WARN': 1, 'ERROR': 2, 'STALE': 3}


def diagnostic_status_msg(name: str, level: int | str | bytes, message: str,
                          hardware_id: str = '',
                          values: Mapping[str, Any] | None = None) -> DiagnosticStatus:
    """diagnostic_msgs/msg/DiagnosticStatus.

    level: 0..3 (OK, WARN, ERROR, STALE), their names, or the message's byte constant.
    values: key -> value; values are written with str() (floats in full precision).
    """
    if isinstance(level, str):
        level = _LEVELS[level.upper()]
    if isinstance(level, (bytes, bytearray)):
        level = level[0]
    if not 0 <= int(level) <= 3:
        raise ValueError(f'level: {level} is not one of 0 (OK), 1 (WARN), 2 (ERROR), 3 (STALE)')
    status = DiagnosticStatus(name=name, message=message, hardware_id=hardware_id,
                              level=bytes([int(level)]))
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()]
    return status


def diagnostic_array_msg(stamp: Any, statuses: Iterable[tuple],
                         frame_id: str = '') -> DiagnosticArray:
    """diagnostic_msgs/msg/DiagnosticArray for DIAGNOSTICS.

    stamp: builtin_interfaces/Time or (sec, nanosec). statuses: tuples
    (name, level, message, hardware_id, {key: value}) as for `diagnostic_status_msg`.
    """
    msg = DiagnosticArray()
    msg.header.stamp = _time(stamp)
    msg.header.frame_id = frame_id
    msg.status = [diagnostic_status_msg(*status) for status in statuses]
    return msg
