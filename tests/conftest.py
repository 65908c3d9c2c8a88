"""Shared test fixtures.

Tests import the working tree (not a stale install): the three package folders go on
sys.path here and on PYTHONPATH for the node processes the tests start. Every test
that starts nodes gets its own ROS_DOMAIN_ID and localhost-only discovery, so tests
never see each other's traffic or send discovery off the machine.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from worktree import CONFIG, ROOT, SOURCES, claim_domain, node_env  # noqa: F401


@pytest.fixture
def ros_domain(monkeypatch) -> int:
    """A ROS_DOMAIN_ID of this test's own (no other test or suite on the machine uses it
    meanwhile), exported to the processes it starts."""
    with claim_domain() as domain:
        monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
        monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        yield domain


class NodeProcess:
    """A node (or any of the project's commands) in its own process."""

    def __init__(self, args, env=None, cwd=None):
        self.args = [sys.executable, *args]
        self.proc = subprocess.Popen(self.args, env=env or node_env(), cwd=cwd or ROOT,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.stdout = ''
        self.stderr = ''

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig=signal.SIGINT, timeout=10.0) -> int:
        """Send ``sig``, wait, collect output; returns the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        self.stdout += out or ''
        self.stderr += err or ''
        return self.proc.returncode


@pytest.fixture
def start_process(ros_domain):
    """Start project processes in this test's domain; all are stopped at teardown."""
    started = []

    def start(*args, env=None, cwd=None) -> NodeProcess:
        node = NodeProcess(list(args), env=env or node_env(), cwd=cwd)
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()


def wait_for(predicate, timeout=10.0, interval=0.01, spin=None):
    """Poll ``predicate`` (spinning ``spin()`` between polls) until true or timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if spin is not None:
            spin()
        if predicate():
            return True
        if spin is None:
            time.sleep(interval)
    return bool(predicate())


class RosClient:
    """A node in the test process, in the test's own domain and rclpy context."""

    def __init__(self, domain: int, name: str = 'test_client'):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_once(self, timeout=0.01):
        self.executor.spin_once(timeout_sec=timeout)

    def collect(self, msg_type, topic, qos=10, raw=False) -> list:
        """Subscribe and return the list the messages will be appended to."""
        received = []
        self.node.create_subscription(msg_type, topic, received.append, qos, raw=raw)
        return received

    def wait_for(self, predicate, timeout=10.0) -> bool:
        return wait_for(predicate, timeout=timeout, spin=self.spin_once)

    def wait_for_subscriber(self, publisher, timeout=10.0) -> bool:
        return self.wait_for(lambda: publisher.get_subscription_count() > 0, timeout)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros_client(ros_domain):
    client = RosClient(ros_domain)
    yield client
    client.close()


# Hypothesis runs the same examples on every machine and every run, so a CI failure is
# reproducible; set HYPOTHESIS_PROFILE=explore for fresh random examples.
from hypothesis import settings as _hypothesis_settings  # noqa: E402

_hypothesis_settings.register_profile('ci', derandomize=True, deadline=None)
_hypothesis_settings.register_profile('explore', deadline=None)
_hypothesis_settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'ci'))
