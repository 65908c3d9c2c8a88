"""The topic contract of the rig: every joint name, topic name and QoS profile, in one place.

Only standard common_interfaces messages are used. SI units: rad and m.

All profiles are reliable, volatile, keep-last: that is the ROS 2 default profile
(``QoSProfile(depth=10)``), so ``ros2 topic pub``, ``ros2 topic echo`` and
``ros2 bag record`` interoperate with every node without any ``--qos-*`` flag, and a
subscriber that asks for the default profile always matches.
"""
from __future__ import annotations

from dataclasses import dataclass

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# --- joints -----------------------------------------------------------------------------

INNER_ROTATION = 'inner_rotation'
"""Rotation of the inner tube at its base, rad (not wrapped: 2 pi and 0 are different commands)."""
INNER_TRANSLATION = 'inner_translation'
"""Translation of the inner tube, m, within the rig's translation limits."""
JOINT_NAMES: tuple[str, ...] = (INNER_ROTATION, INNER_TRANSLATION)
JOINT_UNITS: dict[str, str] = {INNER_ROTATION: 'rad', INNER_TRANSLATION: 'm'}

# N tubes (docs/model.md §14): every tube's joints are named for the tube; for the tube named
# ``inner`` these are INNER_ROTATION and INNER_TRANSLATION.
ROTATION_SUFFIX = '_rotation'
"""A tube's rotation joint is ``<tube name>_rotation`` (rad, not wrapped)."""
TRANSLATION_SUFFIX = '_translation'
"""A tube's translation joint is ``<tube name>_translation`` (m, within its limits)."""
DISTAL_TWIST_SUFFIX = '_distal_twist'
"""A tube's twist at its distal end in MODEL_TUBE_TWISTS is ``<tube name>_distal_twist`` (rad)."""


def rotation_joint(tube: str) -> str:
    """The rotation joint of the tube named ``tube``."""
    return tube + ROTATION_SUFFIX


def translation_joint(tube: str) -> str:
    """The translation joint of the tube named ``tube``."""
    return tube + TRANSLATION_SUFFIX


def distal_twist_name(tube: str) -> str:
    """The tube's entry in MODEL_TUBE_TWISTS."""
    return tube + DISTAL_TWIST_SUFFIX


def joints_of(tubes) -> tuple[str, ...]:
    """Every tube's rotation, then every tube's translation, outermost first."""
    return tuple(rotation_joint(t) for t in tubes) + tuple(translation_joint(t) for t in tubes)


def joint_unit(joint: str) -> str:
    """'rad' for a rotation joint, 'm' for a translation joint."""
    return 'rad' if joint.endswith(ROTATION_SUFFIX) else 'm'


def joint_command_topic(joint: str) -> str:
    """The per-joint Float64 command topic of ``joint``: ``/ctr/<joint>/command`` (for the
    inner tube ROTATION_COMMAND and TRANSLATION_COMMAND).
    """
    return f'/ctr/{joint}/command'

DISK_READING_JOINT = 'disk_reading'
"""The one joint name in RIG_DISK_READING_STAMPED: the distal disk's reading, rad."""

DEFAULT_FRAME_ID = 'ctr_base'
"""Frame of the robot base: z along the tubes at the base, as in the model."""

# --- nodes: the names parameter files key their sections by -----------------------------

MODEL_NODE = 'ctr_model'
RIG_NODE = 'ctr_rig_driver'
CONTROLLER_NODE = 'twist_controller'
RECORDER_NODE = 'ctr_recorder'
EXPERIMENT_NODE = 'ctr_experiment'

# --- topics -----------------------------------------------------------------------------

# commands (user or controller -> model and rig)
JOINT_COMMANDS = '/ctr/joint_commands'
ROTATION_COMMAND = '/ctr/inner_rotation/command'
TRANSLATION_COMMAND = '/ctr/inner_translation/command'
TWIST_TARGET = '/ctr/twist_target'
TIP_WRENCH = '/ctr/tip_wrench'

