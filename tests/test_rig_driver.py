"""The simulated rig driver (node ctr_rig_driver), across processes over Fast DDS.

Every test starts ``python -m ctr_rig_driver.nodes.rig_driver`` in its own ROS domain and talks
to it from the test process: commands on the contract's topics, readings from
/ctr/rig/joint_states and /ctr/rig/disk_reading(_stamped), counts from /diagnostics,
parameters through the node's set_parameters service. No fixed sleeps: every wait is on a
message with a timeout. The 1 degree sweeps are in tests/test_plant.py; here the sweeps are
coarser (10 degree steps, a fast indexer) so the suite stays quick.
"""
from __future__ import annotations

import math
import signal

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter, parameter_value_to_python
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from conftest import CONFIG
from ctr_msgs_py import contract
from ctr_rig_driver.sim.plant import loop_width, up_down_sweep

DEG = math.pi / 180.0
DRIVER = ('-m', 'ctr_rig_driver.nodes.rig_driver')


def driver_args(*params: str, config=CONFIG) -> list[str]:
    args = [*DRIVER, '--ros-args']
    if config is not None:
        args += ['--params-file', str(config)]
    for p in params:
        args += ['-p', p]
    return args


def start_driver(start_process, *params: str):
    return start_process(*driver_args(*params))


def is_multiple(value: float, step: float, tol: float = 1e-9) -> bool:
    q = value / step
    return abs(q - round(q)) < tol


