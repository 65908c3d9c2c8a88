"""The model node ``ctr_model`` across processes over Fast DDS, plus its parameter helpers.

Every node test starts ``python -m ctr_model.node.model_node`` in its own process and ROS
domain (conftest), talks to it from the test process and waits on messages with
timeouts, never fixed sleeps. Predictions are compared with ``solve(...)`` run here.
"""
from __future__ import annotations

import ast
import math
import signal

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from conftest import CONFIG, ROOT, NodeProcess, wait_for
from ctr_model.node import tube_parameters
from ctr_model.node.command_intake import SEQUENCE_UNSUPPORTED, Overwrites
from ctr_model.node.model_node import startup_check
from ctr_model.mechanics import solve
from ctr_model.params import load_tube_set, tube_parameter_names
from ctr_msgs_py.node import accept_integers_for_doubles, startup_problem
from ctr_msgs_py.param_file import load_parameters
from ctr_msgs_py.parameters import ConfigError
from ctr_msgs_py import contract, convert

NODE = ('-m', 'ctr_model.node.model_node')
TUBES = load_tube_set(CONFIG, 'ctr_model')
TOL = 1e-9
STATUS = 'ctr_model: prediction'


# --- harness --------------------------------------------------------------------------------


class ModelHarness:
    """Publishers to and subscribers of one model node, in the test's ROS client."""

    def __init__(self, client, proc: NodeProcess):
        self.client = client
        self.proc = proc
        node = client.node
        self.twists = client.collect(Float64, contract.MODEL_DISTAL_TWIST)
        self.paths = client.collect(PathMsg, contract.MODEL_CENTERLINE)
        self.frames = client.collect(PoseArray, contract.MODEL_FRAMES)
        self.joints = client.collect(JointState, contract.MODEL_JOINT_STATES)
        self.diagnostics = client.collect(DiagnosticArray, contract.DIAGNOSTICS)
        qos = contract.COMMAND_QOS
        self.pub_joint = node.create_publisher(JointState, contract.JOINT_COMMANDS, qos)
        self.pub_rot = node.create_publisher(Float64, contract.ROTATION_COMMAND, qos)
        self.pub_trans = node.create_publisher(Float64, contract.TRANSLATION_COMMAND, qos)
        self._stamp = 1000

    def wait_ready(self, timeout=20.0):
        """Until the node subscribes to every command topic and publishes every prediction."""
        node = self.client.node
        topics = (contract.MODEL_DISTAL_TWIST, contract.MODEL_CENTERLINE, contract.MODEL_FRAMES,
                  contract.MODEL_JOINT_STATES)

        def ready():
            assert self.proc.alive(), f'node exited: {self.proc.stop()} {self.proc.stderr}'
            return (all(p.get_subscription_count() > 0
                        for p in (self.pub_joint, self.pub_rot, self.pub_trans))
                    and all(node.count_publishers(t) > 0 for t in topics)
                    and len(self.diagnostics) > 0)
        assert self.client.wait_for(ready, timeout), 'model node did not come up'
        return self

    def next_stamp(self) -> tuple[int, int]:
        self._stamp += 1
        return (self._stamp, 500)

    def send_joint_state(self, names, positions, stamp=None) -> tuple[int, int]:
        stamp = stamp or self.next_stamp()
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
        msg.name = list(names)
        msg.position = [float(v) for v in positions]
        self.pub_joint.publish(msg)
        return stamp

    def wait_prediction(self, rotation, translation, stamp=None, timeout=10.0):
        """(joint_state, path, frames) of the first prediction for these joint values
        (and stamp, if given) received after ``self.mark()``."""
        start = self._mark

        def match(js):
            if stamp is not None and (js.header.stamp.sec, js.header.stamp.nanosec) != stamp:
                return False
            return (list(js.name) == list(contract.JOINT_NAMES)
                    and abs(js.position[0] - rotation) <= TOL
                    and abs(js.position[1] - translation) <= TOL)

        found = {}

        def done():
            if 'js' not in found:
                for js in self.joints[start['joints']:]:
                    if match(js):
                        found['js'] = js
                        break
            if 'js' not in found:
                return False
            key = (found['js'].header.stamp.sec, found['js'].header.stamp.nanosec)
            for name, items in (('path', self.paths), ('frames', self.frames)):
                if name not in found:
                    for m in items[start[name]:]:
                        if (m.header.stamp.sec, m.header.stamp.nanosec) == key:
                            found[name] = m
            return 'path' in found and 'frames' in found
        assert self.client.wait_for(done, timeout), (
            f'no prediction for ({rotation}, {translation}) stamp {stamp}; got joints '
            f'{[tuple(j.position) for j in self.joints[-3:]]}')
        return found['js'], found['path'], found['frames']

    def mark(self):
        self._mark = {'joints': len(self.joints), 'paths': len(self.paths),
                      'path': len(self.paths), 'frames': len(self.frames),
                      'twists': len(self.twists)}

    def wait_twist(self, value, timeout=10.0):
        start = self._mark['twists']
        assert self.client.wait_for(
            lambda: any(abs(m.data - value) <= TOL for m in self.twists[start:]), timeout), (
            f'no distal twist {value}; got {[m.data for m in self.twists[-3:]]}')

    def status_values(self) -> dict:
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == STATUS:
                    return {kv.key: kv.value for kv in status.values}
        return {}

    def wait_status(self, predicate, timeout=10.0) -> dict:
        start = len(self.diagnostics)
        ok = self.client.wait_for(
            lambda: len(self.diagnostics) > start and predicate(self.status_values()), timeout)
        assert ok, f'diagnostics never matched; last: {self.status_values()}'
        return self.status_values()

    def call(self, srv_type, name, request, timeout=10.0):
        cli = self.client.node.create_client(srv_type, f'/ctr_model/{name}')
        try:
            assert self.client.wait_for(lambda: cli.service_is_ready(), timeout), name
            future = cli.call_async(request)
            assert self.client.wait_for(future.done, timeout), f'{name} did not answer'
            return future.result()
        finally:
            self.client.node.destroy_client(cli)

    def set_parameters(self, **values):
        request = SetParameters.Request()
        request.parameters = [Parameter(k, value=v).to_parameter_msg() for k, v in values.items()]
        return self.call(SetParameters, 'set_parameters', request).results

    def get_parameters(self, *names):
        request = GetParameters.Request(names=list(names))
        values = self.call(GetParameters, 'get_parameters', request).values
        return {n: Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
                for n, v in zip(names, values)}


