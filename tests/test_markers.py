"""Tube markers: the MarkerArray encoder against rclpy's serializer, the markers of a solution,
and ``/ctr/model/tubes`` from a model node across processes.

The DDS checks share one model node process (module scope): they only read from it, or
set ``marker_rate`` and put it back.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64
from visualization_msgs.msg import Marker, MarkerArray

from conftest import CONFIG, NodeProcess, RosClient
from ctr_model.node import markers
from ctr_model.mechanics import solve
from ctr_model.params import load_tube_set
from ctr_msgs_py import contract, convert
from test_convert import FRAMES, assert_encodes
from test_model_node import NODE, ModelHarness
from worktree import claim_domain, node_env

TUBES = load_tube_set(CONFIG, 'ctr_model')
TUBE_IDS = {(markers.TUBES_NS, markers.OUTER_ID), (markers.TUBES_NS, markers.INNER_ID)}
ALL_IDS = TUBE_IDS | {(markers.TIP_FRAME_NS, k) for k in range(3)} | {(markers.TWIST_NS, 0)}
MAX_MESSAGE_BYTES = 20_000


# --- the encoder, byte for byte -------------------------------------------------------------


def marker_msg(sec, nsec, frame, spec: convert.MarkerSpec) -> Marker:
    m = Marker()
    m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
    m.header.frame_id = frame
    m.ns, m.id, m.type, m.action = spec.ns, spec.id, spec.type, spec.action
    p, o = m.pose.position, m.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = (float(v) for v in spec.pose)
    m.scale.x, m.scale.y, m.scale.z = (float(v) for v in spec.scale)
    m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in spec.color)
    m.points = [Point(x=float(x), y=float(y), z=float(z))
                for x, y, z in np.asarray(spec.points, dtype=float).reshape(-1, 3)]
    m.text = spec.text
    return m


def _specs(points: int, text: str, ns: str) -> list[convert.MarkerSpec]:
    rng = np.random.default_rng(points)
    return [
        convert.MarkerSpec('', 0, markers.ARROW, markers.DELETEALL),
        convert.MarkerSpec(ns, -7, markers.LINE_STRIP, scale=(2.591e-3, 0.0, 0.0),
                           color=(0.5, 0.25, 1.0, 0.125), points=rng.normal(size=(points, 3))),
        convert.MarkerSpec(ns, 2**31 - 1, markers.TEXT_VIEW_FACING,
                           pose=tuple(rng.normal(size=7)), scale=(0.0, 0.0, 0.01), text=text),
        convert.MarkerSpec('tip_frame', 1, markers.ARROW, points=rng.normal(size=(2, 3))),
    ]


@pytest.mark.parametrize('points', [0, 1, 2, 3, 64])
@pytest.mark.parametrize('frame', FRAMES[:9])
def test_marker_array_matches_rclpy(points, frame):
    text, ns = ('twist 66.4 deg', 'tubes') if points % 2 else ('\u00b0 disk', 'x' * points)
    specs = _specs(points, text, ns)
    encoded = convert.encode_marker_array(1700000000, 123456789, frame, specs)
    msg = MarkerArray(markers=[marker_msg(1700000000, 123456789, frame, s) for s in specs])
    assert_encodes(encoded, msg)


def test_empty_marker_array_matches_rclpy():
    assert_encodes(convert.encode_marker_array(0, 0, '', []), MarkerArray())


@pytest.mark.parametrize('spec, message', [
    (convert.MarkerSpec('a', 0, 4, points=np.zeros((3, 2))), 'points: expected shape (N, 3), got (3, 2)'),
    (convert.MarkerSpec('a\0', 0, 4), 'ns: a ROS string cannot contain NUL characters'),
    (convert.MarkerSpec('a', 0, 9, text='x\0'), 'text: a ROS string cannot contain NUL characters'),
    (convert.MarkerSpec('a', 2**31, 4),
     "marker 'a' 2147483648: 'i' format requires -2147483648 <= number <= 2147483647"),
])
def test_marker_encoder_rejects_bad_input(spec, message):
    with pytest.raises(ValueError) as info:
        convert.encode_marker_array(0, 0, 'f', [spec])
    assert str(info.value) == message


# --- the markers of a solution, in process --------------------------------------------------


def arc_position(path_points: np.ndarray, point: np.ndarray) -> tuple[float, float]:
    """(arc length along the polyline of the point nearest ``point``, its distance), m."""
    a, b = path_points[:-1], path_points[1:]
    ab = b - a
    t = np.clip(np.einsum('ij,ij->i', point - a, ab) / np.einsum('ij,ij->i', ab, ab), 0.0, 1.0)
    nearest = a + t[:, None] * ab
    dist = np.linalg.norm(nearest - point, axis=1)
    k = int(np.argmin(dist))
    lengths = np.concatenate([[0.0], np.cumsum(np.linalg.norm(ab, axis=1))])
    return float(lengths[k] + t[k] * np.linalg.norm(ab[k])), float(dist[k])


def check_bodies(by_id: dict, path_points: np.ndarray, translation: float) -> None:
    """Each tube's body: a line strip as wide as the tube, on the centerline, over the tube."""
    outer, inner = by_id[(markers.TUBES_NS, markers.OUTER_ID)], by_id[(markers.TUBES_NS, markers.INNER_ID)]
    for marker, tube in ((outer, TUBES.outer), (inner, TUBES.inner)):
        assert marker.type == markers.LINE_STRIP
        assert abs(marker.scale.x - tube.outer_diameter) <= 0.05 * tube.outer_diameter
        assert marker.color.a > 0.0
        for p in marker.points:
            assert arc_position(path_points, np.array([p.x, p.y, p.z]))[1] <= 1e-9
    assert outer.color != inner.color
    ends = {}
    for name, marker in (('outer', outer), ('inner', inner)):
        first = marker.points[0]
        last = marker.points[-1]
        ends[name] = (arc_position(path_points, np.array([first.x, first.y, first.z]))[0],
                      arc_position(path_points, np.array([last.x, last.y, last.z]))[0])
    l1, l2 = TUBES.outer.length, TUBES.inner.length
    tol = 1e-5   # the polyline's arc length against the true one
    assert ends['outer'][0] == pytest.approx(0.0, abs=tol)
    assert ends['outer'][1] == pytest.approx(min(l1, l1 + max(translation, 0.0)), abs=tol)
    assert ends['inner'][1] == pytest.approx(l1 + translation, abs=tol)
    assert ends['inner'][0] == pytest.approx(max(0.0, l1 + translation - l2), abs=tol)


