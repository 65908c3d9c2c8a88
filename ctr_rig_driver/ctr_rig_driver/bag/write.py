"""What the recorder needs to write a bag ``ros2 bag`` reads: connections, QoS and types.

The message definition and RIHS01 hash of each connection come from the rosbags Jazzy
typestore (project types from their installed ``.msg`` files), the offered QoS from the
publishers, as ``ros2 bag record`` writes them.
"""
from __future__ import annotations

import importlib
from pathlib import Path
import re

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.typesys import get_types_from_msg
from rosbags.typesys.base import TypesysError

__all__ = ['to_rosbags_qos', 'subscription_qos', 'import_message_class', 'ensure_type']


def _qos_time(nanoseconds: int) -> QosTime:
    return QosTime(nanoseconds // 10**9, nanoseconds % 10**9)


def to_rosbags_qos(profile: QoSProfile) -> Qos:
    """Convert an rclpy QoS profile (as discovered for a publisher) to rosbags' Qos."""
    def enum(target, value, unknown):
        try:
            return target[value.name]
        except KeyError:
            return unknown

    return Qos(
        history=enum(QosHistory, profile.history, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
        durability=enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
        deadline=_qos_time(profile.deadline.nanoseconds),
        lifespan=_qos_time(profile.lifespan.nanoseconds),
        liveliness=enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(publishers: list[TopicEndpointInfo], depth: int) -> QoSProfile:
    """Choose a QoS that matches every publisher, as ``ros2 bag record`` adapts it.

    Reliable only if all publishers are reliable (a reliable reader does not match a
    best-effort writer); transient local only if all publishers offer it.
    """
    profiles = [p.qos_profile for p in publishers]
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        liveliness=LivelinessPolicy.AUTOMATIC,
    )


_MSG_TYPE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*/msg/[A-Z][A-Za-z0-9]*$')


def import_message_class(msgtype: str) -> type:
    """``'std_msgs/msg/Float64'`` -> the generated rclpy message class.

    The type name comes from the graph, i.e. from any program in the domain: only a
    well-formed ``pkg/msg/Name`` whose ``.msg`` definition is installed in the ament index
    is imported, so a made-up type can never import (and run) an arbitrary module.
    """
    if not _MSG_TYPE.match(msgtype) or _find_msg_file(msgtype) is None:
        raise ValueError(f'{msgtype!r} is not an installed message type')
    package, _, name = msgtype.rpartition('/')
    module = importlib.import_module(package.replace('/', '.'))
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise ValueError(f'{msgtype!r} is not an installed message type')
    return cls


def _find_msg_file(msgtype: str) -> Path | None:
    """Find the installed ``.msg`` definition of ``msgtype`` (``share/<pkg>/msg/<Name>.msg``)."""
    package, _, name = msgtype.split('/', 2)
    try:
        share = Path(get_package_share_directory(package))
    except (PackageNotFoundError, OSError):   # OSError: no AMENT_PREFIX_PATH
        return None
    path = share / 'msg' / f'{name.rpartition("/")[2]}.msg'
    return path if path.is_file() else None


def ensure_type(typestore, msgtype: str) -> tuple[str, str]:
    """Message definition and RIHS01 hash of ``msgtype``.

    Types missing from the Jazzy typestore (project messages) are loaded from their
    installed ``.msg`` files, dependencies included. Raises KeyError if not found.
    """
    for _ in range(64):
        try:
            msgdef, _ = typestore.generate_msgdef(msgtype, ros_version=2)
            return msgdef, typestore.hash_rihs01(msgtype)
        except (TypesysError, KeyError) as exc:
            missing = re.search(r"'([^']+/[^']+)'", str(exc))
            name = missing.group(1) if missing else msgtype
            path = _find_msg_file(name)
            if path is None or name in typestore.fielddefs:
                raise KeyError(f'no message definition found for {name}') from None
            typestore.register(get_types_from_msg(path.read_text(), name))
    raise KeyError(f'message definition of {msgtype} is too deeply nested')
