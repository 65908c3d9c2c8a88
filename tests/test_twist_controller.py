"""The twist controller: its ROS-free core on the simulated plant, then the node closing the
loop on the rig driver across processes over Fast DDS; uncalibrated (the elastic inverse) and
with the calibrated reading model of a paper run on another seed (``reading_runs``)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from conftest import CONFIG, scaled
from ctr_msgs_py import contract
from ctr_rig_driver.sim.parameters import PlantParameters
from ctr_rig_driver.sim.plant import RigPlant, rig_tube_set, sweep_readings
from ctr_rig_driver.control.twist_loop import FeedForward, ReadingFeedForward, TwistLoop, twist_slope
from ctr_model.reading import ReadingModel
from ctr_model.params import load_tube_set
from ctr_msgs_py.param_file import load_parameters
import reading_runs
from test_rig_driver import DEG, Rig, driver_args

CONTROLLER = ('-m', 'ctr_rig_driver.nodes.twist_controller')


@pytest.fixture(scope='module')
def feedforward():
    return FeedForward(rig_tube_set())


# --------------------------------------------------------------------------- the core

def test_feedforward_inverts_the_model(feedforward):
    from ctr_model.mechanics import solve

    tubes = rig_tube_set()
    for target in np.radians([-200.0, 0.0, 10.0, 66.4169, 123.4, 180.0, 291.0, 350.0, 725.0]):
        rotation = feedforward.inverse(target)
        twist = solve(tubes, rotation=rotation, translation=0.0, samples=0).distal_twist
        assert twist == pytest.approx(target, abs=2e-5)
    assert feedforward.inverse(math.pi) == pytest.approx(math.pi)   # coplanar: output = input
    assert math.degrees(feedforward.inverse(math.radians(66.4169))) == pytest.approx(90.0, abs=1e-3)
    assert feedforward.monotone
    # the correction's slope is the core's analytic d twist / d input: it matches the table
    inputs = np.linspace(0.1, 2 * math.pi - 0.1, 25)
    slopes = np.array([twist_slope(feedforward, x) for x in inputs])
    table = np.array([(feedforward.twist(x + 1e-3) - feedforward.twist(x - 1e-3)) / 2e-3
                      for x in inputs])
    np.testing.assert_allclose(slopes, table, rtol=2e-3)
    assert slopes.min() > 0.3 and slopes.max() < 3.0
    # at another translation the map (and so the inverse) changes
    assert feedforward.inverse(math.radians(90.0), 0.05) != feedforward.inverse(math.radians(90.0))


def close_loop(loop: TwistLoop, rig: RigPlant, target: float) -> TwistLoop:
    command = loop.start(target)
    while command is not None:
        reading = sweep_readings(rig, [command], dt=0.01)[0]
        command = loop.update(reading)
    return loop


@pytest.mark.parametrize('scale', [1.0, 0.8])
def test_feedback_reaches_every_target_where_feedforward_alone_misses(feedforward, scale):
    """Every target in [10, 350] degrees (5 degree grid, shuffled so it is approached from
    both sides) on the plant with the default hysteresis and noise; scale 0.8: the rig's
    tubes are softer than the model's, a real model error."""
    targets = np.radians(np.arange(10.0, 350.1, 5.0))
    np.random.default_rng(4).shuffle(targets)
    errors = {}
    for feedback in (False, True):
        rig = RigPlant(PlantParameters(shear_modulus_scale=scale))
        loop = TwistLoop(feedforward, feedback=feedback)
        errors[feedback] = []
        for target in targets:
            close_loop(loop, rig, target)
            assert loop.state.done
            # the rig's own disk, not the loop's bookkeeping
            errors[feedback].append(abs(target - rig.reading().disk_reading))
            assert all(abs(c / DEG - round(c / DEG)) < 1e-9 for c in [loop.state.command])
            if feedback:
                assert loop.state.iterations <= 10
    assert max(errors[True]) <= DEG + 1e-9
    assert max(errors[False]) >= 4 * DEG and np.mean(errors[False]) >= 3 * DEG


