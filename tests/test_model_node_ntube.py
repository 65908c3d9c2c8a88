"""The model node with an N-tube parameter file and a tip wrench, across processes over Fast DDS.

A three-tube file (config/three_tubes.yaml with compliant transmissions on the middle and the
inner tube, so that a constraint between tube ends can be broken), gravity on the tubes'
weight: joints commanded by name on /ctr/joint_commands and on their own Float64 topics, a
wrench alone on /ctr/tip_wrench, each prediction (Path, PoseArray, joint states, distal twist,
tube twists, the echoed wrench, markers) held to ``solve()`` run here on the same inputs from
the same start, following the same branch (to 1e-12: the CLI is held to ``solve()`` the same
way, so node and CLI agree); then every bad input of the new surface, rejected with the line
a user sees, counted, and harmless; a bad start exits 2 with one line.

Two node processes for the DDS checks (one for what must be predicted, one for what must be
refused: the second reads its log at the end), two that exit at start.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray

from conftest import ROOT
from ctr_model.mechanics import solve
from ctr_model.node import markers
from ctr_model.node.model_node import startup_check
from ctr_model.params import load_tube_set
from ctr_model.reading import ReadingModel, advance, relaxed_state
from ctr_msgs_py import contract
from ctr_msgs_py.node import startup_problem
from test_markers import arc_position
from test_model_node import NODE, ModelHarness

GRAVITY = (0.0, -9.81, 0.0)
EXACT = 1e-12          # node against solve() here: the same numbers
START = {'initial.middle_rotation': 0.5}
READING = {'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': [0.02, 0.08],
           'reading.weights': [0.3, 0.3], 'reading.linear_weight': 0.4}   # rides on the loaded twist
TRANSMISSIONS = {'middle': 0.3, 'inner': 0.35}   # inner carriage behind middle's: d_in - d_mid < 0.05


@pytest.fixture(scope='module')
def three_tubes(tmp_path_factory):
    """(path, TubeStack) of the test's three-tube file."""
    data = yaml.safe_load((ROOT / 'config' / 'three_tubes.yaml').read_text())
    tubes = data['/**']['ros__parameters']['tubes']
    for name, length in TRANSMISSIONS.items():
        tubes[name]['transmission_length'] = length
    path = tmp_path_factory.mktemp('ntube') / 'three_tubes.yaml'
    path.write_text(yaml.safe_dump(data))
    return path, load_tube_set(path)


class NTubeHarness(ModelHarness):
    """ModelHarness for N tubes: every joint's topic, the wrench, and the new outputs."""

    def __init__(self, client, proc, stack):
        super().__init__(client, proc)
        self.stack = stack
        self.names = contract.joints_of(stack.names)
        node = client.node
        self.tube_twists = client.collect(JointState, contract.MODEL_TUBE_TWISTS)
        self.wrenches = client.collect(WrenchStamped, contract.MODEL_TIP_WRENCH)
        self.tubes = client.collect(MarkerArray, contract.MODEL_TUBES)
        self.readings = client.collect(Float64, contract.MODEL_DISK_READING)
        qos = contract.COMMAND_QOS
        self.pub_float = {j: node.create_publisher(Float64, contract.joint_command_topic(j), qos)
                          for j in self.names}
        self.pub_wrench = node.create_publisher(WrenchStamped, contract.TIP_WRENCH, qos)

    def wait_ready(self, timeout=20.0):
        super().wait_ready(timeout)
        pubs = list(self.pub_float.values()) + [self.pub_wrench]
        assert self.client.wait_for(lambda: all(p.get_subscription_count() > 0 for p in pubs), timeout)
        for topic in (contract.MODEL_TUBE_TWISTS, contract.MODEL_TIP_WRENCH, contract.MODEL_TUBES):
            assert self.client.wait_for(lambda t=topic: self.client.node.count_publishers(t) > 0, timeout)
        return self

    def send_wrench(self, force, torque, frame='', stamp=None):
        msg = WrenchStamped()
        if stamp is not None:
            msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
        msg.header.frame_id = frame
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = (float(v) for v in force)
        msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = (float(v) for v in torque)
        self.pub_wrench.publish(msg)

    def mark(self):
        super().mark()
        self._mark.update(tube_twists=len(self.tube_twists), wrenches=len(self.wrenches),
                          readings=len(self.readings))

    def wait_outputs(self, joints, stamp=None, wrench=None, timeout=10.0) -> dict:
        """Every output of the first prediction since ``mark()`` for these joint values (and
        stamp, and echoed wrench, when given): {'joints', 'path', 'frames', 'tube_twists',
        'wrench'}, all with one stamp.
        """
        start = self._mark

        def stamp_of(msg):
            return msg.header.stamp.sec, msg.header.stamp.nanosec

        def echo_of(msg):
            w = msg.wrench
            return (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z)

        found = {}

        def done():
            if 'joints' not in found:
                for js in self.joints[start['joints']:]:
                    if (tuple(js.name) == self.names and tuple(js.position) == tuple(joints)
                            and (stamp is None or stamp_of(js) == stamp)):
                        found['joints'] = js
                        break
                else:
                    return False
            key = stamp_of(found['joints'])
            for name, items in (('path', self.paths), ('frames', self.frames),
                                ('tube_twists', self.tube_twists), ('wrench', self.wrenches)):
                if name not in found:
                    for msg in items[start[name if name != 'wrench' else 'wrenches']:]:
                        if stamp_of(msg) == key and (name != 'wrench' or wrench is None
                                                     or echo_of(msg) == tuple(wrench)):
                            found[name] = msg
            return len(found) == 5
        assert self.client.wait_for(done, timeout), (
            f'no prediction for {joints} stamp {stamp}; got {[tuple(j.position) for j in self.joints[-3:]]}')
        return found