@pytest.fixture
def model_node(start_process, ros_client):
    def start(*extra):
        # diagnostics at 5 Hz so waiting on them is quick (the default is 1 Hz)
        proc = start_process(*NODE, '--ros-args', '--params-file', str(CONFIG),
                             '-p', 'diagnostics_period:=0.2', *extra)
        return ModelHarness(ros_client, proc).wait_ready()
    return start


def assert_matches(sol, path, frames):
    assert len(path.poses) == len(sol.positions) == len(frames.poses)
    assert path.header.frame_id == 'ctr_base' == frames.header.frame_id
    for i, (p, q) in enumerate(zip(sol.positions, sol.quaternions)):
        for pose in (path.poses[i].pose, frames.poses[i]):
            got_p = (pose.position.x, pose.position.y, pose.position.z)
            got_q = (pose.orientation.x, pose.orientation.y, pose.orientation.z,
                     pose.orientation.w)
            assert max(abs(a - b) for a, b in zip(got_p, p)) <= TOL, (i, got_p, p)
            assert max(abs(a - b) for a, b in zip(got_q, q)) <= TOL, (i, got_q, q)
        assert path.poses[i].header == path.header


# --- predictions ----------------------------------------------------------------------------


def test_joint_state_commands_predict_like_the_core(model_node):
    m = model_node()
    # The prediction published at start (0, 0) is in the diagnostics.
    initial = solve(TUBES, 0.0, 0.0)
    values = m.wait_status(lambda v: 'distal_twist' in v)
    assert float(values['rotation']) == 0.0 and float(values['translation']) == 0.0
    assert abs(float(values['distal_twist']) - initial.distal_twist) <= TOL
    previous = initial
    for rotation, translation in ((1.57, 0.0), (3.0, 0.03), (-2.0, -0.05), (7.0, 0.1)):
        m.mark()
        stamp = m.send_joint_state(contract.JOINT_NAMES, (rotation, translation))
        js, path, frames = m.wait_prediction(rotation, translation, stamp)
        sol = solve(TUBES, rotation, translation, previous=previous)
        previous = sol
        assert path.header.stamp == js.header.stamp == frames.header.stamp
        assert_matches(sol, path, frames)
        m.wait_twist(sol.distal_twist)
    values = m.wait_status(lambda v: v.get('commands_accepted') == '4')
    assert values['commands_rejected'] == '0'
    assert float(values['lambda']) == pytest.approx(previous.stability_number, abs=TOL)
    assert float(values['stability_margin']) == pytest.approx(previous.stability_margin, abs=TOL)
    assert values['unique_for_all_inputs'] == str(previous.unique_for_all_inputs)
    assert values['equilibria'] == '1' and values['branch_stable'] == 'True'
    assert float(values['solve_time_ms']) > 0.0
    assert values['path'] == 'exact' and values['snapped'] == 'False'

    # A tip wrench on the two tubes: the general path, then back to the exact one when it is
    # lifted, each following the branch; the tubes' twists and the wrench with every prediction.
    from geometry_msgs.msg import WrenchStamped
    twists = m.client.collect(JointState, contract.MODEL_TUBE_TWISTS)
    echoes = m.client.collect(WrenchStamped, contract.MODEL_TIP_WRENCH)
    pub = m.client.node.create_publisher(WrenchStamped, contract.TIP_WRENCH, contract.COMMAND_QOS)
    assert m.client.wait_for(lambda: pub.get_subscription_count() > 0
                             and m.client.node.count_publishers(contract.MODEL_TIP_WRENCH) > 0)
    for force, path in (((0.0, -0.05, 0.0), 'general'), ((0.0, 0.0, 0.0), 'exact')):
        m.mark()
        msg = WrenchStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp = m.next_stamp()
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = force
        pub.publish(msg)
        _, path_msg, frames = m.wait_prediction(7.0, 0.1, stamp)
        sol = solve(TUBES, 7.0, 0.1, previous=previous, wrench=force + (0.0,) * 3 if any(force) else None)
        previous = sol
        assert sol.path == path
        assert_matches(sol, path_msg, frames)
        assert m.client.wait_for(lambda s=stamp: any((t.header.stamp.sec, t.header.stamp.nanosec) == s
                                                     for t in twists)
                                 and any((e.header.stamp.sec, e.header.stamp.nanosec) == s for e in echoes))
        twist = next(t for t in twists if (t.header.stamp.sec, t.header.stamp.nanosec) == stamp)
        assert list(twist.name) == ['outer_distal_twist', 'inner_distal_twist']
        assert max(abs(a - b) for a, b in zip(twist.position, sol.tube_twists)) <= TOL
        echo = next(e for e in echoes if (e.header.stamp.sec, e.header.stamp.nanosec) == stamp)
        assert (echo.wrench.force.x, echo.wrench.force.y, echo.wrench.force.z) == force
        assert echo.header.frame_id == 'ctr_base'
        m.wait_status(lambda v, p=path: v.get('path') == p)