class Rig:
    """The test's view of a running driver: its topics, diagnostics and services."""

    def __init__(self, client, node_name: str = 'ctr_rig_driver'):
        self.client = client
        node = client.node
        self.joints = client.collect(JointState, contract.RIG_JOINT_STATES, contract.STATE_QOS)
        self.disk = client.collect(Float64, contract.RIG_DISK_READING, contract.STATE_QOS)
        self.stamped = client.collect(JointState, contract.RIG_DISK_READING_STAMPED,
                                      contract.STATE_QOS)
        self.diagnostics = client.collect(DiagnosticArray, contract.DIAGNOSTICS,
                                          contract.DIAGNOSTICS_QOS)
        self.rotation_pub = node.create_publisher(Float64, contract.ROTATION_COMMAND,
                                                  contract.COMMAND_QOS)
        self.translation_pub = node.create_publisher(Float64, contract.TRANSLATION_COMMAND,
                                                     contract.COMMAND_QOS)
        self.joint_pub = node.create_publisher(JointState, contract.JOINT_COMMANDS,
                                               contract.COMMAND_QOS)
        self.set_client = node.create_client(SetParameters, f'/{node_name}/set_parameters')
        self.atomic_client = node.create_client(SetParametersAtomically,
                                                f'/{node_name}/set_parameters_atomically')
        self.get_client = node.create_client(GetParameters, f'/{node_name}/get_parameters')
        self.reset_client = node.create_client(Trigger, f'/{node_name}/reset')
        self.target = {contract.INNER_ROTATION: 0.0, contract.INNER_TRANSLATION: 0.0}
        self.resolution = {contract.INNER_ROTATION: DEG, contract.INNER_TRANSLATION: 1e-5}

    def wait_up(self, timeout: float = 20.0) -> None:
        ok = self.client.wait_for(
            lambda: self.joints and self.stamped and self.diagnostics
            and all(p.get_subscription_count() > 0
                    for p in (self.rotation_pub, self.translation_pub, self.joint_pub)),
            timeout)
        assert ok, 'the driver did not come up'

    # -- commands

    def rotate(self, value: float) -> None:
        self.rotation_pub.publish(Float64(data=float(value)))
        self.target[contract.INNER_ROTATION] = float(value)

    def translate(self, value: float) -> None:
        self.translation_pub.publish(Float64(data=float(value)))
        self.target[contract.INNER_TRANSLATION] = float(value)

    def joint_command(self, names, positions) -> None:
        self.joint_pub.publish(JointState(name=list(names), position=[float(v) for v in positions]))

    # -- readings

    def at_rest(self, msg: JointState, rotation=None, translation=None) -> bool:
        values = dict(zip(msg.name, msg.position))
        speeds = dict(zip(msg.name, msg.velocity))
        for name, target in ((contract.INNER_ROTATION, rotation),
                             (contract.INNER_TRANSLATION, translation)):
            if speeds[name] != 0.0:
                return False
            if target is not None:
                res = self.resolution[name]
                if abs(values[name] - round(target / res) * res) > 1e-12:
                    return False
        return True

    def settle(self, rotation=None, translation=None, timeout: float = 10.0):
        """Wait for a joint state at rest on the given targets; returns (joint state,
        disk reading of the same stamp)."""
        scanned = [len(self.joints)]
        found = []

        def done():
            for msg in self.joints[scanned[0]:]:
                if self.at_rest(msg, rotation, translation):
                    found.append(msg)
                    return True
            scanned[0] = len(self.joints)
            return False

        assert self.client.wait_for(done, timeout), \
            f'not at rest on rotation {rotation}, translation {translation} in {timeout} s'
        msg = found[0]
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        disk = []
        assert self.client.wait_for(lambda: any(
            (m.header.stamp.sec, m.header.stamp.nanosec) == stamp and disk.append(m) is None
            for m in reversed(self.stamped)), 5.0), 'no stamped disk reading for that stamp'
        return msg, disk[0].position[0]

    def move(self, rotation: float, timeout: float = 10.0) -> float:
        """Command a rotation and return the disk reading once the rig is at rest on it."""
        self.rotate(rotation)
        return self.settle(rotation=rotation, timeout=timeout)[1]

    def sweep(self, rotations) -> list[float]:
        return [self.move(x) for x in rotations]

    # -- diagnostics

    def status(self) -> dict:
        status = self.diagnostics[-1].status[0]
        values = {kv.key: kv.value for kv in status.values}
        values['_level'] = status.level[0] if isinstance(status.level, bytes) else status.level
        values['_message'] = status.message
        return values

    def wait_status(self, predicate, timeout: float = 10.0) -> dict:
        start = len(self.diagnostics)
        ok = self.client.wait_for(lambda: len(self.diagnostics) > start and predicate(self.status()),
                                  timeout)
        assert ok, f'diagnostics never matched; last: {self.status() if self.diagnostics else None}'
        return self.status()

    # -- services

    def _call(self, client, request, timeout: float = 10.0):
        assert self.client.wait_for(client.service_is_ready, timeout), 'service not available'
        future = client.call_async(request)
        assert self.client.wait_for(future.done, timeout), 'service call timed out'
        return future.result()

    def set_parameters(self, atomic: bool = False, **values):
        """Set parameters (``plant__seed=3`` for ``plant.seed``); a list of results."""
        parameters = [Parameter(name.replace('__', '.'), value=v).to_parameter_msg()
                      for name, v in values.items()]
        if atomic:
            request = SetParametersAtomically.Request(parameters=parameters)
            return [self._call(self.atomic_client, request).result]
        return self._call(self.set_client, SetParameters.Request(parameters=parameters)).results

    def get_parameter(self, name: str):
        request = GetParameters.Request(names=[name])
        return parameter_value_to_python(self._call(self.get_client, request).values[0])

    def reset(self) -> str:
        response = self._call(self.reset_client, Trigger.Request())
        assert response.success
        return response.message


@pytest.fixture
def rig(ros_client):
    return Rig(ros_client)


# --------------------------------------------------------------------------- scales, rates and stops

