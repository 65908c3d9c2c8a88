"""Closed-loop control of the distal twist: node ``twist_controller``.

Usage::

    twist_controller --ros-args --params-file config/rig.yaml
    python -m ctr_rig_driver.nodes.twist_controller --ros-args -p feedback:=false

Takes a target distal twist on /ctr/twist_target (std_msgs/Float64, rad, not wrapped: the
disk reads whole turns) and commands the inner tube's rotation on
/ctr/inner_rotation/command, with the loop of ``ctr_rig_driver.control.twist_loop``:

1. feed-forward: the inverse of the model's twist map, psi such that the mechanics core's
   distal twist alpha(psi) = target, at the translation the rig reads, rounded to the
   indexer's steps. With a calibrated reading model (``reading.*``, as the model node
   reads them: the file ``calibrate --write-config`` writes), the inverse of the predicted
   reading instead: the controller keeps the model's history along the commands it sent,
   relaxed where it first sees the rig (a rig reset: call ``~/reset_history`` with the
   rig's ``~/reset``), and takes the indexer step whose predicted reading is nearer;
2. feedback (``feedback: true``): once the rig has settled on the command
   (``ctr_rig_driver.control.settle``: ``settle_samples`` joint states on it and at rest, and two disk
   readings taken at rest: stamped no earlier than the first joint state at rest, on
   /ctr/rig/disk_reading_stamped; a rig that publishes only /ctr/rig/disk_reading has its
   readings counted as they arrive, which on a busy machine may be readings still queued
   from the motion), the error e = target - reading is integrated:
   command += gain * e / slope, the slope of the predicted reading along the correction
   (with a reading model) or alpha'(command) (without), in whole indexer steps (at least
   one step while |e| > tolerance), then it waits for the rig to settle again; until
   |e| <= ``tolerance`` or ``max_iterations`` corrections.

Status on /ctr/controller/status (diagnostic_msgs/DiagnosticStatus ``twist_controller``) on
every new target, every correction and when done, and every ``status_period`` s: values
state (idle, moving, settled, failed), settled (True once the controller is done with the
target and the rig is at rest), within_tolerance, target, reading, error, command,
feedforward, predicted (the predicted reading at the command; the elastic twist without a
reading model) (rad, and *_deg twins), iterations, feedback, tolerance, reading_model,
settle_time (s from the target to settled). Level OK (idle, moving, settled within tolerance), WARN (settled
outside the tolerance: feed-forward alone, or max_iterations used up), ERROR (the rig did
not settle within ``settle_timeout``). A non-finite target is rejected with a warning and
counted (``targets_rejected``); the controller keeps its last target.

A new target restarts from the feed-forward. Service ``~/reset_history`` (std_srvs/Trigger):
relax the reading history at the rig's current input. Exit status: 0 on SIGINT/shutdown; 2
with one line on stderr for a bad configuration.
"""
from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ctr_model.node import tube_parameters
from ctr_model.mechanics import MODELS
from ctr_model.params import default_tube_parameters, tube_set_from_parameters
from ctr_msgs_py import contract, messages
from ctr_msgs_py.node import (accept_integers_for_doubles, declare_parameters,
                              refuse_bad_changes, run_node)
from ctr_msgs_py.parameters import ConfigError, ParameterSpec, check_all

from ..control.settle import FAILED, MOVING, SETTLED, SettleWatch
from ..control.twist_loop import FeedForward, ReadingFeedForward, TwistLoop
from ..rig import DEGREE
from ctr_model.node import reading_parameters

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
    check_all(reading_parameters.READING_PARAMETERS, values)
    tubes = tube_set_from_parameters({**default_tube_parameters(), **{
        k: v for k, v in values.items() if k.startswith('tubes.') or k == 'translation_limits'}})
    reading_parameters.reading_model(values, tubes, 0.0)   # the reading model as a whole