# model outputs
MODEL_DISTAL_TWIST = '/ctr/model/distal_twist'
MODEL_DISK_READING = '/ctr/model/disk_reading'
MODEL_CENTERLINE = '/ctr/model/centerline'
MODEL_FRAMES = '/ctr/model/frames'
MODEL_JOINT_STATES = '/ctr/model/joint_states'
MODEL_TUBES = '/ctr/model/tubes'
MODEL_TUBE_TWISTS = '/ctr/model/tube_twists'
MODEL_TIP_WRENCH = '/ctr/model/tip_wrench'
DIAGNOSTICS = '/diagnostics'

# rig outputs
RIG_JOINT_STATES = '/ctr/rig/joint_states'
RIG_DISK_READING = '/ctr/rig/disk_reading'
RIG_DISK_READING_STAMPED = '/ctr/rig/disk_reading_stamped'
CONTROLLER_STATUS = '/ctr/controller/status'

# --- QoS --------------------------------------------------------------------------------


def _reliable(depth: int) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


COMMAND_QOS = _reliable(10)
"""Commands: reliable so no command is silently dropped (a lost step of a sweep is a wrong
data point); volatile so a late-joining node never acts on a stale command; depth 10
absorbs a burst from a script without blocking it."""

PREDICTION_QOS = _reliable(10)
"""Model predictions (twist, disk reading, centerline, frames, model joint states, tube
markers): reliable so a recorded bag holds every prediction paired with its command;
volatile because a prediction is only meaningful for the command that caused it; depth 10
lets a slow viewer (RViz) fall behind briefly without the model blocking."""

STATE_QOS = _reliable(10)
"""Rig measurements (joint states, disk readings, controller status): reliable because
each reading is an experimental sample; volatile as readings are time-stamped and
superseded; depth 10 covers bursts at the rig's rate."""

DIAGNOSTICS_QOS = _reliable(10)
"""/diagnostics: the profile the diagnostic_aggregator and rqt_robot_monitor use
(the ROS default: reliable, volatile, depth 10), so standard tools see our status."""

QOS_PROFILES: dict[str, QoSProfile] = {
    'COMMAND_QOS': COMMAND_QOS,
    'PREDICTION_QOS': PREDICTION_QOS,
    'STATE_QOS': STATE_QOS,
    'DIAGNOSTICS_QOS': DIAGNOSTICS_QOS,
}


@dataclass(frozen=True)
class Topic:
    """One row of the contract: topic name, ROS type, who talks to whom, QoS profile name."""

    name: str
    type: str
    direction: str
    qos: str
    description: str

    @property
    def qos_profile(self) -> QoSProfile:
        return QOS_PROFILES[self.qos]