def test_float64_commands_and_partial_joint_states(model_node):
    m = model_node()
    previous = None
    steps = [
        ('rot', 1.0, (1.0, 0.0)),
        ('trans', 0.04, (1.0, 0.04)),
        ('js', ([contract.INNER_TRANSLATION], [-0.02]), (1.0, -0.02)),      # rotation kept
        ('js', ([contract.INNER_ROTATION], [2.5]), (2.5, -0.02)),           # translation kept
        ('js', ([contract.INNER_TRANSLATION, contract.INNER_ROTATION], [0.01, -1.0]), (-1.0, 0.01)),
        ('rot', -3.5, (-3.5, 0.01)),
    ]
    for kind, value, (rotation, translation) in steps:
        m.mark()
        stamp = None
        if kind == 'rot':
            m.pub_rot.publish(Float64(data=value))
        elif kind == 'trans':
            m.pub_trans.publish(Float64(data=value))
        else:
            stamp = m.send_joint_state(*value)
        js, path, frames = m.wait_prediction(rotation, translation, stamp)
        sol = solve(TUBES, rotation, translation, previous=previous)
        previous = sol
        assert_matches(sol, path, frames)
        m.wait_twist(sol.distal_twist)
        # Float64 commands carry no stamp: the node stamps with its clock (non-zero).
        assert js.header.stamp.sec > 0


# --- parameters -----------------------------------------------------------------------------


