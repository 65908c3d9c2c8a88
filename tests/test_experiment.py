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
from ctr_rig_driver.analysis import statistics
from ctr_rig_driver.analysis import steps as analysis_steps
from ctr_rig_driver.bag import read as bagio
from ctr_rig_driver.experiment.input_path import InputPath
from ctr_rig_driver.experiment.protocol import MINOR_LOOP_TURNS, Protocol
from ctr_rig_driver.sim.parameters import PlantParameters
from ctr_rig_driver.sim.plant import RigPlant, sweep_readings

from conftest import CONFIG, scaled
import reading_runs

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
    # every command's prediction is in the bag (the translation's and 25 rotations'); the
    # model's prediction at start comes before the run, and on a loaded machine the recorder
    # may have matched some of its topics in time for it and not others
    answered = len(steps) + 1
    for topic in (contract.MODEL_DISTAL_TWIST, contract.MODEL_DISK_READING, contract.MODEL_CENTERLINE,
                  contract.MODEL_FRAMES, contract.MODEL_JOINT_STATES):
        assert counts[topic] in (answered, answered + 1), (topic, counts)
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
    lost = {topic: row['lost'] for topic, row in record['recording'].items()}
    assert set(lost) == set(counts) and lost.pop(contract.DIAGNOSTICS) in (0, None)  # several publishers
    assert set(lost.values()) == {0}, lost
    assert record['unsettled_steps'] == []