def test_no_feedback_means_one_command_and_max_iterations_is_respected(feedforward):
    loop = TwistLoop(feedforward, feedback=False)
    assert loop.start(math.radians(100.0)) == pytest.approx(round(math.degrees(
        feedforward.inverse(math.radians(100.0)))) * DEG)
    assert loop.update(math.radians(94.0)) is None and loop.state.done
    assert loop.state.error == pytest.approx(math.radians(6.0))
    capped = TwistLoop(feedforward, max_iterations=2)
    capped.start(math.radians(100.0))
    assert capped.update(math.radians(90.0)) is not None
    assert capped.update(math.radians(90.0)) is not None
    assert capped.update(math.radians(90.0)) is None and capped.state.iterations == 2
    assert not capped.within_tolerance()


def calibrated_loop(path, feedback):
    """The loop as the node builds it from a calibrated parameter file, relaxed at 0."""
    values = load_parameters(path)
    tubes = load_tube_set(path)
    feedforward = FeedForward(tubes)
    model = ReadingModel.from_parameters(values, tubes, 0.0)
    reading = ReadingFeedForward(feedforward, lambda translation: model)
    reading.relax(0.0, 0.0)
    return TwistLoop(feedforward, feedback=feedback, reading=reading)


@pytest.fixture(scope='module')
def calibrated(tmp_path_factory):
    """The calibrated parameter files (paper run, seed 0) of both simulated mechanisms."""
    folder = tmp_path_factory.mktemp('calibrated')
    return {kind: reading_runs.calibrated_config(folder, kind)
            for kind in ('prandtl_ishlinskii', 'moment_friction')}


FF_MAX_DEG = 1.3      # README: 1.2 deg (measured 1.18 deg; moment friction 0.95 deg)
FF_MEDIAN_DEG = 0.5   # README: 0.4 deg (measured 0.40 deg; moment friction 0.32 deg)


@pytest.mark.parametrize('mechanism', ['prandtl_ishlinskii', 'moment_friction'])
def test_calibrated_feedforward_lands_on_every_target_without_feedback(calibrated, mechanism):
    """Targets anywhere in [10, 350] deg in a random order, the rig never reset, on a plant
    seed the calibration never saw: the inverse of the predicted reading alone."""
    targets = np.random.default_rng(11).uniform(10.0 * DEG, 350.0 * DEG, 60)
    results = {}
    for feedback in (False, True):
        rig = RigPlant(PlantParameters(seed=3, rotation_rate=50.0, hysteresis_model=mechanism))
        loop = calibrated_loop(calibrated[mechanism], feedback)
        errors, corrections = [], []
        for target in targets:
            close_loop(loop, rig, target)
            errors.append(abs(target - rig.reading().disk_reading))
            corrections.append(loop.state.iterations)
            if not feedback:
                assert loop.state.iterations == 0
        results[feedback] = (np.degrees(errors), corrections)
    # README: within 1.2 deg, median 0.4 deg (asserted with 0.1 deg of margin; the plant and
    # the targets are seeded, so these are the same numbers on every machine)
    errors, _ = results[False]
    assert errors.max() <= FF_MAX_DEG and np.median(errors) <= FF_MEDIAN_DEG, errors.round(2)
    # with feedback: every target within one division, median corrections 0
    errors, corrections = results[True]
    assert errors.max() <= 1.0 + 1e-9 and np.median(corrections) == 0, corrections
    if mechanism == 'prandtl_ishlinskii':
        # the elastic inverse instead (no reading model): 4.1-7.6 deg, median 6.6 deg
        rig = RigPlant(PlantParameters(seed=3, rotation_rate=50.0, hysteresis_model=mechanism))
        loop = TwistLoop(FeedForward(rig_tube_set()), feedback=False)
        elastic = []
        for target in targets:
            close_loop(loop, rig, target)
            elastic.append(abs(target - rig.reading().disk_reading))
        elastic = np.degrees(elastic)
        assert 6.0 <= np.median(elastic) <= 7.2 and elastic.max() <= 8.0, elastic.round(2)