def _with(stack, name, **changes):
    """``stack`` with tube ``name``'s fields changed."""
    from dataclasses import replace
    k = stack.names.index(name)
    tubes = tuple(replace(t, **changes) if i == k else t for i, t in enumerate(stack.tubes))
    return type(stack)(tubes, stack.names, stack.translation_limits, stack.densities)


def assert_outputs(out, sol, names, wrench, frame='ctr_base'):
    """A prediction's messages against a Solution, to EXACT."""
    path, frames = out['path'], out['frames']
    assert path.header.frame_id == frame == frames.header.frame_id
    assert len(path.poses) == len(sol.positions) == len(frames.poses)
    got = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z,
                     p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z,
                     p.pose.orientation.w] for p in path.poses])
    want = np.hstack([sol.positions, sol.quaternions])
    assert np.max(np.abs(got - want)) <= EXACT
    got_frames = np.array([[p.position.x, p.position.y, p.position.z, p.orientation.x,
                            p.orientation.y, p.orientation.z, p.orientation.w] for p in frames.poses])
    assert np.max(np.abs(got_frames - want)) <= EXACT
    twists = out['tube_twists']
    assert tuple(twists.name) == tuple(f'{n}_distal_twist' for n in names)
    assert np.max(np.abs(np.array(twists.position) - sol.tube_twists)) <= EXACT
    echo = out['wrench']
    assert echo.header.frame_id == frame
    w = echo.wrench
    assert (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z) == tuple(wrench)


@pytest.fixture
def ntube_node(start_process, ros_client, three_tubes):
    path, stack = three_tubes

    def start(*extra):
        proc = start_process(*NODE, '--ros-args', '--params-file', str(path),
                             '-p', 'diagnostics_period:=0.1', '-p', f'gravity:={list(GRAVITY)}', *extra)
        return NTubeHarness(ros_client, proc, stack).wait_ready()
    return start


