"""The model node ``ctr_model``: joint commands and a tip wrench in, predicted twist, disk
reading and centerline out.

A thin shell over the core: raw command bytes -> ``ctr_msgs_py.convert`` decoders ->
``ctr_msgs_py.validate`` -> the newest command waits -> ``ctr_model.mechanics.solve`` ->
``ctr_msgs_py.convert`` encoders -> publish. Topics, joint names and QoS are those of
``ctr_msgs_py.contract``.

Latest wins: callbacks only validate and keep the newest command; the spin loop waits on
its own wait set, takes every command already queued
(:class:`~ctr_model.node.command_intake.CommandIntake`) and then solves once, for the newest,
so a flood never builds a backlog; services and timers go to the executor only when one
is ready. Commands superseded before they were solved are counted
(``commands_superseded``). One thread: parameter changes, commands and solves never race.

Tubes: a two-tube parameter file (a TubeSet: the joints ``inner_rotation`` and
``inner_translation``, the outer fixed, on today's topics) or an N-tube file
(``tubes.names``, a TubeStack: every tube's ``<name>_rotation`` and ``<name>_translation``
on /ctr/joint_commands and on ``/ctr/<joint>/command``; the constraints between tube ends
checked per command), ``ctr_model.node.joints``. A joint not commanded stays where it is.
The tip wrench (/ctr/tip_wrench: base frame, latest wins) is an input like the joints: a new
one alone makes a prediction; with it and ``gravity`` the core answers on its general path.

Every prediction publishes one distal twist (elastic), one disk reading, one Path, one
PoseArray, one model JointState, one JointState of the tubes' distal twists and the tip
wrench it was made for. Markers (``/ctr/model/tubes``) go out at most
``marker_rate`` times a second, for the newest prediction, and once more after the last
one (a trailing publish), so a viewer always shows the latest prediction; a DELETEALL
goes first after start and whenever the tubes or the frame change.

Disk reading: with ``reading.model: none`` it is the elastic twist. Otherwise the reading
model's history advances through every accepted command, superseded ones included
(:class:`~ctr_model.reading.ReadingHistory`: twist-only solves at the turning
points, the newest command's twist from its prediction). ``~/reset_history``
(std_srvs/Trigger) relaxes it at the current elastic twist and publishes a new
prediction; a change of the tubes, the model, ``gravity`` or ``reading.*`` relaxes it too.
For N tubes or under a load every accepted input is a turning point (docs/model.md §14.9).

When the history fails (a core failure while it folds in a turning point or the newest
command), the prediction's disk reading is published as NaN: there is no predicted reading
for it, and the contract keeps one reading per prediction. The failure and its reason go
to the log (one line) and to ``/diagnostics`` (``reading_history_failures``,
``reading_history_last_failure``, ``readings_not_predicted``), and the history relaxes
itself at that prediction's elastic twist (``reading_history_self_resets``; said in the
same line), so the next prediction has a reading again. Test hook: the environment
variable ``CTR_MODEL_TEST_HISTORY_FAILS_ABOVE`` (rad) makes the history fail on purpose
above that elastic twist (``ctr_model.reading.FAULT_ENV``; for the tests only).

Stamps: every prediction of one solve carries the command's ``header.stamp`` when a
JointState command (or a WrenchStamped) carries a non-zero one (so a bag pairs a prediction
with its command), otherwise the node's clock when the command arrived (or when the prediction at start or
after a parameter change was made).

Branch history: each solve follows the branch of the last one (``previous=``), as the rig
does (with a reading model, the twist-only solves at turning points count as solves); a
change of the tubes or the model starts afresh from rotation 0.

A runtime change is validated as a whole (tube set, model, samples, frame id, gravity, the
tip-wrench limits against the wrench in force, the reading model at the current translation,
and a trial solve at the current joint values and wrench) and
either applied, with a new prediction published, or refused with a one-line reason naming
the parameter, leaving the node as it was.

Why one module of about 750 lines: it is one node's wiring, in sections (parameters, the
reading history, commands, the prediction loop, markers, diagnostics); what stands alone
lives beside it (command_intake, joints, markers, diagnostics; the history in
ctr_model.reading.tracking).
"""
from __future__ import annotations

import math
import os
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, WrenchStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from ctr_msgs_py import contract, convert, messages, validate
from ctr_msgs_py.node import (accept_integers_for_doubles, declare_parameters,
                              refuse_bad_changes, run_node)