def test_scales_rates_and_end_stops(start_process, rig):
    driver = start_driver(start_process, 'plant.translation_rate:=0.05',
                          'translation_limits:=[-0.02, 0.02]', 'diagnostics_period:=0.1')
    rig.wait_up()
    # indexer: 1 rad at 2 rad/s takes 0.5 s; the scale reads whole degrees throughout
    first = len(rig.joints)
    rig.rotate(1.0)
    msg, _ = rig.settle(rotation=1.0)
    moving = rig.joints[first:]
    names = list(moving[0].name)
    assert names == [contract.INNER_ROTATION, contract.INNER_TRANSLATION]
    rotations = [m.position[0] for m in moving]
    speeds = [m.velocity[0] for m in moving]
    assert all(is_multiple(x, DEG) for x in rotations)
    assert max(speeds) <= 2.0 + 1e-9 and max(speeds) == pytest.approx(2.0)
    assert msg.position[0] == pytest.approx(round(1.0 / DEG) * DEG, abs=1e-12)
    # the travel takes 0.5 s of plant time, which the driver steps by the real time between
    # samples: it lies between the span of the moving samples and that span widened by the
    # samples just before and after (however late a loaded machine ran the timer)
    t = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in rig.joints[first - 1:]]
    v = [m.velocity[0] for m in rig.joints[first - 1:]]
    on = [i for i, speed in enumerate(v) if speed > 0]
    assert t[on[-1]] - t[on[0]] <= 0.5 + 5e-3
    assert t[min(on[-1] + 1, len(t) - 1)] - t[max(on[0] - 1, 0)] >= 0.5 - 5e-3
    assert all(is_multiple(m.data, DEG) for m in rig.disk)
    assert all(is_multiple(m.position[0], DEG) for m in rig.stamped)
    assert all(m.name == [contract.DISK_READING_JOINT] for m in rig.stamped[-5:])

    # ball screw: rate limited, reads in 1e-5 m steps
    first = len(rig.joints)
    rig.translate(0.0123456)
    msg, _ = rig.settle(translation=0.0123456)
    moving = rig.joints[first:]
    assert all(is_multiple(m.position[1], 1e-5, 1e-6) for m in moving)
    assert max(m.velocity[1] for m in moving) <= 0.05 + 1e-9
    assert msg.position[1] == pytest.approx(0.01235, abs=1e-12)

    # past the upper stop: drives to the stop, says so, never beyond
    first = len(rig.joints)
    rig.translate(0.25)
    msg, _ = rig.settle(translation=0.02)
    assert max(m.position[1] for m in rig.joints[first:]) == pytest.approx(0.02, abs=1e-12)
    status = rig.wait_status(lambda s: s['at_upper_stop'] == 'True' and s['state'] == 'settled')
    assert status['commands_clamped'] == '1' and status['commands_rejected'] == '0'
    assert status['_level'] == 1 and 'end stop' in status['_message']
    assert status['last_clamp'] == ('inner_translation: 0.25 m is past the upper end stop '
                                    '0.02 m; driving to the stop, not beyond')
    # a JointState past the lower stop: the rotation applies, the translation stops at -0.02
    rig.joint_command([contract.INNER_TRANSLATION, contract.INNER_ROTATION], [-1.0, 0.5])
    msg, _ = rig.settle(rotation=0.5, translation=-0.02)
    status = rig.wait_status(lambda s: s['at_lower_stop'] == 'True' and s['state'] == 'settled')
    assert status['commands_clamped'] == '2' and status['translation_target'] == '-0.02'
    # back inside the range: no warning level any more
    rig.translate(0.0)
    rig.settle(translation=0.0)
    status = rig.wait_status(lambda s: s['state'] == 'settled' and s['at_lower_stop'] == 'False')
    assert status['_level'] == 0 and status['commands_accepted'] == '5'

    # other scale resolutions, set live: readings are multiples of them
    results = rig.set_parameters(plant__indexer_resolution=5 * DEG, plant__disk_resolution=2 * DEG)
    assert all(r.successful for r in results)
    rig.resolution[contract.INNER_ROTATION] = 5 * DEG
    first = len(rig.joints)
    rig.rotate(2.0)
    rig.settle(rotation=2.0)
    assert all(is_multiple(m.position[0], 5 * DEG) for m in rig.joints[first:])
    assert all(is_multiple(m.position[0], 2 * DEG) for m in rig.stamped[-20:])

    assert driver.stop() == 0
    assert driver.stderr.count('past the upper end stop') == 1
    assert 'past the lower end stop' in driver.stderr
    assert 'Traceback' not in driver.stderr


# --------------------------------------------------------------------------- hysteresis

