"""The analysis (ctr_rig_driver.analysis) on bags written here with rosbags' Writer.

``write_protocol_bag`` plays the protocol against the plain-Python plant on a simulated
clock, with the timing of the real chain (command, model prediction ~1 ms later, rig
samples every 10 ms, next command once the rig settled), and writes what a recorder would:
commands, rig joint states, disk readings, model twist (and, when asked, the model's joint
states and its predicted disk reading, as the model node publishes them), in a rosbag2
MCAP bag with the Jazzy typestore. No ROS processes here.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from ctr_msgs_py import contract
from ctr_model.reading import ReadingModel, readings_along, relaxed_state
from ctr_model.params import load_tube_set
from ctr_rig_driver.analysis import cli, report, statistics
from ctr_rig_driver.analysis import steps as analysis_steps
from ctr_rig_driver.bag import read as bagio
from ctr_rig_driver.analysis.calibration import model_twist
from ctr_rig_driver.rig import DEGREE
from ctr_rig_driver.sim.parameters import PlantParameters
from ctr_rig_driver.experiment.protocol import MINOR_LOOP_TURNS, Protocol
from ctr_rig_driver.sim.plant import RigPlant, loop_width, sweep_readings

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'rig.yaml'
PNG = b'\x89PNG\r\n\x1a\n'
TS = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000 * 10**9


def protocol(step_deg: float, range_deg: float = 360.0, repetitions: int = 1) -> np.ndarray:
    n = int(round(range_deg / step_deg))
    up = np.radians(np.arange(n + 1) * step_deg)
    one = np.concatenate([up, up[-2::-1]])
    return np.concatenate([one] * repetitions)


def _float64(value):
    return TS.types['std_msgs/msg/Float64'](data=float(value))


def _joint_state(t_ns, names, positions, velocities=()):
    types = TS.types
    stamp = types['builtin_interfaces/msg/Time'](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    header = types['std_msgs/msg/Header'](stamp=stamp, frame_id='')
    return types['sensor_msgs/msg/JointState'](
        header=header, name=list(names), position=np.asarray(positions, dtype=np.float64),
        velocity=np.asarray(velocities, dtype=np.float64), effort=np.zeros(0))


def write_protocol_bag(path: Path, inputs, plant: RigPlant | None = None, *,
                       command_topic: str = contract.ROTATION_COMMAND, with_model: bool = True,
                       tick_s: float = 0.01, cut_short: set[int] = frozenset(),
                       translation: float | None = None, predicted_readings=None,
                       tubes=None) -> Path:
    """Write a bag of the protocol ``inputs`` (rad) played on ``plant`` (default plant if
    None). Steps in ``cut_short`` get the next command before the rig settled.
    ``predicted_readings`` (rad, one per input): written as the model node's predicted disk
    reading, with the model's joint states, one of each per prediction."""
    plant = plant or RigPlant(PlantParameters())
    tubes = tubes or load_tube_set(CONFIG)
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns = {}

    def write(topic, msgtype, t_s, msg):
        if topic not in conns:
            conns[topic] = writer.add_connection(topic, msgtype, typestore=TS)
        writer.write(conns[topic], T0 + int(round(t_s * 1e9)), TS.serialize_cdr(msg, msgtype))

    def tick(t):
        r = plant.step(tick_s)
        ns = T0 + int(round(t * 1e9))
        write(contract.RIG_JOINT_STATES, 'sensor_msgs/msg/JointState', t,
              _joint_state(ns, contract.JOINT_NAMES, (r.rotation_reading, r.translation_reading),
                           (r.rotation_velocity, r.translation_velocity)))
        write(contract.RIG_DISK_READING, 'std_msgs/msg/Float64', t + 1e-5, _float64(r.disk_reading))
        return r

    t = 0.0
    for _ in range(3):  # the rig publishes before the protocol starts
        t += tick_s
        tick(t)
    if translation is not None:
        t += 1e-3
        write(contract.TRANSLATION_COMMAND, 'std_msgs/msg/Float64', t, _float64(translation))
        plant.command(translation=translation)
        while True:
            t += tick_s
            r = tick(t)
            if not r.moving and r.translation_velocity == 0:
                break
    model = _core_predictions(tubes, inputs, plant.screw.position) if with_model else None
    for i, psi in enumerate(inputs):
        t += 1e-3
        if command_topic == contract.JOINT_COMMANDS:
            write(command_topic, 'sensor_msgs/msg/JointState', t,
                  _joint_state(0, [contract.INNER_ROTATION], [psi]))
        else:
            write(command_topic, 'std_msgs/msg/Float64', t, _float64(psi))
        plant.command(rotation=float(psi))
        if model is not None:
            write(contract.MODEL_DISTAL_TWIST, 'std_msgs/msg/Float64', t + 1e-3, _float64(model[i]))
        if predicted_readings is not None:
            write(contract.MODEL_DISK_READING, 'std_msgs/msg/Float64', t + 1.01e-3,
                  _float64(predicted_readings[i]))
            # stamped as the model node stamps a Float64 command's prediction: when it arrived
            write(contract.MODEL_JOINT_STATES, 'sensor_msgs/msg/JointState', t + 1.02e-3,
                  _joint_state(T0 + int(round(t * 1e9)), contract.JOINT_NAMES,
                               (psi, plant.screw.position)))
        if i in cut_short:
            continue
        for _ in range(1000):
            t += tick_s
            r = tick(t)
            if not r.moving and r.rotation_velocity == 0.0:
                break
        t += tick_s
        tick(t)  # one more sample: the disk reading unchanged over two samples
    writer.close()
    return path