def test_joints_by_name_and_a_tip_wrench_predict_like_solve(ntube_node, three_tubes):
    _, stack = three_tubes
    m = ntube_node(*[a for k, v in {**START, **READING}.items() for a in ('-p', f'{k}:={v}')])
    names = m.names
    zero = (0.0,) * 6
    # The start: initial.middle_rotation, every other joint at 0; published at start (cold).
    joints = [0.0] * 6
    joints[names.index('middle_rotation')] = START['initial.middle_rotation']
    values = m.wait_status(lambda v: 'joint.middle_rotation' in v)
    assert [float(values[f'joint.{n}']) for n in names] == joints
    assert values['path'] == 'general' and values['tubes'] == 'outer, middle, inner'
    assert values['lambda'] == 'None' and values['gravity'] == str(list(GRAVITY))
    # With a reading model the node relaxes its history at the start's twist first (a
    # twist-only solve), and its first prediction follows that solve.
    relaxed = solve(stack, joints[:3], joints[3:], samples=0, gravity=GRAVITY)
    previous = solve(stack, joints[:3], joints[3:], gravity=GRAVITY, previous=relaxed)
    assert float(values['distal_twist']) == pytest.approx(previous.distal_twist, abs=EXACT)
    reading = ReadingModel.from_parameters(READING)
    state = relaxed_state(reading, relaxed.distal_twist)

    wrench = zero
    steps = [   # (how, what, joints it changes, wrench after)
        ('js', {'middle_rotation': 1.0, 'inner_translation': 0.03}),
        ('float', {'inner_rotation': 2.0}),
        ('float', {'middle_translation': 0.02}),
        ('wrench', ((0.0, -0.098, 0.0), (0.0, 0.0, 0.001))),           # a wrench alone
        ('wrench', ((0.05, 0.0, 0.0), (0.0, 0.0, 0.0)), 'ctr_base', None),   # unstamped, named frame
        ('js', {'outer_rotation': 0.3}),                                # under the wrench
    ]
    for how, what, *rest in steps:
        m.mark()
        stamp = None
        if how == 'js':
            stamp = m.send_joint_state(list(what), list(what.values()))
            for name, value in what.items():
                joints[names.index(name)] = value
        elif how == 'float':
            ((name, value),) = what.items()
            m.pub_float[name].publish(Float64(data=value))
            joints[names.index(name)] = value
        else:
            frame, stamp = (rest[0], rest[1]) if rest else ('', m.next_stamp())
            m.send_wrench(*what, frame=frame, stamp=stamp)
            wrench = tuple(what[0]) + tuple(what[1])
        out = m.wait_outputs(joints, stamp, wrench)
        sol = solve(stack, joints[:3], joints[3:], wrench=None if wrench == zero else wrench,
                    gravity=GRAVITY, previous=previous)
        previous = sol
        assert_outputs(out, sol, stack.names, wrench)
        if stamp is None:   # an unstamped command: stamped on arrival, all outputs alike
            assert out['joints'].header.stamp.sec > 0
        m.wait_twist(sol.distal_twist)
        assert m.client.wait_for(lambda s=sol: any(abs(t.data - s.distal_twist) <= EXACT
                                                   for t in m.twists[m._mark['twists']:]))
        # the predicted disk reading: the plays on the loaded elastic twist, every input a
        # turning point
        state = advance(reading, state, sol.distal_twist)
        assert m.client.wait_for(lambda r=state.reading: any(abs(x.data - r) <= EXACT
                                                             for x in m.readings[m._mark['readings']:]))
    values = m.wait_status(lambda v: v.get('commands_accepted') == str(len(steps)))
    assert values['wrenches_accepted'] == '2' and values['commands_rejected'] == '0'
    assert values['snapped'] == str(previous.snapped) and values['branch_stable'] == str(previous.stable)
    assert values['tip_force'] == str([0.05, 0.0, 0.0]) and float(values['solve_time_ms']) > 0.0

    # Markers: one body per tube, each of its outer diameter and its own colour, on the
    # centerline from the base plate to the tube's end (L1 + d_i).
    stamp = (out['joints'].header.stamp.sec, out['joints'].header.stamp.nanosec)
    assert m.client.wait_for(lambda: any(a.markers and (a.markers[-1].header.stamp.sec,
                                                        a.markers[-1].header.stamp.nanosec) == stamp
                                         for a in m.tubes))
    array = next(a for a in m.tubes if a.markers and (a.markers[-1].header.stamp.sec,
                                                      a.markers[-1].header.stamp.nanosec) == stamp)
    bodies = {mk.id: mk for mk in array.markers if mk.ns == markers.TUBES_NS and mk.action == markers.ADD}
    assert sorted(bodies) == [0, 1, 2]
    centerline = np.asarray(previous.positions)
    colours = set()
    for k, tube in enumerate(stack.tubes):
        mk = bodies[k]
        assert mk.type == markers.LINE_STRIP and mk.scale.x == tube.outer_diameter
        colours.add((mk.color.r, mk.color.g, mk.color.b))
        ends = [arc_position(centerline, np.array([p.x, p.y, p.z])) for p in (mk.points[0], mk.points[-1])]
        assert max(e[1] for e in ends) <= 1e-9
        assert ends[0][0] == pytest.approx(0.0, abs=1e-5)
        assert ends[1][0] == pytest.approx(stack.outer_length + joints[3 + k], abs=1e-5)
    assert len(colours) == 3


