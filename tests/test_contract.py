"""The contract: names, types, QoS profiles and the TOPICS table."""
from __future__ import annotations

import importlib
import re

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ctr_msgs_py import contract

NAME_CONSTANTS = ['JOINT_COMMANDS', 'ROTATION_COMMAND', 'TRANSLATION_COMMAND', 'TWIST_TARGET',
                  'MODEL_DISTAL_TWIST', 'MODEL_CENTERLINE', 'MODEL_FRAMES',
                  'MODEL_JOINT_STATES', 'DIAGNOSTICS', 'RIG_JOINT_STATES', 'RIG_DISK_READING',
                  'RIG_DISK_READING_STAMPED', 'CONTROLLER_STATUS', 'MODEL_DISK_READING',
                  'MODEL_TUBES', 'TIP_WRENCH', 'MODEL_TUBE_TWISTS', 'MODEL_TIP_WRENCH']


def test_joint_names_and_units():
    assert contract.INNER_ROTATION == 'inner_rotation'
    assert contract.INNER_TRANSLATION == 'inner_translation'
    assert contract.JOINT_NAMES == ('inner_rotation', 'inner_translation')
    assert contract.JOINT_UNITS == {'inner_rotation': 'rad', 'inner_translation': 'm'}
    assert contract.DISK_READING_JOINT == 'disk_reading'
    assert contract.DEFAULT_FRAME_ID == 'ctr_base'


def test_topic_names():
    assert contract.JOINT_COMMANDS == '/ctr/joint_commands'
    assert contract.ROTATION_COMMAND == '/ctr/inner_rotation/command'
    assert contract.TRANSLATION_COMMAND == '/ctr/inner_translation/command'
    assert contract.MODEL_DISTAL_TWIST == '/ctr/model/distal_twist'
    assert contract.MODEL_CENTERLINE == '/ctr/model/centerline'
    assert contract.MODEL_FRAMES == '/ctr/model/frames'
    assert contract.MODEL_JOINT_STATES == '/ctr/model/joint_states'
    assert contract.DIAGNOSTICS == '/diagnostics'
    assert contract.RIG_JOINT_STATES == '/ctr/rig/joint_states'
    assert contract.RIG_DISK_READING == '/ctr/rig/disk_reading'
    assert contract.RIG_DISK_READING_STAMPED == '/ctr/rig/disk_reading_stamped'
    assert contract.TWIST_TARGET == '/ctr/twist_target'
    assert contract.CONTROLLER_STATUS == '/ctr/controller/status'


def test_table_covers_every_topic_once():
    names = [t.name for t in contract.TOPICS]
    assert len(names) == len(set(names))
    assert set(names) == {getattr(contract, c) for c in NAME_CONSTANTS}


@pytest.mark.parametrize('row', contract.TOPICS, ids=lambda r: r.name)
def test_row_is_valid(row):
    # a valid fully qualified ROS name, an importable standard type, a known profile
    assert re.fullmatch(r'(/[A-Za-z][A-Za-z0-9_]*)+', row.name)
    package, kind, message = row.type.split('/')
    assert kind == 'msg'
    assert package in {'std_msgs', 'sensor_msgs', 'geometry_msgs', 'nav_msgs',
                       'diagnostic_msgs', 'visualization_msgs'}
    msg_type = getattr(importlib.import_module(f'{package}.msg'), message)
    assert msg_type.__name__ == message
    assert row.qos in contract.QOS_PROFILES
    assert row.qos_profile is contract.QOS_PROFILES[row.qos]
    assert row.direction and row.description and '\n' not in row.description
    with pytest.raises(AttributeError):
        row.name = 'x'  # frozen


