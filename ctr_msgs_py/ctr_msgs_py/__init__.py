"""The contract of the concentric-tube rig, and the scaffolding every node shares.

Submodules: `contract` (joint and topic names, QoS profiles, the TOPICS table), `validate`
(command messages -> JointCommand or CommandRejected), `convert` (plain arrays <-> serialized
CDR bytes, no rclpy), `messages` (rclpy message objects for low-rate topics, header stamps),
`parameters` (parameter specs and their one check, pure Python), `param_file` (ROS 2
parameter files, pure Python) and `node` (declare parameters, start-up checks, a node's
``main``). Depends only on rclpy, numpy, PyYAML and common_interfaces messages.

Submodules load on first use, so the pure ones (``parameters``, ``param_file``, ``convert``)
can be imported without rclpy.
"""
import importlib

_SUBMODULES = ('contract', 'convert', 'messages', 'validate', 'parameters', 'param_file', 'node')

__all__ = list(_SUBMODULES)


def __getattr__(name):
    if name in _SUBMODULES:
        return importlib.import_module(f'{__name__}.{name}')
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