from ctr_msgs_py.parameters import ConfigError, ParameterSpec, check_all
from ctr_msgs_py.validate import CommandRejected, RejectionCounter

from ..mechanics import MODELS, Solution, TubeError, TubeSet, solve
from ..reading import FAULT_ENV, ReadingHistory, ReadingModels
from . import diagnostics as model_diagnostics
from . import markers, reading_parameters, tube_parameters
from .command_intake import CommandIntake, PendingPrediction
from .joints import ZERO_WRENCH, JointLayout, initial_conflict, initial_specs

NODE_NAME = contract.MODEL_NODE
WARN_THROTTLE_SEC = 1.0
IDLE_WAIT_SEC = 0.1            # longest wait: how soon the loop notices a shutdown

PARAMETERS: dict[str, ParameterSpec] = {
    'model': ParameterSpec(
        'torsion', "mechanics model: torsion (torsional compliance, the paper's boundary-value "
        'problem), rigid (torsionally rigid) or in_plane', one_of=MODELS),
    'samples': ParameterSpec(
        101, 'centerline samples, base to tip, in the Path and PoseArray', bounds=(2, 100000)),
    'frame_id': ParameterSpec(
        contract.DEFAULT_FRAME_ID, 'frame of the predicted centerline (the robot base: z along '
        'the tubes at the base)', note='non-empty frame name'),
    'initial_rotation': ParameterSpec(
        0.0, 'inner tube rotation of the prediction published at start (N tubes: the innermost '
        "tube's; initial.<joint> for every joint)", 'rad', read_only=True),
    'initial_translation': ParameterSpec(
        0.0, 'inner tube translation of the prediction published at start (N tubes: the '
        "innermost tube's)", 'm', read_only=True, note='within translation_limits'),
    'max_tip_force': ParameterSpec(
        validate.DEFAULT_MAX_TIP_FORCE, f'largest tip force magnitude accepted on '
        f'{contract.TIP_WRENCH}', 'N', bounds=(0.0, 1000.0),
        note='at least the force of the wrench in force'),
    'max_tip_moment': ParameterSpec(
        validate.DEFAULT_MAX_TIP_MOMENT, f'largest tip moment magnitude accepted on '
        f'{contract.TIP_WRENCH}', 'N m', bounds=(0.0, 100.0),
        note='at least the moment of the wrench in force'),
    'gravity': ParameterSpec(
        [0.0, 0.0, 0.0], "gravity on the tubes' own weight, base-frame components (the tubes "
        'with a density: tubes.<name>.density of an N-tube file)', 'm/s^2', bounds=(-1000.0, 1000.0),
        note='three values'),
    'diagnostics_period': ParameterSpec(
        1.0, 'period of the status published on /diagnostics', 's', bounds=(0.05, 60.0)),
    'marker_rate': ParameterSpec(
        30.0, 'most marker messages a second on /ctr/model/tubes (the last prediction is '
        'always drawn; 0: no markers)', 'Hz', bounds=(0.0, 1000.0)),
}
_PREDICTION_PARAMETERS = ('model', 'samples', 'frame_id', 'gravity')   # a change: a new prediction


def _check_frame_id(frame_id: str) -> str:
    if not frame_id.strip():
        raise TubeError('frame_id', f'expected a non-empty frame name, got {frame_id!r}')
    if '\0' in frame_id:
        raise TubeError('frame_id', 'cannot contain NUL characters')
    return frame_id


def _check_gravity(gravity) -> tuple[float, float, float]:
    values = tuple(float(v) for v in gravity)
    if len(values) != 3:
        raise TubeError('gravity', f'expected three values (gx, gy, gz) in m/s^2, got {list(values)}')
    return values


def _start(layout: JointLayout, initial: dict) -> tuple:
    return tuple(initial[f'initial.{joint}'] for joint in layout.names)


def startup_check(values) -> None:
    """The start-up values of the node's parameters (files and -p), before rcl reads them."""
    tubes = tube_parameters.check_any_tube_values(values)
    check_all(PARAMETERS, values)
    layout = JointLayout.of(tubes)
    initial = check_all(initial_specs(layout), values)
    conflict = initial_conflict(layout, values)
    if conflict is not None:
        raise conflict
    if 'gravity' in values:
        _check_gravity(values['gravity'])
    checked = check_all(reading_parameters.READING_PARAMETERS, values)
    unknown = {k: v for k, v in values.items() if k.startswith('reading.') and k not in checked}
    legacy = {k: values[k] for k in ('initial_rotation', 'initial_translation') if k in values}
    specs = initial_specs(layout, legacy)
    start = _start(layout, {name: initial.get(name, spec.default) for name, spec in specs.items()})
    try:
        layout.check_start(start)
    except TubeError:
        return   # the node names the start
    reading_parameters.reading_model({**checked, **unknown}, layout.contact_tubes(),
                                     layout.contact_translation(start))


