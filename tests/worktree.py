"""The working tree, for the tests and the benchmark scripts.

Importing this puts the three package folders first on ``sys.path`` (the tests and
benchmarks exercise the working tree, never a stale install), the venv on
``AMENT_PREFIX_PATH`` (message definitions, the ament index) and discovery on localhost.
:func:`node_env` is the environment for the node processes they start, and
:func:`claim_domain` a ROS domain no other test or benchmark on this machine uses meanwhile.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [str(ROOT / name) for name in ('ctr_msgs_py', 'ctr_model', 'ctr_rig_driver')]
CONFIG = ROOT / 'config' / 'rig.yaml'

for _path in reversed(SOURCES):
    if _path not in sys.path:
        sys.path.insert(0, _path)
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
_venv = sys.prefix   # the venv itself: its python is only a link to the base interpreter
if _venv not in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
    os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join(
        p for p in (_venv, os.environ.get('AMENT_PREFIX_PATH', '')) if p)


def node_env(**extra) -> dict:
    """The environment of a node process: the working tree first on PYTHONPATH, unbuffered
    output, and ``extra`` (e.g. ``ROS_DOMAIN_ID=7``)."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(SOURCES + [env.get('PYTHONPATH', '')]).rstrip(os.pathsep)
    env['PYTHONUNBUFFERED'] = '1'
    env.update({k: str(v) for k, v in extra.items()})
    return env


DOMAINS = range(1, 101)   # valid ROS_DOMAIN_IDs on every platform
_LOCKS = Path(tempfile.gettempdir()) / 'ctr_rig_ros_domains'


@contextlib.contextmanager
def claim_domain():
    """A ROS domain id held for the duration of the ``with``: claimed with a lock file, so
    suites and benchmarks running side by side on one machine never share a domain."""
    _LOCKS.mkdir(exist_ok=True)
    start = os.getpid()
    for offset in range(len(DOMAINS)):
        domain = DOMAINS[(start + offset) % len(DOMAINS)]
        handle = open(_LOCKS / f'{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError(f'every ROS domain in {DOMAINS} is in use on this machine')