def test_calibrated_feedforward_follows_the_commands_it_sent(calibrated):
    loop = calibrated_loop(calibrated['prandtl_ishlinskii'], feedback=True)
    reading = loop.reading
    first = loop.start(120.0 * DEG)
    assert reading.rotation == first                    # the history moved to the command
    predicted = loop.state.predicted
    assert abs(predicted - 120.0 * DEG) <= 0.6 * DEG    # the nearer of two indexer steps
    # a correction moves the predicted reading by the error (the secant of the move): after
    # a reversal the reading sticks, so a small step back needs more input than the slope says
    command = loop.update(predicted + 3.0 * DEG)        # the disk read 3 deg too high
    assert command < first and reading.rotation == command
    assert abs(loop.state.predicted - (predicted - 3.0 * DEG)) <= 0.6 * DEG
    assert first - command > 3.0 * DEG


# --------------------------------------------------------------------------- across processes

class Controller:
    def __init__(self, client):
        self.client = client
        self.statuses = client.collect(DiagnosticStatus, contract.CONTROLLER_STATUS,
                                       contract.STATE_QOS)
        self.target_pub = client.node.create_publisher(Float64, contract.TWIST_TARGET,
                                                       contract.COMMAND_QOS)
        self.set_client = client.node.create_client(SetParameters,
                                                    '/twist_controller/set_parameters')

    @staticmethod
    def values(status: DiagnosticStatus) -> dict:
        out = {kv.key: kv.value for kv in status.values}
        out['_level'] = status.level[0] if isinstance(status.level, bytes) else status.level
        return out

    def wait_up(self):
        assert self.client.wait_for(lambda: self.statuses
                                    and self.target_pub.get_subscription_count() > 0, 20.0)

    def go(self, target: float, timeout: float = 30.0) -> dict:
        start = len(self.statuses)
        self.target_pub.publish(Float64(data=float(target)))
        found = []

        def settled():
            for status in self.statuses[start:]:
                v = self.values(status)
                if v['settled'] == 'True' and float(v['target']) == float(target):
                    found.append(v)
                    return True
            return False

        assert self.client.wait_for(settled, timeout), \
            f'not settled on {math.degrees(target):.2f} deg: {self.values(self.statuses[-1])}'
        return found[0]

    def set(self, **values):
        request = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                    for k, v in values.items()])
        assert self.client.wait_for(self.set_client.service_is_ready, 10.0)
        future = self.set_client.call_async(request)
        assert self.client.wait_for(future.done, 10.0)
        assert all(r.successful for r in future.result().results)


def test_controller_settles_the_rig_within_one_division(start_process, ros_client):
    start_process(*driver_args())   # the default rig: 13 deg hysteresis, 0.5 deg noise
    # the node's own deadline for the rig to settle, scaled like the tests' (a loaded machine
    # can hold a reading back past the default 10 s)
    start_process(*CONTROLLER, '--ros-args', '--params-file', str(CONFIG),
                  '-p', 'status_period:=0.2', '-p', f'settle_timeout:={scaled(10.0):g}')
    rig = Rig(ros_client)
    controller = Controller(ros_client)
    rig.wait_up()
    controller.wait_up()

    # each disk reading checked is the one paired by stamp with a joint state at rest on the
    # final command: on a busy machine readings from before the rest still arrive after the status
    report = []
    for degrees in (10.0, 123.4, 350.0, 200.6):
        target = degrees * DEG
        v = controller.go(target)
        disk = rig.settle(rotation=float(v['command']))[1]
        assert abs(disk - target) <= DEG + 1e-9, (degrees, math.degrees(disk))
        assert float(v['reading']) == disk and v['within_tolerance'] == 'True'
        assert v['_level'] == 0 and v['feedback'] == 'True'
        report.append((degrees, math.degrees(disk - target), int(v['iterations']),
                       float(v['settle_time'])))
    assert max(r[3] for r in report) < 10.0

    # a bad target is rejected and counted; the controller keeps its last target
    controller.target_pub.publish(Float64(data=math.nan))
    assert ros_client.wait_for(lambda: controller.values(controller.statuses[-1])
                               ['targets_rejected'] == '1', 5.0)
    assert float(controller.values(controller.statuses[-1])['target']) == 200.6 * DEG

    # feed-forward alone: the hysteresis leaves errors of several degrees
    controller.set(feedback=False)
    ff_errors = []
    for degrees in (100.0, 250.0):
        target = degrees * DEG
        v = controller.go(target)
        disk = rig.settle(rotation=float(v['command']))[1]
        assert v['iterations'] == '0' and v['feedback'] == 'False'
        ff_errors.append(abs(disk - target))
        assert (v['_level'] == 1) == (abs(disk - target) > DEG + 1e-9)
    # README: the elastic model's feed-forward alone leaves 6-8 deg (measured 6 and 7 deg)
    assert all(5.5 * DEG <= e <= 8.5 * DEG for e in ff_errors), np.degrees(ff_errors)
    print('feedback:', report, 'feed-forward errors (deg):', np.degrees(ff_errors).round(2))