class ModelNode(Node):
    """The ``ctr_model`` node; raises ConfigError (``parameter: reason``) when its
    configuration cannot work. Run it with :meth:`spin`.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._tube_parameters, tubes = tube_parameters.NodeTubes.declare(self)
        values = declare_parameters(self, PARAMETERS)
        layout = JointLayout.of(tubes)
        initial = declare_parameters(self, initial_specs(layout, values))
        reading_values = reading_parameters.declare_reading_parameters(self)
        start = _start(layout, initial)
        try:
            _check_frame_id(values['frame_id'])
            gravity = _check_gravity(values['gravity'])
            try:
                layout.check_start(start)
            except TubeError as exc:
                raise _start_error(layout, exc, start, values) from None
            solve(tubes, *layout.solve_args(start), samples=values['samples'], model=values['model'],
                  gravity=_gravity_for(tubes, gravity))
        except TubeError as exc:
            raise ConfigError(exc.parameter, exc.reason) from None
        reading_parameters.reading_model(reading_values, layout.contact_tubes(),
                                         layout.contact_translation(start))
        self._tubes = tubes
        self._layout = layout
        self._gravity = gravity
        self._target = start                         # newest accepted joint values (rad, m)
        self._wrench = ZERO_WRENCH                   # newest accepted tip wrench (N, N m)
        self._pending: PendingPrediction | None = PendingPrediction(
            start, ZERO_WRENCH, self._now(), from_command=False)
        self._solution: Solution | None = None        # the last published prediction
        self._solution_stamp = (0, 0)
        self._solution_wrench = ZERO_WRENCH
        self._solution_joints = start
        self._follow: Solution | None = None          # the branch the next solve follows
        self._accepted = 0
        self._wrenches_accepted = 0
        self._superseded = 0
        self._published = 0
        self._rejected = RejectionCounter()
        self._rejected_kinds: dict[str, int] = {}
        self._reject_loggers: dict[str, object] = {}
        self._solve_failures = 0
        self._solve_time_max = 0.0
        self._disk_reading: float | None = None
        self._history_resets = 0
        self._history: ReadingHistory | None = None
        self._history_fails_above = _history_fault_hook()
        self._history_fault: str | None = None    # a failure not yet answered by a relax
        self._history_failures = 0
        self._history_last_failure = ''
        self._history_self_resets = 0
        self._readings_not_predicted = 0
        self._use_reading(reading_values)
        self._markers = markers.MarkerSchedule(values['marker_rate'])

        qos = contract.PREDICTION_QOS
        self._pub_twist = self.create_publisher(Float64, contract.MODEL_DISTAL_TWIST, qos)
        self._pub_reading = self.create_publisher(Float64, contract.MODEL_DISK_READING, qos)
        self._pub_path = self.create_publisher(Path, contract.MODEL_CENTERLINE, qos)
        self._pub_frames = self.create_publisher(PoseArray, contract.MODEL_FRAMES, qos)
        self._pub_joints = self.create_publisher(JointState, contract.MODEL_JOINT_STATES, qos)
        self._pub_tube_twists = self.create_publisher(JointState, contract.MODEL_TUBE_TWISTS, qos)
        self._pub_wrench = self.create_publisher(WrenchStamped, contract.MODEL_TIP_WRENCH, qos)
        self._pub_tubes = self.create_publisher(MarkerArray, contract.MODEL_TUBES, qos)
        self._pub_diag = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS,
                                               contract.DIAGNOSTICS_QOS)
        # Raw subscriptions: the commands are decoded by ctr_msgs_py.convert, not built as
        # rclpy message objects (which costs several times the decode).
        cq = contract.COMMAND_QOS
        subscriptions = [self.create_subscription(JointState, contract.JOINT_COMMANDS,
                                                  self._on_joint_state, cq, raw=True)]
        for joint, topic in layout.command_topics():
            subscriptions.append(self.create_subscription(
                Float64, topic, lambda data, joint=joint, topic=topic: self._on_joint(joint, topic, data),
                cq, raw=True))
        subscriptions.append(self.create_subscription(WrenchStamped, contract.TIP_WRENCH,
                                                      self._on_wrench, cq, raw=True))
        self._intake = CommandIntake(subscriptions, node=self)
        self.create_service(Trigger, '~/reset_history', self._on_reset_history)
        self._diag_timer = None
        self._make_diag_timer()
        self.add_pre_set_parameters_callback(lambda ps: accept_integers_for_doubles(self, ps))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        topics = [contract.JOINT_COMMANDS] + [t for _, t in layout.command_topics()] + [contract.TIP_WRENCH]
        if layout.stack:
            limits = ', '.join(f'{name} {list(lim)}' for name, lim in
                               zip(tubes.names, tubes.translation_limits))
            what = f'{tubes.count} tubes ({", ".join(tubes.names)}), translation limits {limits} m'
        else:
            what = f'translation limits {list(tubes.translation_limits)} m'
        self.get_logger().info(
            f'{self._value("model")} model, {self._value("samples")} samples in frame '
            f'{self._value("frame_id")!r}, reading model {self._value("reading.model")}; '
            f'commands on {", ".join(topics)}; {what}')

    def _value(self, name: str):
        return self.get_parameter(name).value

    def _make_diag_timer(self) -> None:
        if self._diag_timer is not None:
            self.destroy_timer(self._diag_timer)
        self._diag_timer = self.create_timer(self._value('diagnostics_period'),
                                             self._publish_diagnostics)

    def _solve(self, joints: tuple, wrench: tuple, samples: int) -> Solution:
        """The core at these joint values and this wrench, following the branch of the last
        solve (no wrench and no gravity given when zero: two unloaded tubes keep the exact path).
        """
        return solve(self._tubes, *self._layout.solve_args(joints), samples=samples,
                     model=self._value('model'), previous=self._follow,
                     wrench=None if wrench == ZERO_WRENCH else wrench,
                     gravity=_gravity_for(self._tubes, self._gravity))

    def _where(self, joints: tuple, wrench: tuple) -> str:
        """An input in words, for a log line: today's 'rotation ... rad, translation ... m'
        for two tubes, every joint for N; the wrench when there is one.
        """
        if self._layout.stack:
            pairs = zip(self._layout.names, joints)
            text = 'joints ' + ', '.join(f'{name} {value!r}' for name, value in pairs)
        else:
            text = f'rotation {joints[0]!r} rad, translation {joints[1]!r} m'
        return text if wrench == ZERO_WRENCH else f'{text}, tip wrench {list(wrench)}'

    # --- the reading model and its history ------------------------------------------------

    def _use_reading(self, values: dict) -> None:
        """Take ``reading.*`` values (already checked) and relax the history at the target."""
        values, layout = dict(values), self._layout
        self._reading = ReadingModels(
            values['reading.model'],
            lambda translation: reading_parameters.reading_model(values, layout.contact_tubes(),
                                                                 translation),
            lambda line: self.get_logger().warning(line, throttle_duration_sec=WARN_THROTTLE_SEC))
        self._history_fault = None
        if values['reading.model'] == 'none':
            self._history = None
            return
        self._history = ReadingHistory(self._reading.at, self._elastic_twist_at,
                                       self._history_fails_above)
        self._relax_history()

    def _elastic_twist_at(self, rotation, translation) -> float:
        """A twist-only solve (no centerline) following the branch, at a history input
        (``JointLayout.history_key``); rad.
        """
        joints, wrench = self._layout.from_history_key(rotation, translation)
        sol = self._solve(joints, wrench, 0)
        self._follow = sol
        return sol.distal_twist

    def _relax_history(self) -> None:
        key = self._layout.history_key(self._target, self._wrench)
        self._history.relax(*key, self._elastic_twist_at(*key))
        self._history_resets += 1
        self._history_fault = None

    def _history_failed(self, reason: str) -> None:
        """The history is no longer where the commands left it: count it, keep the reason;
        the next prediction publishes no reading (NaN) and relaxes it.
        """
        self._history_failures += 1
        self._history_last_failure = reason
        if self._history_fault is None:
            self._history_fault = reason

    def _predicted_reading(self, joints: tuple, wrench: tuple, elastic_twist: float) -> float:
        """The history's reading for this prediction (rad), or NaN when the history failed:
        then it relaxes at this prediction's elastic twist, and says so in one line.
        """
        key = self._layout.history_key(joints, wrench)
        where = self._where(joints, wrench)
        if self._history_fault is None:
            try:
                return self._history.commit(*key, elastic_twist).reading
            except Exception as exc:  # a core failure must not kill the node
                self._history_failed(f'reading history failed at {where}: {_one_line(exc)}')
        failure, self._history_fault = self._history_fault, None
        self._readings_not_predicted += 1
        try:
            self._history.relax(*key, elastic_twist)
        except Exception as exc:
            self._history_fault = failure      # still failed: the next prediction tries again
            then = f'relaxing it failed too ({_one_line(exc)})'
        else:
            self._history_self_resets += 1
            then = f'the history relaxed itself at elastic twist {elastic_twist!r} rad ({where})'
        self._history_last_failure = f'{failure}; {then}'
        self.get_logger().error(f'{failure}: no predicted reading for this prediction (NaN on '
                                f'{contract.MODEL_DISK_READING}); {then}',
                                throttle_duration_sec=WARN_THROTTLE_SEC)
        return math.nan

    def _on_reset_history(self, request, response):
        if self._history is None:
            response.success = True
            response.message = ('reading.model is none: the disk reading is the elastic twist, '
                                'there is no history to relax')
            return response
        try:
            self._relax_history()
        except Exception as exc:  # never raise out of a callback
            response.success = False
            response.message = f'cannot relax the history: {exc}'.replace('\n', ' ')
            return response
        if self._pending is None:
            self._pending = PendingPrediction(self._target, self._wrench, self._now(),
                                              from_command=False)
        state = self._history.state
        response.success = True
        response.message = (f'history relaxed at elastic twist {state.elastic_twist!r} rad, '
                            f'reading {state.reading!r} rad')
        self.get_logger().info(response.message)
        return response

    # --- parameters -----------------------------------------------------------------------

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        for specs in (PARAMETERS, reading_parameters.READING_PARAMETERS):
            result = refuse_bad_changes(specs, parameters)
            if not result.successful:
                return result
        result = self._tube_parameters.check_change(self, parameters)
        if not result.successful:
            return result
        values = {name: self._value(name) for name in _PREDICTION_PARAMETERS + _WRENCH_LIMITS}
        values.update({p.name: p.value for p in parameters if p.name in values})
        try:
            _check_frame_id(values['frame_id'])
            gravity = _check_gravity(values['gravity'])
            tubes = self._tube_parameters.tubes(self, parameters)
            layout = JointLayout.of(tubes)
            joints = self._target
            try:
                if layout.stack:
                    tubes.check_translations(layout.solve_args(joints)[1])
                else:
                    tubes.check_translation(joints[1])
            except TubeError as exc:
                raise _excluded(layout, exc, parameters, joints) from None
            self._check_wrench_limits(values)
            reading_parameters.reading_model(reading_parameters.reading_values(self, parameters),
                                             layout.contact_tubes(), layout.contact_translation(joints))
            # A trial solve: a change that the core cannot solve is refused here.
            wrench = self._wrench
            solve(tubes, *layout.solve_args(joints), samples=values['samples'], model=values['model'],
                  wrench=None if wrench == ZERO_WRENCH else wrench, gravity=_gravity_for(tubes, gravity))
        except (TubeError, ConfigError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except Exception as exc:  # never raise out of a callback
            return SetParametersResult(successful=False,
                                       reason=f'{parameters[0].name}: {exc}'.replace('\n', ' '))
        return SetParametersResult(successful=True)

    def _check_wrench_limits(self, values: dict) -> None:
        force, moment = (math.sqrt(sum(v * v for v in part)) for part in (self._wrench[:3], self._wrench[3:]))
        if force > values['max_tip_force']:
            raise TubeError('max_tip_force', f'{values["max_tip_force"]:g} N is below the force of the tip '
                            f'wrench in force ({force:.6g} N)')
        if moment > values['max_tip_moment']:
            raise TubeError('max_tip_moment', f'{values["max_tip_moment"]:g} N m is below the moment of '
                            f'the tip wrench in force ({moment:.6g} N m)')

    def _after_set_parameters(self, parameters) -> None:
        names = {p.name for p in parameters}
        if 'diagnostics_period' in names:
            self._make_diag_timer()
        if 'marker_rate' in names:
            self._markers.set_rate(self._value('marker_rate'))
        reading = reading_parameters.touches_reading(parameters)
        if (not self._tube_parameters.touches(parameters) and not reading
                and not names & set(_PREDICTION_PARAMETERS)):
            return
        tubes = self._tube_parameters.tubes(self)
        if tubes != self._tubes or 'model' in names:
            self._follow = None
        if tubes != self._tubes or 'frame_id' in names:
            self._markers.clear()
        tubes_changed = tubes != self._tubes
        self._tubes = tubes
        self._layout = JointLayout.of(tubes)
        self._gravity = _check_gravity(self._value('gravity'))
        if reading or tubes_changed or names & {'model', 'gravity'}:
            self._use_reading(reading_parameters.reading_values(self))
        self._pending = PendingPrediction(self._target, self._wrench, self._now(), from_command=False)
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value!r}' for p in parameters) + '; new prediction published')

    # --- commands -------------------------------------------------------------------------

    def _now(self) -> tuple[int, int]:
        return self.get_clock().now().seconds_nanoseconds()

    def _reject(self, topic: str, exc: CommandRejected) -> None:
        self._rejected.record(exc)
        kind = exc.kind
        self._rejected_kinds[kind] = self._rejected_kinds.get(kind, 0) + 1
        key = (topic == contract.TIP_WRENCH, kind)
        logger = self._reject_loggers.get(key)
        if logger is None:
            # One logger object per kind (the wrench's apart from the joints'): rclpy keeps
            # the throttle state per logger object and call site, so a NaN does not hide the
            # unknown joint name that follows it, nor a joint's NaN the wrench's.
            logger = rclpy.logging.get_logger(self.get_logger().name)
            self._reject_loggers[key] = logger
        logger.warning(f'rejected command on {topic}: {exc} '
                       f'({self._rejected.total} rejected so far)',
                       throttle_duration_sec=WARN_THROTTLE_SEC)

    def _accept(self, joints: tuple, wrench: tuple, stamp: tuple[int, int]) -> None:
        self._target = joints
        self._wrench = wrench
        if self._pending is not None and self._pending.from_command:
            self._superseded += 1
        self._pending = PendingPrediction(joints, wrench, stamp)
        self._accepted += 1
        if self._history is not None and self._history_fault is None:
            try:
                self._history.push(*self._layout.history_key(joints, wrench))
            except Exception as exc:  # validated already; a core failure must not kill the node
                self._history_failed(f'reading history failed at a turning point before '
                                     f'{self._where(joints, wrench)}: {_one_line(exc)}')

    def _guarded(self, topic: str, parse, data: bytes) -> None:
        """Decode and validate one joint command (``parse(data)`` -> ({joint: value}, stamp
        or None)), with the joints it leaves unchanged; accept it or count and log the
        rejection.
        """
        try:
            changes, stamp = parse(data)
            joints = self._layout.updated(self._target, changes)
        except CommandRejected as exc:
            self._reject(topic, exc)
            return
        except Exception as exc:  # a message validation did not foresee: reject, never raise
            self._reject(topic, CommandRejected(topic, f'cannot read the command ({exc})'))
            return
        self._accept(joints, self._wrench, stamp or self._now())

    def _joint_state(self, data: bytes):
        msg = convert.decode_joint_state(data)
        stamp = msg.stamp if msg.stamp[0] or msg.stamp[1] else None
        return self._layout.from_joint_state(msg), stamp

    def _on_joint_state(self, data: bytes) -> None:
        self._guarded(contract.JOINT_COMMANDS, self._joint_state, data)

    def _on_joint(self, joint: str, topic: str, data: bytes) -> None:
        self._guarded(topic, lambda d: (self._layout.from_float(joint, convert.decode_float64(d)), None),
                      data)

    def _on_wrench(self, data: bytes) -> None:
        """A tip wrench: checked (frame, finite, magnitudes), then an input like a command."""
        topic = contract.TIP_WRENCH
        try:
            msg = convert.decode_wrench_stamped(data)
            wrench = validate.tip_wrench(msg.frame_id, msg.force, msg.torque,
                                         expected_frame=self._value('frame_id'),
                                         max_force=self._value('max_tip_force'),
                                         max_moment=self._value('max_tip_moment'))
        except CommandRejected as exc:
            self._reject(topic, exc)
            return
        except Exception as exc:  # a message validation did not foresee: reject, never raise
            self._reject(topic, CommandRejected('WrenchStamped', f'cannot read the wrench ({exc})'))
            return
        stamp = msg.stamp if msg.stamp[0] or msg.stamp[1] else self._now()
        self._wrenches_accepted += 1
        self._accept(self._target, wrench.values, stamp)

    # --- solve and publish ----------------------------------------------------------------

    def solve_pending(self) -> bool:
        """Solve the waiting prediction (if any) and publish it; True if published."""
        pending, self._pending = self._pending, None
        if pending is None:
            return False
        joints, wrench = pending.joints, pending.wrench
        try:
            sol = self._solve(joints, wrench, self._value('samples'))
        except Exception as exc:  # validated already; a core failure must not kill the node
            self._solve_failures += 1
            self.get_logger().error(f'solve failed at {self._where(joints, wrench)}: {exc}',
                                    throttle_duration_sec=WARN_THROTTLE_SEC)
            return False
        self._solution = self._follow = sol
        self._solution_stamp = pending.stamp
        self._solution_wrench = wrench
        self._solution_joints = joints
        self._solve_time_max = max(self._solve_time_max, sol.solve_time)
        reading = sol.distal_twist
        if self._history is not None:
            reading = self._predicted_reading(joints, wrench, sol.distal_twist)
        self._disk_reading = reading
        sec, nsec = pending.stamp
        frame = self._value('frame_id')
        try:
            self._pub_twist.publish(convert.encode_float64(sol.distal_twist))
            self._pub_reading.publish(convert.encode_float64(reading))
            self._pub_path.publish(convert.encode_path(sec, nsec, frame, sol.positions,
                                                       sol.quaternions))
            self._pub_frames.publish(convert.encode_pose_array(sec, nsec, frame, sol.positions,
                                                               sol.quaternions))
            self._pub_joints.publish(convert.encode_joint_state(sec, nsec, self._layout.names, joints))
            # after the prediction itself: on the exact path the tubes' twists cost a little
            self._pub_tube_twists.publish(convert.encode_joint_state(
                sec, nsec, self._layout.twist_names(), sol.tube_twists))
            self._pub_wrench.publish(convert.encode_wrench_stamped(sec, nsec, frame, wrench[:3],
                                                                   wrench[3:]))
        except Exception as exc:  # e.g. the context shut down mid-publish
            if self.context.ok():
                self.get_logger().error(f'publishing failed: {exc}',
                                        throttle_duration_sec=WARN_THROTTLE_SEC)
            return False
        self._published += 1
        self._markers.new_prediction()
        return True

    def publish_markers(self, now: float) -> bool:
        """Draw the last prediction on /ctr/model/tubes if it is not drawn yet and the
        marker rate allows it at ``now`` (time.monotonic()); True if published.
        """
        sol = self._solution
        if not self._markers.ready(now) or sol is None:
            return False
        started = time.perf_counter()
        try:
            specs = markers.marker_specs(sol, sol.tubes,
                                         None if self._history is None else self._disk_reading,
                                         clear=self._markers.clear_first)
            data = convert.encode_marker_array(*self._solution_stamp, self._value('frame_id'),
                                               specs)
            self._pub_tubes.publish(data)
        except Exception as exc:  # e.g. the context shut down mid-publish
            if self.context.ok():
                self.get_logger().error(f'publishing markers failed: {exc}',
                                        throttle_duration_sec=WARN_THROTTLE_SEC)
            return False
        self._markers.sent(now, len(data), time.perf_counter() - started)
        return True

    def spin(self, stop) -> None:
        """Run until ``stop`` (SIGINT/SIGTERM) or shutdown: wait for a command (or a service
        request or timer), take every queued command, solve the newest once, publish; draw
        markers when due; repeat.
        """
        executor = SingleThreadedExecutor()
        executor.add_node(self)
        intake = self._intake
        try:
            while not stop and self.context.ok():
                other = False
                if self._pending is None:
                    timeout = IDLE_WAIT_SEC
                    timeout = min(timeout, self._markers.wait(time.monotonic()))
                    if timeout > 0.0:
                        if intake.available:
                            other = intake.wait(timeout)
                        else:
                            executor.spin_once(timeout_sec=timeout)
                intake.drain()
                if other:   # a service request or a timer: the executor runs it
                    executor.spin_once(timeout_sec=0)
                self.solve_pending()
                self.publish_markers(time.monotonic())
        finally:
            executor.shutdown(timeout_sec=0.5)

    # --- diagnostics ----------------------------------------------------------------------

    def diagnostic_values(self) -> dict:
        return {
            **model_diagnostics.solution_values(self._solution, self._disk_reading),
            'solve_time_max_ms': self._solve_time_max * 1e3,
            'model': self._value('model'),
            'samples': self._value('samples'),
            'frame_id': self._value('frame_id'),
            **self._input_values(),
            'commands_accepted': self._accepted,
            'wrenches_accepted': self._wrenches_accepted,
            'commands_superseded': self._superseded,
            'commands_rejected': self._rejected.total,
            **model_diagnostics.overwritten_values(*self._intake.overwritten()),
            'predictions_published': self._published,
            'solve_failures': self._solve_failures,
            **self._markers.values(),
            **model_diagnostics.reading_values(self._reading, self._history, self._history_resets),
            **model_diagnostics.history_failure_values(
                self._history_failures, self._history_last_failure, self._history_self_resets,
                self._readings_not_predicted),
            **model_diagnostics.rejection_values(self._rejected, self._rejected_kinds),
        }

    def _input_values(self) -> dict:
        """The last prediction's input: every joint (N tubes), the tip wrench, gravity."""
        values = {}
        if self._layout.stack:
            values['tubes'] = ', '.join(self._layout.tube_names)
            values.update({f'joint.{name}': value
                           for name, value in zip(self._layout.names, self._solution_joints)})
        wrench = self._solution_wrench
        values.update({'tip_force': list(wrench[:3]), 'tip_moment': list(wrench[3:]),
                       'gravity': list(self._gravity)})
        return values

    def _publish_diagnostics(self) -> None:
        try:
            level, message = model_diagnostics.level(self._solution, self._solve_failures,
                                                     self._rejected.total,
                                                     self._history_failures,
                                                     self._history_last_failure)
            status = (f'{self.get_name()}: prediction', level, message, NODE_NAME,
                      self.diagnostic_values())
            self._pub_diag.publish(messages.diagnostic_array_msg(self._now(), [status]))
        except Exception as exc:  # never raise out of a callback
            if self.context.ok():
                self.get_logger().error(f'diagnostics failed: {exc}',
                                        throttle_duration_sec=WARN_THROTTLE_SEC)