def _core_predictions(tubes, inputs, translation):
    return model_twist(tubes, np.asarray(inputs), translation)


@pytest.fixture
def ideal_plant():
    """Hysteresis and noise off: the disk reads the core's twist on the 1 degree scale."""
    return RigPlant(PlantParameters(hysteresis_width=0.0, friction_noise=0.0, rotation_rate=20.0))


# --------------------------------------------------------------------------- pairing

def test_readings_pair_with_their_inputs(tmp_path, ideal_plant):
    inputs = protocol(10.0)
    bag = write_protocol_bag(tmp_path / 'bag', inputs, ideal_plant)
    steps = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(bag))
    assert len(steps) == inputs.size and steps.settled.all()
    np.testing.assert_allclose(steps.input, inputs)
    truth = model_twist(load_tube_set(CONFIG), inputs)
    np.testing.assert_allclose(steps.reading, np.round(np.degrees(truth)) * DEGREE, atol=1e-12)
    np.testing.assert_allclose(steps.model, truth)
    assert steps.model_source == 'bag'
    assert np.max(np.abs(steps.error)) <= 0.5 * DEGREE + 1e-12
    turn = int(np.argmax(inputs))
    assert (steps.direction[:turn + 1] == 1).all() and (steps.direction[turn + 1:] == -1).all()
    assert (steps.repetition == 1).all()


def test_directions_and_repetitions_from_the_inputs_alone():
    x = np.radians([0, 1, 2, 1, 0, 0, 1, 2, 1, 0])
    direction, repetition = analysis_steps._directions(x)
    assert direction.tolist() == [1, 1, 1, -1, -1, 1, 1, 1, -1, -1]
    assert repetition.tolist() == [1, 1, 1, 1, 1, 2, 2, 2, 2, 2]


def test_loop_width_matches_the_plant_and_repetitions_are_split(tmp_path):
    params = PlantParameters(rotation_rate=20.0)
    inputs = protocol(4.0, repetitions=2)
    bag = write_protocol_bag(tmp_path / 'bag', inputs, RigPlant(params))
    steps = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(bag))
    assert steps.repetitions == 2 and steps.settled.all()
    # the same path read offline: hysteresis and noise depend on the path only
    offline = sweep_readings(RigPlant(params), inputs)
    np.testing.assert_allclose(steps.reading, offline, atol=1e-12)
    summary = statistics.summarize(steps, bagio.topic_counts(bag))
    half = inputs.size // 2
    for rep in (1, 2):
        sl = slice((rep - 1) * half, rep * half)
        expected = math.degrees(loop_width(inputs[sl], offline[sl]))
        got = summary['repetitions'][rep - 1]['largest_forward_reverse_difference_deg']
        assert got == pytest.approx(expected, abs=1e-9)
    big = summary['largest_forward_reverse_difference']
    assert 10.0 <= big['value_deg'] <= 18.0  # the paper's 14 degrees, give or take the noise
    assert big['percent_of_full_scale'] == pytest.approx(100 * big['value_deg'] / 360.0)