def test_a_loaded_paper_run_records_the_load_and_is_analysed_under_it(start_process, tmp_path, capsys):
    """The paper's protocol (short) under a 50 g dead load, gravity along -x, hysteresis and
    noise off: the runner sends the wrench before the protocol (the model node and the rig
    both take it before the first command), the bag and experiment.json record it, the disk
    reads the rig's tubes under it, and the analysis compares the reading with the loaded
    prediction and draws the free one beside it; calibrate works on the run."""
    from ctr_rig_driver.analysis.calibration import model_twist
    from ctr_rig_driver.analysis.cli import calibrate_main
    from ctr_rig_driver.elastic import Load

    out = tmp_path / 'run'
    proc = run_experiment(start_process, '--step', '30', '--repetitions', '1', '--output', str(out),
                          '--tip-mass', '0.05', '--gravity', '-9.81', '0', '0',
                          '--plant-param', 'hysteresis_width=0', '--plant-param', 'friction_noise=0')
    assert proc.proc.returncode == 0, proc.stdout + proc.stderr
    wrench = [0.05 * -9.81, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert ('experiment: under load: a 50 g mass on the tip; tip wrench F = (-0.4905, 0, 0) N, '
            'M = (0, 0, 0) N m in ctr_base') in proc.stdout
    # experiment.json: the load, sent once and taken by both nodes before the first command
    record = json.loads((out / 'experiment.json').read_text())
    load = record['load']
    assert load['tip_mass_kg'] == 0.05 and load['gravity'] == [-9.81, 0.0, 0.0]
    assert load['tip_wrench'] == wrench and load['frame_id'] == 'ctr_base'
    assert [(s['why'], s['taken_by']) for s in load['sent']] == [('start of the run',
                                                                  ['model node', 'rig driver'])]
    lost = {topic: row['lost'] for topic, row in record['recording'].items()}
    assert lost.pop(contract.DIAGNOSTICS) in (0, None) and set(lost.values()) == {0}, lost
    # the bag: the wrench sent, stamped as sent, and the model's echo with every prediction
    bag = bagio.read_bag(out / 'bag', [contract.TIP_WRENCH, contract.MODEL_TIP_WRENCH,
                                       contract.ROTATION_COMMAND])
    (t_sent, sent), = bag[contract.TIP_WRENCH]
    assert sent.header.frame_id == 'ctr_base'
    assert int(sent.header.stamp.sec) * 10**9 + sent.header.stamp.nanosec == load['sent'][0]['stamp_ns']
    assert [sent.wrench.force.x, sent.wrench.force.y, sent.wrench.force.z] == wrench[:3]
    assert t_sent < bag[contract.ROTATION_COMMAND][0][0]                 # before the protocol
    echoes = [(m.wrench.force.x, m.wrench.torque.z) for t, m in bag[contract.MODEL_TIP_WRENCH]
              if t > t_sent]
    assert len(echoes) >= 25 + 1 and set(echoes) == {(wrench[0], 0.0)}
    # the readings: the rig's own tubes under the load, as the plant reads them offline
    inputs = np.array([x for _, x, _ in Protocol(step_deg=30, repetitions=1).steps()])
    plant = RigPlant(PlantParameters(hysteresis_width=0.0, friction_noise=0.0))
    plant.apply_wrench(wrench)
    rows = csv_rows(out / 'twist.csv')
    measured = np.radians([float(r['reading_deg']) for r in rows])
    np.testing.assert_allclose(measured, sweep_readings(plant, inputs), atol=1e-9)
    # the predictions: the model node's, under the load (the core's loaded twist on the path,
    # within the general path's tolerance); the free one beside it, the core's without load
    tubes = plant.tubes
    loaded = model_twist(tubes, inputs, 0.0, load=Load(wrench, (-9.81, 0.0, 0.0)))
    free = model_twist(tubes, inputs)
    np.testing.assert_allclose(np.radians([float(r['model_deg']) for r in rows]), loaded, atol=1e-5)
    np.testing.assert_allclose(np.radians([float(r['free_model_deg']) for r in rows]), free, atol=1e-9)
    assert [float(r['tip_force_x_n']) for r in rows] == pytest.approx([wrench[0]] * len(rows), abs=1e-9)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['load']['tip_wrench'] == wrench and summary['load']['gravity'] == [-9.81, 0.0, 0.0]
    shift = summary['load']['loaded_minus_free_model']
    assert shift['max_abs_deg'] == pytest.approx(np.degrees(np.max(np.abs(loaded - free))), abs=1e-4)
    assert shift['max_abs_deg'] == pytest.approx(5.98, abs=0.01)          # at 180 deg
    # the reading follows the loaded prediction on the 1 deg disk, not the free one
    assert summary['model_error']['all_steps']['max_abs_deg'] <= 0.5 + 1e-6
    assert summary['load']['reading_minus_loaded_model']['max_abs_deg'] <= 0.5 + 1e-6
    assert summary['load']['reading_minus_free_model']['max_abs_deg'] >= 5.5
    assert 'load: tip wrench F = (-0.4905, 0, 0) N, M = (0, 0, 0) N m, gravity (-9.81, 0, 0) m/s^2; ' \
           'reading - loaded model RMS' in proc.stdout
    assert summary['calibration']['shear_modulus_scale'] == pytest.approx(1.0, abs=0.02)
    data = (out / 'fig8_twist.png').read_bytes()
    assert data.startswith(PNG) and len(data) > 10_000
    # calibrate on the loaded run: the loaded model, so the scale comes out at 1
    capsys.readouterr()
    assert calibrate_main([str(out / 'bag'), '--config', str(CONFIG), '--reading-model',
                           'prandtl_ishlinskii']) == 0
    printed = capsys.readouterr().out
    scale = float(printed.split('shear modulus scale ')[1].split()[0])
    assert scale == pytest.approx(1.0, abs=0.02), printed


def test_a_publisher_the_recorder_never_matches_stops_the_run_naming_its_topic(
        start_process, ros_client, tmp_path):
    """Before the first command the runner waits until the recorder has matched every
    publisher of what the run needs (the recorder's own count, ~/matched). A second
    publisher of another type on the rig's disk reading can never be matched (the recorder
    subscribes with one type): the run stops before its first command, naming the topic."""
    from std_msgs.msg import String

    ros_client.node.create_publisher(String, contract.RIG_DISK_READING, 10)
    timeout = scaled(3.0)
    out = tmp_path / 'run'
    proc = run_experiment(start_process, '--step', '90', '--repetitions', '1', '--output',
                          str(out), '--startup-timeout', f'{timeout:g}')
    assert proc.proc.returncode == 1, proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if 'did not match' in line]
    assert lines == [
        f'experiment: the recorder did not match every publisher of {contract.RIG_DISK_READING} '
        f"(1 of 2 matched) within {timeout:g} s (see ctr_recorder's log): their messages would "
        'be missing from the bag'], proc.stderr
    assert 'Traceback' not in proc.stderr
    assert bagio.topic_counts(out / 'bag').get(contract.ROTATION_COMMAND, 0) == 0   # no command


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