def test_table_types():
    types = {t.name: t.type for t in contract.TOPICS}
    assert types[contract.JOINT_COMMANDS] == 'sensor_msgs/msg/JointState'
    assert types[contract.ROTATION_COMMAND] == 'std_msgs/msg/Float64'
    assert types[contract.TRANSLATION_COMMAND] == 'std_msgs/msg/Float64'
    assert types[contract.MODEL_DISTAL_TWIST] == 'std_msgs/msg/Float64'
    assert types[contract.MODEL_CENTERLINE] == 'nav_msgs/msg/Path'
    assert types[contract.MODEL_FRAMES] == 'geometry_msgs/msg/PoseArray'
    assert types[contract.MODEL_JOINT_STATES] == 'sensor_msgs/msg/JointState'
    assert types[contract.DIAGNOSTICS] == 'diagnostic_msgs/msg/DiagnosticArray'
    assert types[contract.RIG_JOINT_STATES] == 'sensor_msgs/msg/JointState'
    assert types[contract.RIG_DISK_READING] == 'std_msgs/msg/Float64'
    assert types[contract.RIG_DISK_READING_STAMPED] == 'sensor_msgs/msg/JointState'
    assert types[contract.TWIST_TARGET] == 'std_msgs/msg/Float64'
    assert types[contract.CONTROLLER_STATUS] == 'diagnostic_msgs/msg/DiagnosticStatus'


def test_qos_by_role():
    qos = {t.name: t.qos for t in contract.TOPICS}
    for name in (contract.JOINT_COMMANDS, contract.ROTATION_COMMAND,
                 contract.TRANSLATION_COMMAND, contract.TWIST_TARGET):
        assert qos[name] == 'COMMAND_QOS'
    for name in (contract.MODEL_DISTAL_TWIST, contract.MODEL_CENTERLINE, contract.MODEL_FRAMES,
                 contract.MODEL_JOINT_STATES):
        assert qos[name] == 'PREDICTION_QOS'
    assert qos[contract.DIAGNOSTICS] == 'DIAGNOSTICS_QOS'
    for name in (contract.RIG_JOINT_STATES, contract.RIG_DISK_READING,
                 contract.RIG_DISK_READING_STAMPED, contract.CONTROLLER_STATUS):
        assert qos[name] == 'STATE_QOS'


@pytest.mark.parametrize('name', sorted(contract.QOS_PROFILES))
def test_profiles_are_default_compatible(name):
    """Reliable, volatile, keep-last 10: what `ros2 topic pub/echo` and `ros2 bag` use."""
    profile = contract.QOS_PROFILES[name]
    assert profile is getattr(contract, name)
    assert profile.reliability == ReliabilityPolicy.RELIABLE
    assert profile.durability == DurabilityPolicy.VOLATILE
    assert profile.history == HistoryPolicy.KEEP_LAST
    assert profile.depth == 10
    assert profile == QoSProfile(depth=10)  # the ROS default profile, policy for policy


def test_lookup():
    assert contract.topic(contract.MODEL_CENTERLINE).type == 'nav_msgs/msg/Path'
    with pytest.raises(KeyError, match="no topic '/nope' in the contract"):
        contract.topic('/nope')


def test_markdown_table():
    table = contract.markdown_table()
    lines = table.splitlines()
    assert lines[0] == '| topic | type | direction | QoS | description |'
    assert lines[1] == '|---|---|---|---|---|'
    assert len(lines) == 2 + len(contract.TOPICS)
    for line, row in zip(lines[2:], contract.TOPICS):
        assert line.startswith(f'| `{row.name}` | `{row.type}` | {row.direction} | `{row.qos}` |')
        assert line.count(' | ') == 4  # no stray cell separators from descriptions
    assert table.endswith('\n')


def test_the_readme_table_is_the_contracts():
    from worktree import ROOT
    assert contract.markdown_table() in (ROOT / 'README.md').read_text()


def test_no_model_or_driver_import():
    import subprocess
    import sys
    code = ('import sys, ctr_msgs_py, ctr_msgs_py.contract, ctr_msgs_py.validate, '
            'ctr_msgs_py.convert; bad = [m for m in sys.modules if m.split(".")[0] in '
            '("ctr_model", "ctr_rig_driver")]; assert not bad, bad')
    from conftest import node_env
    subprocess.run([sys.executable, '-c', code], check=True, env=node_env())