def _as_msgs(specs) -> dict:
    return {(s.ns, s.id): marker_msg(0, 0, 'ctr_base', s) for s in specs}


@pytest.mark.parametrize('translation', [0.02, 0.0, -0.05])
def test_marker_specs_follow_the_centerline(translation):
    sol = solve(TUBES, 1.3, translation)
    specs = markers.marker_specs(sol, TUBES, disk_reading=1.2)
    by_id = _as_msgs(specs)
    assert set(by_id) == ALL_IDS and len(specs) == len(ALL_IDS)
    check_bodies(by_id, sol.positions, translation)
    text = by_id[(markers.TWIST_NS, 0)].text
    assert text == f'twist {math.degrees(sol.distal_twist):.1f} deg, disk {math.degrees(1.2):.1f} deg'
    # The tip frame: three arrows from the tip along the columns of its rotation.
    tip = sol.positions[-1]
    axes = []
    for k in range(3):
        start, end = (np.array([p.x, p.y, p.z]) for p in by_id[(markers.TIP_FRAME_NS, k)].points)
        np.testing.assert_allclose(start, tip, atol=1e-15)
        axes.append((end - start) / np.linalg.norm(end - start))
    axes = np.array(axes).T
    np.testing.assert_allclose(axes.T @ axes, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(axes, markers._rotation(sol.quaternions[-1]), atol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0)


def test_marker_specs_clear_and_stay_small_at_any_sample_count():
    sol = solve(TUBES, 2.0, 0.1, samples=5000)
    specs = markers.marker_specs(sol, TUBES, clear=True)
    assert (specs[0].action, specs[0].ns) == (markers.DELETEALL, '')
    assert all(len(s.points) <= markers.MAX_BODY_POINTS for s in specs)
    assert 'disk' not in specs[-1].text
    data = convert.encode_marker_array(1, 2, 'ctr_base', specs)
    assert len(data) < MAX_MESSAGE_BYTES
    check_bodies(_as_msgs(specs[1:]), sol.positions, 0.1)


# --- /ctr/model/tubes across processes ------------------------------------------------------


@pytest.fixture(scope='module')
def node():
    """One model node for the module's read-only checks, with markers and disk readings
    collected (the raw marker messages too)."""
    with claim_domain() as domain:
        env = node_env(ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        proc = NodeProcess([*NODE, '--ros-args', '--params-file', str(CONFIG),
                            '-p', 'diagnostics_period:=0.2'], env=env)
        client = RosClient(domain)
        try:
            m = ModelHarness(client, proc)
            m.tubes = client.collect(MarkerArray, contract.MODEL_TUBES)
            m.tubes_raw = client.collect(MarkerArray, contract.MODEL_TUBES, raw=True)
            m.readings = client.collect(Float64, contract.MODEL_DISK_READING)
            m.wait_ready()
            assert client.wait_for(lambda: client.node.count_publishers(contract.MODEL_TUBES) > 0)
            yield m
        finally:
            client.close()
            proc.stop()


def wait_markers(m, stamp, timeout=10.0) -> MarkerArray:
    """The first marker message with this stamp (sec, nanosec)."""
    found = []

    def done():
        found[:] = [a for a in m.tubes if a.markers
                    and (a.markers[-1].header.stamp.sec, a.markers[-1].header.stamp.nanosec) == stamp]
        return bool(found)
    assert m.client.wait_for(done, timeout), f'no markers for stamp {stamp}'
    return found[0]


def test_tubes_topic_draws_each_tube_along_the_centerline(node):
    m = node
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (1.3, 0.02))
    _, path, _ = m.wait_prediction(1.3, 0.02, stamp)
    array = wait_markers(m, stamp)
    assert {(mk.ns, mk.id) for mk in array.markers if mk.action == markers.ADD} == ALL_IDS
    assert all(mk.header.frame_id == 'ctr_base' for mk in array.markers)
    by_id = {(mk.ns, mk.id): mk for mk in array.markers if mk.action == markers.ADD}
    centerline = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                           for p in path.poses])
    check_bodies(by_id, centerline, 0.02)   # the inner tube 20 mm past the outer's end
    twist = solve(TUBES, 1.3, 0.02).distal_twist
    assert by_id[(markers.TWIST_NS, 0)].text == f'twist {math.degrees(twist):.1f} deg'
    assert m.client.wait_for(lambda: len(m.tubes_raw) >= len(m.tubes))
    assert max(len(raw) for raw in m.tubes_raw) < MAX_MESSAGE_BYTES
    # One disk reading per prediction; with reading.model none it is the elastic twist.
    m.wait_twist(twist)
    assert m.client.wait_for(lambda: any(abs(r.data - twist) <= 1e-12 for r in m.readings))


