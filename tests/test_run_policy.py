"""The experiment's pure parts, without DDS: the fault policy, the settle rule, the run record.

The runner, the analysis and the twist controller decide "the rig has settled" with the
same two functions (ctr_rig_driver.rig), so one tolerance governs all three.
"""
from __future__ import annotations

import json
import math

import pytest

from ctr_rig_driver import rig
from ctr_rig_driver.experiment.errors import UsageError
from ctr_rig_driver.experiment.faults import Fault, FaultPolicy
from ctr_rig_driver.experiment.record import RunRecord

STEPS = 25


def decide(policy, process=None, restarts=0, step=3, input_deg=90.0):
    return policy.decide(Fault(step, math.radians(input_deg), 'rig driver exited with status -9',
                               process, restarts), STEPS)


def test_stop_policy_stops_at_any_fault_and_says_the_bag_is_kept():
    policy = FaultPolicy('stop')
    for process in ('rig driver', 'model node', 'recorder', None):
        decision = decide(policy, process)
        assert decision.action == 'stop'
        assert decision.message == ('rig driver exited with status -9 at step 4 of 25 (input '
                                    '90 deg); stopping: the bag holds everything up to the fault')


def test_resume_policy_restarts_a_dead_node_until_its_restarts_are_used_up():
    policy = FaultPolicy('resume', max_restarts=2, fault_timeout=30.0)
    for restarts in (0, 1):
        decision = decide(policy, 'rig driver', restarts)
        assert decision.action == 'restart'
        assert decision.message.startswith('fault: rig driver exited with status -9 at step 4 '
                                           'of 25 (input 90 deg); restarting it')
    decision = decide(policy, 'rig driver', 2)
    assert decision.action == 'stop' and '(2 restarts already)' in decision.message


def test_resume_policy_never_resumes_the_recorder():
    decision = decide(FaultPolicy('resume'), 'recorder')
    assert decision.action == 'stop'
    assert '(the recorder cannot be resumed into the same bag)' in decision.message


def test_resume_policy_waits_for_a_silent_rig_and_says_how_long():
    policy = FaultPolicy('resume', fault_timeout=45.0)
    decision = decide(policy, None)
    assert decision.action == 'wait' and 'waiting up to 45 s' in decision.message
    assert policy.gave_up(Fault(3, math.radians(90), 'no rig joint states'), STEPS) == (
        'no rig joint states at step 4 of 25 (input 90 deg); it did not come back within 45 s; '
        'stopping: the bag holds everything up to the fault')


def test_an_unknown_policy_is_a_usage_error():
    with pytest.raises(UsageError, match='--on-fault: expected stop or resume'):
        FaultPolicy('retry')


def test_run_record_is_written_as_json(tmp_path):
    record = RunRecord(command=['experiment'], protocol={'step_deg': 1.0}, options={})
    record.faults.append({'step': 3, 'action': 'stopped'})
    path = record.write(tmp_path)
    assert path == tmp_path / 'experiment.json'
    data = json.loads(path.read_text())
    assert data['faults'] == [{'step': 3, 'action': 'stopped'}] and data['steps_done'] == 0


@pytest.mark.parametrize('position, target, tolerance, expected', [
    (math.radians(53.0), math.radians(53.0), rig.ROTATION_TOLERANCE, True),
    (math.radians(53.5), math.radians(53.0), rig.ROTATION_TOLERANCE, True),   # half a division
    (math.radians(53.6), math.radians(53.0), rig.ROTATION_TOLERANCE, False),
    (0.02004, 0.02, rig.TRANSLATION_TOLERANCE, True),
    (0.0201, 0.02, rig.TRANSLATION_TOLERANCE, False),
])
def test_on_target_within_half_a_division(position, target, tolerance, expected):
    assert rig.on_target(position, target, tolerance) is expected


def test_at_rest_by_velocity_or_by_a_repeated_position():
    assert rig.at_rest(0.0) and rig.at_rest(-rig.REST_SPEED)
    assert not rig.at_rest(2 * rig.REST_SPEED) and not rig.at_rest(20.0)
    # a driver that publishes no velocity: at rest when the position repeats
    assert rig.at_rest(math.nan, 1.0, 1.0)
    assert not rig.at_rest(math.nan, 1.0, 0.99) and not rig.at_rest(math.nan, 1.0, None)
