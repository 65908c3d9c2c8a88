"""Recorder node and bag reading helpers, across processes over real DDS.

Every test starts ``python -m ctr_rig_driver.nodes.recorder`` in its own ROS domain,
publishes from the test process once the recorder has subscribed (polled, no fixed
sleeps), stops it with a signal and reads the bag back with rosbags.
"""
from __future__ import annotations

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

from ctr_rig_driver.bag import read as bagio

RECORDER = ('-m', 'ctr_rig_driver.nodes.recorder')
QOS = QoSProfile(depth=1000)  # deep enough that a 1 kHz burst never overwrites unacked samples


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
    publish_paced(pub, (Float64(data=float(i)) for i in range(n)), 1000.0)
    assert all_acked(pub)
    assert recorder.stop(signal.SIGINT) == 0, recorder.stderr
    assert 'Traceback' not in recorder.stderr
    [line] = summary_lines(recorder.stdout)
    assert '/ctr/value: 2000' in line

    bag = bagio.read_bag(out)
    t_s, values = bagio.float64_series(bag, '/ctr/value')
    assert len(values) == n
    np.testing.assert_array_equal(values, np.arange(n, dtype=float))
    assert np.all(np.diff(t_s) >= 0)
    assert 1.0 < t_s[-1] - t_s[0] < 10.0  # ~2 s at 1 kHz; log times are real receive times
    assert abs(t_s[-1] - time.time()) < 60.0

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


def test_regex_selects_topics(start_process, ros_client, tmp_path):
    out = tmp_path / 'bag'
    recorder = start_recorder(start_process, out, topic_regex='^/ctr/keep')
    keep = ros_client.node.create_publisher(Float64, '/ctr/keep', QOS)
    drop = ros_client.node.create_publisher(Float64, '/ctr/drop', QOS)
    wait_subscribed(ros_client, keep, recorder)
    # Both topics existed for the same discovery round; give it two more rounds.
    ros_client.wait_for(lambda: drop.get_subscription_count() > 0, timeout=1.2)
    assert drop.get_subscription_count() == 0
    for i in range(20):
        keep.publish(Float64(data=float(i)))
        drop.publish(Float64(data=-1.0))
    assert all_acked(keep)
    assert recorder.stop(signal.SIGINT) == 0, recorder.stderr
    assert bagio.topic_counts(out) == {'/ctr/keep': 20}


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
    recorder.proc.wait(timeout=15)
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
    recorder.proc.wait(timeout=15)
    assert recorder.stop() == 2
    [line] = recorder.stderr.strip().splitlines()
    assert line.startswith(f'ctr_recorder: {name}: ')
    assert 'Traceback' not in recorder.stderr
    assert not out.exists()


def _wait_flushed(out: Path, topic: str, count: int, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if len(bagio.scan_mcap(out).messages.get(topic, [])) >= count:
            return True
        time.sleep(0.05)
    return False


def test_sigkill_loses_at_most_the_last_flush_period(start_process, ros_client, tmp_path):
    out = tmp_path / 'bag'
    recorder = start_recorder(start_process, out, flush_period=0.2)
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
    # What survived is a gap-free prefix; the loss is bounded by ~one flush period of
    # the last burst (0.2 s = 200 messages at 1 kHz, plus scheduling slack).
    np.testing.assert_array_equal(values, np.arange(len(values), dtype=float))
    print(f'SIGKILL: {len(values)} of {first + more} readable, {scan.unread_bytes} B tail unread')
    assert first <= len(values) <= first + more
    assert first + more - len(values) <= 400, f'lost {first + more - len(values)}'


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
