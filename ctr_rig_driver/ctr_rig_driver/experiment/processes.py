"""The experiment's child processes: the nodes it brings up, their logs, their take-down."""
from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
from typing import Any

__all__ = ['Process', 'ros_value', 'bring_up', 'take_down']


def _terminate_with_parent() -> None:
    """In the child, before exec: SIGTERM when the parent dies (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: children are stopped by the runner only
        pass


class Process:
    """One child node, its output in a log file."""

    def __init__(self, name: str, args: list[str], log: Path):
        self.name = name
        self.log_path = log
        self._log = open(log, 'w')
        env = dict(os.environ)  # inherited: ROS_DOMAIN_ID, PYTHONPATH, AMENT_PREFIX_PATH
        env.setdefault('PYTHONUNBUFFERED', '1')
        self.args = [sys.executable, '-m', *args]
        self._env = env
        self.restarts = 0
        self._start()

    def _start(self) -> None:
        # Its own process group: a Ctrl-C at the terminal reaches the runner only, which
        # then stops the children in order (nodes first, the recorder last). And a
        # SIGTERM when the runner dies, even by SIGKILL, so no child outlives it.
        self.proc = subprocess.Popen(self.args, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=self._env, process_group=0,
                                     preexec_fn=_terminate_with_parent)
        self._interrupted = False

    def restart(self) -> None:
        """Start the same command again (after a fault), appending to the same log."""
        self.restarts += 1
        self._log.write(f'\n--- experiment: restart {self.restarts} of {self.name} ---\n')
        self._log.flush()
        self._start()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def tail(self, lines: int = 3) -> str:
        try:
            text = self.log_path.read_text(errors='replace').strip().splitlines()
        except OSError:
            return ''
        return ' | '.join(text[-lines:])

    def interrupt(self) -> None:
        """Send SIGINT once (a second one would cut a node's own clean shutdown short)."""
        if not self._interrupted and self.proc.poll() is None:
            self._interrupted = True
            try:
                self.proc.send_signal(signal.SIGINT)
            except ProcessLookupError:
                pass

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGINT (once), wait; then SIGTERM, wait; then SIGKILL. Returns the exit status."""
        self.interrupt()
        for sig, wait in ((None, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if self.proc.poll() is not None:
                break
            if sig is not None:
                try:
                    self.proc.send_signal(sig)
                except ProcessLookupError:
                    break
            try:
                self.proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        self._log.close()
        return self.proc.returncode


def ros_value(value: Any) -> str:
    """``value`` as a ``-p name:=value`` text that rcl reads with the same type."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # always with a '.' or an exponent: a ROS double
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, str) for v in value):
            return '[' + ', '.join(value) + ']'
        return '[' + ', '.join(ros_value(float(v)) for v in value) + ']'
    return str(value)


def bring_up(out: Path, config: Path, bringup: bool, publish_rate: float,
             overrides: dict, model_config: Path | None = None, *,
             rig_driver: bool = True, gravity: tuple | None = None) -> list[Process]:
    """Start the nodes (model node and rig driver unless ``bringup`` is False; no rig
    driver with ``rig_driver=False``: the hand-operated rig) and the recorder writing
    ``out/bag``; their output goes to ``out/logs/``. The rig driver reads ``config``, the
    model node ``model_config`` (default ``config``); ``gravity`` (m/s^2), if given, is
    both nodes' ``gravity`` (on the weight of the tubes that have a density).
    """
    logs = out / 'logs'
    logs.mkdir()
    procs = []
    weight = [] if gravity is None else ['-p', f'gravity:={ros_value(list(gravity))}']
    if bringup:
        procs.append(Process('model node', ['ctr_model.node.model_node', '--ros-args',
                                            '--params-file', str(model_config or config), *weight],
                             logs / 'model_node.log'))
    if bringup and rig_driver:
        rig_args = ['ctr_rig_driver.nodes.rig_driver', '--ros-args', '--params-file', str(config),
                    '-p', f'publish_rate:={ros_value(float(publish_rate))}', *weight]
        for name, value in overrides.items():
            rig_args += ['-p', f'plant.{name}:={ros_value(value)}']
        procs.append(Process('rig driver', rig_args, logs / 'rig_driver.log'))
    procs.append(Process('recorder', ['ctr_rig_driver.nodes.recorder', '--ros-args',
                                      '-p', f'output:={out / "bag"}'], logs / 'recorder.log'))
    return procs


def take_down(procs: list[Process]) -> dict:
    """Nodes first (so the recorder drains quickly once they are quiet), recorder last."""
    status = {}
    nodes = [p for p in procs if p.name != 'recorder']
    for p in nodes:
        p.interrupt()
    for p in nodes:
        status[p.name] = p.stop(timeout=10.0)
    for p in procs:
        if p.name == 'recorder':
            status[p.name] = p.stop(timeout=20.0)
    return status
