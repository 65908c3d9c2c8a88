"""The topic contract of the concentric-tube rig: names, QoS, command validation, encoders.

Submodules: `contract` (joint and topic names, QoS profiles, the TOPICS table),
`validate` (command messages -> JointCommand or CommandRejected), `convert` (plain arrays
-> serialized CDR bytes for ``publisher.publish`` and message builders). Depends only on
rclpy, numpy and common_interfaces messages.
"""
from . import contract, convert, validate
from .validate import CommandRejected, JointCommand

__all__ = ['contract', 'convert', 'validate', 'CommandRejected', 'JointCommand']