def test_parameter_changes_accepted_and_refused(model_node):
    m = model_node()
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (1.2, 0.04))
    m.wait_prediction(1.2, 0.04, stamp)

    # Accepted: an integer for a double parameter (as `ros2 param set` sends "4") is read as 4.0.
    m.mark()
    (result,) = m.set_parameters(**{'tubes.inner.precurvature': 4})
    assert result.successful, result.reason
    tubes = TUBES.with_changes(inner={'precurvature': 4.0})
    _, path, frames = m.wait_prediction(1.2, 0.04)
    assert_matches(solve(tubes, 1.2, 0.04), path, frames)
    assert m.get_parameters('tubes.inner.precurvature') == {'tubes.inner.precurvature': 4.0}

    # Refused: each leaves the node as it was, with a reason naming the parameter.
    refusals = {
        'tubes.inner.outer_diameter': (3.0e-3, 'does not fit in the outer tube'),
        'tubes.outer.wall_thickness': (1.5e-3, 'thicker than the radius'),
        'translation_limits': ([-0.01, 0.01], 'current translation 0.04 m'),
        'model': ('elastic', "'elastic' is not one of torsion, rigid, in_plane"),
        'samples': (1, 'out of range'),
        'frame_id': ('', 'non-empty'),
        'initial_rotation': (1.0, 'read-only'),
    }
    before = m.get_parameters(*refusals)
    for name, (value, text) in refusals.items():
        (result,) = m.set_parameters(**{name: value})
        assert not result.successful, name
        assert text in result.reason, (name, result.reason)
        if name not in ('samples', 'initial_rotation'):    # rclpy's own texts for these
            assert result.reason.startswith(f'{name}: '), result.reason
    assert m.get_parameters(*refusals) == before

    # The node still predicts with the accepted tubes, and then with a new model and samples.
    m.mark()
    stamp = m.send_joint_state([contract.INNER_ROTATION], [2.0])
    _, path, frames = m.wait_prediction(2.0, 0.04, stamp)
    assert_matches(solve(tubes, 2.0, 0.04), path, frames)

    m.mark()
    assert all(r.successful for r in m.set_parameters(model='rigid', samples=11))
    _, path, frames = m.wait_prediction(2.0, 0.04)
    sol = solve(tubes, 2.0, 0.04, samples=11, model='rigid')
    assert len(path.poses) == 11
    assert_matches(sol, path, frames)
    m.wait_twist(2.0)   # torsionally rigid: the distal twist is the input rotation


# --- bad input ------------------------------------------------------------------------------


BAD_INPUTS = [
    # (topic kind, payload, warning text, kind of problem)
    ('js', ([contract.INNER_ROTATION], [math.nan]), 'inner_rotation: position is NaN'),
    ('js', (list(contract.JOINT_NAMES), [0.0, math.inf]), 'inner_translation: position is inf'),
    ('js', (['elbow'], [0.1]), "JointState: unknown joint name 'elbow'"),
    ('js', (list(contract.JOINT_NAMES), [0.5]), 'JointState: 2 names but 1 position'),
    ('js', ([contract.INNER_TRANSLATION], [0.5]),
     'inner_translation: 0.5 m is outside the limits [-0.1, 0.1] m'),
    # Same kinds as above within a second: counted, but their warnings are throttled.
    ('rot', -math.inf, None),
    ('trans', math.nan, None),
    ('trans', -0.2, None),
]


def test_bad_inputs_are_rejected_counted_and_harmless(model_node):
    m = model_node('-p', 'diagnostics_period:=0.1')
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (0.7, 0.02))
    js, _, _ = m.wait_prediction(0.7, 0.02, stamp)
    joints_before = len(m.joints)
    for count, (kind, payload, _) in enumerate(BAD_INPUTS, start=1):
        if kind == 'js':
            m.send_joint_state(*payload)
        elif kind == 'rot':
            m.pub_rot.publish(Float64(data=payload))
        else:
            m.pub_trans.publish(Float64(data=payload))
        m.wait_status(lambda v, n=count: v.get('commands_rejected') == str(n))
    values = m.status_values()
    # The last valid prediction stays current; nothing was published for bad input.
    assert (float(values['rotation']), float(values['translation'])) == (0.7, 0.02)
    assert len(m.joints) == joints_before
    assert values['commands_accepted'] == '1'
    assert values['rejected.JointState'] == '2'
    assert values['rejected.inner_rotation'] == '2'
    assert values['rejected.inner_translation'] == '4'
    assert values['rejected_kind.nan'] == '2' and values['rejected_kind.out_of_limits'] == '2'
    assert values['last_rejection'] == 'inner_translation: -0.2 m is outside the limits [-0.1, 0.1] m'
    # Still answering.
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (-0.3, -0.01))
    _, path, frames = m.wait_prediction(-0.3, -0.01, stamp)
    assert_matches(solve(TUBES, -0.3, -0.01), path, frames)
    assert m.proc.stop() == 0
    output = m.proc.stdout + m.proc.stderr
    for _, _, text in BAD_INPUTS:
        if text:
            assert text in output, (text, output)
    assert 'Traceback' not in output
    # Throttled per kind: two NaN commands within a second give one NaN warning.
    assert output.count('position is NaN') == 1