def test_markers_are_rate_limited_and_the_last_prediction_is_drawn(node):
    m = node
    assert m.set_parameters(marker_rate=2.0)[0].successful
    try:
        before = len(m.tubes)
        m.mark()
        for i in range(20):   # one prediction after the other
            stamp = m.send_joint_state(contract.JOINT_NAMES, (0.05 * i, 0.0))
            m.wait_prediction(0.05 * i, 0.0, stamp)
        last = wait_markers(m, stamp)     # the trailing publish
        assert m.tubes[-1] is last
        drawn = [a for a in m.tubes[before:] if a.markers]
        predicted = len(m.joints) - m._mark['joints']
        assert len(drawn) < predicted
        assert all(mk.action == markers.ADD for a in drawn for mk in a.markers)
    finally:
        assert m.set_parameters(marker_rate=30.0)[0].successful


def test_marker_rate_zero_draws_nothing_and_bad_rates_are_refused(node):
    m = node
    (result,) = m.set_parameters(marker_rate=-1.0)
    assert not result.successful
    assert result.reason == 'Parameter marker_rate out of range Min: 0.0, Max: 1000.0, value: -1.0'
    assert m.get_parameters('marker_rate') == {'marker_rate': 30.0}
    assert m.set_parameters(marker_rate=0.0)[0].successful
    try:
        drawn = m.wait_status(lambda v: 'markers_published' in v)['markers_published']
        m.mark()
        stamp = m.send_joint_state(contract.JOINT_NAMES, (0.4, 0.0))
        m.wait_prediction(0.4, 0.0, stamp)
        values = m.wait_status(lambda v: v.get('rotation') == '0.4')
        assert values['markers_published'] == drawn
    finally:
        assert m.set_parameters(marker_rate=30.0)[0].successful


