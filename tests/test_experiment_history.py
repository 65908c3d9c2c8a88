"""The runner keeps the rig's hysteresis and the model's reading history together across a
fault: a model node killed mid-run is restarted, reset at the run's start, and the
dominant turning points of the input path are commanded again (the rig settling on each),
then the protocol goes on."""
from __future__ import annotations

import csv
import json
import math
import os
import signal

import numpy as np
import pytest
from std_msgs.msg import Float64

from conftest import CONFIG
from ctr_msgs_py import contract
from ctr_rig_driver.bag import read as bagio
from ctr_rig_driver.experiment.protocol import Protocol
import reading_runs
from test_faults import child_pid


def test_a_restarted_model_node_gets_its_history_back(start_process, ros_client, tmp_path):
    calibrated = reading_runs.calibrated_config(tmp_path)
    out = tmp_path / 'run'
    commands = ros_client.collect(Float64, contract.ROTATION_COMMAND, contract.COMMAND_QOS)
    proc = start_process('-m', 'ctr_rig_driver.experiment', '--config', str(CONFIG),
                         '--progress', 'off', '--step', '10', '--repetitions', '2',
                         '--model-config', str(calibrated), '--plant-param', 'seed=1',
                         '--on-fault', 'resume', '--output', str(out))
    model_pid = child_pid(proc.proc.pid, 'ctr_model.node.model_node')
    # past the reversal at 360 deg, on the way back down
    assert ros_client.wait_for(lambda: len(commands) >= 45 or not proc.alive(), 60.0)
    assert proc.alive(), proc.stop()
    os.kill(model_pid, signal.SIGKILL)
    proc.proc.wait(timeout=120.0)
    assert proc.stop() == 0, (proc.stdout, proc.stderr)
    assert "the model's reading history rebuilt from the turning points so far" in proc.stderr
    record = json.loads((out / 'experiment.json').read_text())
    assert [f['process'] for f in record['faults']] == ['model node']
    assert record['faults'][0]['action'] == 'resumed'
    rebuild = record['resets'][-1]
    assert rebuild['why'] == 'the model node restarted (history rebuilt)'
    fault_step = record['faults'][0]['step']
    steps = Protocol(step_deg=10.0, repetitions=2).steps()
    # the last input commanded: the step before the fault's, or its own when the fault
    # was found while waiting for it
    last = rebuild['replayed_deg'][-1]
    assert last in (pytest.approx(math.degrees(steps[fault_step - 1][1])),
                    pytest.approx(math.degrees(steps[fault_step][1])))
    assert rebuild['replayed_deg'] == pytest.approx([360.0, last])
    # they are in the bag, right before the step the runner repeats, and settled on
    recorded = [m.data for _, m in bagio.read_bag(out / 'bag')[contract.ROTATION_COMMAND]]
    replay = [math.radians(d) for d in (360.0, last)] + [steps[fault_step][1]]
    at = [i for i in range(len(recorded) - 2) if np.allclose(recorded[i:i + 3], replay)]
    assert len(at) == 1
    assert record['steps_done'] == len(steps)
    summary = json.loads((out / 'summary.json').read_text())
    with open(out / 'twist.csv') as f:
        rows = list(csv.DictReader(f))
    assert [rows[at[0] + k]['settled'] for k in range(2)] == ['1', '1']
    assert rebuild['model'] is not None                      # ~/reset_history answered
    prediction = summary['reading_prediction']
    # the restarted node predicts as if it had never stopped
    assert prediction['rms_deg'] <= 0.5 and prediction['max_abs_deg'] <= 2.0, prediction
