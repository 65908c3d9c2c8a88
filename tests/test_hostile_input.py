"""Hostile input across processes: random JointState and Float64 commands at the nodes.

Promise: bad input never crashes a node and never changes its state; every message the
contract's validation rejects is counted in the node's diagnostics, by subject.

Each hypothesis example publishes a handful of messages (NaN, inf, huge, -0.0, empty and
mismatched arrays, unknown / duplicate / very long names) at ONE running node, then a valid
sentinel command, and checks that

- the node answers the sentinel correctly (the model node: the prediction equals
  ``ctr_model.mechanics.solve`` run here; the rig driver: its targets are the sentinel's),
- its cumulative accepted and rejected counters (and rejected-by-subject) equal what
  ``ctr_msgs_py.validate`` - the same rules, run here - says about what was sent.

The node is started once per test (a hypothesis example costs a DDS round trip, not a
process start), so the counters add up over the examples. Each topic gets at most 9
messages before the node has taken them (the command QoS keeps 10), so DDS never drops one
and the counts are exact. Names never contain NUL: rosidl strings are C strings, so a NUL
truncates the name on the wire (``'inner_rotation\\x00x'`` arrives as ``'inner_rotation'``);
that is the middleware's behaviour, not the node's, and is noted in docs/guarantees.md.
"""
from __future__ import annotations

import ast
import math
import sys
from collections import Counter

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from conftest import CONFIG
from ctr_model.mechanics import solve
from ctr_model.params import load_tube_set
from ctr_msgs_py import contract, validate
from ctr_msgs_py.validate import CommandRejected
from diagnostic_msgs.msg import DiagnosticArray
from test_model_node import NODE, TUBES, ModelHarness, assert_matches

MODEL_LIMITS = load_tube_set(CONFIG, 'ctr_model').translation_limits
# The rig driver validates names, counts and finiteness, but drives a finite translation
# past an end stop to the stop instead of rejecting it (see rig_driver.py).
RIG_LIMITS = (-sys.float_info.max, sys.float_info.max)
RIG_STATUS = 'ctr_rig_driver: rig'

SPECIAL = [math.nan, -math.nan, math.inf, -math.inf, -0.0, 0.0, 5e-324, -5e-324,
           1e300, -1e300, 1.7976931348623157e308, -1.7976931348623157e308,
           0.1, -0.1, 0.1 + 1e-17, 0.10000000000000002, -0.10000000000000002, 1e-3, 3.0]
values = st.one_of(st.sampled_from(SPECIAL), st.floats(), st.floats(-0.2, 0.2))
# no NUL (see the module docstring); surrogates are excluded by st.text() already
name_text = st.text(alphabet=st.characters(blacklist_characters='\x00'), max_size=12)
names = st.one_of(
    st.sampled_from(list(contract.JOINT_NAMES)),
    st.sampled_from(['', ' inner_rotation', 'INNER_ROTATION', 'inner_rotation ',
                     'disk_reading', 'inner_translation\n', '\u00e9l\u00e9ment']),
    name_text,
    st.text(alphabet='ab\u00fc/', min_size=200, max_size=3000),      # very long
)


@st.composite
def joint_states(draw):
    name_list = draw(st.lists(names, max_size=4))
    if draw(st.booleans()) and name_list:                                  # often duplicate
        name_list.append(draw(st.sampled_from(name_list)))
    if draw(st.integers(0, 9)) < 7:
        positions = draw(st.lists(values, min_size=len(name_list), max_size=len(name_list)))
    else:                                                                  # mismatched/empty
        positions = draw(st.lists(values, max_size=5))
    velocity = draw(st.lists(values, max_size=3))                          # ignored by nodes
    return ('js', name_list, positions, velocity)


hostile = st.one_of(
    joint_states(),
    st.tuples(st.just('rot'), values),
    st.tuples(st.just('trans'), values),
)
batches = st.lists(hostile, min_size=1, max_size=9).filter(
    lambda b: all(sum(1 for m in b if m[0] == k) <= 8 for k in ('js', 'rot', 'trans')))
sentinels = st.tuples(st.floats(-12.0, 12.0), st.floats(-0.1, 0.1))

HOSTILE_SETTINGS = dict(deadline=None, derandomize=True, database=None,
                        suppress_health_check=[HealthCheck.function_scoped_fixture,
                                               HealthCheck.too_slow])


