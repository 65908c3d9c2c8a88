"""The model node ``ctr_model``: joint commands in, predicted twist and centerline out.

A thin shell over the core: subscription callback -> ``ctr_msgs_py.validate`` -> store the
newest command -> ``ctr_model.mechanics.solve`` -> ``ctr_msgs_py.convert`` encoders ->
publish. Topics, joint names and QoS are those of ``ctr_msgs_py.contract``.

Latest wins. Callbacks only validate and store the newest command; the node's spin loop
(:meth:`ModelNode.spin`) waits for a callback, then takes every command already queued on
the command subscriptions (running their callbacks) and then solves once, for the newest
command. A flood of
commands therefore never builds a backlog: commands superseded before they were solved are
counted (``commands_superseded`` in diagnostics), never queued. Everything runs in one
thread, so parameter changes, commands and solves never race.

Stamps. Every prediction of one solve (distal twist has no header; centerline, frames and
joint states do) carries the same stamp: the command's ``header.stamp`` when a JointState
command carries a non-zero stamp (so a bag, or a latency benchmark, pairs a prediction with
its command), otherwise the node's clock when the command was received (or when the
initial / reconfigured prediction was made). ``/ctr/model/joint_states`` carries the joint
values the prediction is for.

Branch history. Each solve passes the last published solution as ``previous=``, so the
node follows the branch the way the rig does; a change of the tubes or the model starts
afresh from the branch reached from rotation 0. Under latest wins the branch is followed
over the commands actually solved.

Parameters: the tube set and ``translation_limits`` (``ctr_model.node_params``), ``model``,
``samples``, ``frame_id``, ``initial_rotation``, ``initial_translation`` (read-only: the
joint values of the prediction published at start) and ``diagnostics_period``. A runtime
change is validated as a whole (tube set, model, samples, frame id, and a trial solve at
the current joint values) and either applied, with a new prediction published, or refused
with a one-line reason naming the parameter, leaving the node exactly as it was.

Bad commands get a throttled warning (1 s, per kind of problem) with the
``CommandRejected`` text, are counted in diagnostics by subject and by kind, and leave the
last valid prediction current. Bad configuration at start exits with status 2 and one line.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ctr_msgs_py import contract, convert, validate
from ctr_msgs_py.validate import CommandRejected, RejectionCounter

from . import node_params
from .mechanics import MODELS, Solution, TubeError, TubeSet, solve

NODE_NAME = 'ctr_model'
EXIT_BAD_CONFIG = node_params.EXIT_BAD_CONFIG
WARN_THROTTLE_SEC = 1.0
MAX_DRAIN = 200          # callbacks run per solve at most (bounds the latency of one loop)

NODE_PARAMETERS: dict[str, node_params.ParameterSpec] = {
    'model': node_params.ParameterSpec(
        'torsion', "mechanics model: torsion (torsional compliance, the paper's boundary-value "
        'problem), rigid (torsionally rigid) or in_plane', constraints='one of: ' + ', '.join(MODELS)),
    'samples': node_params.ParameterSpec(
        101, 'centerline samples, base to tip, in the Path and PoseArray', '', 2, 100000,
        constraints='integer >= 2'),
    'frame_id': node_params.ParameterSpec(
        contract.DEFAULT_FRAME_ID, 'frame of the predicted centerline (the robot base: z along '
        'the tubes at the base)', constraints='non-empty frame name'),
    'initial_rotation': node_params.ParameterSpec(
        0.0, 'inner tube rotation of the prediction published at start', 'rad',
        constraints='finite', read_only=True),
    'initial_translation': node_params.ParameterSpec(
        0.0, 'inner tube translation of the prediction published at start', 'm',
        constraints='within translation_limits', read_only=True),
    'diagnostics_period': node_params.ParameterSpec(
        1.0, 'period of the status published on /diagnostics', 's', 0.05, 60.0),
}
_NODE_PARAMETERS = ('model', 'samples', 'frame_id', 'diagnostics_period')   # changeable at runtime


@dataclass(frozen=True)
class Config:
    tubes: TubeSet
    model: str
    samples: int
    frame_id: str


class ConfigurationError(ValueError):
    """A configuration the node cannot start with; ``str()`` is ``parameter: reason``."""


def _check_frame_id(frame_id) -> str:
    if not isinstance(frame_id, str) or not frame_id.strip():
        raise TubeError('frame_id', f'expected a non-empty frame name, got {frame_id!r}')
    if '\0' in frame_id:
        raise TubeError('frame_id', 'cannot contain NUL characters')
    return frame_id


def _check_model(model) -> str:
    if model not in MODELS:
        raise TubeError('model', f'unknown model {model!r} (expected one of {", ".join(MODELS)})')
    return model


def _check_samples(samples) -> int:
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise TubeError('samples', f'expected an integer >= 2, got {samples!r}')
    return samples


class ModelNode(Node):
    """The ``ctr_model`` node. Call :meth:`configure` after construction, then :meth:`spin`."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._target = (0.0, 0.0)             # newest accepted joint values (rad, m)
        self._pending = None                  # (rotation, translation, (sec, nsec)) to solve
        self._pending_is_command = False
        self._solution: Solution | None = None
        self._stamp = (0, 0)
        self._reset_branch = False
        self._accepted = 0
        self._superseded = 0
        self._published = 0
        self._rejected = RejectionCounter()
        self._rejected_kinds: dict[str, int] = {}
        self._solve_failures = 0
        self._solve_time_max = 0.0
        self._reject_loggers: dict[str, object] = {}
        self._config: Config | None = None
        self._diag_timer = None
        self._command_subs = []
        self._can_take = True

    # --- setup -----------------------------------------------------------------------------

    def configure(self) -> None:
        """Declare the parameters, build the model, create the topics. Raises
        ConfigurationError (``parameter: reason``) on a configuration that cannot work."""
        try:
            node_params.declare_tube_parameters(self)
            self._declare_node_parameters()
            config = self._config_from_parameters()
            rotation = self.get_parameter('initial_rotation').value
            translation = self.get_parameter('initial_translation').value
            if not math.isfinite(rotation):
                raise TubeError('initial_rotation', f'must be finite, got {rotation}')
            try:
                config.tubes.check_translation(translation)
            except TubeError as exc:
                raise TubeError('initial_translation', exc.reason) from None
            solve(config.tubes, rotation, translation, samples=config.samples,
                  model=config.model)
        except TubeError as exc:
            raise ConfigurationError(str(exc)) from None
        self._config = config
        self._target = (float(rotation), float(translation))

        qos = contract.PREDICTION_QOS
        self._pub_twist = self.create_publisher(Float64, contract.MODEL_DISTAL_TWIST, qos)
        self._pub_path = self.create_publisher(Path, contract.MODEL_CENTERLINE, qos)
        self._pub_frames = self.create_publisher(PoseArray, contract.MODEL_FRAMES, qos)
        self._pub_joints = self.create_publisher(JointState, contract.MODEL_JOINT_STATES, qos)
        self._pub_diag = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS,
                                               contract.DIAGNOSTICS_QOS)
        cq = contract.COMMAND_QOS
        self._command_subs = [
            self.create_subscription(JointState, contract.JOINT_COMMANDS, self._on_joint_state, cq),
            self.create_subscription(Float64, contract.ROTATION_COMMAND, self._on_rotation, cq),
            self.create_subscription(Float64, contract.TRANSLATION_COMMAND, self._on_translation,
                                     cq),
        ]
        self._make_diag_timer()

        self.add_pre_set_parameters_callback(
            lambda params: node_params.coerce_numeric_parameters(self, params))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        self._pending = (self._target[0], self._target[1], self._now())
        self.get_logger().info(
            f'{config.model} model, {config.samples} samples in frame {config.frame_id!r}; '
            f'commands on {contract.JOINT_COMMANDS}, {contract.ROTATION_COMMAND}, '
            f'{contract.TRANSLATION_COMMAND}; translation limits '
            f'{list(config.tubes.translation_limits)} m')

    def _declare_node_parameters(self) -> None:
        for name, spec in NODE_PARAMETERS.items():
            node_params.declare_spec(self, name, spec)

    def _config_from_parameters(self, changes=()) -> Config:
        """The configuration of the node's parameters with ``changes`` applied; raises TubeError."""
        values = {name: self.get_parameter(name).value for name in _NODE_PARAMETERS}
        for p in changes:
            if p.name in values:
                values[p.name] = p.value
        tubes = node_params.tube_set_from_node(self, changes)
        return Config(tubes, _check_model(values['model']), _check_samples(values['samples']),
                      _check_frame_id(values['frame_id']))

    def _make_diag_timer(self) -> None:
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
        period = float(self.get_parameter('diagnostics_period').value)
        self._diag_timer = self.create_timer(period, self._publish_diagnostics)

    # --- parameters -----------------------------------------------------------------------

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        try:
            config = self._config_from_parameters(parameters)
            rotation, translation = self._target
            try:
                config.tubes.check_translation(translation)
            except TubeError:
                low, high = config.tubes.translation_limits
                raise TubeError('translation_limits', f'[{low}, {high}] m would exclude the '
                                f'current translation {translation} m') from None
            # A trial solve: a change that the core cannot solve is refused here.
            solve(config.tubes, rotation, translation, samples=config.samples,
                  model=config.model)
        except TubeError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except Exception as exc:  # never raise out of a callback
            return SetParametersResult(successful=False,
                                       reason=f'{parameters[0].name}: {exc}'.replace('\n', ' '))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, parameters) -> None:
        names = {p.name for p in parameters}
        try:
            if 'diagnostics_period' in names:
                self._make_diag_timer()
            if not names & (set(node_params.tube_parameter_names()) | {'model', 'samples',
                                                                       'frame_id'}):
                return
            old = self._config
            self._config = self._config_from_parameters()
            if old is None or old.tubes != self._config.tubes or old.model != self._config.model:
                self._reset_branch = True
            self._pending = (self._target[0], self._target[1], self._now())
            self._pending_is_command = False
            self.get_logger().info('parameters changed: ' + ', '.join(
                f'{p.name}={p.value!r}' for p in parameters) + '; new prediction published')
        except Exception as exc:  # cannot happen after validation; never raise
            self.get_logger().error(f'applying parameters failed: {exc}')

    # --- commands -------------------------------------------------------------------------

    def _now(self) -> tuple[int, int]:
        return self.get_clock().now().seconds_nanoseconds()

    def _reject(self, topic: str, exc: CommandRejected) -> None:
        self._rejected.record(exc)
        kind = exc.kind
        self._rejected_kinds[kind] = self._rejected_kinds.get(kind, 0) + 1
        logger = self._reject_loggers.get(kind)
        if logger is None:
            # One logger object per kind: rclpy keeps the throttle state per logger object
            # and call site, so a NaN does not hide the unknown joint name that follows it.
            logger = rclpy.logging.get_logger(self.get_logger().name)
            self._reject_loggers[kind] = logger
        logger.warning(f'rejected command on {topic}: {exc} '
                       f'({self._rejected.total} rejected so far)',
                       throttle_duration_sec=WARN_THROTTLE_SEC)

    def _accept(self, command: validate.JointCommand, stamp: tuple[int, int]) -> None:
        rotation = self._target[0] if command.rotation is None else command.rotation
        translation = self._target[1] if command.translation is None else command.translation
        self._target = (rotation, translation)
        if self._pending is not None and self._pending_is_command:
            self._superseded += 1
        self._pending = (rotation, translation, stamp)
        self._pending_is_command = True
        self._accepted += 1

    def _guarded(self, topic: str, parse, msg) -> None:
        try:
            command = parse(msg)
        except CommandRejected as exc:
            self._reject(topic, exc)
            return
        except Exception as exc:  # a message validation did not foresee: reject, never raise
            self._reject(topic, CommandRejected(topic, f'cannot read the command ({exc})'))
            return
        stamp = None
        header = getattr(msg, 'header', None)
        if header is not None and (header.stamp.sec or header.stamp.nanosec):
            stamp = (header.stamp.sec, header.stamp.nanosec)
        self._accept(command, stamp or self._now())

    def _limits(self):
        return self._config.tubes.translation_limits

    def _on_joint_state(self, msg) -> None:
        self._guarded(contract.JOINT_COMMANDS,
                      lambda m: validate.from_joint_state(m, self._limits()), msg)

    def _on_rotation(self, msg) -> None:
        self._guarded(contract.ROTATION_COMMAND, validate.from_rotation, msg)

    def _on_translation(self, msg) -> None:
        self._guarded(contract.TRANSLATION_COMMAND,
                      lambda m: validate.from_translation(m, self._limits()), msg)

    # --- solve and publish ----------------------------------------------------------------

    def solve_pending(self) -> bool:
        """Solve the newest pending command (if any) and publish; True if published."""
        if self._pending is None:
            return False
        rotation, translation, (sec, nsec) = self._pending
        self._pending = None
        self._pending_is_command = False
        config = self._config
        previous = None if self._reset_branch else self._solution
        try:
            sol = solve(config.tubes, rotation, translation, samples=config.samples,
                        model=config.model, previous=previous)
        except Exception as exc:  # validated already; a core failure must not kill the node
            self._solve_failures += 1
            self.get_logger().error(f'solve failed at rotation {rotation} rad, translation '
                                    f'{translation} m: {exc}',
                                    throttle_duration_sec=WARN_THROTTLE_SEC)
            return False
        self._reset_branch = False
        self._solution = sol
        self._stamp = (sec, nsec)
        self._solve_time_max = max(self._solve_time_max, sol.solve_time)
        frame = config.frame_id
        try:
            self._pub_twist.publish(convert.encode_float64(sol.distal_twist))
            self._pub_path.publish(convert.encode_path(sec, nsec, frame, sol.positions,
                                                       sol.quaternions))
            self._pub_frames.publish(convert.encode_pose_array(sec, nsec, frame, sol.positions,
                                                               sol.quaternions))
            self._pub_joints.publish(convert.encode_joint_state(
                sec, nsec, contract.JOINT_NAMES, (rotation, translation)))
        except Exception as exc:  # e.g. the context shut down mid-publish
            if self.context.ok():
                self.get_logger().error(f'publishing failed: {exc}',
                                        throttle_duration_sec=WARN_THROTTLE_SEC)
            return False
        self._published += 1
        return True

    def drain_commands(self) -> int:
        """Run the command callbacks for every command already received; returns how many.

        Takes the messages straight from the subscriptions, as the executor does
        (``subscription.handle.take_message``), without building a wait set: in rclpy a
        wait set costs about a millisecond, a take some microseconds. Latest wins: the
        callbacks only validate and store, so after this the newest command is pending.
        """
        count = 0
        if not self._can_take:
            return count
        for sub in self._command_subs:
            for _ in range(MAX_DRAIN):
                try:
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                except AttributeError:        # an rclpy without take_message: spin only
                    self._can_take = False
                    return count
                except Exception:             # e.g. shutting down
                    return count
                if taken is None:
                    break
                count += 1
                sub.callback(taken[0])
        return count

    def spin(self, executor) -> None:
        """Run until shutdown: wait for one callback, drain the command queues, solve the
        newest command once, publish; repeat."""
        while self.context.ok():
            if self._pending is None:
                executor.spin_once(timeout_sec=0.5)
            self.drain_commands()
            self.solve_pending()

    # --- diagnostics ----------------------------------------------------------------------

    def diagnostic_values(self) -> dict:
        sol = self._solution
        config = self._config
        values = {}
        if sol is not None:
            values.update({
                'lambda': sol.stability_number,
                'stability_margin': sol.stability_margin,
                'unique_for_all_inputs': sol.unique_for_all_inputs,
                'equilibria': len(sol.equilibria),
                'branch': sol.branch,
                'branch_stable': sol.stable,
                'rotation': sol.rotation,
                'translation': sol.translation,
                'distal_twist': sol.distal_twist,
                'solve_time_ms': sol.solve_time * 1e3,
            })
        values.update({
            'solve_time_max_ms': self._solve_time_max * 1e3,
            'model': config.model,
            'samples': config.samples,
            'frame_id': config.frame_id,
            'commands_accepted': self._accepted,
            'commands_superseded': self._superseded,
            'commands_rejected': self._rejected.total,
            'predictions_published': self._published,
            'solve_failures': self._solve_failures,
        })
        for subject, count in sorted(self._rejected.by_subject.items()):
            values[f'rejected.{subject}'] = count
        for kind, count in sorted(self._rejected_kinds.items()):
            values[f'rejected_kind.{kind}'] = count
        if self._rejected.last:
            values['last_rejection'] = self._rejected.last
        return values

    def _publish_diagnostics(self) -> None:
        try:
            sol = self._solution
            if sol is None:
                level, message = 'STALE', 'no prediction yet'
            elif self._solve_failures:
                level, message = 'ERROR', f'{self._solve_failures} solves failed'
            elif not sol.stable:
                level, message = 'WARN', 'the followed equilibrium is unstable (snap expected)'
            elif len(sol.equilibria) > 1:
                level, message = 'OK', f'{len(sol.equilibria)} equilibria at this input'
            else:
                level, message = 'OK', 'predicting'
            if self._rejected.total:
                message += f'; {self._rejected.total} commands rejected'
            status = (f'{self.get_name()}: prediction', level, message, NODE_NAME,
                      self.diagnostic_values())
            self._pub_diag.publish(convert.diagnostic_array_msg(self._now(), [status]))
        except Exception as exc:  # never raise out of a callback
            if self.context.ok():
                self.get_logger().error(f'diagnostics failed: {exc}',
                                        throttle_duration_sec=WARN_THROTTLE_SEC)


def main(args=None) -> int:
    node_params.init_ros(NODE_NAME, args)   # a bad configuration exits 2 with one line
    node = None
    status = 0
    try:
        node = ModelNode()
        try:
            node.configure()
        except ConfigurationError as exc:
            print(f'{NODE_NAME}: {exc}', file=sys.stderr, flush=True)
            status = EXIT_BAD_CONFIG
        else:
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            try:
                node.spin(executor)
            finally:
                executor.shutdown(timeout_sec=0.5)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            try:
                node.destroy_node()
            except Exception:
                pass
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