TOPICS: tuple[Topic, ...] = (
    Topic(JOINT_COMMANDS, 'sensor_msgs/msg/JointState', 'user -> model, rig', 'COMMAND_QOS',
          f'joint position command: name one joint or both, any order '
          f'({INNER_ROTATION} rad, {INNER_TRANSLATION} m); velocity and effort are ignored'),
    Topic(ROTATION_COMMAND, 'std_msgs/msg/Float64', 'user -> model, rig', 'COMMAND_QOS',
          'inner tube rotation command, rad (not wrapped)'),
    Topic(TRANSLATION_COMMAND, 'std_msgs/msg/Float64', 'user -> model, rig', 'COMMAND_QOS',
          'inner tube translation command, m (within the translation limits)'),
    Topic(TWIST_TARGET, 'std_msgs/msg/Float64', 'user -> controller', 'COMMAND_QOS',
          'desired distal twist (disk reading), rad'),
    Topic(TIP_WRENCH, 'geometry_msgs/msg/WrenchStamped', 'user -> model, rig', 'COMMAND_QOS',
          f'a dead load at the tip (docs/model.md §14.1): the force at the tip point (N) and the '
          f'moment about it (N m), fixed in direction, in {DEFAULT_FRAME_ID!r} (the node\'s '
          f'frame_id; an empty frame means that one); latest wins; a new wrench alone makes a '
          f'prediction'),
    Topic(MODEL_DISTAL_TWIST, 'std_msgs/msg/Float64', 'model -> user', 'PREDICTION_QOS',
          'predicted elastic twist at the distal end (relative twist of the frictionless '
          'tubes), rad'),
    Topic(MODEL_DISK_READING, 'std_msgs/msg/Float64', 'model -> user', 'PREDICTION_QOS',
          'predicted disk reading (the elastic twist through the reading model and its '
          'history; the elastic twist itself with reading.model none), rad, one per '
          'prediction; NaN: no predicted reading for that prediction (the history failed: '
          'the reason is in /diagnostics, and the history relaxed itself at that elastic '
          'twist)'),
    Topic(MODEL_CENTERLINE, 'nav_msgs/msg/Path', 'model -> user', 'PREDICTION_QOS',
          f'predicted centerline, base to tip, poses in {DEFAULT_FRAME_ID!r}, m'),
    Topic(MODEL_FRAMES, 'geometry_msgs/msg/PoseArray', 'model -> user', 'PREDICTION_QOS',
          'predicted material frames along the centerline (same samples as the centerline)'),
    Topic(MODEL_JOINT_STATES, 'sensor_msgs/msg/JointState', 'model -> user', 'PREDICTION_QOS',
          'joint values the latest prediction was made for (rad, m)'),
    Topic(MODEL_TUBE_TWISTS, 'sensor_msgs/msg/JointState', 'model -> user', 'PREDICTION_QOS',
          'each tube\'s twist at its distal end against the frame carried without twist from the '
          'base plate (<tube>_distal_twist, rad), one per prediction, stamped as it'),
    Topic(MODEL_TIP_WRENCH, 'geometry_msgs/msg/WrenchStamped', 'model -> user', 'PREDICTION_QOS',
          f'the tip wrench the prediction was made for (N, N m, in {DEFAULT_FRAME_ID!r}), one per '
          'prediction, stamped as it'),
    Topic(MODEL_TUBES, 'visualization_msgs/msg/MarkerArray', 'model -> user', 'PREDICTION_QOS',
          'the predicted robot for RViz: tube bodies of their outer diameters along the '
          'centerline, tip frame arrows, twist text; at most marker_rate a second'),
    Topic(DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', 'model, rig -> user',
          'DIAGNOSTICS_QOS', 'solver and rig health: stability margin, rejected commands, timing'),
    Topic(RIG_JOINT_STATES, 'sensor_msgs/msg/JointState', 'rig -> user, controller', 'STATE_QOS',
          'measured joint values of the (simulated) rig (rad, m)'),
    Topic(RIG_DISK_READING, 'std_msgs/msg/Float64', 'rig -> user, controller', 'STATE_QOS',
          'distal disk reading, rad (1 degree resolution)'),
    Topic(RIG_DISK_READING_STAMPED, 'sensor_msgs/msg/JointState', 'rig -> user, controller',
          'STATE_QOS',
          f'the disk reading with a time stamp: one joint {DISK_READING_JOINT!r}, '
          'position [rad]'),
    Topic(CONTROLLER_STATUS, 'diagnostic_msgs/msg/DiagnosticStatus', 'controller -> user',
          'STATE_QOS', 'twist controller state: level, message and key values (target, error)'),
)


def topic(name: str) -> Topic:
    """The contract row for ``name``; KeyError names the unknown topic."""
    for row in TOPICS:
        if row.name == name:
            return row
    raise KeyError(f'no topic {name!r} in the contract')


def markdown_table(topics: tuple[Topic, ...] = TOPICS) -> str:
    """The contract as a Markdown table (for the README)."""
    lines = ['| topic | type | direction | QoS | description |', '|---|---|---|---|---|']
    for row in topics:
        cells = [f'`{row.name}`', f'`{row.type}`', row.direction, f'`{row.qos}`',
                 row.description.replace('|', '\\|')]
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'