def build(item):
    """The rclpy message for one drawn item, and its topic kind."""
    kind = item[0]
    if kind == 'js':
        _, name_list, positions, velocity = item
        msg = JointState()
        msg.name = list(name_list)
        msg.position = [float(v) for v in positions]
        msg.velocity = [float(v) for v in velocity]
        return kind, msg
    return kind, Float64(data=float(item[1]))


def verdict(kind, msg, limits):
    """None if the contract accepts the message, else the CommandRejected subject."""
    topic = {'js': contract.JOINT_COMMANDS, 'rot': contract.ROTATION_COMMAND,
             'trans': contract.TRANSLATION_COMMAND}[kind]
    try:
        validate.from_command(topic, msg, limits)
    except CommandRejected as exc:
        return exc.subject
    return None


class Expected:
    """Cumulative counters the node must show."""

    def __init__(self, accepted=0):
        self.accepted = accepted
        self.rejected = Counter()
        self.tried = 0

    def add(self, kind, msg, limits):
        self.tried += 1
        subject = verdict(kind, msg, limits)
        if subject is None:
            self.accepted += 1
        else:
            self.rejected[subject] += 1

    @property
    def rejected_total(self):
        return sum(self.rejected.values())


# --- the model node -------------------------------------------------------------------------


@pytest.fixture
def model(start_process, ros_client):
    proc = start_process(*NODE, '--ros-args', '--params-file', str(CONFIG),
                         '-p', 'diagnostics_period:=0.05')
    return ModelHarness(ros_client, proc).wait_ready()


def model_counts_match(m, expected):
    def ok(values):
        subjects = {k[len('rejected.'):]: int(v) for k, v in values.items()
                    if k.startswith('rejected.')}
        return (values.get('commands_accepted') == str(expected.accepted)
                and values.get('commands_rejected') == str(expected.rejected_total)
                and subjects == dict(+expected.rejected))
    return ok


def test_model_node_survives_hostile_commands(model):
    m = model
    pubs = {'js': m.pub_joint, 'rot': m.pub_rot, 'trans': m.pub_trans}
    expected = Expected()

    @settings(max_examples=40, **HOSTILE_SETTINGS)
    @given(batch=batches, sentinel=sentinels)
    def example(batch, sentinel):
        assert m.proc.alive(), m.proc.stderr
        messages = [build(item) for item in batch]
        # Float64 first, and taken by the node, so the sentinel (on /ctr/joint_commands,
        # after the JointStates: one topic keeps its order) is the newest command.
        floats = [(k, msg) for k, msg in messages if k != 'js']
        for kind, msg in floats:
            expected.add(kind, msg, MODEL_LIMITS)
            pubs[kind].publish(msg)
        if floats:
            m.wait_status(model_counts_match(m, expected), timeout=10.0)
        for kind, msg in messages:
            if kind == 'js':
                expected.add(kind, msg, MODEL_LIMITS)
                m.pub_joint.publish(msg)
        rotation, translation = sentinel
        m.mark()
        stamp = m.send_joint_state(contract.JOINT_NAMES, (rotation, translation))
        expected.accepted += 1
        _, path, frames = m.wait_prediction(rotation + 0.0, translation + 0.0, stamp)
        assert_matches(solve(TUBES, rotation, translation), path, frames)
        m.wait_status(model_counts_match(m, expected), timeout=10.0)

    example()
    assert expected.rejected_total > 0 and expected.tried > 50
    assert 'solve_failures' in m.status_values()    # a core failure is counted, never raised
    assert m.proc.alive()
    assert m.proc.stop() == 0, m.proc.stderr
    assert 'Traceback' not in m.proc.stderr + m.proc.stdout
    print(f'model node: {expected.tried} hostile messages, {expected.rejected_total} rejected')


def test_model_node_refuses_huge_finite_rotations_and_keeps_answering(model):
    """A finite but huge rotation (here 2e6 rad and 1.7e308 rad) is refused as out of
    limits, never accepted: it used to reach the core, which raised OverflowError, left the
    node with a target it could not solve and an ERROR status for the rest of its life."""
    m = model
    for value in (2.0e6, 1.7e308, -1.7e308):
        m.pub_rot.publish(Float64(data=value))
    m.send_joint_state(contract.JOINT_NAMES, (1.0e300, 0.0))
    values = m.wait_status(lambda v: v.get('commands_rejected') == '4')
    assert values['commands_accepted'] == '0' and values['solve_failures'] == '0', values
    assert values.get('rejected_kind.out_of_limits') == '4', values
    m.mark()
    m.pub_trans.publish(Float64(data=0.01))           # the target rotation is still 0
    _, path, frames = m.wait_prediction(0.0, 0.01)
    assert_matches(solve(TUBES, 0.0, 0.01), path, frames)
    values = m.wait_status(lambda v: v.get('commands_accepted') == '1')
    assert values['solve_failures'] == '0', values