def _one_line(exc: Exception) -> str:
    return str(exc).replace('\n', ' ')


_WRENCH_LIMITS = ('max_tip_force', 'max_tip_moment')


def _gravity_for(tubes, gravity: tuple):
    """``solve()``'s gravity: None when it is zero or the tubes have no density (a TubeSet),
    so that two unloaded tubes keep the exact path.
    """
    if isinstance(tubes, TubeSet) or not any(gravity):
        return None
    return gravity


def _start_error(layout: JointLayout, exc: TubeError, start: tuple, values: dict) -> TubeError:
    """A start outside the limits or the constraints, naming the parameter that gave it:
    ``initial.<joint>``, or ``initial_rotation`` / ``initial_translation`` for the innermost
    tube when that is what gave the value.
    """
    inner = f'initial.{layout.innermost}_translation'
    legacy = values.get('initial_translation', 0.0)
    value = start[layout.index(inner[len('initial.'):])]
    if exc.parameter == inner and legacy == value and (not layout.stack or legacy != 0.0):
        return TubeError('initial_translation', exc.reason)
    return exc


def _excluded(layout: JointLayout, exc: Exception, parameters, joints: tuple) -> TubeError:
    """A change of the tubes that would leave the current joint values outside them."""
    if not layout.stack:
        low, high = layout.tubes.translation_limits
        return TubeError('translation_limits', f'[{low}, {high}] m would exclude the current '
                         f'translation {joints[1]} m')
    name = next((p.name for p in parameters if p.name.startswith('tubes.')), parameters[0].name)
    return TubeError(name, f'would exclude the current joint values ({exc})')


def _history_fault_hook() -> float | None:
    """The test hook's elastic twist (rad) from the environment, or None when unset."""
    text = os.environ.get(FAULT_ENV, '').strip()
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ConfigError(FAULT_ENV, f'expected a finite elastic twist in rad, got {text!r}')
    return value


def main(args=None) -> int:
    return run_node(ModelNode, NODE_NAME, args, startup_check=startup_check,
                    spin=ModelNode.spin)


if __name__ == '__main__':
    raise SystemExit(main())
