"""Validation of incoming command messages: a `JointCommand` or a `CommandRejected`.

Every rejection is a `CommandRejected` whose ``str()`` is one line ``subject: reason``
(under 300 characters, no newline, long or odd names shown escaped and truncated), so a
node can log it as it is. Nodes throttle those warnings with rclpy's own
``logger.warning(str(exc), throttle_duration_sec=1.0)`` (rclpy 7.1.6 supports it; the
throttle state is per call site), so there is no throttle helper here.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from numbers import Real
from typing import Any

from .contract import (DEFAULT_FRAME_ID, INNER_ROTATION, INNER_TRANSLATION, JOINT_COMMANDS, JOINT_NAMES,
                       ROTATION_COMMAND, ROTATION_SUFFIX, TRANSLATION_COMMAND, joints_of, translation_joint)

_MAX_NAME = 40  # characters of a name echoed into a message


@dataclass(frozen=True)
class JointCommand:
    """Validated joint values; None for a joint the command does not set.

    rotation: rad, finite, not wrapped, at most MAX_COMMAND_ROTATION in magnitude.
    translation: m, finite, within the limits.
    """

    rotation: float | None = None
    translation: float | None = None


MAX_COMMAND_ROTATION = 1.0e6
"""rad: a rotation command beyond this (159155 turns) is refused. No rig winds that far, and
far beyond it a float no longer resolves a degree (at 1e13 rad its step is 2e-3 rad)."""


class CommandRejected(ValueError):
    """A command that cannot be executed; ``str()`` is one line ``subject: reason``.

    ``kind`` is a short key for the kind of problem (``nan``, ``infinite``, ``not_a_number``,
    ``out_of_limits``, ``no_names``, ``length_mismatch``, ``unknown_joint``,
    ``duplicate_joint``, ``wrong_frame``, ``constraint``), for counters and per-kind throttling
    of warnings.
    """

    def __init__(self, subject: str, reason: str, kind: str = 'other'):
        self.subject = subject
        self.reason = reason
        self.kind = kind
        super().__init__(f'{subject}: {reason}')


def quote_name(name: Any) -> str:
    """``name`` quoted and escaped for a log line; long names truncated with their length."""
    if not isinstance(name, str):
        name = str(name)
    text = repr(name[:_MAX_NAME])
    if len(text) > _MAX_NAME + 2:  # escapes can make repr much longer than the name
        text = text[:_MAX_NAME] + '...' + text[-1]
    if len(name) > _MAX_NAME:
        text += f'... ({len(name)} characters)'
    return text


def _plural(count: int, word: str) -> str:
    return f'{count} {word}' if count == 1 else f'{count} {word}s'


def _finite(subject: str, value: Any) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError, OverflowError):
        raise CommandRejected(subject, f'position {quote_name(value)} is not a number',
                              'not_a_number') from None
    if math.isnan(value):
        raise CommandRejected(subject, 'position is NaN', 'nan')
    if math.isinf(value):
        raise CommandRejected(subject, f'position is {value}', 'infinite')
    return value + 0.0  # -0.0 + 0.0 == +0.0


def _check_limits(limits: tuple[float, float]) -> tuple[float, float]:
    # Bad limits are the caller's bug, not a bad command: plain ValueError.
    try:
        low, high = (float(v) for v in limits)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'translation_limits: expected (low, high) in m, got {limits!r}') from exc
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise ValueError(f'translation_limits: [{low}, {high}] m is not a finite interval')
    return low, high


def _translation(value: Any, limits: tuple[float, float]) -> float:
    low, high = _check_limits(limits)
    value = _finite(INNER_TRANSLATION, value)
    if not low <= value <= high:
        raise CommandRejected(INNER_TRANSLATION,
                              f'{value} m is outside the limits [{low}, {high}] m', 'out_of_limits')
    return value


def _scalar(msg_or_float: Any) -> Any:
    value = getattr(msg_or_float, 'data', msg_or_float)
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f'expected std_msgs/Float64 or a real number, got {type(value).__name__}')
    return value


def _rotation(value: Any) -> float:
    value = _finite(INNER_ROTATION, value)
    if abs(value) > MAX_COMMAND_ROTATION:
        raise CommandRejected(INNER_ROTATION, f'{value:g} rad is beyond +-{MAX_COMMAND_ROTATION:g} rad '
                              f'({MAX_COMMAND_ROTATION / (2 * math.pi):.0f} turns)', 'out_of_limits')
    return value


def from_rotation(msg_or_float: Any) -> JointCommand:
    """std_msgs/Float64 (or a number), rad, from ROTATION_COMMAND -> JointCommand(rotation=x)."""
    return JointCommand(rotation=_rotation(_scalar(msg_or_float)))


def from_translation(msg_or_float: Any, translation_limits: tuple[float, float]) -> JointCommand:
    """std_msgs/Float64 (or a number), m, from TRANSLATION_COMMAND -> JointCommand(translation=x).

    translation_limits: (low, high), m, inclusive.
    """
    return JointCommand(translation=_translation(_scalar(msg_or_float), translation_limits))


def _named_positions(msg: Any, expected: tuple) -> dict:
    """{name: position} of a JointState command whose names are ``expected`` ones, each once,
    with as many positions as names (the checks every JointState command gets first).
    """
    names = list(msg.name)
    positions = list(msg.position)
    if not names:
        raise CommandRejected('JointState', 'empty name list (expected '
                              + ' and/or '.join(expected) + ')', 'no_names')
    if len(positions) != len(names):
        raise CommandRejected('JointState', f'{_plural(len(names), "name")} but '
                              f'{_plural(len(positions), "position")}', 'length_mismatch')
    seen: set[str] = set()
    for name in names:
        if name not in expected:
            raise CommandRejected('JointState', f'unknown joint name {quote_name(name)} '
                                  f'(expected {", ".join(expected)})', 'unknown_joint')
        if name in seen:
            raise CommandRejected('JointState', f'duplicate joint name {quote_name(name)}',
                                  'duplicate_joint')
        seen.add(name)
    return dict(zip(names, positions))


def from_joint_state(msg: Any, translation_limits: tuple[float, float]) -> JointCommand:
    """A sensor_msgs/JointState from JOINT_COMMANDS -> JointCommand.

    The message names one joint or both, in any order; ``position[i]`` is the command for
    ``name[i]`` (rad or m). velocity and effort are ignored. Checks, first failure reported:
    names present, as many positions as names, every name known and named once, every
    position finite, the translation within ``translation_limits`` (low, high), m.
    """
    values = _named_positions(msg, JOINT_NAMES)
    rotation = translation = None
    if INNER_ROTATION in values:
        rotation = _rotation(values[INNER_ROTATION])
    if INNER_TRANSLATION in values:
        translation = _translation(values[INNER_TRANSLATION], translation_limits)
    return JointCommand(rotation=rotation, translation=translation)


def from_command(topic: str, msg: Any, translation_limits: tuple[float, float]) -> JointCommand:
    """A message from one of the command topics (``JOINT_COMMANDS``, ``ROTATION_COMMAND``,
    ``TRANSLATION_COMMAND``) -> JointCommand, by the rules of that topic.
    """
    if topic == JOINT_COMMANDS:
        return from_joint_state(msg, translation_limits)
    if topic == ROTATION_COMMAND:
        return from_rotation(msg)
    if topic == TRANSLATION_COMMAND:
        return from_translation(msg, translation_limits)
    raise ValueError(f'{topic!r} is not a command topic')


# --- N tubes: joints named for their tubes (docs/model.md §14.1) -------------------------------


@dataclass(frozen=True)
class Joints:
    """The joints a node takes commands for: ``names`` (every tube's rotation, then every
    tube's translation, outermost first, as ``contract.joints_of``) and each translation
    joint's limits (m). A JointState command may name any of them, in any order; a joint not
    named stays where it is.
    """

    names: tuple
    limits: dict = field(default_factory=dict)

    @classmethod
    def of_tubes(cls, tubes, translation_limits) -> 'Joints':
        """For tubes named ``tubes`` (outermost first) with one (low, high) each, m."""
        tubes = tuple(tubes)
        limits = {translation_joint(t): _check_limits(lim) for t, lim in zip(tubes, translation_limits)}
        return cls(joints_of(tubes), limits)

    def is_rotation(self, joint: str) -> bool:
        return joint.endswith(ROTATION_SUFFIX)

    def value(self, joint: str, value: Any) -> float:
        """One joint's command (rad or m), checked: finite, a rotation within
        +-MAX_COMMAND_ROTATION, a translation within its limits.
        """
        if joint not in self.names:
            raise CommandRejected('JointState', f'unknown joint name {quote_name(joint)} '
                                  f'(expected {", ".join(self.names)})', 'unknown_joint')
        value = _finite(joint, value)
        if self.is_rotation(joint):
            if abs(value) > MAX_COMMAND_ROTATION:
                raise CommandRejected(joint, f'{value:g} rad is beyond +-{MAX_COMMAND_ROTATION:g} rad '
                                      f'({MAX_COMMAND_ROTATION / (2 * math.pi):.0f} turns)',
                                      'out_of_limits')
            return value
        low, high = self.limits[joint]
        if not low <= value <= high:
            raise CommandRejected(joint, f'{value} m is outside the limits [{low}, {high}] m',
                                  'out_of_limits')
        return value


def joint_values(msg: Any, joints: Joints) -> dict[str, float]:
    """A sensor_msgs/JointState from JOINT_COMMANDS -> {joint: value} for the joints it names.

    Checks, first failure reported (the messages of ``from_joint_state``): names present, as
    many positions as names, every name one of ``joints`` and named once, every position
    finite, rotations within +-MAX_COMMAND_ROTATION, translations within their limits.
    Constraints between tube ends are the model's (the core's TubeStack.check_translations).
    """
    return {name: joints.value(name, value) for name, value in _named_positions(msg, joints.names).items()}


def joint_value(joint: str, msg_or_float: Any, joints: Joints) -> dict[str, float]:
    """std_msgs/Float64 (or a number) from ``joint``'s own command topic -> {joint: value}."""
    return {joint: joints.value(joint, _scalar(msg_or_float))}


