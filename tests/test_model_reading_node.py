"""The reading model in the model node: ``/ctr/model/disk_reading``, its history through every
accepted command, ``~/reset_history`` and the ``reading.*`` parameters.

The history is checked against the core (``advance`` over the elastic twist of every
command) in process, and across processes on one model node with a Prandtl-Ishlinskii
model (module scope; each test starts by resetting the history).
"""
from __future__ import annotations

import math
import random

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from conftest import CONFIG, NodeProcess, RosClient
from ctr_model.mechanics import solve
from ctr_model.reading import ReadingModel, advance, relaxed_state
from ctr_model.node.model_node import startup_check
from ctr_model.params import load_tube_set
from ctr_model.reading import FAULT_ENV, ReadingHistory
from ctr_model.node.reading_parameters import reading_model
from ctr_msgs_py import contract, convert
from ctr_msgs_py.node import startup_problem
from ctr_msgs_py.parameters import ConfigError
from test_model_node import NODE, STATUS, ModelHarness
from worktree import claim_domain, node_env

TUBES = load_tube_set(CONFIG, 'ctr_model')
THRESHOLDS = [0.05, 0.15, 0.3]
WEIGHTS = [0.3, 0.3, 0.4]
PI = ReadingModel('prandtl_ishlinskii', THRESHOLDS, WEIGHTS)
PI_ARGS = ('-p', 'reading.model:=prandtl_ishlinskii',
           '-p', f'reading.thresholds:={THRESHOLDS}', '-p', f'reading.weights:={WEIGHTS}')
TOL = 1e-12


def twist(rotation: float, translation: float = 0.0) -> float:
    return solve(TUBES, rotation, translation, samples=0).distal_twist


def expected_readings(model_at, commands, start=(0.0, 0.0)) -> list[float]:
    """The reading after each command, advancing through every one from a relaxed start."""
    state = relaxed_state(model_at(start[1]), twist(*start))
    out = []
    for rotation, translation in commands:
        state = advance(model_at(translation), state, twist(rotation, translation))
        out.append(state.reading)
    return out


def turning_points(commands) -> list:
    """The commands where the rotation turns back or the translation changes, and the last."""
    keep = []
    for i, (rotation, translation) in enumerate(commands):
        if i + 1 == len(commands):
            keep.append((rotation, translation))
            break
        prev = commands[i - 1] if i else (0.0, 0.0)
        nxt = commands[i + 1]
        if (nxt[1] != translation or prev[1] != translation
                or (rotation - prev[0]) * (nxt[0] - rotation) < 0.0):
            keep.append((rotation, translation))
    return keep


# --- the history, in process ----------------------------------------------------------------


def random_path(seed: int, count: int, translations=(0.0,)) -> list:
    rng = random.Random(seed)
    rotation, path = 0.0, []
    while len(path) < count:
        translation = rng.choice(translations)
        step = rng.choice((-1, 1)) * rng.uniform(0.005, 0.05)
        for _ in range(rng.randint(1, 40)):
            rotation += step
            path.append((rotation, translation))
    return path[:count]


@pytest.mark.parametrize('kind, translations', [
    ('prandtl_ishlinskii', (0.0,)),
    ('prandtl_ishlinskii', (0.0, 0.02, -0.03)),
    ('moment_friction', (0.0, 0.02, -0.03)),   # the contact from the tubes at each translation
])
def test_history_equals_every_command_at_the_cost_of_its_turning_points(kind, translations):
    values = {'reading.model': kind, 'reading.thresholds': THRESHOLDS, 'reading.weights': WEIGHTS}

    def model_at(translation):
        return reading_model(values, TUBES, translation)

    path = random_path(7, 600, translations)
    solves = []

    def elastic(rotation, translation):
        solves.append((rotation, translation))
        return twist(rotation, translation)
    history = ReadingHistory(model_at, elastic)
    history.relax(0.0, 0.0, twist(0.0))
    expected = expected_readings(model_at, path)
    rng = random.Random(3)
    for i, (rotation, translation) in enumerate(path):
        history.push(rotation, translation)
        if rng.random() < 0.05:   # now and then the newest command is predicted
            state = history.commit(rotation, translation, twist(rotation, translation))
            assert state.reading == pytest.approx(expected[i], abs=TOL)
    state = history.commit(*path[-1], twist(*path[-1]))
    assert state.reading == pytest.approx(expected[-1], abs=TOL)
    # Only turning points (and translation changes) were solved.
    assert set(solves) <= set(turning_points(path)) and len(solves) < len(path) / 5
    # Replaying the turning points alone gives the same state.
    replay = ReadingHistory(model_at, twist)
    replay.relax(0.0, 0.0, twist(0.0))
    for command in turning_points(path):
        replay.push(*command)
    final = replay.commit(*path[-1], twist(*path[-1]))
    np.testing.assert_allclose(final.plays, state.plays, atol=TOL)
    assert final.reading == pytest.approx(state.reading, abs=TOL)