# --- flood ----------------------------------------------------------------------------------


def test_flood_latest_wins_and_stays_responsive(model_node):
    m = model_node()
    # a first command answered before the flood: the node has the publisher's numbers from
    # its message 1 (what DDS overwrote before a first take could not be counted)
    m.mark()
    first = m.send_joint_state(contract.JOINT_NAMES, (0.0, -0.05))
    m.wait_prediction(0.0, -0.05, first)
    m.mark()
    n = 2000
    last = None
    for i in range(n):   # as fast as the test process can publish, raw CDR
        rotation = 0.003 * i
        translation = -0.05 + 0.1 * i / n
        last = (rotation, translation, (10_000 + i, 0))
        m.pub_joint.publish(convert.encode_joint_state(10_000 + i, 0, contract.JOINT_NAMES,
                                                       (rotation, translation)))
    rotation, translation, stamp = last
    js, path, frames = m.wait_prediction(rotation, translation, stamp, timeout=20.0)
    assert_matches(solve(TUBES, rotation, translation), path, frames)
    # Latest wins: far fewer predictions than commands, and none after the last command's.
    flood = [(j.header.stamp.sec, j.header.stamp.nanosec) for j in m.joints[m._mark['joints']:]]
    assert len(flood) < n and flood[-1] == stamp
    # Still responsive, no backlog: the next command is answered by the very next
    # prediction the node publishes (a latency of one prediction, nothing queued before it)
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (0.25, 0.0))
    m.wait_prediction(0.25, 0.0, stamp, timeout=5.0)
    after = [(j.header.stamp.sec, j.header.stamp.nanosec) for j in m.joints[m._mark['joints']:]]
    assert after[0] == stamp, after
    # The node's account adds up: every command sent was accepted, rejected or overwritten
    # by DDS in the subscription's history before the node took it; every accepted one was
    # predicted or superseded (and one prediction is the start's).
    sent = 1 + n + 1
    values = m.wait_status(lambda v: v.get('rotation') == repr(0.25))
    accepted, superseded = int(values['commands_accepted']), int(values['commands_superseded'])
    overwritten = int(values['commands_overwritten'])
    assert values['commands_rejected'] == '0'
    assert accepted + overwritten == sent, values
    assert int(values['predictions_published']) == accepted - superseded + 1, values  # + start
    assert superseded > 0
    print(f'flood of {n}: {accepted} accepted ({superseded} superseded), {overwritten} '
          f'overwritten by DDS, {len(flood)} predictions')


def test_the_intakes_count_of_overwritten_commands_follows_the_sequence_numbers():
    a, b = (1,) * 16, (2,) * 16
    graph = [a]
    count = Overwrites(lambda: graph, depth=10)
    for seq in (1, 2, 3):
        count.on_message(seq)
    count.on_batch(3)
    count.on_message(9)            # 5 overwritten by DDS while the node solved
    assert count.value == 5
    graph = [b]                    # a restarted publisher, matched late: a new count
    count.on_message(4)
    count.on_message(5)
    assert count.value == 5
    graph = []                     # a jump no publisher in the graph accounts for
    count.on_message(20)
    assert count.value is None and 'no publisher in the graph accounts for' in count.unknown
    several = Overwrites(lambda: [a, b])
    several.on_message(1)
    several.on_message(1)
    assert several.value is None and several.unknown.startswith('several publishers')
    sentinel = Overwrites(lambda: [a])
    sentinel.on_message(SEQUENCE_UNSUPPORTED)
    assert sentinel.value is None
    late = Overwrites(lambda: [a], depth=10)   # a first take that found the history full
    for seq in range(30, 40):
        late.on_message(seq)
    late.on_batch(10)
    assert late.value is None and late.unknown.startswith('the first take')