def test_controller_settles_on_readings_taken_at_rest_not_on_late_ones(start_process, ros_client):
    """A scripted rig publishing as the rig driver does (each reading plain and stamped): at
    rest on the command, then readings from the motion (stamped before the rest) arriving
    late, as a busy machine can deliver them, then readings taken at rest. The controller
    must judge the rest by the latter only."""
    from sensor_msgs.msg import JointState

    start_process(*CONTROLLER, '--ros-args', '--params-file', str(CONFIG),
                  '-p', 'status_period:=0.2')
    controller = Controller(ros_client)
    commands = ros_client.collect(Float64, contract.ROTATION_COMMAND, contract.COMMAND_QOS)
    node = ros_client.node
    joints = node.create_publisher(JointState, contract.RIG_JOINT_STATES, contract.STATE_QOS)
    plain = node.create_publisher(Float64, contract.RIG_DISK_READING, contract.STATE_QOS)
    stamped = node.create_publisher(JointState, contract.RIG_DISK_READING_STAMPED, contract.STATE_QOS)
    clock = [1_000]                                       # s, the scripted rig's stamps

    def joint_state(rotation):
        clock[0] += 1
        msg = JointState(name=list(contract.JOINT_NAMES), position=[rotation, 0.0],
                         velocity=[0.0, 0.0])
        msg.header.stamp.sec = clock[0]
        joints.publish(msg)

    def reading(value, sec):
        msg = JointState(name=[contract.DISK_READING_JOINT], position=[value])
        msg.header.stamp.sec = sec
        stamped.publish(msg)
        plain.publish(Float64(data=value))

    assert ros_client.wait_for(lambda: all(p.get_subscription_count() > 0
                                           for p in (joints, plain, stamped)), 20.0)
    controller.wait_up()
    joint_state(0.0)                                      # the rig as first seen
    target = 40.0 * DEG
    start = len(controller.statuses)
    controller.target_pub.publish(Float64(data=target))
    assert ros_client.wait_for(lambda: commands, 10.0)
    command = commands[-1].data
    late = target - 5.0 * DEG                            # read while still moving
    rest_from = clock[0] + 1
    for _ in range(8):                                   # at rest on the command: 8 > settle_samples
        joint_state(command)
    for _ in range(3):                                   # the motion's readings, delivered late
        reading(late, rest_from - 1)
    joint_state(command)                                 # the rest goes on: judge now
    ros_client.wait_for(lambda: False, 1.0, scale=False)  # time to (mis)judge them

    def at_rest_on_target():                             # the rig streams on, read at rest
        reading(target, clock[0])
        joint_state(command)
        return any(controller.values(v)['settled'] == 'True' for v in controller.statuses[start:])

    assert ros_client.wait_for(at_rest_on_target, 10.0)
    done = next(controller.values(v) for v in controller.statuses[start:]
                if controller.values(v)['settled'] == 'True')
    assert float(done['reading']) == target and done['within_tolerance'] == 'True'
    assert done['iterations'] == '0' and len(commands) == 1   # no correction from a late reading