def test_history_with_reading_none_stays_idle():
    history = ReadingHistory(lambda t: ReadingModel(), twist)
    history.push(1.0, 0.0)
    assert history.commit(1.0, 0.0, 0.5) is None and history.solves == 0


# --- parameters -------------------------------------------------------------------------------


@pytest.mark.parametrize('values, message', [
    ({'reading.model': 'prandtl_ishlinskii'}, 'reading.thresholds: missing (reading.model is '
     'prandtl_ishlinskii)'),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': [0.1, 0.2],
      'reading.weights': [1.0]}, 'reading.weights: 1 weights for 2 thresholds (one weight per '
     'threshold)'),
    ({'reading.model': 'moment_friction', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.contact.phase': 0.2}, 'reading.contact.phase: given without '
     'reading.contact.curvatures (give the contact as a whole, or none of it to take it from '
     'the tubes)'),
    ({'reading.model': 'none', 'reading.colour': 1.0}, 'reading.colour: unknown reading parameter '
     '(expected one of reading.model, reading.thresholds, reading.weights, reading.linear_weight, '
     'reading.scalings, reading.contact.curvatures, reading.contact.phase, '
     'reading.contact.stability_number, reading.contact.transmission_number)'),
])
def test_bad_reading_values_are_one_line(values, message):
    with pytest.raises(ConfigError) as info:
        startup_check(values)
    assert str(info.value) == message


def test_bad_reading_start_up_exits_2(start_process):
    proc = start_process(*NODE, '--ros-args', '--params-file', str(CONFIG),
                         '-p', 'reading.model:=prandtl_ishlinskii', '-p', 'reading.weights:=[-1.0]',
                         '-p', 'reading.thresholds:=[0.1]')
    assert proc.proc.wait(timeout=30.0) == 2
    proc.stop()
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert lines == ['ctr_model: reading.weights: must not be negative, got -1.0 (-p reading.weights)']
    assert startup_problem('ctr_model', ['n', '--ros-args', *PI_ARGS], startup_check) is None


# --- across processes -----------------------------------------------------------------------