def test_joint_commands_and_no_model_topic(tmp_path, ideal_plant):
    inputs = protocol(30.0)
    bag = write_protocol_bag(tmp_path / 'bag', inputs, ideal_plant,
                             command_topic=contract.JOINT_COMMANDS, with_model=False)
    steps = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(bag))
    np.testing.assert_allclose(steps.input, inputs)
    assert steps.model_source == 'core' and steps.settled.all()
    assert np.nanmax(np.abs(steps.error)) <= 0.5 * DEGREE + 1e-12


def test_bag_without_commands_is_split_into_plateaus(tmp_path, ideal_plant):
    inputs = protocol(30.0)
    full = write_protocol_bag(tmp_path / 'full', inputs, ideal_plant)
    # the same recording without the command topic (a rig turned by hand)
    messages = bagio.read_bag(full)
    writer = Writer(tmp_path / 'nocmd', version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    types = bagio.topic_types(full)
    for topic, items in messages.items():
        if topic == contract.ROTATION_COMMAND:
            continue
        conn = writer.add_connection(topic, types[topic], typestore=TS)
        for t_ns, msg in items:
            writer.write(conn, t_ns, TS.serialize_cdr(msg, types[topic]))
    writer.close()
    steps = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(tmp_path / 'nocmd'))
    assert steps.segmentation == 'plateaus'
    np.testing.assert_allclose(steps.input, inputs)
    reference = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(full))
    np.testing.assert_allclose(steps.reading, reference.reading)


def test_unsettled_steps_are_flagged_and_left_out(tmp_path, ideal_plant):
    inputs = protocol(30.0)
    bag = write_protocol_bag(tmp_path / 'bag', inputs, ideal_plant, cut_short={3, 7})
    steps = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(bag))
    assert np.flatnonzero(~steps.settled).tolist() == [3, 7]
    summary = statistics.summarize(steps, {})
    assert summary['protocol']['unsettled_steps'] == 2
    assert summary['model_error']['all_steps']['samples'] == inputs.size - 2


def test_translation_is_taken_from_the_rig(tmp_path, ideal_plant):
    inputs = protocol(45.0)
    bag = write_protocol_bag(tmp_path / 'bag', inputs, ideal_plant, translation=0.002)
    steps = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(bag))
    np.testing.assert_allclose(steps.translation, 0.002, atol=1e-5)
    assert steps.settled.all()


# --------------------------------------------------------------------------- outputs

def test_analyze_writes_every_output(tmp_path):
    inputs = protocol(6.0, repetitions=2)
    bag = write_protocol_bag(tmp_path / 'run' / 'bag', inputs,
                             RigPlant(PlantParameters(rotation_rate=20.0)))
    summary = report.analyze(bag, config=CONFIG)
    out = tmp_path / 'run'
    for name in report.OUTPUT_FILES.values():
        assert (out / name).is_file(), name
        if name.endswith('.png'):
            data = (out / name).read_bytes()
            assert data.startswith(PNG) and len(data) > 5000, name
    written = json.loads((out / 'summary.json').read_text())
    assert written['message_counts'] == bagio.topic_counts(bag)
    assert written['message_counts'][contract.ROTATION_COMMAND] == inputs.size
    assert written['protocol']['repetitions'] == 2
    assert written['protocol']['step_deg'] == pytest.approx(6.0)
    assert len(written['model_error']['per_repetition']) == 2
    for rep in written['model_error']['per_repetition']:
        assert rep['rms_deg'] > 0 and rep['max_abs_deg'] >= rep['rms_deg']
    assert written['calibration']['shear_modulus_scale'] == pytest.approx(1.0, abs=0.05)
    assert summary['outputs']['summary'] == 'summary.json'
    with open(out / 'twist.csv') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == inputs.size
    assert {'input_deg', 'direction', 'repetition', 'reading_deg', 'model_deg'} <= set(rows[0])
    assert rows[0]['direction'] == 'forward' and rows[-1]['direction'] == 'reverse'
    assert float(rows[61]['input_deg']) == pytest.approx(6.0 * 59)  # reverse leg, step 61


