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

from .contract import (INNER_ROTATION, INNER_TRANSLATION, JOINT_COMMANDS, JOINT_NAMES,
                       ROTATION_COMMAND, TRANSLATION_COMMAND)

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
    ``duplicate_joint``), for counters and per-kind throttling of warnings.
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


def from_joint_state(msg: Any, translation_limits: tuple[float, float]) -> JointCommand:
    """A sensor_msgs/JointState from JOINT_COMMANDS -> JointCommand.

    The message names one joint or both, in any order; ``position[i]`` is the command for
    ``name[i]`` (rad or m). velocity and effort are ignored. Checks, first failure reported:
    names present, as many positions as names, every name known and named once, every
    position finite, the translation within ``translation_limits`` (low, high), m.
    """
    names = list(msg.name)
    positions = list(msg.position)
    if not names:
        raise CommandRejected('JointState', 'empty name list (expected '
                              + ' and/or '.join(JOINT_NAMES) + ')', 'no_names')
    if len(positions) != len(names):
        raise CommandRejected('JointState', f'{_plural(len(names), "name")} but '
                              f'{_plural(len(positions), "position")}', 'length_mismatch')
    seen: set[str] = set()
    for name in names:
        if name not in JOINT_NAMES:
            raise CommandRejected('JointState', f'unknown joint name {quote_name(name)} '
                                  f'(expected {", ".join(JOINT_NAMES)})', 'unknown_joint')
        if name in seen:
            raise CommandRejected('JointState', f'duplicate joint name {quote_name(name)}',
                                  'duplicate_joint')
        seen.add(name)
    values = dict(zip(names, positions))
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