def test_minor_loops_predicted_by_a_calibrated_model(start_process, tmp_path):
    """A model calibrated offline on a paper run (plant seed 0) is handed to the model node
    alone (--model-config); the rig keeps --config's tubes and runs the minor-loops
    protocol on another seed. The reading prediction is the model node's, from the bag."""
    calibrated = reading_runs.calibrated_config(tmp_path)
    out = tmp_path / 'run'
    proc = run_experiment(start_process, '--protocol', 'minor-loops', '--step', '2',
                          '--model-config', str(calibrated), '--plant-param', 'seed=1',
                          '--output', str(out), '--no-analyze')
    assert proc.proc.returncode == 0, proc.stdout + proc.stderr
    assert f'model configuration {calibrated}' in proc.stdout
    steps = Protocol(kind='minor-loops', step_deg=2.0).steps()
    inputs = np.array([x for _, x, _ in steps])
    record = json.loads((out / 'experiment.json').read_text())
    assert record['protocol']['kind'] == 'minor-loops'
    assert record['options']['model_config'] == str(calibrated)
    start = record['resets'][0]
    assert start['step'] == 0 and start['rig'].startswith('plant reset: rotation 0 rad')
    # the analysis without its figures (the figures: test_analyze)
    steps_of_bag = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(out / 'bag'))
    summary = statistics.summarize(steps_of_bag, {})
    # the rig was reset before the first step: its readings are the plant's from a reset
    np.testing.assert_allclose(steps_of_bag.reading, offline(inputs, seed=1), atol=1e-9)
    assert summary['protocol']['turning_points_deg'] == pytest.approx(list(MINOR_LOOP_TURNS))
    assert summary['protocol']['legs'] == len(MINOR_LOOP_TURNS) - 1
    assert summary['model_error']['all_steps']['rms_deg'] > 5.0       # the elastic twist
    prediction = summary['reading_prediction']
    assert prediction['samples'] >= 0.95 * len(steps)
    assert prediction['rms_deg'] <= 0.5 and prediction['max_abs_deg'] <= 2.0, prediction
    assert start['model'] is not None                                 # ~/reset_history answered