def test_existing_outputs_are_not_overwritten(tmp_path, ideal_plant, capsys):
    bag = write_protocol_bag(tmp_path / 'run' / 'bag', protocol(45.0), ideal_plant)
    assert cli.analyze_main([str(bag), '--no-calibrate']) == 0
    out = capsys.readouterr().out
    assert 'largest forward/reverse difference' in out and 'summary.json' in out
    before = (tmp_path / 'run' / 'summary.json').read_bytes()
    assert cli.analyze_main([str(bag)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('analyze: ') and '\n' not in err and '--force' in err
    assert (tmp_path / 'run' / 'summary.json').read_bytes() == before
    assert cli.analyze_main([str(bag), '--force']) == 0
    other = tmp_path / 'elsewhere'
    assert cli.analyze_main([str(bag), '--output', str(other)]) == 0
    assert (other / 'fig8_twist.png').is_file()


def test_not_a_bag_is_one_line(tmp_path, capsys):
    assert cli.analyze_main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('analyze: ') and 'metadata.yaml' in err and '\n' not in err


# ------------------------------------------------------------------ any path, and the predicted reading

def plant_operator(width=13.0 * DEGREE, n=8) -> ReadingModel:
    """The default plant's hysteresis as a reading model (what a perfect calibration gives)."""
    r_max = width * n / (n + 1)
    return ReadingModel('prandtl_ishlinskii', tuple(r_max * np.arange(1, n + 1) / n), (1.0 / n,) * n)


def node_predictions(model, inputs, tubes=None):
    """What a model node with this reading model publishes along ``inputs``: relaxed at
    the first, advanced through every command."""
    path = model_twist(tubes or load_tube_set(CONFIG), inputs)
    return readings_along(model, relaxed_state(model, path[0]), path)[0]


@pytest.fixture(scope='module')
def minor_loop_bag(tmp_path_factory):
    inputs = np.array([x for _, x, _ in Protocol(kind='minor-loops', step_deg=2.0).steps()])
    predicted = node_predictions(plant_operator(), inputs)
    folder = tmp_path_factory.mktemp('minor')
    bag = write_protocol_bag(folder / 'run' / 'bag', inputs,
                             RigPlant(PlantParameters(rotation_rate=20.0, seed=1)),
                             predicted_readings=predicted)
    return bag, inputs, predicted


def test_any_path_is_split_by_direction_into_legs(minor_loop_bag):
    bag, inputs, _ = minor_loop_bag
    steps = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(bag))
    summary = statistics.summarize(steps, {})
    assert summary['protocol']['turning_points_deg'] == pytest.approx(list(MINOR_LOOP_TURNS))
    assert summary['protocol']['legs'] == len(MINOR_LOOP_TURNS) - 1 == len(summary['legs'])
    assert summary['protocol']['repetitions'] == 1     # reversals inside the range are not repetitions
    for leg, (a, b) in zip(summary['legs'], zip(MINOR_LOOP_TURNS, MINOR_LOOP_TURNS[1:])):
        assert leg['direction'] == ('forward' if b > a else 'reverse')
        assert leg['to_deg'] == pytest.approx(b)
        assert leg['model_error']['samples'] == leg['settled_steps'] > 0
    # a leg's first step is the one after the turning point, except the first leg's
    assert summary['legs'][1]['from_deg'] == pytest.approx(178.0)
    assert summary['legs'][0]['from_deg'] == 0.0
    assert sum(leg['steps'] for leg in summary['legs']) == inputs.size


def test_reading_prediction_is_the_one_recorded_in_the_bag(minor_loop_bag, tmp_path):
    bag, inputs, predicted = minor_loop_bag
    summary = report.analyze(bag, tmp_path / 'out', CONFIG)
    steps = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(bag))
    np.testing.assert_array_equal(steps.predicted_reading, predicted)
    pred = summary['reading_prediction']
    assert pred['samples'] == inputs.size == pred['steps_with_a_prediction']
    error = np.degrees(steps.reading - predicted)
    assert pred['rms_deg'] == pytest.approx(float(np.sqrt(np.mean(error ** 2))))
    assert pred['max_abs_deg'] == pytest.approx(float(np.max(np.abs(error))))
    # the plant's own operator predicts to the floor of the disk and the stick-slip ...
    assert pred['rms_deg'] <= 0.5 and pred['max_abs_deg'] <= 1.5
    # ... where the elastic model is off by the loop
    assert summary['model_error']['all_steps']['rms_deg'] > 5.0
    assert all(leg['reading_prediction']['rms_deg'] <= 0.6 for leg in summary['legs'])
    with open(tmp_path / 'out' / 'twist.csv') as f:
        rows = list(csv.DictReader(f))
    assert float(rows[100]['predicted_reading_deg']) == pytest.approx(math.degrees(predicted[100]))
    assert rows[100]['leg'] == '2'
    for name in ('fig8_twist.png', 'fig9_hysteresis.png'):
        assert (tmp_path / 'out' / name).read_bytes().startswith(PNG)
    assert 'reading prediction (reading - predicted reading): RMS' in report.headline(summary)


