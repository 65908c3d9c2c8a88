"""Shared test fixtures.

Tests import the working tree (not a stale install): the three package folders go on
sys.path here and on PYTHONPATH for the node processes the tests start. Every test
that starts nodes gets its own ROS_DOMAIN_ID and localhost-only discovery, so tests
never see each other's traffic or send discovery off the machine.

Waiting: every wait is for an event (``wait_for``, ``RosClient.wait_for``, a process
exit) and its deadline is multiplied by one factor, ``TIMEOUT_SCALE`` (environment
variable ``CTR_TEST_TIMEOUT_SCALE``, default 3: the deadlines written in the tests are
what an idle machine needs with room to spare, and a 2-core machine with every core busy
elsewhere takes up to three times as long). A passing test never waits out a deadline,
so the factor costs time only when something is wrong. A retry period (a command repeated
until it is answered) is not a deadline: ``scale=False``.

DDS timing: ``tests/fastdds_profile.xml`` (``FASTRTPS_DEFAULT_PROFILES_FILE``, for the test
process and every process it starts, unless already set) makes Fast DDS repeat itself
sooner (writer heartbeats every 0.1 s, participant announcements every 0.5 s) so a test
does not wait up to 3 s for an acknowledgement or a discovery it needs; QoS and
everything the nodes do are unchanged. The benchmarks run with Fast DDS's defaults.
"""
from __future__ import annotations

import copy
import functools
import os
import signal
import subprocess
import sys
import time

# One OpenBLAS thread in every test process and every node it starts (before numpy loads it):
# OpenBLAS's default, a thread per core, splits each small dense solve over both cores and
# its threads spin between calls, so under pytest-xdist's two workers (or any other load)
# they take the cores from each other (the N-tube energy test took 10 s instead of 1 s).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from worktree import CONFIG, ROOT, SOURCES, claim_domain, node_env  # noqa: F401

os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(ROOT / 'tests' / 'fastdds_profile.xml'))
os.environ.setdefault('PYTHONFAULTHANDLER', '1')   # a process that crashes in C says where

TIMEOUT_SCALE = float(os.environ.get('CTR_TEST_TIMEOUT_SCALE', '3'))
if not TIMEOUT_SCALE > 0:
    raise ValueError(f'CTR_TEST_TIMEOUT_SCALE must be > 0, got {TIMEOUT_SCALE}')


TEST_HISTORY = 1000   # samples every test subscription keeps (RosClient.collect)


def scaled(seconds: float) -> float:
    """A deadline of ``seconds`` (as an idle machine needs) for this machine."""
    return seconds * TIMEOUT_SCALE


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

    def wait_exit(self, timeout=15.0) -> int | None:
        """Wait (scaled deadline) for the process to exit by itself; its status, or None."""
        try:
            return self.proc.wait(timeout=scaled(timeout))
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig=signal.SIGINT, timeout=10.0) -> int:
        """Send ``sig``, wait (scaled deadline), collect output; returns the exit status."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            out, err = self.proc.communicate(timeout=scaled(timeout))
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


def wait_for(predicate, timeout=10.0, interval=0.01, spin=None, scale=True):
    """Poll ``predicate`` (spinning ``spin()`` between polls) until true or the deadline
    (``timeout`` s, scaled unless ``scale`` is False)."""
    deadline = time.monotonic() + (scaled(timeout) if scale else timeout)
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
        """Subscribe and return the list the messages will be appended to.

        The subscription keeps at least TEST_HISTORY samples whatever ``qos`` says (its
        reliability and durability are kept, so it matches the same publishers): the test
        process is not always scheduled on a loaded machine, and a keep-last 10 history
        would drop what the test is waiting for.
        """
        from rclpy.qos import QoSProfile

        profile = QoSProfile(depth=qos) if isinstance(qos, int) else copy.copy(qos)
        profile.depth = max(profile.depth, TEST_HISTORY)
        received = []
        self.node.create_subscription(msg_type, topic, received.append, profile, raw=raw)
        return received

    def wait_for(self, predicate, timeout=10.0, scale=True) -> bool:
        """Spin until ``predicate()`` or the deadline (scaled unless ``scale`` is False)."""
        return wait_for(predicate, timeout=timeout, spin=self.spin_once, scale=scale)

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


# --------------------------------------------------------------------------- shared helpers

@functools.lru_cache(maxsize=None)
def paper_tubes():
    """The paper's rig (config/rig.yaml) as a TubeSet, loaded once."""
    from ctr_model.params import load_tube_set
    return load_tube_set(CONFIG)


@pytest.fixture(scope='session')
def tubes():
    return paper_tubes()


def errors_deg(prediction, measured) -> tuple[float, float]:
    """(RMS, largest |error|) in degrees of measured - prediction (rad)."""
    e = np.degrees(np.asarray(measured) - np.asarray(prediction))
    return float(np.sqrt(np.mean(e ** 2))), float(np.max(np.abs(e)))


@pytest.fixture(scope='module')
def piped(tmp_path_factory):
    """The hand-operated rig fed from a pipe (tests/manual_run.py), once per module."""
    import manual_run
    run = manual_run.piped_manual_run(tmp_path_factory.getbasetemp())
    assert run['status'] == 0, run['stdout'] + run['stderr']
    return run
