"""Recorder node and bag reading helpers, across processes over real DDS; the loss
accounting (``ctr_rig_driver.bag.loss``) without DDS.

Every node test starts ``python -m ctr_rig_driver.nodes.recorder`` in its own ROS domain,
publishes from the test process once the recorder has subscribed (polled, no fixed
sleeps), stops it with a signal and reads the bag back with rosbags.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
import signal
import time

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
import numpy as np
import pytest
from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
import yaml

from conftest import wait_for
from ctr_rig_driver.analysis import report, statistics
from ctr_rig_driver.bag import read as bagio
from ctr_rig_driver.bag.loss import (SEQUENCE_UNSUPPORTED, TopicTally, recording_entry,
                                     total_lost)
from ctr_rig_driver.bag.write import import_message_class
from ctr_rig_driver.sim.parameters import PlantParameters
from ctr_rig_driver.sim.plant import RigPlant
from test_analyze import protocol, write_protocol_bag

RECORDER = ('-m', 'ctr_rig_driver.nodes.recorder')
QOS = QoSProfile(depth=1000)  # deep enough that a 1 kHz burst never overwrites unacked samples
SIGKILL_LOSS_S = 0.25         # what a SIGKILL of the recorder may lose (docs/guarantees.md)


def start_recorder(start_process, output: Path, **params):
    args = [*RECORDER, '--ros-args', '-p', f'output:={output}', '-p', 'status_period:=0.0']
    for name, value in params.items():
        args += ['-p', f'{name}:={value}']
    return start_process(*args)


def wait_subscribed(ros_client, publisher, recorder, timeout=10.0) -> None:
    """Wait until the recorder has discovered the topic and subscribed to it."""
    ok = ros_client.wait_for(
        lambda: publisher.get_subscription_count() > 0 or not recorder.alive(), timeout)
    assert ok and recorder.alive(), (
        f'recorder did not subscribe: exit {recorder.stop()}, stderr {recorder.stderr}')


def publish_paced(publisher, messages, rate_hz: float) -> None:
    """Publish ``messages`` at ``rate_hz`` (deadline based, so pacing errors don't add up)."""
    start = time.monotonic()
    for i, msg in enumerate(messages):
        publisher.publish(msg)
        delay = start + (i + 1) / rate_hz - time.monotonic()
        if delay > 0:
            time.sleep(delay)


def all_acked(publisher) -> bool:
    return publisher.wait_for_all_acked(Duration(seconds=5.0))


def summary_lines(stdout: str) -> list[str]:
    return [line for line in stdout.splitlines() if line.startswith('recorder: wrote')]


def test_records_every_float64_in_order_and_stops_cleanly_on_sigint(
        start_process, ros_client, tmp_path):
    out = tmp_path / 'bag'
    recorder = start_recorder(start_process, out)
    pub = ros_client.node.create_publisher(Float64, '/ctr/value', QOS)
    wait_subscribed(ros_client, pub, recorder)

    n = 2000
    started = time.time()
    publish_paced(pub, (Float64(data=float(i)) for i in range(n)), 1000.0)
    assert all_acked(pub)
    acked = time.time()
    assert recorder.stop(signal.SIGINT) == 0, recorder.stderr
    assert 'Traceback' not in recorder.stderr
    [line] = summary_lines(recorder.stdout)
    assert '/ctr/value: 2000' in line and ', 0 lost;' in line

    bag = bagio.read_bag(out)
    t_s, values = bagio.float64_series(bag, '/ctr/value')
    assert len(values) == n
    np.testing.assert_array_equal(values, np.arange(n, dtype=float))
    assert np.all(np.diff(t_s) >= 0)
    # log times are the real receive times: between the first publish and the last ack,
    # and at least the paced duration apart (2 s at 1 kHz)
    assert started - 0.01 <= t_s[0] and t_s[-1] <= acked + 0.01
    assert t_s[-1] - t_s[0] >= (n - 1) / 1000.0 - 0.01
    # what the recording received and missed, as summary.json reports it
    assert bagio.recording(out) == {'/ctr/value': {'received': n, 'lost': 0}}

    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == n
    [entry] = meta['topics_with_message_count']
    assert entry['message_count'] == n
    assert entry['topic_metadata']['name'] == '/ctr/value'
    assert entry['topic_metadata']['type'] == 'std_msgs/msg/Float64'
    assert entry['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    [qos] = entry['topic_metadata']['offered_qos_profiles']
    assert qos['reliability'] == 'reliable' and qos['durability'] == 'volatile'
    assert bagio.topic_counts(out) == {'/ctr/value': n}
    assert bagio.topic_types(out) == {'/ctr/value': 'std_msgs/msg/Float64'}

    # The MCAP itself carries definition and QoS: what `ros2 bag play` needs.
    with Reader(out) as reader:
        [conn] = reader.connections
        assert conn.msgdef.data.strip() == 'float64 data'
        assert conn.ext.offered_qos_profiles[0].reliability.name == 'RELIABLE'


def test_several_topics_and_sigterm(start_process, ros_client, tmp_path):
    out = tmp_path / 'bag'
    recorder = start_recorder(start_process, out)
    node = ros_client.node
    pubs = {
        '/ctr/value': node.create_publisher(Float64, '/ctr/value', QOS),
        '/ctr/joint_states': node.create_publisher(JointState, '/ctr/joint_states', QOS),
        '/ctr/tip_path': node.create_publisher(PathMsg, '/ctr/tip_path', QOS),
    }
    for pub in pubs.values():
        wait_subscribed(ros_client, pub, recorder)

    n = 300
    start = time.monotonic()
    for i in range(n):
        pubs['/ctr/value'].publish(Float64(data=0.5 * i))
        js = JointState(name=['rotation', 'translation'],
                        position=[0.01 * i, -0.001 * i], velocity=[1.0, 2.0])
        js.header.stamp.sec, js.header.stamp.nanosec = 100 + i, 250_000_000
        pubs['/ctr/joint_states'].publish(js)
        if i % 10 == 0:
            path = PathMsg()
            path.header.frame_id = 'base'
            for k in range(5):
                pose = PoseStamped()
                pose.pose.position.z = 0.01 * k + i
                pose.pose.orientation.w = 1.0
                path.poses.append(pose)
            pubs['/ctr/tip_path'].publish(path)
        delay = start + (i + 1) / 500.0 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    assert all(all_acked(pub) for pub in pubs.values())
    assert recorder.stop(signal.SIGTERM) == 0, recorder.stderr
    [line] = summary_lines(recorder.stdout)
    assert all(f'{t}: ' in line for t in pubs)

    counts = {'/ctr/value': n, '/ctr/joint_states': n, '/ctr/tip_path': n // 10}
    assert bagio.topic_counts(out) == counts
    assert bagio.topic_types(out) == {
        '/ctr/value': 'std_msgs/msg/Float64',
        '/ctr/joint_states': 'sensor_msgs/msg/JointState',
        '/ctr/tip_path': 'nav_msgs/msg/Path',
    }
    bag = bagio.read_bag(out)
    assert {t: len(v) for t, v in bag.items()} == counts

    _, values = bagio.float64_series(bag, '/ctr/value')
    np.testing.assert_array_equal(values, 0.5 * np.arange(n))
    t_s, pos = bagio.joint_state_series(bag, '/ctr/joint_states', ['translation', 'rotation'])
    assert pos.shape == (n, 2)
    np.testing.assert_allclose(pos[:, 0], -0.001 * np.arange(n))
    np.testing.assert_allclose(pos[:, 1], 0.01 * np.arange(n))
    t_hdr, _ = bagio.joint_state_series(bag, '/ctr/joint_states', ['rotation'],
                                        use_header_stamp=True)
    np.testing.assert_allclose(t_hdr, 100.25 + np.arange(n))
    _, missing = bagio.joint_state_series(bag, '/ctr/joint_states', ['no_such_joint'])
    assert np.isnan(missing).all()

    paths = [m for _, m in bag['/ctr/tip_path']]
    assert [len(p.poses) for p in paths] == [5] * (n // 10)
    assert paths[3].header.frame_id == 'base'
    assert math.isclose(paths[3].poses[4].pose.position.z, 30.04)


def test_the_recorder_says_how_many_publishers_it_has_matched(start_process, ros_client, tmp_path):
    from std_srvs.srv import Trigger

    recorder = start_recorder(start_process, tmp_path / 'bag')
    first = ros_client.node.create_publisher(Float64, '/ctr/value', QOS)
    wait_subscribed(ros_client, first, recorder)
    ros_client.node.create_publisher(Float64, '/ctr/value', QOS)
    client = ros_client.node.create_client(Trigger, '/ctr_recorder/matched')
    assert ros_client.wait_for(client.service_is_ready)
    answers = []

    def matched_both() -> bool:
        future = client.call_async(Trigger.Request())
        assert ros_client.wait_for(future.done), 'the recorder did not answer'
        answers.append(future.result())
        return json.loads(answers[-1].message) == {'/ctr/value': 2}
    assert ros_client.wait_for(matched_both), answers[-1]
    assert answers[-1].success
    assert recorder.stop() == 0


def test_regex_selects_topics(start_process, ros_client, tmp_path):
    out = tmp_path / 'bag'
    recorder = start_recorder(start_process, out, topic_regex='^/ctr/keep')
    keep = ros_client.node.create_publisher(Float64, '/ctr/keep', QOS)
    drop = ros_client.node.create_publisher(Float64, '/ctr/drop', QOS)
    wait_subscribed(ros_client, keep, recorder)
    # A topic announced after /ctr/drop: once the recorder took it, its discovery had
    # /ctr/drop in view too (one participant's endpoints are announced in order).
    probe = ros_client.node.create_publisher(Float64, '/ctr/keep_probe', QOS)
    wait_subscribed(ros_client, probe, recorder)
    assert drop.get_subscription_count() == 0
    for i in range(20):
        keep.publish(Float64(data=float(i)))
        drop.publish(Float64(data=-1.0))
    assert all_acked(keep)
    assert recorder.stop(signal.SIGINT) == 0, recorder.stderr
    assert bagio.topic_counts(out) == {'/ctr/keep': 20, '/ctr/keep_probe': 0}


def test_topics_list_overrides_regex(start_process, ros_client, tmp_path):
    out = tmp_path / 'bag'
    recorder = start_recorder(start_process, out, topics='[/ctr/a, plain/b]')
    a = ros_client.node.create_publisher(Float64, '/ctr/a', QOS)
    b = ros_client.node.create_publisher(Float64, '/plain/b', QOS)  # outside the default regex
    c = ros_client.node.create_publisher(Float64, '/ctr/c', QOS)  # inside it, but not listed
    wait_subscribed(ros_client, a, recorder)
    wait_subscribed(ros_client, b, recorder)
    assert c.get_subscription_count() == 0
    for i in range(10):
        for pub in (a, b, c):
            pub.publish(Float64(data=float(i)))
    assert all_acked(a) and all_acked(b)
    assert recorder.stop(signal.SIGINT) == 0, recorder.stderr
    assert bagio.topic_counts(out) == {'/ctr/a': 10, '/plain/b': 10}


def test_existing_output_folder_is_refused_and_untouched(start_process, tmp_path):
    out = tmp_path / 'bag'
    out.mkdir()
    (out / 'keep.txt').write_text('previous run')
    recorder = start_recorder(start_process, out)
    recorder.wait_exit()
    assert recorder.stop() == 2
    expected = f'ctr_recorder: output: folder {out} already exists; choose another'
    assert recorder.stderr.strip() == expected
    assert 'Traceback' not in recorder.stderr
    assert sorted(p.name for p in out.iterdir()) == ['keep.txt']
    assert (out / 'keep.txt').read_text() == 'previous run'


@pytest.mark.parametrize(('params', 'name'), [
    ({'topic_regex': "'^/ctr/(unclosed'"}, 'topic_regex'),
    ({'flush_period': -1.0}, 'flush_period'),
    ({'log_time': 'wall'}, 'log_time'),
])
def test_bad_parameter_exits_2_with_one_line(start_process, tmp_path, params, name):
    out = tmp_path / 'bag'
    recorder = start_recorder(start_process, out, **params)
    recorder.wait_exit()
    assert recorder.stop() == 2
    [line] = recorder.stderr.strip().splitlines()
    assert line.startswith(f'ctr_recorder: {name}: ')
    assert 'Traceback' not in recorder.stderr
    assert not out.exists()


def _wait_flushed(out: Path, topic: str, count: int, timeout: float = 5.0) -> bool:
    def flushed():
        try:
            return len(bagio.scan_mcap(out).messages.get(topic, [])) >= count
        except (OSError, ValueError):   # not created yet / header not flushed yet
            return False
    return wait_for(flushed, timeout, interval=0.05)


def test_sigkill_loses_at_most_the_last_quarter_second(start_process, ros_client, tmp_path):
    out = tmp_path / 'bag'
    recorder = start_recorder(start_process, out)             # the default flush_period
    pub = ros_client.node.create_publisher(Float64, '/ctr/value', QOS)
    wait_subscribed(ros_client, pub, recorder)

    first = 1000
    publish_paced(pub, (Float64(data=float(i)) for i in range(first)), 1000.0)
    assert all_acked(pub)
    assert _wait_flushed(out, '/ctr/value', first)  # within a flush period or two
    more = 500
    publish_paced(pub, (Float64(data=float(i)) for i in range(first, first + more)), 1000.0)
    assert recorder.stop(signal.SIGKILL) == -signal.SIGKILL

    assert not (out / 'metadata.yaml').exists()
    with pytest.raises(FileNotFoundError, match='metadata'):  # strict readers need it
        with AnyReader([out]):
            pass
    scan = bagio.scan_mcap(out)
    assert not scan.complete and scan.chunks >= 1
    assert scan.types == {'/ctr/value': 'std_msgs/msg/Float64'}
    _, values = bagio.float64_series(scan.messages, '/ctr/value')
    # What survived is a gap-free prefix; at most the last 0.25 s of the burst is lost
    # (250 messages at 1 kHz: one flush period and what DDS/rclpy still held).
    np.testing.assert_array_equal(values, np.arange(len(values), dtype=float))
    print(f'SIGKILL: {len(values)} of {first + more} readable, {scan.unread_bytes} B tail unread')
    assert first <= len(values) <= first + more
    assert first + more - len(values) <= SIGKILL_LOSS_S * 1000.0, \
        f'lost {first + more - len(values)}'


def test_sigkill_without_periodic_flush_loses_the_open_chunk(start_process, ros_client, tmp_path):
    """rosbags alone writes a chunk only past 1 MiB: a short run killed leaves no messages.

    Not even the MCAP header: it sits in the file object's buffer, so the file is empty.
    """
    out = tmp_path / 'bag'
    recorder = start_recorder(start_process, out, flush_period=0.0)
    pub = ros_client.node.create_publisher(Float64, '/ctr/value', QOS)
    wait_subscribed(ros_client, pub, recorder)
    for i in range(200):
        pub.publish(Float64(data=float(i)))
    assert all_acked(pub)
    assert recorder.stop(signal.SIGKILL) == -signal.SIGKILL
    assert (out / 'bag.mcap').stat().st_size == 0
    scan = bagio.scan_mcap(out)
    assert scan.chunks == 0
    assert scan.messages == {}


def test_qos_conversion_matches_rosbag2_yaml():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    from ctr_rig_driver.bag.write import to_rosbags_qos

    qos = to_rosbags_qos(QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
                                    durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                    deadline=Duration(seconds=1, nanoseconds=5)))
    assert qos.depth == 7
    assert qos.reliability.name == 'BEST_EFFORT'
    assert qos.durability.name == 'TRANSIENT_LOCAL'
    assert qos.history.name == 'KEEP_LAST'
    assert (qos.deadline.sec, qos.deadline.nsec) == (1, 5)


# --------------------------------------------------------------------------- what was missed

A, B = (1,) * 16, (2,) * 16          # two publishers' endpoint GIDs


def feed(tally: TopicTally, sequences, publishers=(A,)) -> int:
    """Feed publication sequence numbers (one batch each); the messages found lost."""
    lost = 0
    for seq in sequences:
        lost += tally.on_message(seq, lambda: publishers)
        tally.on_batch(1, 0.0)
    return lost


def test_a_single_publishers_sequence_gaps_are_counted_exactly():
    tally = TopicTally(depth=1000, publishers=frozenset([A]))
    assert feed(tally, [5, 6, 7]) == 0                  # numbering starts wherever it matched
    assert feed(tally, [10, 11, 20]) == 2 + 8
    assert tally.entry() == {'received': 6, 'lost': 10, 'exact': True} and tally.exact


def test_a_restarted_publisher_is_a_new_count_not_a_loss():
    tally = TopicTally(depth=1000, publishers=frozenset([A]))
    feed(tally, range(1, 501))
    # the node restarts: its new writer numbers from 1 again (or from whatever it had
    # sent before the recorder matched it), with another GID
    assert feed(tally, [3, 4, 5], publishers=(B,)) == 0
    assert feed(tally, [9], publishers=(B,)) == 3        # a gap of the new publisher
    # a new publisher whose numbers happen to be higher than the old one's: no loss
    tally2 = TopicTally(depth=1000, publishers=frozenset([A]))
    feed(tally2, [1, 2])
    assert feed(tally2, [40, 41], publishers=(B,)) == 0 and tally2.lost == 0
    # a restarted node that matches late: its first number taken is not 1, and not a loss
    late = TopicTally(depth=1000, publishers=frozenset([A]))
    feed(late, [1, 2, 3])
    assert feed(late, [7, 8, 9], publishers=(B,)) == 0
    assert late.entry() == {'received': 6, 'lost': 0, 'exact': True}
    # the restarted writer's own gap is then counted, against its GID
    assert feed(late, [12], publishers=(B,)) == 2 and late.lost == 2 and late.exact


def test_a_number_going_back_with_only_the_counted_publisher_in_the_graph_is_unknown():
    # not the same writer (a writer's numbers only grow), yet the graph shows no other:
    # the new writer's earlier messages cannot be accounted for
    tally = TopicTally(depth=1000, publishers=frozenset([A]))
    assert feed(tally, [7, 8, 2, 3]) == 0
    assert tally.lost is None and not tally.exact
    assert tally.entry() == {
        'received': 4, 'lost': None, 'exact': False,
        'reason': 'publication sequence number 2 after 8 while the graph shows only the '
                  'publisher counted: from a writer the graph does not show'}


@pytest.mark.parametrize('remembered', [frozenset(), frozenset([A])],
                         ids=['none-remembered', 'one-remembered'])
def test_the_end_of_a_run_a_gap_after_the_publisher_left_is_unknown_never_0(remembered):
    # the runner stops the nodes first and the recorder drains after them: the graph is
    # empty when the last messages are taken
    gap = TopicTally(depth=1000, publishers=remembered)
    assert feed(gap, [1, 2, 3]) == 0
    assert feed(gap, [50], publishers=()) == 0
    assert gap.entry() == {
        'received': 4, 'lost': None, 'exact': False,
        'reason': 'publication sequence number 50 after 3 with no publisher in the graph '
                  '(it had left)'}
    assert gap.lost is None and gap.reason.startswith('publication sequence number 50')
    # and it stays unknown: later numbers cannot make it exact again
    feed(gap, [51, 52], publishers=())
    assert gap.lost is None and not gap.exact
    # without a gap the graph is never asked and the count stays exact
    whole = TopicTally(depth=1000, publishers=remembered)
    assert feed(whole, [1, 2, 3, 4, 5], publishers=()) == 0
    assert whole.entry() == {'received': 5, 'lost': 0, 'exact': True}


def test_a_jump_with_only_a_publisher_seen_before_in_the_graph_is_unknown():
    tally = TopicTally(depth=1000, publishers=frozenset([A]))
    feed(tally, [1, 2])
    feed(tally, [1, 2], publishers=(B,))        # A restarted as B: a new count
    assert tally.lost == 0 and tally.exact
    assert feed(tally, [9], publishers=(A,)) == 0   # B gone, only the old A's GID shows
    assert tally.lost is None and not tally.exact
    assert 'only a publisher seen before, not the one counted' in tally.reason


def test_the_unsupported_sequence_number_sentinel_is_no_number_never_exact():
    # rclpy hands on rmw's UINT64_MAX where the middleware does not number publications
    tally = TopicTally(depth=10, publishers=frozenset([A]))
    for _ in range(3):
        tally.on_message(SEQUENCE_UNSUPPORTED, lambda: (A,))
    tally.on_batch(3, 0.0)
    assert tally.unnumbered and not tally.exact
    assert tally.entry() == {'received': 3, 'lost': 0, 'exact': False}   # from the events
    tally.on_lost_event(2)
    assert tally.lost == 2
    tally.on_batch(10, 0.0)                     # the history filled: overwrites unseen
    assert tally.entry() == {
        'received': 3, 'lost': None, 'exact': False,
        'reason': 'no publication sequence numbers and a take found the history full: '
                  'keep-last overwrites are not reported by the message-lost event'}
    assert SEQUENCE_UNSUPPORTED == 2**64 - 1


def test_several_publishers_count_lost_events_or_say_unknown():
    tally = TopicTally(depth=10, publishers=frozenset([A, B]))
    assert feed(tally, [1, 1, 2, 2, 5, 3], publishers=(A, B)) == 0   # interleaved: no gaps
    assert not tally.exact and tally.lost == 0
    tally.on_lost_event(3)
    assert tally.lost == 3
    tally.on_batch(10, 0.2)                 # a take found the history full: overwrites unseen
    assert tally.lost is None and tally.entry() == {
        'received': 6, 'lost': None, 'exact': False,
        'reason': 'several publishers (interleaved sequence numbers) and a take found the '
                  'history full: keep-last overwrites are not reported by the message-lost event'}
    # a gap counted while the topic had one publisher stays counted
    early = TopicTally(depth=10, publishers=frozenset([A]))
    feed(early, [1, 2, 4])
    feed(early, [1, 5], publishers=(A, B))
    assert early.lost == 1 and not early.exact


def test_a_first_take_that_found_the_history_full_makes_the_loss_unknown():
    tally = TopicTally(depth=10, publishers=frozenset([A]))
    for seq in range(20, 30):
        tally.on_message(seq, lambda: (A,))
    tally.on_batch(10, 0.1)                 # what came before seq 20 may have been overwritten
    assert tally.lost is None
    from_one = TopicTally(depth=10, publishers=frozenset([A]))
    for seq in range(1, 11):                # ... unless it starts at the publisher's first
        from_one.on_message(seq, lambda: (A,))
    from_one.on_batch(10, 0.1)
    assert from_one.lost == 0
    steady = TopicTally(depth=10, publishers=frozenset([A]))
    feed(steady, [1])
    for seq in range(2, 12):
        steady.on_message(seq, lambda: (A,))
    steady.on_batch(10, 0.1)                # later: the numbers tell exactly
    assert steady.lost == 0 and steady.largest_backlog == 10


def test_without_sequence_numbers_the_loss_comes_from_events():
    tally = TopicTally(depth=100)
    for _ in range(3):
        tally.on_message(None, lambda: ())
    tally.on_batch(3, 0.0)
    assert tally.lost == 0 and not tally.exact
    tally.on_lost_event(2)
    assert tally.lost == 2


def test_recording_totals_and_the_line_analyze_prints():
    complete = {'/a': {'received': 10, 'lost': 0}, '/b': {'received': 5, 'lost': 0}}
    gap = {'/a': {'received': 7, 'lost': 3}, '/b': {'received': 5, 'lost': 0}}
    unknown = {'/a': {'received': 10, 'lost': None}, '/b': {'received': 5, 'lost': 0}}
    assert total_lost(complete) == 0 and total_lost(gap) == 3 and total_lost(unknown) is None
    assert statistics.recording_total(complete) == {
        'received': 15, 'lost': 0, 'complete': True, 'lost_on': {}, 'unknown_on': {}}
    assert statistics.recording_total(gap) == {
        'received': 12, 'lost': 3, 'complete': False, 'lost_on': {'/a': 3}, 'unknown_on': {}}
    assert statistics.recording_total(unknown)['complete'] is None
    left = {'/a': {'received': 10, 'lost': None, 'reason': 'publication sequence number 9 '
                   'after 3 with no publisher in the graph (it had left)'},
            '/b': {'received': 5, 'lost': 0}}
    assert report.recording_line(statistics.recording_total(left)) == (
        'recording: 15 messages, lost unknown on /a (publication sequence number 9 after 3 '
        'with no publisher in the graph (it had left))')
    assert report.recording_line(statistics.recording_total(complete)) == \
        'recording: 15 messages, 0 lost'
    assert report.recording_line(statistics.recording_total(gap)) == \
        'recording: INCOMPLETE: 3 messages lost (/a 3); 12 recorded'
    assert report.recording_line(statistics.recording_total(unknown)).startswith(
        'recording: 15 messages, lost unknown')
    tallies = {'/b': TopicTally(depth=5), '/a': TopicTally(depth=5)}
    assert list(recording_entry(tallies)) == ['/a', '/b']


def test_a_bag_another_tool_recorded_says_lost_unknown(tmp_path):
    bag = write_protocol_bag(tmp_path / 'bag', protocol(90.0))     # rosbags' Writer, as ros2 bag
    recording = bagio.recording(bag)
    assert recording and all(e['lost'] is None for e in recording.values())
    assert recording == {t: {'received': n, 'lost': None}
                         for t, n in bagio.topic_counts(bag).items()}
    assert bagio.recorder_accounting(bag) is None
    assert 'lost unknown' in report.recording_line(statistics.recording_total(recording))
    assert bagio.recording(tmp_path / 'no_such_bag') is None


def test_messages_dropped_on_purpose_are_counted_exactly_per_topic_in_summary_json(
        start_process, ros_client, tmp_path):
    """An experiment replayed into a recorder whose history holds only 50 messages, plus a
    burst on one topic that overruns it: summary.json says exactly what is missing."""
    source = write_protocol_bag(tmp_path / 'source', protocol(30.0), RigPlant(PlantParameters(
        hysteresis_width=0.0, friction_noise=0.0, rotation_rate=20.0)))
    with Reader(source) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        replay = [(c.topic, bytes(raw)) for c, _, raw in reader.messages()]
    burst_topic = '/ctr/burst'
    out = tmp_path / 'run' / 'bag'
    recorder = start_recorder(start_process, out, qos_depth=50)
    node = ros_client.node
    pubs = {topic: node.create_publisher(import_message_class(msgtype), topic, QOS)
            for topic, msgtype in types.items()}
    pubs[burst_topic] = node.create_publisher(Float64, burst_topic, QOS)
    for pub in pubs.values():
        wait_subscribed(ros_client, pub, recorder)
    published = {topic: 0 for topic in pubs}
    # the burst topic's first message reaches the file before the burst (its first take
    # must not find the history full: what came before it could not be counted)
    pubs[burst_topic].publish(Float64(data=-1.0))
    published[burst_topic] += 1
    assert _wait_flushed(out, burst_topic, 1)
    start = time.monotonic()
    for i, (topic, raw) in enumerate(replay):        # the experiment, at 500 Hz
        pubs[topic].publish(raw)
        published[topic] += 1
        delay = start + (i + 1) / 500.0 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    for i in range(5000):                            # as fast as the test can publish
        pubs[burst_topic].publish(Float64(data=float(i)))
    published[burst_topic] += 5000
    assert all(all_acked(pub) for pub in pubs.values())
    assert recorder.stop(signal.SIGINT) == 0, recorder.stderr
    assert '[WARN]' in recorder.stderr and f'{burst_topic}: ' in recorder.stderr
    warnings = [line for line in recorder.stderr.splitlines() if 'the bag is incomplete' in line]
    assert len({line.split(': ')[1] for line in warnings}) == len(warnings)   # once per topic

    summary = report.analyze(out, out.parent, calibrate=False)
    written = json.loads((out.parent / 'summary.json').read_text())
    assert written['recording'] == summary['recording']
    received = bagio.topic_counts(out)
    assert set(written['recording']) == set(published)
    for topic, entry in written['recording'].items():
        assert entry == {'received': received[topic], 'lost': published[topic] - received[topic]}
    assert written['recording'][burst_topic]['lost'] > 0
    total = written['recording_total']
    assert total['complete'] is False and total['lost'] == sum(published.values()) - sum(
        received.values())
    assert report.headline(summary).splitlines()[-1].startswith('recording: INCOMPLETE: ')
    print(f'dropped on purpose: {total["lost_on"]}')
