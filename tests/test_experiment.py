"""End to end: the runner brings up the real processes (model node, rig driver, recorder),
drives a short protocol, takes everything down and analyses the bag.

Each run uses the test's own ROS domain (conftest). The checks compare the outputs with
the simulated rig's settings: the plant's hysteresis and noise are path-only, so the same
inputs played offline through ``plant.sweep_readings`` give exactly the readings the bag
must hold.
"""
from __future__ import annotations

import csv
import json
import math
import signal
import subprocess

import numpy as np
import pytest

from ctr_msgs_py import contract
from ctr_rig_driver.bag import read as bagio
from ctr_rig_driver.experiment.protocol import Protocol
from ctr_rig_driver.sim.parameters import PlantParameters
from ctr_rig_driver.sim.plant import RigPlant, sweep_readings

from conftest import CONFIG

PNG = b'\x89PNG\r\n\x1a\n'
RUN_TIMEOUT = 120.0


def run_experiment(start_process, *args, timeout=RUN_TIMEOUT):
    proc = start_process('-m', 'ctr_rig_driver.experiment', '--config', str(CONFIG),
                         '--progress', 'lines', *args)
    try:
        out, err = proc.proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.stop()
        pytest.fail(f'experiment did not finish in {timeout} s:\n{proc.stdout}\n{proc.stderr}')
    proc.stdout, proc.stderr = out, err
    return proc


def offline(inputs, **plant):
    return sweep_readings(RigPlant(PlantParameters(**plant)), inputs)


