"""Closed-loop control of the distal twist: node ``twist_controller``.

Usage::

    twist_controller --ros-args --params-file config/rig.yaml
    python -m ctr_rig_driver.nodes.twist_controller --ros-args -p feedback:=false

Takes a target distal twist on /ctr/twist_target (std_msgs/Float64, rad, not wrapped: the
disk reads whole turns) and commands the inner tube's rotation on
/ctr/inner_rotation/command, with the loop of ``ctr_rig_driver.control.twist_loop``:

1. feed-forward: the inverse of the model's twist map, psi such that the mechanics core's
   distal twist alpha(psi) = target, at the translation the rig reads, rounded to the
   indexer's steps;
2. feedback (``feedback: true``): once the rig has settled on the command
   (``settle_samples`` joint states on it and at rest, ``ctr_rig_driver.rig``, and a fresh
   disk reading), the error e = target - reading of /ctr/rig/disk_reading is integrated:
   command += gain * e / alpha'(command), in whole indexer steps (at least one step while
   |e| > tolerance), then it waits for the rig to settle again; until |e| <= ``tolerance``
   or ``max_iterations`` corrections.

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
import time

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ctr_model import tube_parameters
from ctr_model.mechanics import MODELS
from ctr_msgs_py import contract, convert
from ctr_msgs_py.node import (accept_integers_for_doubles, declare_parameters,
                              refuse_bad_changes, run_node)
from ctr_msgs_py.parameters import ParameterSpec, check_all

from ..control.twist_loop import FeedForward, TwistLoop
from ..rig import DEGREE, at_rest, on_target

NODE_NAME = contract.CONTROLLER_NODE

PARAMETERS: dict[str, ParameterSpec] = {
    'feedback': ParameterSpec(True, 'integral feedback on the disk reading (false: '
                              'feed-forward alone)'),
    'gain': ParameterSpec(1.0, 'integral gain: command += gain * error / model slope, per '
                          'correction', bounds=(0.05, 2.0)),
    'tolerance': ParameterSpec(DEGREE, 'settled when |target - disk reading| is at most this '
                               '(default one disk division)', 'rad', (0.0, math.pi)),
    'max_iterations': ParameterSpec(30, 'most feedback corrections per target', bounds=(0, 1000)),
    'indexer_resolution': ParameterSpec(DEGREE, "step of the indexer's scale: commands are "
                                        'multiples of it (0: any angle)', 'rad', (0.0, math.pi / 2)),
    'settle_samples': ParameterSpec(5, 'consecutive rig joint states at rest on the command '
                                    'before the disk is read', bounds=(1, 1000)),
    'settle_timeout': ParameterSpec(10.0, 'the rig must reach each command within this (else '
                                    'ERROR)', 's', (0.1, 600.0)),
    'status_period': ParameterSpec(0.5, 'period of the status heartbeat', 's', (0.02, 60.0)),
    'model': ParameterSpec('torsion', 'mechanics model of the feed-forward', one_of=MODELS),
}


def startup_check(values) -> None:
    """The start-up values of the controller's parameters (files and -p)."""
    tube_parameters.check_tube_values(values)
    check_all(PARAMETERS, values)


class TwistController(Node):
    """Feed-forward + feedback controller of the distal twist on the (simulated) rig;
    raises ConfigError when it cannot start.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        tubes = tube_parameters.declare_tube_parameters(self)
        values = declare_parameters(self, PARAMETERS)
        self.loop = TwistLoop(FeedForward(tubes, values['model']))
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
        self.add_pre_set_parameters_callback(lambda ps: accept_integers_for_doubles(self, ps))
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f'twist controller up: feedback {"on" if self.loop.feedback else "off"}, gain '
            f'{self.loop.gain:g}, tolerance {math.degrees(self.loop.tolerance):g} deg, '
            f'max {self.loop.max_iterations} iterations')

    # ------------------------------------------------------------------ parameters

    def _configure_loop(self) -> None:
        get = lambda name: self.get_parameter(name).value  # noqa: E731
        self.loop.feedback = bool(get('feedback'))
        self.loop.gain = float(get('gain'))
        self.loop.tolerance = float(get('tolerance'))
        self.loop.max_iterations = int(get('max_iterations'))
        self.loop.indexer_resolution = float(get('indexer_resolution'))

    def _check_parameters(self, parameters) -> SetParametersResult:
        result = tube_parameters.check_tube_change(self, parameters)
        if not result.successful:
            return result
        return refuse_bad_changes(PARAMETERS, parameters)

    def _apply_parameters(self, parameters) -> None:
        if tube_parameters.touches_tubes(parameters) or any(p.name == 'model' for p in parameters):
            self.loop.ff = FeedForward(tube_parameters.tube_set_from_node(self),
                                       self.get_parameter('model').value)
        if any(p.name == 'status_period' for p in parameters):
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
        settled = (rotation is not None
                   and on_target(rotation, self.loop.state.command,
                                 self.loop.indexer_resolution / 2.0)
                   and all(at_rest(v) for v in speeds.values()))
        if not settled:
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
    return run_node(TwistController, NODE_NAME, args, startup_check=startup_check)


if __name__ == '__main__':
    raise SystemExit(main())