# --- the rig driver -------------------------------------------------------------------------


class RigView:
    def __init__(self, client, proc):
        self.client, self.proc = client, proc
        node = client.node
        self.joints = client.collect(JointState, contract.RIG_JOINT_STATES, contract.STATE_QOS)
        self.diagnostics = client.collect(DiagnosticArray, contract.DIAGNOSTICS,
                                          contract.DIAGNOSTICS_QOS)
        q = contract.COMMAND_QOS
        self.pubs = {'js': node.create_publisher(JointState, contract.JOINT_COMMANDS, q),
                     'rot': node.create_publisher(Float64, contract.ROTATION_COMMAND, q),
                     'trans': node.create_publisher(Float64, contract.TRANSLATION_COMMAND, q)}

    def wait_up(self, timeout=20.0):
        def up():
            assert self.proc.alive(), f'rig driver exited: {self.proc.stop()} {self.proc.stderr}'
            return (self.joints and self.values()
                    and all(p.get_subscription_count() > 0 for p in self.pubs.values()))
        assert self.client.wait_for(up, timeout), 'rig driver did not come up'
        return self

    def values(self):
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == RIG_STATUS:
                    return {kv.key: kv.value for kv in status.values}
        return {}

    def wait_values(self, predicate, timeout=10.0):
        start = len(self.diagnostics)
        ok = self.client.wait_for(lambda: len(self.diagnostics) > start
                                  and predicate(self.values()), timeout)
        assert ok, f'rig diagnostics never matched; last: {self.values()}'
        return self.values()


def rig_counts_match(expected):
    def ok(values):
        return (values.get('commands_accepted') == str(expected.accepted)
                and values.get('commands_rejected') == str(expected.rejected_total)
                and ast.literal_eval(values.get('rejected_by_subject', '{}'))
                == dict(+expected.rejected))
    return ok


def test_rig_driver_survives_hostile_commands(start_process, ros_client):
    proc = start_process('-m', 'ctr_rig_driver.nodes.rig_driver', '--ros-args', '--params-file',
                         str(CONFIG), '-p', 'diagnostics_period:=0.05',
                         '-p', 'publish_rate:=200.0')
    rig = RigView(ros_client, proc).wait_up()
    expected = Expected()

    @settings(max_examples=30, **HOSTILE_SETTINGS)
    @given(batch=batches, sentinel=sentinels)
    def example(batch, sentinel):
        assert proc.alive(), proc.stderr
        messages = [build(item) for item in batch]
        floats = [(k, msg) for k, msg in messages if k != 'js']
        for kind, msg in floats:
            expected.add(kind, msg, RIG_LIMITS)
            rig.pubs[kind].publish(msg)
        if floats:
            rig.wait_values(rig_counts_match(expected))
        for kind, msg in messages:
            if kind == 'js':
                expected.add(kind, msg, RIG_LIMITS)
                rig.pubs['js'].publish(msg)
        rotation, translation = sentinel
        msg = JointState(name=list(contract.JOINT_NAMES), position=[rotation, translation])
        rig.pubs['js'].publish(msg)
        expected.accepted += 1
        values = rig.wait_values(rig_counts_match(expected))
        # the targets are the sentinel's (rejected and superseded commands left no trace)
        assert float(values['rotation_target']) == rotation + 0.0, values
        assert float(values['translation_target']) == translation + 0.0, values
        # and it still steps and publishes finite readings
        n = len(rig.joints)
        assert ros_client.wait_for(lambda: len(rig.joints) > n + 2, 5.0)
        js = rig.joints[-1]
        assert all(math.isfinite(v) for v in js.position), js

    example()
    assert expected.rejected_total > 0
    assert proc.alive()
    assert proc.stop() == 0, proc.stderr
    assert 'Traceback' not in proc.stderr + proc.stdout
    print(f'rig driver: {expected.tried} hostile messages, {expected.rejected_total} rejected')