def test_bad_controller_configuration_exits_2(start_process):
    procs = [start_process(*CONTROLLER, '--ros-args', '-p', 'gain:=-1.0'),
             start_process(*CONTROLLER, '--ros-args', '-p', 'model:=bouc_wen')]
    for proc, expected in zip(procs, ('gain: -1.0 is outside the range [0.05, 2]',
                                      "model: 'bouc_wen' is not one of")):
        proc.proc.wait(timeout=30)
        assert proc.stop() == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('twist_controller: ') and expected in lines[0]


def test_calibrated_controller_without_feedback_across_processes(start_process, ros_client,
                                                                calibrated):
    """The rig driver with its default hysteresis on a seed the calibration did not see, the
    controller with the calibrated file: feed-forward alone, targets in a random order."""
    start_process(*driver_args('plant.seed:=3', 'plant.rotation_rate:=20.0', 'publish_rate:=200.0'))
    start_process(*CONTROLLER, '--ros-args', '--params-file', str(calibrated['prandtl_ishlinskii']),
                  '-p', 'feedback:=false', '-p', 'status_period:=0.2', '-p', 'settle_samples:=3')
    rig = Rig(ros_client)
    controller = Controller(ros_client)
    rig.wait_up()
    controller.wait_up()
    targets = np.random.default_rng(5).uniform(10.0, 350.0, 12) * DEG
    errors = []
    for target in targets:
        v = controller.go(target)
        assert v['feedback'] == 'False' and v['iterations'] == '0'
        assert v['reading_model'] == 'prandtl_ishlinskii'
        errors.append(abs(float(v['reading']) - target))
        assert abs(float(v['predicted']) - target) <= 0.7 * DEG
    errors = np.degrees(errors)
    # README: within 0.83 deg, median 0.37 deg (asserted 0.9 / 0.45 deg: seeded plant and
    # targets, the same readings on every run)
    assert errors.max() <= 0.9 and np.median(errors) <= 0.45, errors.round(2)
    print('calibrated feed-forward errors (deg):', errors.round(2))
    # a reading model that does not hold together is refused at runtime, the node unchanged
    request = SetParameters.Request(parameters=[
        Parameter('reading.weights', value=[0.5, 0.5]).to_parameter_msg()])
    future = controller.set_client.call_async(request)
    assert ros_client.wait_for(future.done, 10.0)
    result = future.result().results[0]
    assert not result.successful
    assert result.reason.startswith('reading.weights: 2 weights for 14 thresholds')
    controller.set(**{'reading.model': 'none'})      # switched off by its name alone
    controller.go(100.0 * DEG)
    v = controller.go(250.0 * DEG)                   # 150 deg forward: the lag saturated
    assert v['reading_model'] == 'none'
    assert abs(float(v['reading']) - 250.0 * DEG) >= 4.0 * DEG   # the elastic inverse misses


@pytest.mark.parametrize('params, expected', [
    (['reading.model:=bouc_wen'], "reading.model: 'bouc_wen' is not one of none, "
                                  'prandtl_ishlinskii, moment_friction'),
    (['reading.model:=prandtl_ishlinskii'], 'reading.thresholds: missing (reading.model is '
                                            'prandtl_ishlinskii)'),
    (['reading.model:=prandtl_ishlinskii', 'reading.thresholds:=[0.1, 0.2]',
      'reading.weights:=[1.0]'], 'reading.weights: 1 weights for 2 thresholds (one weight per '
                                 'threshold)'),
])
def test_bad_reading_configuration_exits_2(start_process, params, expected):
    args = [a for p in params for a in ('-p', p)]
    proc = start_process(*CONTROLLER, '--ros-args', *args)
    proc.proc.wait(timeout=30)
    assert proc.stop() == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('twist_controller: ') and expected in lines[0], lines