def test_bad_input_is_rejected_with_a_line_counted_and_harmless(ntube_node, three_tubes):
    _, stack = three_tubes
    m = ntube_node()
    names = m.names
    joints = [0.0] * 6
    joints[names.index('inner_translation')] = 0.02
    m.mark()
    stamp = m.send_joint_state(['inner_translation'], [0.02])
    m.wait_outputs(joints, stamp)
    published = len(m.joints)
    bad = [   # (how, payload, the line a user sees, kind)
        ('js', (['elbow_rotation'], [0.1]),
         "JointState: unknown joint name 'elbow_rotation' (expected outer_rotation, middle_rotation, "
         'inner_rotation, outer_translation, middle_translation, inner_translation)', 'unknown_joint'),
        ('js', (['middle_translation', 'inner_translation'], [0.0, 0.06]),
         'inner_translation: 0.06 m puts the carriage of inner at or in front of the carriage of middle '
         '(0.29 m against 0.3 m behind the base plate)', 'constraint'),
        ('float', ('outer_translation', 0.01),
         'outer_translation: 0.01 m is outside the limits [0.0, 0.0] m', 'out_of_limits'),
        ('float', ('middle_rotation', math.nan), 'middle_rotation: position is NaN', 'nan'),
        ('wrench', ((0.0, 0.1, 0.0), (0.0, 0.0, 0.0), 'world'),
         "WrenchStamped: frame 'world' is not 'ctr_base' (the wrench is in the base frame; empty means it)",
         'wrong_frame'),
        ('wrench', ((math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), ''), 'WrenchStamped: force.x is NaN', 'nan'),
        ('wrench', ((0.0, 0.0, 0.0), (0.0, -math.inf, 0.0), ''), 'WrenchStamped: torque.y is -inf',
         'infinite'),
        ('wrench', ((12.0, 16.0, 0.0), (0.0, 0.0, 0.0), ''),
         'WrenchStamped: force 20 N is above max_tip_force 10 N', 'out_of_limits'),
        ('wrench', ((0.0, 0.0, 0.0), (0.0, 0.0, 1.5), ''),
         'WrenchStamped: torque 1.5 N m is above max_tip_moment 1 N m', 'out_of_limits'),
    ]
    for count, (how, payload, line, _) in enumerate(bad, start=1):
        if how == 'js':
            m.send_joint_state(*payload)
        elif how == 'float':
            m.pub_float[payload[0]].publish(Float64(data=payload[1]))
        else:
            m.send_wrench(payload[0], payload[1], frame=payload[2])
        # the line, in /diagnostics as in the log
        m.wait_status(lambda v, n=count, line=line: v.get('commands_rejected') == str(n)
                      and v.get('last_rejection') == line)
    values = m.status_values()
    # The last valid prediction stays current: nothing published, the same joints and no wrench.
    assert len(m.joints) == published
    assert [float(values[f'joint.{n}']) for n in names] == joints
    assert values['tip_force'] == str([0.0, 0.0, 0.0]) and values['commands_accepted'] == '1'
    assert values['rejected.WrenchStamped'] == '5' and values['rejected.JointState'] == '1'
    assert values['rejected.inner_translation'] == '1' and values['rejected_kind.constraint'] == '1'
    assert values['rejected_kind.wrong_frame'] == '1' and values['rejected_kind.out_of_limits'] == '3'
    assert values['last_rejection'] == bad[-1][2]
    # A limit of the new surface: refused when set below the wrench in force, else taken.
    m.mark()
    stamp = m.next_stamp()
    m.send_wrench((0.0, -0.5, 0.0), (0.0, 0.0, 0.0), stamp=stamp)
    m.wait_outputs(joints, stamp, (0.0, -0.5, 0.0, 0.0, 0.0, 0.0))
    (result,) = m.set_parameters(max_tip_force=0.25)
    assert not result.successful
    assert result.reason == ('max_tip_force: 0.25 N is below the force of the tip wrench in force (0.5 N)')
    (result,) = m.set_parameters(max_tip_force=-1.0)
    assert not result.successful and 'out of range' in result.reason
    assert m.set_parameters(max_tip_force=2.0)[0].successful
    m.send_wrench((0.0, -3.0, 0.0), (0.0, 0.0, 0.0))
    m.wait_status(lambda v: v.get('last_rejection') == 'WrenchStamped: force 3 N is above max_tip_force 2 N')
    # Still serving, the wrench in force kept.
    m.mark()
    joints[names.index('middle_translation')] = -0.01
    stamp = m.send_joint_state(['middle_translation'], [-0.01])
    m.wait_outputs(joints, stamp, (0.0, -0.5, 0.0, 0.0, 0.0, 0.0))
    # The tubes at runtime: refused as a whole with the parameter named, or taken (a new
    # prediction, from rotation 0: a change of the tubes starts the branch afresh).
    refusals = {'tubes.middle.translation_limits': ([0.0, 0.05], 'would exclude the current joint values '
                                                    '(middle_translation: -0.01 m is outside'),
                'tubes.inner.outer_diameter': (1.3e-3, 'does not fit in middle'),
                'tubes.names': (['a', 'b'], 'read-only')}
    for name, (value, text) in refusals.items():
        (result,) = m.set_parameters(**{name: value})
        assert not result.successful and text in result.reason, (name, result.reason)
    m.mark()
    (result,) = m.set_parameters(**{'tubes.inner.precurvature': 12})
    assert result.successful, result.reason
    out = m.wait_outputs(joints, None, (0.0, -0.5, 0.0, 0.0, 0.0, 0.0))
    changed = _with(stack, 'inner', precurvature=12.0)
    sol = solve(changed, joints[:3], joints[3:], wrench=(0.0, -0.5, 0.0, 0.0, 0.0, 0.0), gravity=GRAVITY)
    assert_outputs(out, sol, stack.names, (0.0, -0.5, 0.0, 0.0, 0.0, 0.0))
    assert m.proc.stop() == 0
    output = m.proc.stdout + m.proc.stderr
    # In the log, throttled per kind within a second (the wrench's apart from the joints'):
    # the first of each kind is there, a joint's NaN does not hide the wrench's.
    seen = set()
    for how, payload, line, kind in bad:
        topic = {'js': contract.JOINT_COMMANDS, 'wrench': contract.TIP_WRENCH}.get(
            how, contract.joint_command_topic(payload[0]))
        if (how == 'wrench', kind) not in seen:
            assert f'rejected command on {topic}: {line} (' in output, (line, output)
        seen.add((how == 'wrench', kind))
    assert 'Traceback' not in output