def test_a_change_of_the_tubes_clears_the_markers_first(node):
    m = node
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (0.9, 0.0))
    m.wait_prediction(0.9, 0.0, stamp)
    array = wait_markers(m, stamp)
    assert all(mk.action == markers.ADD for mk in array.markers)
    before = len(m.tubes)
    (result,) = m.set_parameters(**{'tubes.inner.outer_diameter': 1.2e-3})
    assert result.successful, result.reason
    try:
        assert m.client.wait_for(lambda: len(m.tubes) > before)
        first = m.tubes[before].markers
        assert (first[0].action, first[0].ns) == (markers.DELETEALL, '')
        by_id = {(mk.ns, mk.id): mk for mk in first[1:]}
        assert by_id[(markers.TUBES_NS, markers.INNER_ID)].scale.x == 1.2e-3
        m.mark()
        stamp = m.send_joint_state(contract.JOINT_NAMES, (1.0, 0.0))
        m.wait_prediction(1.0, 0.0, stamp)
        assert all(mk.action == markers.ADD for mk in wait_markers(m, stamp).markers)
    finally:
        assert m.set_parameters(**{'tubes.inner.outer_diameter': TUBES.inner.outer_diameter})[0].successful


def test_raw_marker_message_decodes_as_sent(node):
    # Its own prediction: the markers of the node's start may have gone out before the raw
    # subscription matched (volatile), and other tests' commands need not have run first.
    m = node
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (0.77, 0.0))
    m.wait_prediction(0.77, 0.0, stamp)
    sent = wait_markers(m, stamp)
    raw = []

    def arrived():
        raw[:] = [msg for msg in (deserialize_message(b, MarkerArray) for b in list(m.tubes_raw))
                  if msg.markers and (msg.markers[-1].header.stamp.sec,
                                      msg.markers[-1].header.stamp.nanosec) == stamp]
        return bool(raw)
    assert m.client.wait_for(arrived)
    msg = raw[0]
    assert msg.markers and msg.markers[-1].ns == markers.TWIST_NS
    assert msg == sent


def test_reset_history_without_a_reading_model(node):
    from std_srvs.srv import Trigger

    response = node.call(Trigger, 'reset_history', Trigger.Request())
    assert response.success
    assert response.message == ('reading.model is none: the disk reading is the elastic twist, '
                                'there is no history to relax')
    assert node.wait_status(lambda v: 'reading_model' in v)['reading_model'] == 'none'


def test_a_command_that_does_not_decode_is_rejected(node):
    m = node
    before = int(m.wait_status(lambda v: 'commands_rejected' in v)['commands_rejected'])
    data = convert.encode_joint_state(1, 2, contract.JOINT_NAMES, (0.5, 0.01))
    m.pub_joint.publish(data[:40])
    values = m.wait_status(lambda v: int(v['commands_rejected']) == before + 1)
    assert values['last_rejection'] == ('/ctr/joint_commands: cannot read the command (JointState: '
                                        'cannot decode (a string runs past the end of the data))')
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (0.2, 0.0))
    m.wait_prediction(0.2, 0.0, stamp)