def test_against_running_nodes_with_joint_commands(start_process, tmp_path):
    model = start_process('-m', 'ctr_model.node.model_node', '--ros-args', '--params-file', str(CONFIG))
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
    (['--protocol', 'minor-loops', '--range', '0:90'], '--range: the minor-loops protocol has its own'),
    (['--protocol', 'minor-loops', '--step', '4'], "--step: 4 deg does not divide the leg 180 -> 90 deg"),
    (['--protocol-seed', '3'], '--protocol-seed, --reversals: only for --protocol random'),
    (['--protocol', 'random', '--reversals', '0'], '--reversals: must be at least 1, got 0'),
    (['--protocol', 'random', '--protocol-seed', '-1'], '--protocol-seed: expected an integer >= 0'),
    (['--protocol', 'random', '--step', '100'], '--step: 100 deg leaves no leg amplitude in [2, 90]'),
    (['--model-config', '/nonexistent/cal.yaml'], '--model-config: no such file /nonexistent/cal.yaml'),
    # a tip load: gravity has no default direction; the wrench is checked as the nodes check it
    (['--tip-mass', '0.02'], '--tip-mass: gravity has no default direction (it depends on how the '
                             'rig is mounted): give --gravity GX GY GZ in m/s^2, base frame'),
    (['--tip-mass', '0.02', '--gravity', '0', '-9.81', '0', '--tip-wrench', '0', '0', '0', '0', '0', '0'],
     '--tip-mass, --tip-wrench: give one'),
    (['--tip-mass', '0', '--gravity', '0', '-9.81', '0'], '--tip-mass: must be above 0 kg, got 0'),
    (['--tip-mass', 'nan', '--gravity', '0', '-9.81', '0'],
     '--tip-mass: every value must be finite, got nan'),
    (['--tip-mass', '2', '--gravity', '0', '-9.81', '0'],
     '--tip-mass: force 19.62 N is above max_tip_force 10 N'),
    (['--tip-wrench', '0', 'inf', '0', '0', '0', '0'], '--tip-wrench: every value must be finite, got inf'),
    (['--tip-wrench', '0', '0', '0', '0', '1.5', '0'],
     '--tip-wrench: torque 1.5 N m is above max_tip_moment 1 N m'),
    (['--gravity', 'nan', '0', '0'], '--gravity: every value must be finite, got nan'),
    # a protocol needing a joint the rig does not drive: refused before anything is sent
    (['--plant-param', 'joints=inner_rotation'],
     'the protocol commands inner_rotation and inner_translation, but the rig drives inner_rotation '
     '(plant.joints): refused before anything is sent (model and rig would disagree about '
     'inner_translation)'),
    (['--config', '{three}', '--plant-param', 'joints=middle_rotation,middle_translation'],
     'but the rig drives middle_rotation, middle_translation (plant.joints)'),
    (['--plant-param', 'joints=middle_rotation'],
     "--plant-param plant.joints: 'middle_rotation' is not a joint of these tubes (they have "
     'inner_rotation, inner_translation)'),
])
def test_usage_errors_are_one_line(tmp_path, capsys, args, fragment):
    # rejected before anything starts: run in-process
    from ctr_rig_driver.experiment import cli as experiment

    existing = tmp_path / 'exists'
    existing.mkdir()
    args = [a.format(existing=existing, three=CONFIG.parent / 'three_tubes.yaml') for a in args]
    if '--output' not in args:
        args += ['--output', str(tmp_path / 'new')]
    assert experiment.main(['--config', str(CONFIG), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('experiment: ') and '\n' not in err and fragment in err, err
    assert list(existing.iterdir()) == [] and not (tmp_path / 'new').exists()


def test_a_running_rig_that_lacks_a_joint_is_refused_by_its_joint_states():
    """--no-bringup: the joints the rig drives are those its joint states name (checked in
    bring_up before the first command, by this rule)."""
    from ctr_rig_driver.experiment.errors import UsageError
    from ctr_rig_driver.experiment.load import check_driven

    check_driven(('inner_rotation', 'inner_translation'), 'its joint states')
    with pytest.raises(UsageError) as err:
        check_driven(('inner_rotation',), f'its joint states on {contract.RIG_JOINT_STATES}')
    assert str(err.value) == ('the protocol commands inner_rotation and inner_translation, but the rig '
                              'drives inner_rotation (its joint states on /ctr/rig/joint_states): refused '
                              'before anything is sent (model and rig would disagree about '
                              'inner_translation)')


def test_protocol_inputs():
    steps = Protocol().steps()
    assert len(steps) == 2163  # 721 per repetition: 0..360 forward, 359..0 reverse
    one = [math.degrees(x) for rep, x, _ in steps if rep == 1]
    assert one[0] == 0 and one[360] == pytest.approx(360) and one[-1] == 0
    assert [d for _, _, d in steps[:362]] == [1] * 361 + [-1]
    assert [x for _, x, _ in Protocol(step_deg=90, start_deg=-90, end_deg=90,
                                      repetitions=1).steps()] == pytest.approx(
        [math.radians(v) for v in (-90, 0, 90, 0, -90)])


def legs_of(inputs_deg):
    """Turning points of an input path (deg)."""
    x = np.asarray(inputs_deg, dtype=float)
    moves = np.sign(np.diff(x))
    turns = [x[0]] + [x[i] for i in range(1, x.size - 1) if moves[i] != moves[i - 1]] + [x[-1]]
    return turns, np.abs(np.diff(turns))


def test_minor_loops_protocol():
    steps = Protocol(kind='minor-loops').steps()
    inputs = [math.degrees(x) for _, x, _ in steps]
    turns, _ = legs_of(inputs)
    assert turns == pytest.approx(list(MINOR_LOOP_TURNS))
    assert np.all(np.abs(np.diff(inputs)) == pytest.approx(1.0))
    assert len(steps) == 1 + sum(abs(b - a) for a, b in zip(MINOR_LOOP_TURNS, MINOR_LOOP_TURNS[1:]))
    assert {rep for rep, _, _ in steps} == {1}
    # a step's direction is that of the leg it ends
    for (_, x0, _), (_, x1, d1) in zip(steps, steps[1:]):
        assert d1 == (1 if x1 > x0 else -1)
    two = Protocol(kind='minor-loops', step_deg=2.0, repetitions=2).steps()
    assert len(two) == 2 * (len(steps) - 1) // 2 + 2 and two[0][2] == 1


@pytest.mark.parametrize('seed', [0, 7, 123])
def test_random_protocol_is_a_seeded_walk_with_amplitudes_from_2_to_90_degrees(seed):
    protocol = Protocol(kind='random', seed=seed, reversals=25)
    inputs = [math.degrees(x) for _, x, _ in protocol.steps()]
    turns, amplitudes = legs_of(inputs)
    assert len(turns) == 25 + 2 and turns[0] == 0.0
    assert amplitudes.min() >= 2.0 and amplitudes.max() <= 90.0
    assert min(inputs) >= 0.0 and max(inputs) <= 360.0
    assert turns == pytest.approx(protocol.turning_points())
    again = Protocol(kind='random', seed=seed, reversals=25).turning_points()
    assert again == protocol.turning_points()
    assert Protocol(kind='random', seed=seed + 1, reversals=25).turning_points() != again
    narrow = Protocol(kind='random', seed=seed, start_deg=100, end_deg=160, step_deg=2.0)
    x = [math.degrees(v) for v in narrow.one_repetition()]
    assert min(x) >= 100 and max(x) <= 160 and np.all(np.abs(np.diff(x)) == pytest.approx(2.0))


def test_input_path_keeps_the_dominant_turning_points_since_the_reset():
    path = InputPath(0.0)
    assert path.turning_points() == [0.0] and path.replay() == [] and path.current == 0.0
    for x in (1, 2, 3, 3, 2, 1, 2):
        path.push(float(x))
    assert path.turning_points() == [0.0, 3.0, 1.0, 2.0] and path.current == 2.0
    for x in (5, 6, 4):            # past 3: the loop 3 -> 1 -> 2 is wiped out
        path.push(float(x))
    assert path.turning_points() == [0.0, 6.0, 4.0] and path.replay() == [6.0, 4.0]
    path.reset(0.0)
    for _, x, _ in Protocol(kind='minor-loops').steps()[:1 + 180 + 90 + 180 + 120 + 60 + 40 + 20]:
        path.push(x)               # ... 270 -> 150 -> 210 -> 170 -> 190: nested, all kept
    assert [round(math.degrees(p)) for p in path.turning_points()] == [0, 270, 150, 210, 170, 190]
    path.push(math.radians(215.0))  # past 210: 210 and 170 go
    assert [round(math.degrees(p)) for p in path.turning_points()] == [0, 270, 150, 215]
    path.reset(0.5)
    path.push(-1.0)                # the start is no reversal: never wiped out
    path.push(2.0)
    assert path.turning_points() == [0.5, -1.0, 2.0] and path.origin == 0.5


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