def test_hysteresis_loop_width_with_defaults_and_zero_when_off(start_process, rig):
    start_driver(start_process, 'plant.rotation_rate:=100.0')
    rig.wait_up()
    inputs = up_down_sweep(step=10 * DEG)               # 0 -> 360 -> 0 in 10 degree steps
    readings = rig.sweep(inputs)
    width = loop_width(inputs, readings) / DEG
    assert width == pytest.approx(14.0, abs=2.0)
    assert readings[0] == 0.0 and readings[-1] > 0.0   # the return ends above 0: remanence

    results = rig.set_parameters(plant__hysteresis_width=0.0, plant__friction_noise=0.0)
    assert all(r.successful for r in results), [r.reason for r in results]
    rig.wait_status(lambda s: s['plant.hysteresis_width'] == '0.0')
    readings = rig.sweep(inputs)
    assert loop_width(inputs, readings) == 0.0


def test_agrees_with_the_model_within_the_scale_without_hysteresis_and_noise(
        start_process, rig):
    from ctr_model.mechanics import solve
    from ctr_model.params import load_tube_set

    start_driver(start_process, 'plant.rotation_rate:=100.0', 'plant.translation_rate:=1.0',
                 'plant.hysteresis_width:=0.0', 'plant.friction_noise:=0.0')
    rig.wait_up()
    tubes = load_tube_set(CONFIG)
    for translation in (0.0, 0.05):
        rig.translate(translation)
        rig.settle(translation=translation)
        for degrees in range(0, 361, 30):
            x = degrees * DEG
            reading = rig.move(x)
            model = solve(tubes, rotation=x, translation=translation, samples=0).distal_twist
            assert is_multiple(reading, DEG)
            assert abs(reading - model) <= 0.5 * DEG + 1e-9, (degrees, translation)
    # a softer "true" rig (shear modulus x 0.8) no longer agrees: a real model error
    assert all(r.successful for r in rig.set_parameters(plant__shear_modulus_scale=0.8))
    rig.translate(0.0)
    rig.settle(translation=0.0)
    reading = rig.move(90 * DEG)
    model = solve(tubes, rotation=90 * DEG, translation=0.0, samples=0).distal_twist
    assert reading < model - 2 * DEG


# --------------------------------------------------------------------------- repeatability

def test_a_seed_repeats_across_runs_and_reset(start_process, rig):
    """Two driver runs, same seed: the same readings; then ~/reset repeats them in one run and
    another seed changes them. The runs end on SIGINT and SIGTERM: both exit 0."""
    params = ('plant.rotation_rate:=100.0', 'plant.friction_noise:=0.04', 'plant.seed:=5')
    inputs = up_down_sweep(full_scale=180 * DEG, step=10 * DEG)
    first = start_driver(start_process, *params)
    rig.wait_up()
    run = rig.sweep(inputs)
    assert first.stop(signal.SIGINT) == 0 and 'Traceback' not in first.stderr
    for readings in (rig.joints, rig.stamped, rig.diagnostics):
        readings.clear()
    second = start_driver(start_process, *params)
    rig.wait_up()
    assert rig.sweep(inputs) == run
    assert 'seed 5' in rig.reset()
    assert rig.sweep(inputs) == run
    assert all(r.successful for r in rig.set_parameters(plant__seed=6))
    rig.reset()
    assert rig.sweep(inputs) != run
    assert second.stop(signal.SIGTERM) == 0 and 'Traceback' not in second.stderr


# --------------------------------------------------------------------------- bad input

BAD_COMMANDS = [
    ('rotation', math.nan, 'inner_rotation: position is NaN'),
    ('rotation', math.inf, 'inner_rotation: position is inf'),
    ('translation', -math.inf, 'inner_translation: position is -inf'),
    ('translation', math.nan, 'inner_translation: position is NaN'),
    ('joint', ([], []),
     'JointState: empty name list (expected inner_rotation and/or inner_translation)'),
    ('joint', (['inner_rotation', 'inner_translation'], [0.1]), 'JointState: 2 names but 1 position'),
    ('joint', (['inner_rotation'], []), 'JointState: 1 name but 0 positions'),
    ('joint', (['elbow'], [0.1]),
     "JointState: unknown joint name 'elbow' (expected inner_rotation, inner_translation)"),
    ('joint', (['inner_rotation', 'inner_rotation'], [0.1, 0.2]),
     "JointState: duplicate joint name 'inner_rotation'"),
    ('joint', (['inner_rotation', 'inner_translation'], [0.3, math.nan]),
     'inner_translation: position is NaN'),
    ('joint', (['inner_rotation'], [-math.inf]), 'inner_rotation: position is -inf'),
]