@pytest.mark.parametrize('extra, line', [
    (('-p', 'initial.middle_translation:=0.5'),
     'ctr_model: initial.middle_translation: 0.5 m is outside the limits [-0.1, 0.1] m'),
    (('-p', 'initial.inner_translation:=0.07'),
     'ctr_model: initial.inner_translation: 0.07 m puts the carriage of inner at or in front of the '
     'carriage of middle (0.28 m against 0.3 m behind the base plate)'),
], ids=['outside-limits', 'constraint'])
def test_a_bad_start_exits_2_with_one_line(extra, line, start_process, three_tubes):
    path, _ = three_tubes
    proc = start_process(*NODE, '--ros-args', '--params-file', str(path), *extra)
    assert proc.wait_exit(30.0) == 2
    proc.stop()
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert lines == [line], proc.stderr


@pytest.mark.parametrize('args, problem', [
    (('-p', 'initial.elbow_rotation:=1.0'), 'initial.elbow_rotation: no such joint'),
    (('-p', 'initial_rotation:=1.0', '-p', 'initial.inner_rotation:=2.0'),
     'initial.inner_rotation: 2.0 disagrees with initial_rotation 1.0'),
    (('-p', 'gravity:=[0.0, -9.81]'), 'gravity: expected three values'),
    (('-p', 'tubes.middle.density:=-1.0'), 'tubes.middle.density'),
    (('-p', 'translation_limits:=[-0.1, 0.1]'), 'translation_limits: an N-tube file gives each tube'),
], ids=['unknown-joint', 'start-twice', 'gravity', 'density', 'two-tube-limits'])
def test_a_bad_n_tube_configuration_is_one_line(args, problem, three_tubes):
    path, _ = three_tubes
    found = startup_problem('ctr_model', ['n', '--ros-args', '--params-file', str(path), *args],
                            startup_check)
    assert found is not None and problem in found, found
    assert startup_problem('ctr_model', ['n', '--ros-args', '--params-file', str(path)],
                           startup_check) is None