def reading_feedforward(feedforward: FeedForward, values, tubes) -> ReadingFeedForward | None:
    """The reading model's inverse for ``reading.*`` ``values`` (None for ``none``); the
    model is rebuilt per translation (moment friction's contact follows it). ConfigError.
    """
    first = reading_parameters.reading_model(values, tubes, 0.0)
    if first.kind == 'none':
        return None
    models = {0: first}

    def model_at(translation: float):
        key = int(round(translation * 1e6))
        if key not in models:
            models[key] = reading_parameters.reading_model(values, tubes, translation)
        return models[key]

    return ReadingFeedForward(feedforward, model_at)


class TwistController(Node):
    """Feed-forward + feedback controller of the distal twist on the (simulated) rig;
    raises ConfigError when it cannot start.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        tubes = tube_parameters.declare_tube_parameters(self)
        values = declare_parameters(self, PARAMETERS)
        reading = reading_parameters.declare_reading_parameters(self)
        feedforward = FeedForward(tubes, values['model'])
        self.loop = TwistLoop(feedforward, reading=reading_feedforward(feedforward, reading, tubes))
        self._configure_loop()

        self._translation = 0.0
        self._rotation = math.nan
        self._joint_seen = False
        self._disk = math.nan
        self._disk_stamped = False      # the rig publishes stamped readings: use only those
        self._watch = SettleWatch()
        self._t_target = 0.0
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
        self.create_subscription(JointState, contract.RIG_DISK_READING_STAMPED,
                                 self._on_disk_stamped, contract.STATE_QOS)
        self.create_service(Trigger, '~/reset_history', self._on_reset_history)
        self._status_timer = self.create_timer(self.get_parameter('status_period').value,
                                               self._heartbeat)
        self.add_pre_set_parameters_callback(lambda ps: accept_integers_for_doubles(self, ps))
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f'twist controller up: feedback {"on" if self.loop.feedback else "off"}, gain '
            f'{self.loop.gain:g}, tolerance {math.degrees(self.loop.tolerance):g} deg, '
            f'max {self.loop.max_iterations} iterations, reading model {self._reading_kind()}')

    def _reading_kind(self) -> str:
        return self.get_parameter('reading.model').value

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
        for specs in (PARAMETERS, reading_parameters.READING_PARAMETERS):
            result = refuse_bad_changes(specs, parameters)
            if not result.successful:
                return result
        if reading_parameters.touches_reading(parameters) or tube_parameters.touches_tubes(parameters):
            try:
                tubes = tube_parameters.tube_set_from_node(self, parameters)
                reading_parameters.reading_model(reading_parameters.reading_values(self, parameters),
                                                 tubes, self._translation)
            except (ConfigError, ValueError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        rebuild = tube_parameters.touches_tubes(parameters) or any(p.name == 'model' for p in parameters)
        if rebuild or reading_parameters.touches_reading(parameters):
            tubes = tube_parameters.tube_set_from_node(self)
            feedforward = FeedForward(tubes, self.get_parameter('model').value) if rebuild else self.loop.ff
            self.loop.ff = feedforward
            self.loop.reading = reading_feedforward(
                feedforward, reading_parameters.reading_values(self), tubes)
            self._relax_reading()
        if any(p.name == 'status_period' for p in parameters):
            self.destroy_timer(self._status_timer)
            self._status_timer = self.create_timer(self.get_parameter('status_period').value,
                                                   self._heartbeat)
        self._configure_loop()

    # ------------------------------------------------------------------ reading history

    def _relax_reading(self) -> bool:
        """Relax the reading history at the rig's current input; False before the rig is seen."""
        if self.loop.reading is None or not math.isfinite(self._rotation):
            return False
        self.loop.reading.relax(self._rotation, self._translation)
        return True

    def _on_reset_history(self, request, response):
        if self.loop.reading is None:
            response.success = True
            response.message = 'reading.model is none: the feed-forward inverts the elastic twist'
        elif self._relax_reading():
            response.success = True
            response.message = (f'reading history relaxed at rotation {self._rotation!r} rad, '
                                f'translation {self._translation!r} m')
        else:
            response.success = False
            response.message = f'no rig joint states on {contract.RIG_JOINT_STATES} yet'
        return response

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
        self._watch.commanded(time.monotonic())
        self._command_pub.publish(Float64(data=float(command)))
        self._publish_status()

    def _on_disk(self, msg: Float64) -> None:
        # the plain reading only from a rig that offers no stamped one
        if not (self._disk_stamped or self.count_publishers(contract.RIG_DISK_READING_STAMPED)):
            self._take_disk(float(msg.data), None)

    def _on_disk_stamped(self, msg: JointState) -> None:
        # executors do not deliver two topics in time order: the stamp says when it was read
        if list(msg.name) != [contract.DISK_READING_JOINT] or len(msg.position) != 1:
            return
        self._disk_stamped = True
        self._take_disk(float(msg.position[0]), messages.stamp_ns(msg.header.stamp))

    def _take_disk(self, reading: float, stamp: int | None) -> None:
        self._disk = reading
        self._watch.disk_reading(stamp)

    def _on_joints(self, msg: JointState) -> None:
        values = dict(zip(msg.name, msg.position))
        speeds = dict(zip(msg.name, msg.velocity)) if len(msg.velocity) == len(msg.name) else {}
        if contract.INNER_TRANSLATION in values:
            self._translation = float(values[contract.INNER_TRANSLATION])
        if contract.INNER_ROTATION in values:
            first = not math.isfinite(self._rotation)
            self._rotation = float(values[contract.INNER_ROTATION])
            if first:
                self._relax_reading()   # the rig as first seen: taken as freshly reset
        self._joint_seen = True
        if self._watch.state != MOVING:
            return
        if self._watch.timed_out(time.monotonic(), self.get_parameter('settle_timeout').value):
            self.get_logger().error(
                f'the rig did not settle on {math.degrees(self.loop.state.command):.2f} deg '
                f'within {self.get_parameter("settle_timeout").value:g} s')
            self._publish_status()
            return
        if not self._watch.joint_state(values.get(contract.INNER_ROTATION), speeds.values(),
                                       self.loop.state.command, self.loop.indexer_resolution,
                                       messages.stamp_ns(msg.header.stamp),
                                       self.get_parameter('settle_samples').value):
            return
        command = self.loop.update(self._disk)
        if command is None:
            self._watch.settle()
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
        settled = self._watch.state == SETTLED
        if self._watch.state == FAILED:
            level, message = 'ERROR', 'the rig did not settle on the command'
        elif settled and not within:
            level = 'WARN'
            message = (f'settled outside the tolerance: error {math.degrees(s.error):.2f} deg'
                       + ('' if self.loop.feedback else ' (feed-forward alone)'))
        elif settled:
            level, message = 'OK', f'settled: error {math.degrees(s.error):.2f} deg'
        elif self._watch.state == MOVING:
            level, message = 'OK', f'moving to {math.degrees(s.command):.2f} deg'
        else:
            level, message = 'OK', 'idle: no target yet'
        values = {
            'state': self._watch.state, 'settled': settled, 'within_tolerance': within,
            'target': s.target, 'reading': s.reading, 'error': s.error, 'command': s.command,
            'feedforward': s.feedforward, 'predicted': s.predicted, 'iterations': s.iterations,
            'predicted_deg': math.degrees(s.predicted), 'reading_model': self._reading_kind(),
            'target_deg': math.degrees(s.target), 'reading_deg': math.degrees(s.reading),
            'error_deg': math.degrees(s.error), 'command_deg': math.degrees(s.command),
            'feedback': self.loop.feedback, 'gain': self.loop.gain,
            'tolerance': self.loop.tolerance, 'max_iterations': self.loop.max_iterations,
            'settle_time': self._settle_time, 'translation': s.translation,
            'targets': self.targets, 'targets_rejected': self.targets_rejected,
        }
        return messages.diagnostic_status_msg(NODE_NAME, level, message, 'twist controller', values)

    def _publish_status(self) -> None:
        self._status_pub.publish(self.status())

    def _heartbeat(self) -> None:
        if self._watch.timed_out(time.monotonic(), self.get_parameter('settle_timeout').value):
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