def test_every_bad_command_is_rejected_counted_and_the_target_kept(start_process, rig):
    driver = start_driver(start_process, 'diagnostics_period:=0.05')
    rig.wait_up()
    rig.joint_command([contract.INNER_ROTATION, contract.INNER_TRANSLATION], [0.5, 0.001])
    rig.settle(rotation=0.5, translation=0.001)
    for count, (kind, value, message) in enumerate(BAD_COMMANDS, start=1):
        if kind == 'rotation':
            rig.rotation_pub.publish(Float64(data=value))
        elif kind == 'translation':
            rig.translation_pub.publish(Float64(data=value))
        else:
            rig.joint_command(*value)
        status = rig.wait_status(lambda s: s['commands_rejected'] == str(count))
        assert status['last_rejection'] == message
        assert status['_level'] == 1 and message in status['_message']
    status = rig.status()
    assert status['commands_accepted'] == '1'
    assert float(status['rotation_target']) == 0.5 and float(status['translation_target']) == 0.001
    # still publishing, still on the last valid target, at rest
    seen = len(rig.joints)
    assert rig.client.wait_for(lambda: len(rig.joints) >= seen + 20, 5.0)
    assert all(rig.at_rest(m, 0.5, 0.001) for m in rig.joints[seen:])
    # the level drops back to OK once no new rejections arrive
    rig.wait_status(lambda s: s['_level'] == 0)
    assert driver.stop() == 0
    assert 'rejected command on /ctr/inner_rotation/command (#1, keeping the last valid target): ' \
           'inner_rotation: position is NaN' in driver.stderr


def test_bad_parameters_are_refused_with_a_reason_and_change_nothing(start_process, rig):
    start_driver(start_process, 'diagnostics_period:=0.05')
    rig.wait_up()
    refused = [
        ({'plant__friction_noise': 1e-9},
         'plant.friction_noise: must be 0 or at least 0.0001 rad, got 1e-09'),
        ({'plant__hysteresis_width': -0.1}, 'plant.hysteresis_width'),
        ({'plant__hysteresis_elements': 0}, 'plant.hysteresis_elements'),
        ({'plant__model': 'bouc_wen'}, "plant.model: 'bouc_wen' is not one of torsion, rigid, in_plane"),
        ({'tubes__inner__outer_diameter': 3e-3}, 'tubes.inner.outer_diameter'),
        ({'translation_limits': [0.1, -0.1]}, 'translation_limits'),
        # atomic: a good value does not go through with a bad one
        ({'plant__hysteresis_width': 0.1, 'plant__friction_noise': -1.0}, 'plant.friction_noise'),
    ]
    before = rig.wait_status(lambda s: True)
    for values, reason in refused:
        results = rig.set_parameters(atomic=True, **values)
        assert not all(r.successful for r in results), values
        reasons = ' '.join(r.reason for r in results)
        assert reason in reasons and '\n' not in reasons
    assert rig.get_parameter('plant.hysteresis_width') == pytest.approx(13 * DEG)
    assert rig.get_parameter('plant.friction_noise') == pytest.approx(0.5 * DEG)
    after = rig.wait_status(lambda s: True)
    assert {k: v for k, v in after.items() if k.startswith('plant.')} == \
        {k: v for k, v in before.items() if k.startswith('plant.')}
    # a valid change goes through (an integer is accepted for a double)
    assert all(r.successful for r in rig.set_parameters(plant__hysteresis_width=0.1,
                                                          plant__rotation_rate=3))
    status = rig.wait_status(lambda s: s['plant.hysteresis_width'] == '0.1')
    assert status['plant.rotation_rate'] == '3.0'