def csv_rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_short_protocol_end_to_end(start_process, tmp_path):
    out = tmp_path / 'run'
    proc = run_experiment(start_process, '--step', '30', '--repetitions', '1', '--output',
                          str(out), '--plant-param', 'hysteresis_width=0',
                          '--plant-param', 'friction_noise=0')
    assert proc.proc.returncode == 0, proc.stdout + proc.stderr
    assert 'progress:' in proc.stderr and 'remaining' in proc.stderr
    assert 'largest forward/reverse difference' in proc.stdout

    steps = Protocol(step_deg=30, repetitions=1).steps()
    inputs = np.array([x for _, x, _ in steps])
    counts = bagio.topic_counts(out / 'bag')
    assert counts[contract.ROTATION_COMMAND] == len(steps) == 25
    assert counts[contract.TRANSLATION_COMMAND] == 1
    for topic in (contract.RIG_JOINT_STATES, contract.RIG_DISK_READING,
                  contract.RIG_DISK_READING_STAMPED):
        assert counts[topic] > 2 * len(steps), topic
    assert counts[contract.MODEL_DISTAL_TWIST] >= 1
    assert counts[contract.MODEL_JOINT_STATES] == counts[contract.MODEL_DISTAL_TWIST]
    assert counts[contract.DIAGNOSTICS] >= 1

    summary = json.loads((out / 'summary.json').read_text())
    assert summary['message_counts'] == counts
    assert summary['protocol']['steps'] == 25 and summary['protocol']['unsettled_steps'] == 0
    # hysteresis and noise off: the disk reads the model on its 1 degree scale
    assert summary['largest_forward_reverse_difference']['value_deg'] == pytest.approx(0, abs=1e-9)
    for rep in summary['model_error']['per_repetition']:
        assert rep['max_abs_deg'] <= 0.5 + 1e-9
    cal = summary['calibration']
    assert abs(cal['shear_modulus_scale'] - 1.0) < 0.02
    assert abs(cal['hysteresis_half_width_deg']) < 0.3

    rows = csv_rows(out / 'twist.csv')
    assert [float(r['input_deg']) for r in rows] == pytest.approx(np.degrees(inputs).tolist())
    measured = np.radians([float(r['reading_deg']) for r in rows])
    np.testing.assert_allclose(measured, offline(inputs, hysteresis_width=0, friction_noise=0),
                               atol=1e-9)
    for name in ('fig8_twist.png', 'fig9_hysteresis.png', 'centerline_3d.png', 'calibration.png'):
        data = (out / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000, name
    record = json.loads((out / 'experiment.json').read_text())
    assert record['processes'] == {'model node': 0, 'rig driver': 0, 'recorder': 0}
    assert record['unsettled_steps'] == []


def test_perturbed_rig_loop_width_and_calibration(start_process, tmp_path):
    out = tmp_path / 'run'
    proc = run_experiment(start_process, '--step', '10', '--repetitions', '1', '--output',
                          str(out), '--plant-param', 'shear_modulus_scale=0.9',
                          '--plant-param', 'seed=4')
    assert proc.proc.returncode == 0, proc.stdout + proc.stderr
    inputs = np.array([x for _, x, _ in Protocol(step_deg=10, repetitions=1).steps()])
    rows = csv_rows(out / 'twist.csv')
    measured = np.radians([float(r['reading_deg']) for r in rows])
    expected = offline(inputs, shear_modulus_scale=0.9, seed=4)
    np.testing.assert_allclose(measured, expected, atol=1e-9)  # the bag holds the rig's readings
    summary = json.loads((out / 'summary.json').read_text())
    width = math.degrees(PlantParameters().hysteresis_width)
    measured_width = summary['largest_forward_reverse_difference']['value_deg']
    assert abs(measured_width - width) <= 3.0  # + friction noise and the 1 degree disk
    cal = summary['calibration']
    assert abs(cal['shear_modulus_scale'] - 0.9) <= 2 * cal['shear_modulus_scale_uncertainty']
    assert cal['rms_after_deg'] < 0.5 * cal['rms_before_deg']


def test_against_running_nodes_with_joint_commands(start_process, tmp_path):
    model = start_process('-m', 'ctr_model.model_node', '--ros-args', '--params-file', str(CONFIG))
    rig = start_process('-m', 'ctr_rig_driver.nodes.rig_driver', '--ros-args', '--params-file',
                        str(CONFIG), '-p', 'publish_rate:=400.0', '-p', 'plant.rotation_rate:=20.0')
    out = tmp_path / 'run'
    proc = run_experiment(start_process, '--no-bringup', '--command-topic', 'joint_commands',
                          '--step', '45', '--repetitions', '2', '--output', str(out),
                          '--no-analyze')
    assert proc.proc.returncode == 0, proc.stdout + proc.stderr
    assert model.alive() and rig.alive()  # not ours to stop
    counts = bagio.topic_counts(out / 'bag')
    assert counts[contract.JOINT_COMMANDS] == 2 * 17
    assert contract.ROTATION_COMMAND not in counts
    assert not (out / 'summary.json').exists()
    record = json.loads((out / 'experiment.json').read_text())
    assert set(record['processes']) == {'recorder'}


def test_interrupt_takes_everything_down_and_closes_the_bag(start_process, ros_client, tmp_path):
    from std_msgs.msg import Float64

    commands = ros_client.collect(Float64, contract.ROTATION_COMMAND, contract.COMMAND_QOS)
    out = tmp_path / 'run'
    proc = start_process('-m', 'ctr_rig_driver.experiment', '--config', str(CONFIG), '--output',
                         str(out), '--progress', 'lines')
    # SIGINT once the protocol is under way (default protocol: 2163 steps, it won't finish)
    assert ros_client.wait_for(lambda: len(commands) >= 50 or not proc.alive(), timeout=60)
    status = proc.stop(signal.SIGINT, timeout=40)
    assert status == 130, proc.stdout + proc.stderr
    assert 'interrupted' in proc.stderr
    counts = bagio.topic_counts(out / 'bag')  # closed: complete and readable
    assert 50 <= counts[contract.ROTATION_COMMAND] < 2163
    record = json.loads((out / 'experiment.json').read_text())
    assert record['interrupted']
    assert record['processes'] == {'model node': 0, 'rig driver': 0, 'recorder': 0}
    assert counts[contract.ROTATION_COMMAND] == record['steps_done'] + 1 or \
        counts[contract.ROTATION_COMMAND] == record['steps_done']


@pytest.mark.parametrize('args, fragment', [
    (['--output', '{existing}'], 'already exists'),
    (['--plant-param', 'nope=1'], 'unknown plant parameter'),
    (['--plant-param', 'hysteresis_width=-1'], 'hysteresis_width'),
    (['--plant-param', 'seed'], 'name=value'),
    (['--step', '7'], 'whole steps'),
    (['--range', '90:10'], 'must be above'),
    (['--no-bringup', '--plant-param', 'seed=1'], 'no-bringup'),
])
def test_usage_errors_are_one_line(tmp_path, capsys, args, fragment):
    # rejected before anything starts: run in-process
    from ctr_rig_driver.experiment import cli as experiment

    existing = tmp_path / 'exists'
    existing.mkdir()
    args = [a.format(existing=existing) for a in args]
    if '--output' not in args:
        args += ['--output', str(tmp_path / 'new')]
    assert experiment.main(['--config', str(CONFIG), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('experiment: ') and '\n' not in err and fragment in err, err
    assert list(existing.iterdir()) == [] and not (tmp_path / 'new').exists()


def test_protocol_inputs():
    steps = Protocol().steps()
    assert len(steps) == 2163  # 721 per repetition: 0..360 forward, 359..0 reverse
    one = [math.degrees(x) for rep, x, _ in steps if rep == 1]
    assert one[0] == 0 and one[360] == pytest.approx(360) and one[-1] == 0
    assert [d for _, _, d in steps[:362]] == [1] * 361 + [-1]
    assert [x for _, x, _ in Protocol(step_deg=90, start_deg=-90, end_deg=90,
                                      repetitions=1).steps()] == pytest.approx(
        [math.radians(v) for v in (-90, 0, 90, 0, -90)])


def test_progress_bar_on_a_terminal_and_lines_elsewhere():
    import io

    from ctr_rig_driver.experiment.progress import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    now = [0.0]
    tty = Tty()
    bar = Progress(100, 3, stream=tty, clock=lambda: now[0])
    for i in range(1, 101):
        now[0] = i * 0.5
        bar.update(i, 1 + (i - 1) // 34, f'input {i} deg fwd')
    bar.close()
    text = tty.getvalue()
    assert bar.mode == 'bar' and '\r[' in text and text.endswith('\n')
    assert 'step 100/100' in text and 'rep 3/3' in text and 'elapsed 0:50' in text
    assert 'remaining 0:00' in text
    plain = io.StringIO()
    now[0] = 0.0
    lines = Progress(10, 1, stream=plain, clock=lambda: now[0], every_s=5.0)
    now[0] = 0.0
    lines.update(1)
    now[0] = 1.0
    lines.update(2)          # too soon for another line
    now[0] = 2.0
    lines.update(4)
    now[0] = 10.0
    lines.update(10)         # the last one always
    out = plain.getvalue().splitlines()
    assert lines.mode == 'lines' and len(out) == 2 and '\r' not in plain.getvalue()
    assert out[0].startswith('progress:') and 'remaining 0:00' in out[0] and 'step 10/10' in out[1]