# --- process behaviour ----------------------------------------------------------------------


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_exits_cleanly(model_node, sig):
    m = model_node()
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (0.1, 0.0))
    m.wait_prediction(0.1, 0.0, stamp)
    assert m.proc.stop(sig) == 0, m.proc.stderr
    assert 'Traceback' not in m.proc.stderr, m.proc.stderr


@pytest.mark.parametrize('args, text', [
    (('--params-file', 'no/such/rig.yaml'), 'params-file no/such/rig.yaml: no such file'),
    (('--params-file', '{other}'), "no section applies to node 'ctr_model'"),
    (('--params-file', '{bad_yaml}'), 'not valid YAML'),
    (('--params-file', str(CONFIG), '-p', 'tubes.inner.outer_diameter:=0.003'),
     'tubes.inner.outer_diameter: 0.003 m does not fit in the outer tube'),
    (('--params-file', str(CONFIG), '-p', 'initial_translation:=0.5'),
     'initial_translation: 0.5 m is outside the limits'),
    (('--params-file', str(CONFIG), '-p', 'model:=elastic'),
     "model: 'elastic' is not one of torsion, rigid, in_plane"),
], ids=['missing-file', 'other-node', 'bad-yaml', 'impossible-tubes', 'initial-translation',
        'model'])
def test_bad_configuration_exits_2_with_one_line(args, text, start_process, tmp_path):
    other = tmp_path / 'other.yaml'
    other.write_text('/rig_driver:\n  ros__parameters:\n    samples: 3\n')
    bad_yaml = tmp_path / 'bad.yaml'
    bad_yaml.write_text('/**:\n  ros__parameters: [\n')
    args = [a.format(other=other, bad_yaml=bad_yaml) for a in args]
    proc = start_process(*NODE, '--ros-args', *args)
    status = proc.stop(timeout=30.0) if proc.proc.wait(timeout=30.0) is not None else None
    assert status == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith('ctr_model: ') and text in lines[0], lines[0]


def test_launch_file_names_existing_executable_and_config():
    launch = ROOT / 'ctr_model' / 'launch' / 'model.launch.py'
    tree = ast.parse(launch.read_text())
    constants = {node.targets[0].id: node.value.value for node in tree.body
                 if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant)}
    assert constants['PACKAGE'] == 'ctr_model' and constants['NODE_NAME'] == 'ctr_model'
    setup = (ROOT / 'ctr_model' / 'setup.py').read_text()
    assert f"'{constants['EXECUTABLE']} = ctr_model.node.model_node:main'" in setup
    assert "'share/' + package_name + '/launch', glob('launch/*.launch.py')" in setup
    assert "'share/' + package_name + '/config'" in setup
    assert (ROOT / 'config' / 'rig.yaml').is_file()   # installed as share/ctr_model/config/
    assert 'generate_launch_description' in {n.name for n in tree.body
                                             if isinstance(n, ast.FunctionDef)}
    try:
        import launch_ros  # noqa: F401
    except ImportError:
        return   # no launch in this venv; a Jazzy install runs the rest
    import importlib.util
    spec = importlib.util.spec_from_file_location('model_launch', launch)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    try:
        module.generate_launch_description()
    except Exception as exc:   # package not installed into an ament prefix here
        if 'PackageNotFoundError' not in type(exc).__name__:
            raise


# --- tube parameters, in process (no DDS traffic) -----------------------------------------------


def test_defaults_are_the_rig_file():
    values = load_parameters(CONFIG, 'ctr_model')
    specs = tube_parameters.tube_specs()
    for name in tube_parameter_names():
        expected = values[name]
        assert specs[name].default == (list(expected) if name == 'translation_limits'
                                       else expected), name


