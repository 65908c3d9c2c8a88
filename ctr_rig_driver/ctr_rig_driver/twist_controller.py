"""Closed-loop control of the distal twist: node ``twist_controller`` (issue 4).

Usage::

    twist_controller --ros-args --params-file config/rig.yaml
    python -m ctr_rig_driver.twist_controller --ros-args -p feedback:=false

Takes a target distal twist on /ctr/twist_target (std_msgs/Float64, rad, not wrapped: the
disk reads whole turns) and commands the inner tube's rotation on
/ctr/inner_rotation/command:

1. feed-forward: the inverse of the model's twist map, psi such that the mechanics core's
   distal twist alpha(psi) = target, at the translation the rig reads (a table of
   ``ctr_model.mechanics.sweep`` over one turn, inverted by interpolation; the map is
   periodic, alpha(psi + 2 pi) = alpha(psi) + 2 pi), rounded to the indexer's steps;
2. feedback (``feedback: true``): once the rig is at rest on the command (``settle_samples``
   joint states at rest on it, and a fresh disk reading), the error e = target - reading of
   /ctr/rig/disk_reading is integrated: command += gain * e / alpha'(command), in whole
   indexer steps (at least one step while |e| > tolerance), then it waits for the rig to
   settle again; until |e| <= ``tolerance`` or ``max_iterations`` corrections.

Status on /ctr/controller/status (diagnostic_msgs/DiagnosticStatus ``twist_controller``) on
every new target, every correction and when done, and every ``status_period`` s: values
state (idle, moving, settled, failed), settled (True once the controller is done with the
target and the rig is at rest), within_tolerance, target, reading, error, command,
feedforward (rad, and *_deg twins), iterations, feedback, tolerance, settle_time (s from
the target to settled). Level OK (idle, moving, settled within tolerance), WARN (settled
outside the tolerance: feed-forward alone, or max_iterations used up), ERROR (the rig did
not settle within ``settle_timeout``). A non-finite target is rejected with a warning and
counted (``targets_rejected``); the controller keeps its last target.

A new target restarts from the feed-forward. Exit status: 0 on SIGINT/shutdown; 2 with one
line on stderr for a bad configuration.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ctr_model.mechanics import MODELS, TubeError, sweep
from ctr_model.node_params import (EXIT_BAD_CONFIG, ParameterSpec, check_tube_change,
                                   coerce_numeric_parameters, declare_spec,
                                   declare_tube_parameters, init_ros, tube_set_from_node)
from ctr_msgs_py import contract, convert

from .plant import DEGREE, quantize

NODE_NAME = 'twist_controller'
TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------- ROS-free core

class FeedForward:
    """The inverse of the model's twist map psi -> alpha(psi) (rad), per translation (m).

    One turn is swept in ``step`` (rad) steps and inverted by linear interpolation (the
    interpolation error is ~1e-5 rad with the default 0.5 degree step); other turns follow
    from alpha(psi + 2 pi k) = alpha(psi) + 2 pi k. Tables are cached per translation
    (rounded to 1e-6 m).
    """

    def __init__(self, tubes, model: str = 'torsion', step: float = 0.5 * DEGREE):
        self.tubes = tubes
        self.model = model
        self.rotations = np.linspace(0.0, TWO_PI, int(round(TWO_PI / step)) + 1)
        self._tables: dict[int, np.ndarray] = {}
        self.monotone = True

    def table(self, translation: float) -> np.ndarray:
        key = int(round(translation * 1e6))
        if key not in self._tables:
            twist = np.asarray(sweep(self.tubes, rotations=self.rotations,
                                     translation=translation, model=self.model).distal_twist,
                                 dtype=float)
            twist = twist - twist[0]  # alpha(0) = 0: coplanar tubes
            if np.any(np.diff(twist) <= 0.0):
                # Several equilibria (a snapping rig): invert the rising envelope instead.
                self.monotone = False
                twist = np.maximum.accumulate(twist) + 1e-12 * np.arange(len(twist))
            self._tables[key] = twist
        return self._tables[key]

    def twist(self, rotation: float, translation: float = 0.0) -> float:
        """alpha(rotation), rad, from the table."""
        turns = math.floor(rotation / TWO_PI)
        return float(np.interp(rotation - turns * TWO_PI, self.rotations,
                               self.table(translation))) + turns * TWO_PI

    def inverse(self, target: float, translation: float = 0.0) -> float:
        """The rotation (rad) whose model twist is ``target`` (rad)."""
        table = self.table(translation)
        turns = math.floor(target / table[-1])
        return float(np.interp(target - turns * table[-1], table, self.rotations)) + turns * TWO_PI

    def slope(self, rotation: float, translation: float = 0.0) -> float:
        """d alpha / d psi at ``rotation`` (finite difference on the table), > 0."""
        table = self.table(translation)
        h = self.rotations[1]
        r = rotation - math.floor(rotation / TWO_PI) * TWO_PI
        i = min(int(r / h), len(table) - 2)
        return max(float(table[i + 1] - table[i]) / h, 0.05)


@dataclass
class LoopState:
    target: float = math.nan
    translation: float = 0.0
    feedforward: float = math.nan
    command: float = math.nan
    reading: float = math.nan
    error: float = math.nan
    iterations: int = 0
    done: bool = False


class TwistLoop:
    """Feed-forward plus integral feedback on the disk reading, one target at a time.

    ``start(target, translation)`` returns the first command (rad); each
    ``update(reading)`` (the disk reading once the rig is at rest on the last command)
    returns the next command, or None when done (within ``tolerance``, feedback off, or
    ``max_iterations`` corrections made). Commands are multiples of ``indexer_resolution``.
    """

    def __init__(self, feedforward: FeedForward, indexer_resolution: float = DEGREE,
                 tolerance: float = DEGREE, gain: float = 1.0, max_iterations: int = 30,
                 feedback: bool = True):
        self.ff = feedforward
        self.indexer_resolution = indexer_resolution
        self.tolerance = tolerance
        self.gain = gain
        self.max_iterations = max_iterations
        self.feedback = feedback
        self.state = LoopState()

    def _round(self, rotation: float) -> float:
        return quantize(rotation, self.indexer_resolution)

    def start(self, target: float, translation: float = 0.0) -> float:
        ff = self.ff.inverse(target, translation)
        self.state = LoopState(target=target, translation=translation, feedforward=ff,
                               command=self._round(ff))
        return self.state.command

    def within_tolerance(self) -> bool:
        return not math.isnan(self.state.error) and abs(self.state.error) <= self.tolerance + 1e-12

    def update(self, reading: float) -> float | None:
        s = self.state
        s.reading = reading
        s.error = s.target - reading
        if self.within_tolerance() or not self.feedback or s.iterations >= self.max_iterations:
            s.done = True
            return None
        step = self.gain * s.error / self.ff.slope(s.command, s.translation)
        res = self.indexer_resolution
        if res > 0.0:
            steps = round(step / res)
            if steps == 0:
                steps = 1 if s.error > 0 else -1
            step = steps * res
        s.command = self._round(s.command + step)
        s.iterations += 1
        return s.command


# --------------------------------------------------------------------------- the node



PARAMETERS: dict[str, ParameterSpec] = {
    'feedback': ParameterSpec(True, 'integral feedback on the disk reading (false: feed-forward alone)'),
    'gain': ParameterSpec(1.0, 'integral gain: command += gain * error / model slope, per correction',
                          '1', 0.05, 2.0),
    'tolerance': ParameterSpec(DEGREE, 'settled when |target - disk reading| is at most this (default '
                               'one disk division)', 'rad', 0.0, math.pi),
    'max_iterations': ParameterSpec(30, 'most feedback corrections per target', '1', 0, 1000),
    'indexer_resolution': ParameterSpec(DEGREE, "step of the indexer's scale: commands are multiples of "
                                        'it (0: any angle)', 'rad', 0.0, math.pi / 2),
    'settle_samples': ParameterSpec(5, 'consecutive rig joint states at rest on the command before the '
                                    'disk is read', '1', 1, 1000),
    'settle_timeout': ParameterSpec(10.0, 'the rig must reach each command within this (else ERROR)',
                                    's', 0.1, 600.0),
    'status_period': ParameterSpec(0.5, 'period of the status heartbeat', 's', 0.02, 60.0),
    'model': ParameterSpec('torsion', 'mechanics model of the feed-forward: ' + ', '.join(MODELS)),
}


class ConfigError(ValueError):
    """A configuration the controller cannot start with; ``str()`` is one line."""


class TwistController(Node):
    """Feed-forward + feedback controller of the distal twist on the (simulated) rig."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            declare_tube_parameters(self)
        except TubeError as exc:
            raise ConfigError(str(exc)) from None
        for name, spec in PARAMETERS.items():
            self._declare(name, spec)
        if self.get_parameter('model').value not in MODELS:
            raise ConfigError(f'model: {self.get_parameter("model").value!r} is not one of '
                              f'{", ".join(MODELS)}')
        self.loop = TwistLoop(FeedForward(tube_set_from_node(self), self.get_parameter('model').value))
        self._configure_loop()

        self._translation = 0.0
        self._joint_seen = False
        self._disk = math.nan
        self._disk_count = 0
        self._rest_count = 0
        self._rest_disk_index = 0
        self._state = 'idle'
        self._t_target = 0.0
        self._t_command = 0.0
        self._settle_time = math.nan
        self.targets = 0
        self.targets_rejected = 0

        self._command_pub = self.create_publisher(Float64, contract.ROTATION_COMMAND,
                                                  contract.COMMAND_QOS)
        self._status_pub = self.create_publisher(DiagnosticStatus, contract.CONTROLLER_STATUS,
                                                 contract.STATE_QOS)
        self.create_subscription(Float64, contract.TWIST_TARGET, self._on_target,
                                 contract.COMMAND_QOS)
        self.create_subscription(JointState, contract.RIG_JOINT_STATES, self._on_joints,
                                 contract.STATE_QOS)
        self.create_subscription(Float64, contract.RIG_DISK_READING, self._on_disk,
                                 contract.STATE_QOS)
        self._status_timer = self.create_timer(self.get_parameter('status_period').value,
                                               self._heartbeat)
        self.add_pre_set_parameters_callback(lambda ps: coerce_numeric_parameters(self, ps))
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f'twist controller up: feedback {"on" if self.loop.feedback else "off"}, gain '
            f'{self.loop.gain:g}, tolerance {math.degrees(self.loop.tolerance):g} deg, '
            f'max {self.loop.max_iterations} iterations')

    # ------------------------------------------------------------------ parameters

    def _declare(self, name: str, spec: ParameterSpec) -> None:
        try:
            declare_spec(self, name, spec)
        except TubeError as exc:
            raise ConfigError(str(exc)) from None

    def _configure_loop(self) -> None:
        get = lambda name: self.get_parameter(name).value  # noqa: E731
        self.loop.feedback = bool(get('feedback'))
        self.loop.gain = float(get('gain'))
        self.loop.tolerance = float(get('tolerance'))
        self.loop.max_iterations = int(get('max_iterations'))
        self.loop.indexer_resolution = float(get('indexer_resolution'))

    def _check_parameters(self, parameters) -> SetParametersResult:
        result = check_tube_change(self, parameters)
        if not result.successful:
            return result
        for p in parameters:
            if p.name == 'model' and p.value not in MODELS:
                return SetParametersResult(successful=False, reason=(
                    f'model: {p.value!r} is not one of {", ".join(MODELS)}'))
            if p.name in PARAMETERS and p.type_ == Parameter.Type.NOT_SET:
                return SetParametersResult(successful=False, reason=f'{p.name}: cannot be unset')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        names = {p.name for p in parameters}
        if any(n.startswith('tubes.') or n in ('translation_limits', 'model') for n in names):
            self.loop.ff = FeedForward(tube_set_from_node(self), self.get_parameter('model').value)
        if 'status_period' in names:
            self.destroy_timer(self._status_timer)
            self._status_timer = self.create_timer(self.get_parameter('status_period').value,
                                                   self._heartbeat)
        self._configure_loop()

    # ------------------------------------------------------------------ loop

    def _on_target(self, msg: Float64) -> None:
        target = float(msg.data)
        if not math.isfinite(target):
            self.targets_rejected += 1
            self.get_logger().warning(
                f'rejected target on {contract.TWIST_TARGET} (#{self.targets_rejected}, keeping '
                f'the last target): twist_target: {target} is not finite',
                throttle_duration_sec=1.0)
            return
        self.targets += 1
        self._t_target = time.monotonic()
        self._settle_time = math.nan
        command = self.loop.start(target, self._translation)
        if not self.loop.ff.monotone:
            self.get_logger().warning('the model twist map is not monotone (several '
                                      'equilibria): feed-forward inverts its rising envelope',
                                      throttle_duration_sec=10.0)
        self.get_logger().info(f'target {math.degrees(target):.2f} deg: feed-forward '
                               f'{math.degrees(self.loop.state.feedforward):.2f} deg')
        self._send(command)

    def _send(self, command: float) -> None:
        self._state = 'moving'
        self._rest_count = 0
        self._t_command = time.monotonic()
        self._command_pub.publish(Float64(data=float(command)))
        self._publish_status()

    def _on_disk(self, msg: Float64) -> None:
        self._disk = float(msg.data)
        self._disk_count += 1

    def _on_joints(self, msg: JointState) -> None:
        values = dict(zip(msg.name, msg.position))
        speeds = dict(zip(msg.name, msg.velocity)) if len(msg.velocity) == len(msg.name) else {}
        if contract.INNER_TRANSLATION in values:
            self._translation = float(values[contract.INNER_TRANSLATION])
        self._joint_seen = True
        if self._state != 'moving':
            return
        if time.monotonic() - self._t_command > self.get_parameter('settle_timeout').value:
            self._state = 'failed'
            self.get_logger().error(
                f'the rig did not settle on {math.degrees(self.loop.state.command):.2f} deg '
                f'within {self.get_parameter("settle_timeout").value:g} s')
            self._publish_status()
            return
        rotation = values.get(contract.INNER_ROTATION)
        half = max(self.loop.indexer_resolution / 2.0, 1e-9)
        at_rest = (rotation is not None and abs(rotation - self.loop.state.command) <= half
                   and all(v == 0.0 for v in speeds.values()))
        if not at_rest:
            self._rest_count = 0
            return
        self._rest_count += 1
        if self._rest_count == 1:
            self._rest_disk_index = self._disk_count
        if (self._rest_count < self.get_parameter('settle_samples').value
                or self._disk_count - self._rest_disk_index < 2):
            return
        command = self.loop.update(self._disk)
        if command is None:
            self._state = 'settled'
            self._settle_time = time.monotonic() - self._t_target
            s = self.loop.state
            line = (f'settled: target {math.degrees(s.target):.2f} deg, reading '
                    f'{math.degrees(s.reading):.2f} deg, error {math.degrees(s.error):.2f} deg, '
                    f'{s.iterations} correction(s), {self._settle_time:.2f} s')
            # One call site per severity: rclpy refuses a severity change at a call site.
            if self.loop.within_tolerance():
                self.get_logger().info(line)
            else:
                self.get_logger().warning(line + ' (outside the tolerance)')
            self._publish_status()
        else:
            self._send(command)

    # ------------------------------------------------------------------ status

    def status(self) -> DiagnosticStatus:
        s = self.loop.state
        within = self.loop.within_tolerance()
        settled = self._state == 'settled'
        if self._state == 'failed':
            level, message = 'ERROR', 'the rig did not settle on the command'
        elif settled and not within:
            level = 'WARN'
            message = (f'settled outside the tolerance: error {math.degrees(s.error):.2f} deg'
                       + ('' if self.loop.feedback else ' (feed-forward alone)'))
        elif settled:
            level, message = 'OK', f'settled: error {math.degrees(s.error):.2f} deg'
        elif self._state == 'moving':
            level, message = 'OK', f'moving to {math.degrees(s.command):.2f} deg'
        else:
            level, message = 'OK', 'idle: no target yet'
        values = {
            'state': self._state, 'settled': settled, 'within_tolerance': within,
            'target': s.target, 'reading': s.reading, 'error': s.error, 'command': s.command,
            'feedforward': s.feedforward, 'iterations': s.iterations,
            'target_deg': math.degrees(s.target), 'reading_deg': math.degrees(s.reading),
            'error_deg': math.degrees(s.error), 'command_deg': math.degrees(s.command),
            'feedback': self.loop.feedback, 'gain': self.loop.gain,
            'tolerance': self.loop.tolerance, 'max_iterations': self.loop.max_iterations,
            'settle_time': self._settle_time, 'translation': s.translation,
            'targets': self.targets, 'targets_rejected': self.targets_rejected,
        }
        return convert.diagnostic_status_msg(NODE_NAME, level, message, 'twist controller', values)

    def _publish_status(self) -> None:
        self._status_pub.publish(self.status())

    def _heartbeat(self) -> None:
        if self._state == 'moving' \
                and time.monotonic() - self._t_command > self.get_parameter('settle_timeout').value:
            self._state = 'failed'
            self.get_logger().error(
                f'the rig did not settle on {math.degrees(self.loop.state.command):.2f} deg within '
                f'{self.get_parameter("settle_timeout").value:g} s (joint states on '
                f'{contract.RIG_JOINT_STATES}: {"yes" if self._joint_seen else "none"})')
        self._publish_status()


def main(args: list[str] | None = None) -> int:
    """Run the controller until SIGINT or shutdown; 0, or 2 for a bad configuration."""
    init_ros(NODE_NAME, args)   # a bad configuration exits 2 with one line
    node = None
    status = 0
    try:
        node = TwistController()
        rclpy.spin(node)
    except ConfigError as exc:
        print(f'{NODE_NAME}: {exc}', file=sys.stderr, flush=True)
        status = EXIT_BAD_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():  # a callback cut short by the signal handler's shutdown is a normal stop
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
