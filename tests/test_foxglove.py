"""A bag recorded by the project decodes completely with the official MCAP readers, the
ones Foxglove's format is defined by (``mcap`` and ``mcap-ros2-support``, not our code):
every message of every topic, with the message definitions stored in the bag.

The bag is the piped ``experiment --manual`` run of tests/manual_run.py: the runner, the
model node and the recorder in their own processes, so it holds the commands, the rig's
topics, every topic the model node publishes (its tube markers when it has them; /diagnostics when the run
lasted long enough), plus a visualization_msgs/MarkerArray from the test's own node.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from ctr_msgs_py import contract
from ctr_rig_driver.bag import read as bagio

import manual_run

MARKER_ARRAY = 'visualization_msgs/msg/MarkerArray'


def plain(value):
    """A decoded message (mcap_ros2's or rosbags') as nested lists and dicts of plain values."""
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, bytes):
        return list(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    names = ([f.name for f in dataclasses.fields(value)] if dataclasses.is_dataclass(value)
             else getattr(value, '__slots__', ()))
    # ROS field names are lower case, constants upper case (rosbags keeps those as fields)
    return {name: plain(getattr(value, name)) for name in names
            if not name.startswith('_') and not name.isupper()}


def test_every_message_decodes_with_the_official_readers(piped):
    bag = piped['out'] / 'bag'
    [mcap_file] = list(bag.glob('*.mcap'))
    decoded: dict[str, list] = {}
    types = {}
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert (channel.message_encoding, schema.encoding) == ('cdr', 'ros2msg'), channel.topic
            assert schema.data, channel.topic   # the definition Foxglove decodes with
            types[channel.topic] = schema.name
        for _, channel, _, msg in reader.iter_decoded_messages(log_time_order=True):
            decoded.setdefault(channel.topic, []).append(msg)
    counts = {topic: len(msgs) for topic, msgs in decoded.items()}
    # a topic subscribed to with nothing on it yet (/diagnostics comes once a second) has 0
    # the recorder's own account of what it received, stored in the bag
    received = {t: entry['received'] for t, entry in bagio.recording(bag).items()}
    assert counts == {t: n for t, n in received.items() if n}
    assert counts == {t: n for t, n in bagio.topic_counts(bag).items() if n}   # metadata.yaml
    # what the project's own reader (rosbags) decodes, field for field
    ours = bagio.read_bag(bag)
    for topic, msgs in decoded.items():
        assert [plain(m) for m in msgs] == [plain(m) for _, m in ours[topic]], topic
    # markers: the test's MarkerArray, and the model node's tubes once it publishes them
    assert types[manual_run.MARKER_TOPIC] == MARKER_ARRAY
    assert counts[manual_run.MARKER_TOPIC] == piped['markers_sent'] == 2
    body, cylinder, arrow, text = decoded[manual_run.MARKER_TOPIC][0].markers
    assert body.header.frame_id == 'ctr_base' and len(body.points) == 6
    assert text.text == 'twist 66.4 deg' and arrow.scale.x == pytest.approx(0.0026)
    assert decoded[manual_run.MARKER_TOPIC][1].markers[0].action == 3   # DELETEALL
    tubes = getattr(contract, 'MODEL_TUBES', None)
    if tubes is not None:
        assert types[tubes] == MARKER_ARRAY and counts[tubes] >= 1
        assert all(m.header.frame_id == contract.DEFAULT_FRAME_ID
                   for array in decoded[tubes] for m in array.markers
                   if m.action != 3)
    for topic in (contract.ROTATION_COMMAND, contract.RIG_JOINT_STATES,
                  contract.RIG_DISK_READING_STAMPED, contract.MODEL_CENTERLINE,
                  contract.MODEL_FRAMES):
        assert counts.get(topic, 0) >= 1, topic