# --- the tip wrench (docs/model.md §14.1) -----------------------------------------------------

DEFAULT_MAX_TIP_FORCE = 10.0
"""N: a tip force above this is refused by default (a node's max_tip_force): far beyond what
millimetre NiTi tubes carry elastically."""
DEFAULT_MAX_TIP_MOMENT = 1.0
"""N m: the same for the moment (max_tip_moment)."""


@dataclass(frozen=True)
class TipWrench:
    """A checked tip wrench: force (N) and moment (N m, about the tip point), base frame."""

    force: tuple = (0.0, 0.0, 0.0)
    moment: tuple = (0.0, 0.0, 0.0)

    @property
    def values(self) -> tuple:
        """(fx, fy, fz, mx, my, mz), as solve(wrench=...) takes it."""
        return self.force + self.moment

    @property
    def zero(self) -> bool:
        return not any(self.force) and not any(self.moment)


def tip_wrench(frame_id: str, force: Any, moment: Any, *, expected_frame: str = DEFAULT_FRAME_ID,
               max_force: float = DEFAULT_MAX_TIP_FORCE,
               max_moment: float = DEFAULT_MAX_TIP_MOMENT) -> TipWrench:
    """The parts of a geometry_msgs/WrenchStamped (its header's frame_id, the force's and the
    torque's x, y, z) -> TipWrench, or CommandRejected ``WrenchStamped: reason``: the frame
    empty (meaning ``expected_frame``) or ``expected_frame``, every component finite, |F| at
    most ``max_force`` (N) and |M| at most ``max_moment`` (N m).
    """
    if frame_id not in ('', expected_frame):
        raise CommandRejected('WrenchStamped', f'frame {quote_name(frame_id)} is not '
                              f'{expected_frame!r} (the wrench is in the base frame; empty means it)',
                              'wrong_frame')
    values = []
    for part, vector in (('force', force), ('torque', moment)):
        for axis, value in zip('xyz', vector):
            try:
                value = float(value)
            except (TypeError, ValueError, OverflowError):
                raise CommandRejected('WrenchStamped', f'{part}.{axis} {quote_name(value)} is not a number',
                                      'not_a_number') from None
            if math.isnan(value):
                raise CommandRejected('WrenchStamped', f'{part}.{axis} is NaN', 'nan')
            if math.isinf(value):
                raise CommandRejected('WrenchStamped', f'{part}.{axis} is {value}', 'infinite')
            values.append(value + 0.0)
    f, m = tuple(values[:3]), tuple(values[3:])
    size = math.sqrt(sum(v * v for v in f))
    if size > max_force:
        raise CommandRejected('WrenchStamped', f'force {size:.6g} N is above max_tip_force {max_force:g} N',
                              'out_of_limits')
    size = math.sqrt(sum(v * v for v in m))
    if size > max_moment:
        raise CommandRejected('WrenchStamped', f'torque {size:.6g} N m is above max_tip_moment '
                              f'{max_moment:g} N m', 'out_of_limits')
    return TipWrench(f, m)


def tip_wrench_from_msg(msg: Any, **limits) -> TipWrench:
    """A geometry_msgs/msg/WrenchStamped -> TipWrench (see ``tip_wrench``)."""
    w = msg.wrench
    return tip_wrench(msg.header.frame_id, (w.force.x, w.force.y, w.force.z),
                      (w.torque.x, w.torque.y, w.torque.z), **limits)


@dataclass
class RejectionCounter:
    """Counts rejected commands per subject, for a node's diagnostics."""

    total: int = 0
    by_subject: Counter = field(default_factory=Counter)
    last: str = ''

    def record(self, exc: CommandRejected) -> int:
        """Count ``exc``; returns the new total."""
        self.total += 1
        self.by_subject[exc.subject] += 1
        self.last = str(exc)
        return self.total