# --- in process ---------------------------------------------------------------------------------


def test_an_exact_two_tube_prediction_leads_on_to_a_loaded_one_and_back():
    """A wrench on a two-tube file: the general path follows on from the exact path's last
    prediction (a TubeSet's exact Solution records the inner's joints only) and back."""
    from conftest import paper_tubes
    tubes = paper_tubes()
    free = solve(tubes, 7.0, 0.1, previous=solve(tubes, 3.0, 0.03))
    wrench = (0.0, -0.05, 0.0, 0.0, 0.0, 0.0)
    loaded = solve(tubes, 7.0, 0.1, previous=free, wrench=wrench)
    cold = solve(tubes, 7.0, 0.1, wrench=wrench)
    assert (free.path, loaded.path) == ('exact', 'general')
    assert np.max(np.abs(loaded.positions - cold.positions)) <= 1e-9
    back = solve(tubes, 7.0, 0.1, previous=loaded)
    assert back.path == 'exact' and back.distal_twist == free.distal_twist


def test_the_moment_friction_contact_of_n_tubes_is_the_outermost_and_innermost_pair(three_tubes):
    from ctr_model.node import reading_parameters
    from ctr_model.node.joints import JointLayout
    from ctr_model.reading import MomentContact
    _, stack = three_tubes
    layout = JointLayout.of(stack)
    pair = layout.contact_tubes()
    assert (pair.outer, pair.inner) == (stack.tubes[0], stack.tubes[-1])
    joints = (0.0, 0.4, 1.0, 0.0, 0.01, 0.03)
    assert layout.contact_translation(joints) == 0.03
    model = reading_parameters.reading_model(
        {'reading.model': 'moment_friction', 'reading.thresholds': [0.1], 'reading.weights': [1.0]},
        pair, layout.contact_translation(joints))
    assert model.contact == MomentContact.from_tubes(pair, 0.03)


def test_the_bodies_of_n_tubes_run_from_the_plate_to_each_tubes_end(three_tubes):
    from ctr_model import tube_geometry
    _, stack = three_tubes
    translations = (0.0, 0.02, -0.03)
    sol = solve(stack, (0.0, 1.0, 2.0), translations)
    bodies = tube_geometry.tube_bodies(sol)
    assert [b.name for b in bodies] == list(stack.names)
    assert [b.diameter for b in bodies] == [t.outer_diameter for t in stack.tubes]
    for body, d in zip(bodies, translations):
        assert body.s[0] == 0.0 and body.s[-1] == pytest.approx(stack.outer_length + d, abs=1e-12)
    np.testing.assert_allclose(bodies[1].positions[-1], sol.positions[-1], atol=1e-12)   # the tip tube
    colours = tube_geometry.tube_colours(3)
    assert colours[0] == tube_geometry.OUTER_COLOUR and colours[-1] == tube_geometry.INNER_COLOUR
    assert len(set(colours)) == 3 and tube_geometry.tube_colours(2) == (tube_geometry.OUTER_COLOUR,
                                                                        tube_geometry.INNER_COLOUR)