@pytest.fixture
def rcl_node(ros_domain):
    def make(*args):
        context = rclpy.Context()
        rclpy.init(context=context, args=['x', '--ros-args', *args], domain_id=ros_domain)
        node = rclpy.create_node('ctr_model', context=context)
        made.append((node, context))
        return node
    made = []
    yield make
    for node, context in made:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_tube_parameters_declare_and_validate_changes(rcl_node):
    node = rcl_node('--params-file', str(CONFIG), '-p', 'tubes.outer.straight_length:=0')
    tubes = tube_parameters.declare_tube_parameters(node)
    assert tubes == TUBES
    descriptor = node.describe_parameter('tubes.outer.outer_diameter')
    assert 'outer tube' in descriptor.description and descriptor.additional_constraints == 'units: m'
    assert descriptor.floating_point_range[0].from_value == 0.0
    node.add_pre_set_parameters_callback(lambda ps: accept_integers_for_doubles(node, ps))
    node.add_on_set_parameters_callback(lambda ps: tube_parameters.check_tube_change(node, ps))
    (ok,) = node.set_parameters([Parameter('translation_limits', value=[-0.05, 0.05])])
    assert ok.successful
    (bad,) = node.set_parameters([Parameter('tubes.inner.outer_diameter', value=3e-3)])
    assert not bad.successful and bad.reason.startswith('tubes.inner.outer_diameter: ')
    bad = node.set_parameters_atomically([Parameter('translation_limits', value=[-1, 1])])
    assert not bad.successful and bad.reason.startswith('translation_limits: ')
    assert tube_parameters.tube_set_from_node(node).translation_limits == (-0.05, 0.05)
    # A change proposed as a whole: fitting both tubes at once is fine.
    change = [Parameter('tubes.outer.outer_diameter', value=4e-3),
              Parameter('tubes.inner.outer_diameter', value=3e-3)]
    assert tube_parameters.check_tube_change(node, change).successful


def test_tube_parameters_bad_override_names_the_parameter(rcl_node):
    node = rcl_node('-p', 'tubes.inner.wall_thickness:=-1.0')
    with pytest.raises(ConfigError) as err:
        tube_parameters.declare_tube_parameters(node)
    assert str(err.value).startswith('tubes.inner.wall_thickness: ')


@pytest.mark.parametrize('argv, problem', [
    (['n'], None),
    (['n', '--ros-args', '--params-file', str(CONFIG)], None),
    (['n', '--params-file', 'nope.yaml'], None),            # not a ROS argument
    (['n', '--ros-args', '--params-file'], '--params-file: expected a file name'),
    (['n', '--ros-args', '--params-file', 'nope.yaml'], 'params-file nope.yaml: no such file'),
    (['n', '--ros-args', '-r', '__node:=rig', '--params-file', '{other}'], None),
    (['n', '--ros-args', '--params-file', '{other}'], "no section applies to node 'ctr_model'"),
    (['n', '--ros-args', '--params-file', '{bad_tubes}'], 'tubes.outer.wall_thickness: '),
    (['n', '--ros-args', '--params-file', '{unknown}'], 'tubes.inner.colour: unknown tube parameter'),
])
def test_params_file_problem(argv, problem, tmp_path):
    files = {
        'other': '/rig:\n  ros__parameters:\n    samples: 3\n',
        'bad_tubes': '/**:\n  ros__parameters:\n    tubes:\n      outer:\n        wall_thickness: 0.01\n',
        'unknown': '/ctr_model:\n  ros__parameters:\n    tubes:\n      inner:\n        colour: 1.0\n',
    }
    paths = {}
    for name, text in files.items():
        paths[name] = tmp_path / f'{name}.yaml'
        paths[name].write_text(text)
    argv = [a.format(**paths) for a in argv]
    found = startup_problem('ctr_model', argv, startup_check)
    if problem is None:
        assert found is None
    else:
        assert found is not None and problem in found, found


# --- the latest-wins intake, in process -----------------------------------------------------


def test_command_intake_takes_every_queued_command_in_order(ros_client):
    from ctr_model.node.command_intake import CommandIntake

    node = ros_client.node
    got = []
    qos = contract.COMMAND_QOS
    sub = node.create_subscription(Float64, '/intake_test', lambda m: got.append(m.data), qos)
    pub = node.create_publisher(Float64, '/intake_test', qos)
    intake = CommandIntake([sub], per_subscription=3)
    assert ros_client.wait_for_subscriber(pub)
    assert intake.drain() == 0 and got == []            # nothing queued: returns at once
    for i in range(5):
        pub.publish(Float64(data=float(i)))
    # the samples travel through DDS: take until all five arrived, three per call at most
    assert wait_for(lambda: intake.drain() >= 0 and len(got) == 5, timeout=10.0)
    assert got == [0.0, 1.0, 2.0, 3.0, 4.0] and intake.available