def test_reading_prediction_is_never_recomputed(tmp_path):
    inputs = np.array([x for _, x, _ in Protocol(step_deg=10.0, repetitions=1).steps()])
    right = node_predictions(plant_operator(), inputs)
    wrong = right + DEGREE   # a model node that is 1 degree off: the analysis must say so
    plant = RigPlant(PlantParameters(rotation_rate=20.0, seed=2))
    a = write_protocol_bag(tmp_path / 'a', inputs, plant, predicted_readings=right)
    b = write_protocol_bag(tmp_path / 'b', inputs, RigPlant(PlantParameters(rotation_rate=20.0, seed=2)),
                           predicted_readings=wrong)
    first, second = (statistics.summarize(analysis_steps.extract_steps(
        analysis_steps.read_experiment_bag(bag)), {})['reading_prediction'] for bag in (a, b))
    assert second['mean_deg'] == pytest.approx(first['mean_deg'] - 1.0, abs=1e-9)


def test_steps_with_no_predicted_reading_are_counted_and_reported(tmp_path):
    inputs = np.array([x for _, x, _ in Protocol(step_deg=10.0, repetitions=1).steps()])
    predicted = node_predictions(plant_operator(), inputs)
    predicted[[5, 6, 20]] = np.nan      # the model node's history failed at three steps
    bag = write_protocol_bag(tmp_path / 'run' / 'bag', inputs,
                             RigPlant(PlantParameters(rotation_rate=20.0, seed=2)),
                             predicted_readings=predicted)
    summary = report.analyze(bag, config=CONFIG, calibrate=False)
    pred = summary['reading_prediction']
    assert pred['steps_without_a_prediction'] == 3
    assert pred['steps_with_a_prediction'] == pred['samples'] == inputs.size - 3
    assert pred['rms_deg'] is not None
    lines = report.headline(summary).splitlines()
    assert (f'reading prediction: 3 steps with no predicted reading (NaN on '
            f'{contract.MODEL_DISK_READING} where the model node\'s reading history failed, '
            'see its log, or no prediction paired with the step)') in lines
    # none missing: nothing said
    whole = report.analyze(write_protocol_bag(
        tmp_path / 'whole' / 'bag', inputs, RigPlant(PlantParameters(rotation_rate=20.0, seed=2)),
        predicted_readings=node_predictions(plant_operator(), inputs)),
        config=CONFIG, calibrate=False)
    assert whole['reading_prediction']['steps_without_a_prediction'] == 0
    assert 'steps with no predicted reading' not in report.headline(whole)


def test_without_the_predicted_reading_the_summary_says_so(tmp_path, ideal_plant):
    bag = write_protocol_bag(tmp_path / 'run' / 'bag', protocol(45.0), ideal_plant)
    summary = report.analyze(bag, config=CONFIG, calibrate=False)
    pred = summary['reading_prediction']
    assert pred['samples'] == 0 and pred['rms_deg'] is None and pred['steps_with_a_prediction'] == 0
    assert f'reading prediction: none (no {contract.MODEL_DISK_READING} in the bag)' in \
        report.headline(summary)
    assert summary['model_config'] == summary['config'] == str(CONFIG)


def test_the_model_side_can_come_from_another_configuration(tmp_path, ideal_plant):
    import yaml

    soft = tmp_path / 'soft.yaml'
    raw = yaml.safe_load(CONFIG.read_text())
    for tube in ('outer', 'inner'):
        raw['/**']['ros__parameters']['tubes'][tube]['shear_modulus'] = 0.8 * 2.3e10
    soft.write_text(yaml.safe_dump(raw))
    inputs = protocol(30.0)
    bag = write_protocol_bag(tmp_path / 'run' / 'bag', inputs, ideal_plant, with_model=False)
    base = statistics.summarize(analysis_steps.extract_steps(
        analysis_steps.read_experiment_bag(bag), load_tube_set(CONFIG)), {})
    other = report.analyze(bag, tmp_path / 'other', CONFIG, calibrate=False, model_config=soft)
    assert other['model_config'] == str(soft) and other['config'] == str(CONFIG)
    # the core's predictions where the bag has none come from the model side
    assert base['model_error']['all_steps']['rms_deg'] <= 0.5
    assert other['model_error']['all_steps']['rms_deg'] > 2.0