class ReadingHarness(ModelHarness):
    def __init__(self, client, proc):
        super().__init__(client, proc)
        self.readings = client.collect(Float64, contract.MODEL_DISK_READING)

    def wait_reading(self, value, start=0, timeout=10.0):
        ok = self.client.wait_for(
            lambda: any(abs(r.data - value) <= TOL for r in self.readings[start:]), timeout)
        assert ok, f'no disk reading {value}; got {[r.data for r in self.readings[-3:]]}'

    def reset_at(self, rotation: float) -> str:
        """Move to ``rotation`` (translation 0) and relax the history there."""
        stamp = self.send_joint_state(contract.JOINT_NAMES, (rotation, 0.0))
        self.mark()
        self.wait_prediction(rotation, 0.0, stamp)
        response = self.call(Trigger, 'reset_history', Trigger.Request())
        assert response.success, response.message
        return response.message

    def set_atomically(self, **values):
        """Set ``values`` as one change (``ros2 param load`` does this), validated as a whole."""
        request = SetParametersAtomically.Request(parameters=[
            Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        return self.call(SetParametersAtomically, 'set_parameters_atomically', request).result

    def publish(self, rotation, translation=0.0) -> tuple[int, int]:
        stamp = self.next_stamp()
        self.pub_joint.publish(convert.encode_joint_state(*stamp, contract.JOINT_NAMES,
                                                          (rotation, translation)))
        return stamp


@pytest.fixture(scope='module')
def pi_node():
    with claim_domain() as domain:
        env = node_env(ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        proc = NodeProcess([*NODE, '--ros-args', '--params-file', str(CONFIG),
                            '-p', 'diagnostics_period:=0.2', *PI_ARGS], env=env)
        client = RosClient(domain)
        try:
            yield ReadingHarness(client, proc).wait_ready()
        finally:
            client.close()
            proc.stop()


# A path with reversals, minor loops inside it and a translation step, in bursts of five;
# the last burst turns back in its middle.
PATH = ([(0.02 * i, 0.0) for i in range(1, 60)] + [(1.18 - 0.02 * i, 0.0) for i in range(1, 40)]
        + [(0.4 + 0.02 * i, 0.0) for i in range(1, 15)] + [(0.68 - 0.02 * i, 0.0) for i in range(1, 6)]
        + [(0.58, 0.03), (0.7, 0.03), (0.5, 0.03)]
        + [(0.5, 0.0), (0.7, 0.0), (0.9, 0.0), (0.75, 0.0), (0.7, 0.0)])


def test_disk_reading_follows_every_accepted_command(pi_node):
    m = pi_node
    message = m.reset_at(0.0)
    x0 = twist(0.0)
    assert message == f'history relaxed at elastic twist {x0!r} rad, reading {x0!r} rad'
    expected = expected_readings(lambda t: PI, PATH)
    # Bursts of five (below the command queue's depth, so DDS drops none): the node
    # predicts the last of each and supersedes the others, turning points included.
    predicted = []
    for first in range(0, len(PATH), 5):
        burst = PATH[first:first + 5]
        stamps = [m.publish(*command) for command in burst]
        m.mark()
        m.wait_prediction(*burst[-1], stamps[-1])
        predicted.append(first + len(burst) - 1)
        m.wait_reading(expected[predicted[-1]])
    values = m.wait_status(lambda v: v.get('rotation') == repr(PATH[-1][0]))
    assert int(values['commands_superseded']) > 0
    assert values['reading_model'] == 'prandtl_ishlinskii' and values['reading_elements'] == '3'
    assert float(values['reading_state_reading']) == pytest.approx(expected[-1], abs=TOL)
    assert float(values['reading_offset']) == pytest.approx(expected[-1] - twist(*PATH[-1]), abs=TOL)
    # Skipping the superseded commands would have given another reading.
    skipped = expected_readings(lambda t: PI, [PATH[i] for i in predicted])
    assert abs(skipped[-1] - expected[-1]) > 1e-3

    # After a restart the runner replays the turning points: the same reading.
    m.reset_at(0.0)
    for command in turning_points(PATH):
        stamp = m.publish(*command)
        m.mark()
        m.wait_prediction(*command, stamp)
    m.wait_reading(expected[-1], start=len(m.readings) - 1)


def test_reset_history_relaxes_at_the_current_twist(pi_node):
    m = pi_node
    m.reset_at(0.0)
    for rotation in (0.5, 1.5, 1.0):
        stamp = m.publish(rotation)
        m.mark()
        m.wait_prediction(rotation, 0.0, stamp)
    expected = expected_readings(lambda t: PI, [(0.5, 0.0), (1.5, 0.0), (1.0, 0.0)])
    m.wait_reading(expected[-1])
    assert abs(expected[-1] - twist(1.0)) > 0.05   # the reading lags the elastic twist
    start = len(m.readings)
    m.mark()
    response = m.call(Trigger, 'reset_history', Trigger.Request())
    assert response.success
    m.wait_prediction(1.0, 0.0)                   # a new prediction, relaxed
    m.wait_reading(twist(1.0), start=start)
    values = m.wait_status(lambda v: abs(float(v.get('reading_offset', 1.0))) <= TOL)
    assert float(values['reading_state_elastic_twist']) == pytest.approx(twist(1.0), abs=TOL)


def test_reading_changes_refused_as_a_whole_and_accepted_ones_relax(pi_node):
    m = pi_node
    m.reset_at(0.0)
    commands = [(0.8, 0.0), (0.3, 0.0)]
    for command in commands:
        stamp = m.publish(*command)
        m.mark()
        m.wait_prediction(*command, stamp)
    refusals = [
        ({'reading.model': 'coulomb'},
         "reading.model: 'coulomb' is not one of none, prandtl_ishlinskii, moment_friction"),
        ({'reading.weights': [-1.0, 0.5, 0.5]}, 'reading.weights: must not be negative, got -1.0'),
        ({'reading.thresholds': [0.1]},
         'reading.weights: 3 weights for 1 thresholds (one weight per threshold)'),
        ({'reading.scalings': ['moment']},
         'reading.scalings: only moment_friction scales its thresholds'),
        ({'reading.contact.phase': 0.5}, 'reading.contact.phase: given without '
         'reading.contact.curvatures (give the contact as a whole, or none of it to take it '
         'from the tubes)'),
        ({'reading.model': 'moment_friction', 'reading.contact.curvatures': [1.0]},
         'reading.contact.curvatures: expected [outer, inner] (1/m), got [1.0]'),
    ]
    names = sorted({n for change, _ in refusals for n in change})
    before = m.get_parameters(*names)
    for change, message in refusals:
        result = m.set_atomically(**change)
        assert not result.successful and result.reason == message, (change, result)
    assert m.get_parameters(*names) == before
    # The history was not touched: the next command continues it.
    commands.append((0.6, 0.0))
    stamp = m.publish(*commands[-1])
    m.mark()
    m.wait_prediction(*commands[-1], stamp)
    m.wait_reading(expected_readings(lambda t: PI, commands)[-1])
    # An accepted change (integers accepted for doubles) relaxes the history at the current
    # twist and predicts anew.
    start = len(m.readings)
    m.mark()
    (result,) = m.set_parameters(**{'reading.weights': [0, 0, 1]})
    assert result.successful, result.reason
    try:
        assert list(m.get_parameters('reading.weights')['reading.weights']) == [0.0, 0.0, 1.0]
        m.wait_prediction(0.6, 0.0)
        m.wait_reading(twist(0.6), start=start)
    finally:
        assert m.set_parameters(**{'reading.weights': WEIGHTS})[0].successful


# --- a history that fails -------------------------------------------------------------------

FAILS_ABOVE = 1.0   # rad of elastic twist: above it the test hook makes the history fail
HOOK = f'elastic twist {{:.6g}} rad is above {FAILS_ABOVE:g} rad (test hook {FAULT_ENV})'


@pytest.fixture
def failing_node(start_process, ros_client):
    """A model node with the Prandtl-Ishlinskii model whose history fails, on purpose (the
    test hook ``CTR_MODEL_TEST_HISTORY_FAILS_ABOVE``), above ``FAILS_ABOVE``; own process."""
    proc = start_process(*NODE, '--ros-args', '--params-file', str(CONFIG),
                         '-p', 'diagnostics_period:=0.2', *PI_ARGS,
                         env=node_env(**{FAULT_ENV: str(FAILS_ABOVE)}))
    return ReadingHarness(ros_client, proc).wait_ready()


def wait_nan(m, start: int, timeout=10.0) -> None:
    ok = m.client.wait_for(lambda: any(math.isnan(r.data) for r in m.readings[start:]), timeout)
    assert ok, f'no NaN reading; got {[r.data for r in m.readings[start:]]}'


def test_a_failed_history_publishes_nan_says_why_and_relaxes_itself(failing_node):
    m = failing_node
    assert twist(0.6) < FAILS_ABOVE < twist(2.0) and twist(1.2) < FAILS_ABOVE
    stamp = m.publish(0.6)
    m.mark()
    m.wait_prediction(0.6, 0.0, stamp)
    m.wait_reading(expected_readings(lambda t: PI, [(0.6, 0.0)])[-1])
    assert not any(math.isnan(r.data) for r in m.readings)
    # The history fails on the newest command: its reading is NaN, not the elastic twist.
    start = len(m.readings)
    stamp = m.publish(2.0)
    m.mark()
    m.wait_prediction(2.0, 0.0, stamp)
    wait_nan(m, start)
    assert not any(abs(r.data - twist(2.0)) <= 1e-3 for r in m.readings[start:])  # not elastic
    x = twist(2.0)
    reason = (f'reading history failed at rotation 2.0 rad, translation 0.0 m: '
              f'{HOOK.format(x)}; the history relaxed itself at elastic twist {x!r} rad '
              '(rotation 2.0 rad, translation 0.0 m)')
    values = m.wait_status(lambda v: v.get('reading_history_failures') == '1')
    assert values['reading_history_last_failure'] == reason
    assert values['readings_not_predicted'] == '1' and values['reading_history_self_resets'] == '1'
    assert values['disk_reading'] == 'nan'
    status = [s for s in m.diagnostics[-1].status if s.name == STATUS][0]
    assert status.level == DiagnosticStatus.ERROR
    assert status.message == f'the reading history failed 1 times, last: {reason}'
    # The next good command has a reading again, from the history relaxed at twist(2.0).
    state = relaxed_state(PI, x)
    for rotation in (1.2, 0.5):
        state = advance(PI, state, twist(rotation))
        start = len(m.readings)
        stamp = m.publish(rotation)
        m.mark()
        m.wait_prediction(rotation, 0.0, stamp)
        m.wait_reading(state.reading, start=start)
    values = m.wait_status(lambda v: v.get('rotation') == repr(0.5))
    assert values['readings_not_predicted'] == '1' and values['reading_history_failures'] == '1'
    assert m.proc.stop() == 0
    lines = [line for line in m.proc.stderr.splitlines() if 'reading history failed' in line]
    assert len(lines) == 1 and lines[0].endswith(
        f'[ctr_model]: {reason.split("; the history")[0]}: no predicted reading for this '
        f'prediction (NaN on {contract.MODEL_DISK_READING}); the history relaxed itself at '
        f'elastic twist {x!r} rad (rotation 2.0 rad, translation 0.0 m)'), lines


def test_a_turning_point_the_history_fails_on_leaves_no_reading_until_it_relaxed(failing_node):
    m = failing_node
    assert twist(1.9) > FAILS_ABOVE > twist(0.5) > twist(0.3)
    # 1.9 then 0.5 back to back: 1.9 is either predicted (its commit fails) or superseded
    # (the push of 0.5 folds it in as a turning point, and fails); either way one
    # prediction has no reading, the history relaxes there, and the next one has a reading.
    start = len(m.readings)
    first, second = m.publish(1.9), m.publish(0.5)
    m.mark()
    m.wait_prediction(0.5, 0.0, second)
    wait_nan(m, start)
    values = m.wait_status(lambda v: v.get('rotation') == repr(0.5))
    assert values['reading_history_failures'] == '1' and values['readings_not_predicted'] == '1'
    superseded = not any((j.header.stamp.sec, j.header.stamp.nanosec) == first for j in m.joints)
    if superseded:
        assert values['reading_history_last_failure'] == (
            f'reading history failed at a turning point before rotation 0.5 rad, translation '
            f'0.0 m: {HOOK.format(twist(1.9))}; the history relaxed itself at elastic twist '
            f'{twist(0.5)!r} rad (rotation 0.5 rad, translation 0.0 m)')
        state = relaxed_state(PI, twist(0.5))
        assert math.isnan(m.readings[-1].data)
    else:
        assert values['reading_history_last_failure'].startswith(
            'reading history failed at rotation 1.9 rad, translation 0.0 m: ')
        state = advance(PI, relaxed_state(PI, twist(1.9)), twist(0.5))
        assert m.readings[-1].data == pytest.approx(state.reading, abs=TOL)
    state = advance(PI, state, twist(0.3))
    start = len(m.readings)
    stamp = m.publish(0.3)
    m.mark()
    m.wait_prediction(0.3, 0.0, stamp)
    m.wait_reading(state.reading, start=start)
    print(f'1.9 superseded: {superseded}')


def test_the_test_hook_refuses_a_value_that_is_not_a_number(start_process):
    proc = start_process(*NODE, '--ros-args', '--params-file', str(CONFIG), *PI_ARGS,
                         env=node_env(**{FAULT_ENV: 'high'}))
    assert proc.proc.wait(timeout=30.0) == 2
    proc.stop()
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert lines == [f"ctr_model: {FAULT_ENV}: expected a finite elastic twist in rad, got 'high'"]