def test_bad_configuration_at_start_exits_2_with_one_line(start_process, tmp_path):
    bad_yaml = tmp_path / 'bad.yaml'
    bad_yaml.write_text('/**:\n  ros__parameters:\n    tubes: [unclosed\n')
    cases = [
        (['-p', 'plant.friction_noise:=1e-9'],
         'plant.friction_noise: must be 0 or at least 0.0001 rad, got 1e-09'),
        (['-p', 'plant.hysteresis_width:=-0.1'],
         'plant.hysteresis_width: -0.1 rad is outside the range [0, 1.5708] rad'),
        (['-p', 'tubes.inner.outer_diameter:=3e-3'], 'tubes.inner.outer_diameter'),
        (['--params-file', str(bad_yaml)], 'not valid YAML'),
        (['-p', 'plant.joints:=[inner_twist]'],
         "plant.joints: 'inner_twist' is not a joint of these tubes (they have inner_rotation, "
         'inner_translation)'),
        (['-p', 'max_tip_force:=-1.0'], 'max_tip_force: -1.0 N is outside the range [0, 1000] N'),
    ]
    procs = [start_process(*DRIVER, '--ros-args', *args) for args, _ in cases]
    for proc, (_, expected) in zip(procs, cases):
        proc.wait_exit(30)
        assert proc.stop() == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('ctr_rig_driver: '), proc.stderr
        assert expected in lines[0]


# ------------------------------------------------------- N tubes, a tip load, joints it does not drive

WRENCH_REJECTIONS = [
    ('world', (0.0, -0.2, 0.0), (0.0, 0.0, 0.0),
     "WrenchStamped: frame 'world' is not 'ctr_base' (the wrench is in the base frame; empty means it)"),
    ('', (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), 'WrenchStamped: force.x is NaN'),
    ('ctr_base', (0.0, 0.0, 0.0), (0.0, 0.0, math.inf), 'WrenchStamped: torque.z is inf'),
    ('', (0.0, 11.0, 0.0), (0.0, 0.0, 0.0), 'WrenchStamped: force 11 N is above max_tip_force 10 N'),
    ('', (0.0, 0.0, 0.0), (2.0, 0.0, 0.0), 'WrenchStamped: torque 2 N m is above max_tip_moment 1 N m'),
]


def wrench_msg(frame: str, force, moment, stamp=(0, 0)) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = force
    m.x, m.y, m.z = moment
    return msg


def test_three_tubes_under_a_tip_wrench_driving_two_joints(start_process, ros_client):
    """A three-tube rig driving middle_rotation and inner_rotation: a command naming a joint
    it does not drive moves the joints it drives, is warned about once per joint name and
    counted; every bad tip wrench is rejected with its line and counted, the wrench in force
    kept; a good one moves the disk to the core's twist under it at the rig's joints."""
    from ctr_model.params import load_tube_set

    from ctr_rig_driver.elastic import Load, solve_at

    three = CONFIG.parent / 'three_tubes.yaml'
    driver = start_process(*driver_args(
        'plant.joints:=[inner_rotation, middle_rotation]', 'diagnostics_period:=0.05',
        'plant.hysteresis_width:=0.0', 'plant.friction_noise:=0.0', 'plant.disk_resolution:=0.0',
        'plant.rotation_rate:=50.0', 'initial.middle_translation:=0.01', config=three))
    client, node = ros_client, ros_client.node
    joints = client.collect(JointState, contract.RIG_JOINT_STATES, contract.STATE_QOS)
    stamped = client.collect(JointState, contract.RIG_DISK_READING_STAMPED, contract.STATE_QOS)
    diagnostics = client.collect(DiagnosticArray, contract.DIAGNOSTICS, contract.DIAGNOSTICS_QOS)
    joint_pub = node.create_publisher(JointState, contract.JOINT_COMMANDS, contract.COMMAND_QOS)
    undriven_pub = node.create_publisher(Float64, contract.joint_command_topic('inner_translation'),
                                         contract.COMMAND_QOS)
    wrench_pub = node.create_publisher(WrenchStamped, contract.TIP_WRENCH, contract.COMMAND_QOS)
    assert client.wait_for(lambda: joints and stamped and diagnostics and all(
        p.get_subscription_count() for p in (joint_pub, undriven_pub, wrench_pub)), 20.0)
    assert list(joints[-1].name) == ['middle_rotation', 'inner_rotation']   # the joints it drives

    def status() -> dict:
        return {kv.key: kv.value for kv in diagnostics[-1].status[0].values}

    def wait_status(predicate) -> dict:
        start = len(diagnostics)
        assert client.wait_for(lambda: len(diagnostics) > start and predicate(status()), 10.0), status()
        return status()

    def at_rest_reading() -> float:
        """The disk reading of a joint state at rest on (0.5, 1.0) published from now on."""
        seen = len(joints)
        found = []
        assert client.wait_for(lambda: any(
            list(m.position) == [round(0.5 / DEG) * DEG, round(1.0 / DEG) * DEG]
            and list(m.velocity) == [0.0, 0.0] and found.append(m) is None for m in joints[seen:]), 10.0)
        stamp = found[0].header.stamp
        disk = []
        assert client.wait_for(lambda: any(m.header.stamp == stamp and disk.append(m) is None
                                           for m in stamped), 5.0)
        return disk[0].position[0]

    # a command naming a joint it does not drive: the driven ones applied, the other counted
    joint_pub.publish(JointState(name=['inner_rotation', 'inner_translation', 'middle_rotation'],
                                 position=[1.0, 0.02, 0.5]))
    values = wait_status(lambda s: s['commands_undriven'] == '1')
    assert values['commands_accepted'] == '1' and values['undriven_by_joint'] == "{'inner_translation': 1}"
    assert values['last_undriven'] == ('inner_translation: the rig does not drive this joint (it drives '
                                       'middle_rotation, inner_rotation): not applied')
    free = at_rest_reading()
    undriven_pub.publish(Float64(data=0.03))
    values = wait_status(lambda s: s['commands_undriven'] == '2')
    assert values['commands_accepted'] == '1' and values['commands_rejected'] == '0'
    held = values['joints_held']
    assert "'inner_translation': 0.0" in held and "'middle_translation': 0.01" in held
    tubes = load_tube_set(three)
    where = {'middle_rotation': 0.5, 'inner_rotation': 1.0, 'middle_translation': 0.01}
    assert free == pytest.approx(solve_at(tubes, where).distal_twist, abs=1e-9)

    # every bad wrench: rejected with its line, counted, the wrench in force kept
    for count, (frame, force, moment, line) in enumerate(WRENCH_REJECTIONS, start=1):
        wrench_pub.publish(wrench_msg(frame, force, moment))
        values = wait_status(lambda s: s['commands_rejected'] == str(count))
        assert values['last_rejection'] == line
        assert values['tip_wrench'] == str([0.0] * 6) and values['tip_wrenches_accepted'] == '0'
    # a good one (an empty frame is the base frame): the disk reads the twist under it
    wrench_pub.publish(wrench_msg('', (-0.5, 0.0, 0.0), (0.0, 0.0, 0.01), stamp=(12, 345)))
    values = wait_status(lambda s: s['tip_wrenches_accepted'] == '1')
    assert values['tip_wrench'] == str([-0.5, 0.0, 0.0, 0.0, 0.0, 0.01])
    assert values['tip_wrench_stamp'] == str(12 * 10**9 + 345)
    loaded = at_rest_reading()
    # the limits cannot drop below the wrench in force (as the model node's)
    results = Rig(client).set_parameters(max_tip_force=0.4)
    assert [r.reason for r in results] == ['max_tip_force: 0.4 N is below the tip wrench in force (0.5 N)']
    core = solve_at(tubes, where, Load((-0.5, 0.0, 0.0, 0.0, 0.0, 0.01))).distal_twist
    assert loaded == pytest.approx(core, abs=2e-6)
    assert math.degrees(loaded - free) == pytest.approx(1.106, abs=0.001)   # what the load does here
    assert driver.stop() == 0
    # warned once for the joint it does not drive, however often it was commanded
    assert driver.stderr.count('the rig does not drive this joint') == 1, driver.stderr
