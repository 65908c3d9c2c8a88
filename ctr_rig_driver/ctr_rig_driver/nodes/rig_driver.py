"""The simulated rig driver: node ``ctr_rig_driver`` (docs/model.md §9).

Behaves like the driver of the physical rig, so code written against it (experiments,
controllers, the model node) runs unchanged on the real indexer and disk. It wraps the
plain-Python :class:`ctr_rig_driver.sim.plant.RigPlant`.

Usage::

    rig_driver --ros-args --params-file config/rig.yaml -p plant.hysteresis_width:=0.0
    python -m ctr_rig_driver.nodes.rig_driver --ros-args -p plant.seed:=3

Subscribes (COMMAND_QOS), as the model node does:
    /ctr/joint_commands (sensor_msgs/JointState, any joints of its tubes) and each joint's
    /ctr/<joint>/command (std_msgs/Float64, rad or m; for two tubes today's
    /ctr/inner_rotation/command and /ctr/inner_translation/command);
    /ctr/tip_wrench (geometry_msgs/WrenchStamped): a dead load at the tip, in ``frame_id``.
Publishes every 1 / ``publish_rate`` s (STATE_QOS), with one stamp for all three:
    /ctr/rig/joint_states (sensor_msgs/JointState): the joints it drives (``plant.joints``;
        by default the innermost tube's, for two tubes inner_rotation, inner_translation) as
        the scales read them (multiples of plant.indexer_resolution and
        plant.translation_resolution), velocity = mean speed over the last step (rad/s, m/s);
    /ctr/rig/disk_reading (std_msgs/Float64): the disk, rad, a multiple of plant.disk_resolution;
    /ctr/rig/disk_reading_stamped (sensor_msgs/JointState, joint ``disk_reading``): the same
        reading with the stamp of the joint states it belongs to (pair them by stamp).
And every ``diagnostics_period`` s, and at once when a tip wrench is taken, /diagnostics
(one DiagnosticStatus ``ctr_rig_driver: rig``): moving/settled, at a stop, targets, the
joints driven, commands accepted/rejected/clamped/for joints it does not drive with the last
message, the tip wrench in force (``tip_wrench``: [fx, fy, fz, mx, my, mz], N and N m;
``tip_wrench_stamp``: its header stamp, ns), the simulated ground truth
(``sim.true_twist``) and every plant parameter. Level WARN while a clamped translation holds
a screw at (or on its way to) a stop, or when commands were rejected or named joints it does
not drive since the previous report.
Service ``~/reset`` (std_srvs/Trigger): the rotations it drives back to 0 at once
    (translations kept), the hysteresis relaxed and the friction noise restarted from its
    seed: a fresh, repeatable run. The tip wrench stays.

Commands. Validation is ``ctr_msgs_py.validate`` (the model node's): names, counts and finite
values; a bad command is rejected with its one-line message (warning, throttled to 1/s),
counted, and the last valid target is kept. Two deliberate differences from the model node:
a finite translation past an end stop (``translation_limits``) is NOT rejected but drives
the ball screw to that stop and no further, with a warning and ``commands_clamped`` counted,
as the real screw would do; and a command that names a joint of the tubes the rig does not
drive (``plant.joints``) is applied to the joints it drives, the others warned about once
per joint name and counted (``commands_undriven``, ``undriven_by_joint``), as a rig without
that actuator would do. For N tubes, targets that break the constraints between tube ends
are rejected (``TubeStack.check_translations``). A tip wrench is checked as the model node
checks it (``validate.tip_wrench``: the frame empty or ``frame_id``, finite, ``|F| <=
max_tip_force``, ``|M| <= max_tip_moment``); a bad one is rejected and counted like a
command, the wrench in force kept. A new wrench moves the rig's true twist under the load
through the hysteresis, as a move of the joints does.

Parameters (ranges in the descriptors; ``ros2 param describe`` shows them):
    the tubes (ctr_model.node.tube_parameters, the same parameters as the model node): the
        rig's true tubes and end stops;
    plant.*: ``ctr_rig_driver.sim.parameters.PLANT_PARAMETERS`` (rates, resolutions,
        hysteresis, friction noise, seed, shear_modulus_scale for a "true" rig that differs
        from the model, model, joints, gravity);
    publish_rate, diagnostics_period, frame_id, max_tip_force, max_tip_moment: PARAMETERS.
Changes are validated as a whole in the on-set callback (refused with ``name: reason``,
node unchanged). Rates and resolutions apply at once; a change of the tubes, hysteresis,
noise, seed, model, joints or gravity rebuilds the plant where it stands (positions,
targets and the tip wrench kept, hysteresis relaxed, noise restarted from the seed).

Timing: the plant is stepped by the real elapsed (monotonic) time between timer callbacks,
so the simulated motion runs in real time whatever the timer's jitter; the hysteresis and
noise depend on the path only, so jitter never changes a reading.

Exit status: 0 on SIGINT/shutdown; 2 with one line on stderr for a bad configuration
(params file, tubes, plant parameters).
"""
from __future__ import annotations

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from ctr_model.mechanics import DEFAULT_TRANSLATION_LIMITS, TubeError, TubeSet
from ctr_model.node import tube_parameters
from ctr_model.node.joints import INITIAL_PREFIX, JointLayout, initial_conflict, initial_specs
from ctr_msgs_py import contract, convert, messages, validate
from ctr_msgs_py.node import (accept_integers_for_doubles, declare_parameters,
                              proposed_values, refuse_bad_changes, run_node)
from ctr_msgs_py.parameters import ConfigError, ParameterSpec, check_all
from ctr_msgs_py.validate import CommandRejected, RejectionCounter

from .. import elastic
from ..sim.actuators import BallScrew
from ..sim.parameters import PLANT_PARAMETERS, PlantParameters
from ..sim.plant import RigPlant, driven_joints

NODE_NAME = contract.RIG_NODE
STATUS_NAME = f'{NODE_NAME}: rig'
HARDWARE_ID = 'simulated rig (ctr_rig_driver.sim)'
PLANT_PREFIX = 'plant.'
# Limits that let validate check names, counts and finiteness but never reject a finite
# translation: the driver clamps at its end stops instead.
_NO_LIMITS = (-sys.float_info.max, sys.float_info.max)

_LIVE = {'rotation_rate', 'indexer_resolution', 'translation_rate', 'translation_resolution',
         'disk_resolution'}  # applied in place; anything else rebuilds the plant

PARAMETERS: dict[str, ParameterSpec] = {
    'publish_rate': ParameterSpec(100.0, 'rate of the plant steps and of joint states and '
                                  'disk readings', 'Hz', (1.0, 1000.0)),
    'diagnostics_period': ParameterSpec(0.5, 'period of /diagnostics', 's', (0.02, 60.0)),
    'frame_id': ParameterSpec(contract.DEFAULT_FRAME_ID, 'frame of a tip wrench on '
                              f'{contract.TIP_WRENCH} (the base frame; an empty frame_id means '
                              'this one, any other is rejected)'),
    'max_tip_force': ParameterSpec(validate.DEFAULT_MAX_TIP_FORCE, f'largest tip force magnitude '
                                   f'accepted on {contract.TIP_WRENCH}', 'N', (0.0, 1000.0)),
    'max_tip_moment': ParameterSpec(validate.DEFAULT_MAX_TIP_MOMENT, f'largest tip moment magnitude '
                                    f'accepted on {contract.TIP_WRENCH}', 'N m', (0.0, 100.0)),
    'gravity': ParameterSpec(
        [0.0, 0.0, 0.0], "gravity on the weight of the rig's tubes that have a density "
        '(tubes.<name>.density of an N-tube file), base-frame components; named as the model '
        "node's, so one file's /** section gives both (a tip load comes on "
        f'{contract.TIP_WRENCH})', 'm/s^2', (-1000.0, 1000.0), note='three values'),
}
_PLANT_SPECS = {PLANT_PREFIX + name: spec for name, spec in PLANT_PARAMETERS.items()}


def _plant_parameters(values, translation_limits, gravity) -> PlantParameters:
    """PlantParameters from ``plant.*`` values, the end stops (m) and ``gravity`` (m/s^2);
    ConfigError ``plant.name: reason``.
    """
    plain = {name[len(PLANT_PREFIX):]: value for name, value in values.items()
             if name.startswith(PLANT_PREFIX)}
    try:
        return PlantParameters(translation_limits=tuple(translation_limits), gravity=tuple(gravity),
                               **plain)
    except ConfigError as exc:
        prefix = '' if exc.parameter in ('translation_limits', 'gravity') else PLANT_PREFIX
        raise ConfigError(prefix + exc.parameter, exc.reason) from None


def _plant(params: PlantParameters, tubes, initial=None) -> RigPlant:
    """The plant, or ConfigError naming the parameter these tubes cannot take."""
    try:
        return RigPlant(params, tubes=tubes, initial=initial)
    except ConfigError as exc:
        name = exc.parameter if exc.parameter.startswith('initial.') else PLANT_PREFIX + exc.parameter
        raise ConfigError(name, exc.reason) from None
    except TubeError as exc:
        raise ConfigError(exc.parameter, exc.reason) from None


def _limits_spec(tubes) -> dict:
    """``translation_limits``'s spec where the tubes have it (a two-tube file: the ball
    screw's end stops); an N-tube file gives each tube its own in the tube parameters.
    """
    return {'translation_limits': tube_parameters.tube_specs()['translation_limits']} \
        if isinstance(tubes, TubeSet) else {}


def _initial(layout: JointLayout, values) -> dict[str, float]:
    """{joint: start} from the ``initial.<joint>`` values."""
    return {joint: values[INITIAL_PREFIX + joint] for joint in layout.names}


def startup_check(values) -> None:
    """The start-up values of the driver's parameters (files and -p), before rcl reads them."""
    tubes = tube_parameters.check_any_tube_values(values)
    layout = JointLayout.of(tubes)
    conflict = initial_conflict(layout, values)
    if conflict is not None:
        raise ConfigError(conflict.parameter, conflict.reason)
    check_all(initial_specs(layout), values)
    checked = check_all(PARAMETERS, values)
    plant = check_all(_PLANT_SPECS, values)
    params = _plant_parameters(plant, tubes.translation_limits if isinstance(tubes, TubeSet) else
                               DEFAULT_TRANSLATION_LIMITS,
                               checked.get('gravity', PARAMETERS['gravity'].default))
    try:
        driven_joints(tubes, params.joints)
    except ConfigError as exc:
        raise ConfigError(PLANT_PREFIX + exc.parameter, exc.reason) from None


class RigDriver(Node):
    """The simulated rig as a ROS 2 node; raises ConfigError when it cannot start."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self._tube_parameters, tubes = tube_parameters.NodeTubes.declare(self)
        layout = JointLayout.of(tubes)
        initial = _initial(layout, declare_parameters(self, initial_specs(layout)))
        plant_values = declare_parameters(self, _PLANT_SPECS)
        values = declare_parameters(self, PARAMETERS)
        self._plant_params = _plant_parameters(
            plant_values, tubes.translation_limits if isinstance(tubes, TubeSet)
            else DEFAULT_TRANSLATION_LIMITS, values['gravity'])
        self.plant = _plant(self._plant_params, tubes, initial)
        self._set_joints(tubes)

        self.accepted = 0
        self.clamped = 0
        self.last_clamp = ''
        self.rejections = RejectionCounter()
        self._rejected_reported = 0
        self.undriven = RejectionCounter()   # commands naming joints the rig does not drive
        self._undriven_reported = 0
        self._undriven_warned: set[str] = set()
        self.wrenches = 0                    # tip wrenches taken
        self.wrench_stamp = 0                # ns, the header stamp of the wrench in force
        self._clamped_joints: set[str] = set()   # translations held at a stop by a clamped command
        self._was_at_stop = False

        qos = contract.COMMAND_QOS
        self.create_subscription(JointState, contract.JOINT_COMMANDS, self._on_joint_command, qos)
        for joint in self.plant.joint_names:
            self.create_subscription(Float64, contract.joint_command_topic(joint),
                                     lambda msg, joint=joint: self._on_float(joint, msg), qos)
        self.create_subscription(WrenchStamped, contract.TIP_WRENCH, self._on_wrench, qos)
        self._joint_pub = self.create_publisher(JointState, contract.RIG_JOINT_STATES,
                                                contract.STATE_QOS)
        self._disk_pub = self.create_publisher(Float64, contract.RIG_DISK_READING,
                                               contract.STATE_QOS)
        self._stamped_pub = self.create_publisher(JointState, contract.RIG_DISK_READING_STAMPED,
                                                  contract.STATE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS,
                                               contract.DIAGNOSTICS_QOS)
        self._reset_srv = self.create_service(Trigger, '~/reset', self._on_reset)

        self._step_timer = None
        self._diag_timer = None
        self._last_step = time.monotonic()
        self._start_timers()
        self.add_pre_set_parameters_callback(lambda ps: accept_integers_for_doubles(self, ps))
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        p = self._plant_params
        self.get_logger().info(
            f'simulated rig up: {self.get_parameter("publish_rate").value:g} Hz, driving '
            f'{", ".join(self.plant.driven)}, hysteresis '
            f'{math.degrees(p.hysteresis_width):g} deg ({p.hysteresis_elements} elements), '
            f'friction noise {math.degrees(p.friction_noise):g} deg, seed {p.seed}, shear '
            f'modulus scale {p.shear_modulus_scale:g}, stops '
            f'{[list(lim) for lim in elastic.translation_limits(self.plant.tubes).values()]} m')

    def _set_joints(self, tubes) -> None:
        """The checks of the commands for ``tubes``' joints (every one, driven or not; a
        finite translation is never refused for its limits: the screw stops there).
        """
        names = tuple(joint[:-len(elastic.ROTATION)] for joint in elastic.joint_names(tubes)
                      if joint.endswith(elastic.ROTATION))
        self._joints = validate.Joints.of_tubes(names, [_NO_LIMITS] * len(names))

    # ------------------------------------------------------------------ parameters

    def _plant_values(self, changes=()) -> PlantParameters:
        """PlantParameters from the node's parameters with ``changes``; ConfigError."""
        limits = _limits_spec(self.plant.tubes)
        values = proposed_values(self, {**_PLANT_SPECS, **limits, 'gravity': PARAMETERS['gravity']},
                                 changes)
        stops = values.pop('translation_limits', DEFAULT_TRANSLATION_LIMITS)
        return _plant_parameters(values, list(stops), list(values.pop('gravity')))

    def _check_parameters(self, parameters) -> SetParametersResult:
        for check in (lambda: self._tube_parameters.check_change(self, parameters),
                      lambda: refuse_bad_changes(_PLANT_SPECS, parameters),
                      lambda: refuse_bad_changes(PARAMETERS, parameters)):
            result = check()
            if not result.successful:
                return result
        proposed = {p.name: p.value for p in parameters}
        wrench = self.plant.wrench
        for name, part, units in (('max_tip_force', wrench[:3], 'N'), ('max_tip_moment', wrench[3:], 'N m')):
            size = math.sqrt(sum(v * v for v in part))
            if name in proposed and proposed[name] < size:
                return SetParametersResult(successful=False, reason=(
                    f'{name}: {proposed[name]:g} {units} is below the tip wrench in force '
                    f'({size:.6g} {units})'))
        try:
            params = self._plant_values(parameters)
            if {p.name for p in parameters} & {PLANT_PREFIX + 'joints', PLANT_PREFIX + 'hysteresis_model'}:
                _plant(params, self._tube_parameters.tubes(self, parameters), self.plant.initial)
        except (ConfigError, TubeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        names = {p.name for p in parameters}
        if names & {'publish_rate', 'diagnostics_period'}:
            self._start_timers()
        tubes_changed = self._tube_parameters.touches(parameters)
        plant_names = {n[len(PLANT_PREFIX):] for n in names if n in _PLANT_SPECS}
        if 'gravity' in names:
            plant_names.add('gravity')
        if not tubes_changed and not plant_names:
            return
        params = self._plant_values()
        tubes = self._tube_parameters.tubes(self)
        if not tubes_changed and plant_names <= _LIVE:
            self._retune(params)
        else:
            self._rebuild(params, tubes)
        self._plant_params = params

    def _retune(self, params: PlantParameters) -> None:
        plant = self.plant
        plant.parameters = params
        for axis in plant.axes.values():
            if isinstance(axis, BallScrew):
                axis.rate, axis.resolution = params.translation_rate, params.translation_resolution
            else:
                axis.rate, axis.resolution = params.rotation_rate, params.indexer_resolution
        plant.disk.resolution = params.disk_resolution
        self.get_logger().info('plant rates and resolutions updated in place')

    def _rebuild(self, params: PlantParameters, tubes) -> None:
        old = self.plant
        new = _plant(params, tubes, old.initial)
        new.apply_wrench(old.wrench)
        new.reset(positions=old.positions())
        new.time = old.time
        result = new.command_joints({j: old.axes[j].target for j in new.driven})
        for joint, requested, target in result.clamps:
            self._note_clamp(joint, requested, target)
        self.plant = new
        self._clamped_joints &= set(new.driven)
        self._undriven_warned.clear()
        self.get_logger().info(f'plant rebuilt where it stands, driving {", ".join(new.driven)}: '
                               f'hysteresis relaxed, friction noise restarted from seed {params.seed}')

    def _start_timers(self) -> None:
        for timer in (self._step_timer, self._diag_timer):
            if timer is not None:
                self.destroy_timer(timer)
        self._step_timer = self.create_timer(1.0 / self.get_parameter('publish_rate').value,
                                             self._step)
        self._diag_timer = self.create_timer(self.get_parameter('diagnostics_period').value,
                                             self._publish_diagnostics)

    # ------------------------------------------------------------------ commands

    def _on_joint_command(self, msg: JointState) -> None:
        self._command(contract.JOINT_COMMANDS, lambda: validate.joint_values(msg, self._joints))

    def _on_float(self, joint: str, msg: Float64) -> None:
        self._command(contract.joint_command_topic(joint),
                      lambda: validate.joint_value(joint, msg, self._joints))

    def _reject(self, topic: str, exc: CommandRejected, what: str = 'target') -> None:
        self.rejections.record(exc)
        self.get_logger().warning(
            f'rejected command on {topic} (#{self.rejections.total}, keeping the last valid '
            f'{what}): {exc}', throttle_duration_sec=1.0)

    def _command(self, topic: str, parse) -> None:
        try:
            values = parse()
            result = self.plant.command_joints(values)
        except CommandRejected as exc:
            self._reject(topic, exc)
            return
        except TubeError as exc:   # targets that break the constraints between tube ends
            self._reject(topic, CommandRejected(exc.parameter, exc.reason, 'constraint'))
            return
        if result.undriven:
            self._note_undriven(topic, result.undriven)
        if len(result.undriven) == len(values):
            return
        self.accepted += 1
        self._clamped_joints -= set(values)
        for joint, requested, target in result.clamps:
            self._note_clamp(joint, requested, target)

    @property
    def _clamp_in_force(self) -> bool:
        return bool(self._clamped_joints)

    def _note_undriven(self, topic: str, joints) -> None:
        for joint in joints:
            exc = CommandRejected(joint, f'the rig does not drive this joint (it drives '
                                  f'{", ".join(self.plant.driven)}): not applied', 'undriven')
            self.undriven.record(exc)
            if joint not in self._undriven_warned:   # once per joint name
                self._undriven_warned.add(joint)
                self.get_logger().warning(f'command on {topic}: {exc} (warned once per joint; '
                                          'counted in /diagnostics)')

    def _note_clamp(self, joint: str, requested: float, target: float) -> None:
        limits = elastic.translation_limits(self.plant.tubes)[joint]
        which = 'upper' if target >= limits[1] else 'lower'
        self.clamped += 1
        self._clamped_joints.add(joint)
        self.last_clamp = (f'{joint}: {requested} m is past the {which} end stop {target} m; '
                           'driving to the stop, not beyond')
        # Throttled per stop (rclpy throttles per call site): each stop warns at most 1/s.
        if which == 'upper':
            self.get_logger().warning(self.last_clamp, throttle_duration_sec=1.0)
        else:
            self.get_logger().warning(self.last_clamp, throttle_duration_sec=1.0)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        try:
            wrench = validate.tip_wrench_from_msg(
                msg, expected_frame=self.get_parameter('frame_id').value,
                max_force=self.get_parameter('max_tip_force').value,
                max_moment=self.get_parameter('max_tip_moment').value)
        except CommandRejected as exc:
            self._reject(contract.TIP_WRENCH, exc, 'tip wrench')
            return
        self.plant.apply_wrench(wrench.values)
        self.wrenches += 1
        self.wrench_stamp = messages.stamp_ns(msg.header.stamp)
        self._publish_diagnostics()   # the tip wrench taken, at once: a runner waits for it

    def _on_reset(self, request, response):
        plant = self.plant
        kept = {j: plant.axes[j].position for j in plant.driven if j.endswith(elastic.TRANSLATION)}
        plant.reset(rotation=0.0, positions={**{j: 0.0 for j in plant.driven
                                                if j.endswith(elastic.ROTATION)}, **kept})
        translation = plant.screw.position
        response.success = True
        response.message = (f'plant reset: rotation 0 rad, translation {translation} m kept, '
                            f'hysteresis relaxed, friction noise restarted from seed '
                            f'{plant.parameters.seed}')
        self.get_logger().info(response.message)
        return response

    # ------------------------------------------------------------------ output

    def _step(self) -> None:
        now = time.monotonic()
        dt, self._last_step = now - self._last_step, now
        reading = self.plant.step(max(dt, 0.0))
        sec, nanosec = self.get_clock().now().seconds_nanoseconds()
        self._joint_pub.publish(convert.encode_joint_state(
            sec, nanosec, reading.joints, reading.joint_readings, reading.joint_velocities))
        self._disk_pub.publish(convert.encode_float64(reading.disk_reading))
        self._stamped_pub.publish(convert.encode_joint_state(
            sec, nanosec, (contract.DISK_READING_JOINT,), (reading.disk_reading,)))
        at_stop = reading.at_stop
        if at_stop and not self._was_at_stop and self._clamp_in_force:
            self.get_logger().info(
                f'ball screw at the {"upper" if reading.at_upper_stop else "lower"} end stop '
                f'{reading.translation} m')
        self._was_at_stop = at_stop

    def status(self) -> tuple:
        """(name, level, message, hardware_id, values) of the rig's DiagnosticStatus."""
        plant = self.plant
        r = plant.reading()
        p = plant.parameters
        parts = ['moving' if r.moving else 'settled']
        if r.at_upper_stop or r.at_lower_stop:
            parts.append(f'at the {"upper" if r.at_upper_stop else "lower"} end stop')
        new_rejections = self.rejections.total - self._rejected_reported
        self._rejected_reported = self.rejections.total
        new_undriven = self.undriven.total - self._undriven_reported
        self._undriven_reported = self.undriven.total
        if self._clamp_in_force:
            parts.append('translation clamped at an end stop')
        if new_rejections:
            parts.append(f'{new_rejections} command(s) rejected: {self.rejections.last}')
        if new_undriven:
            parts.append(f'{new_undriven} command(s) for joints it does not drive: {self.undriven.last}')
        if not plant.load.zero:
            parts.append('under a tip load')
        level = 'WARN' if (self._clamp_in_force or new_rejections or new_undriven) else 'OK'
        values = {
            'state': 'moving' if r.moving else 'settled',
            'rotation': r.rotation_reading, 'translation': r.translation_reading,
            'rotation_target': r.rotation_target, 'translation_target': r.translation_target,
            'disk_reading': r.disk_reading,
            'at_lower_stop': r.at_lower_stop, 'at_upper_stop': r.at_upper_stop,
            'joints_driven': list(plant.driven),
            'joint_targets': {j: plant.axes[j].target for j in plant.driven},
            'joints_held': {j: plant.axes[j].position for j in plant.joint_names if j not in plant.driven},
            'commands_accepted': self.accepted,
            'commands_rejected': self.rejections.total,
            'commands_clamped': self.clamped,
            'commands_undriven': self.undriven.total,
            'last_rejection': self.rejections.last, 'last_clamp': self.last_clamp,
            'last_undriven': self.undriven.last,
            'rejected_by_subject': dict(self.rejections.by_subject),
            'undriven_by_joint': dict(self.undriven.by_subject),
            'tip_wrench': list(plant.wrench), 'tip_wrench_stamp': self.wrench_stamp,
            'tip_wrenches_accepted': self.wrenches,
            'sim.true_twist': r.true_twist, 'sim.time': r.time,
            'sim.model': p.model,
        }
        values.update({PLANT_PREFIX + k: v for k, v in p.as_dict().items() if k != 'model'})
        values['hysteresis_width_deg'] = math.degrees(p.hysteresis_width)
        values['friction_noise_deg'] = math.degrees(p.friction_noise)
        return (STATUS_NAME, level, ', '.join(parts), HARDWARE_ID, values)

    def _publish_diagnostics(self) -> None:
        self._diag_pub.publish(messages.diagnostic_array_msg(self.get_clock().now().to_msg(),
                                                            [self.status()]))


def main(args: list[str] | None = None) -> int:
    """Run the driver until SIGINT or shutdown; 0, or 2 for a bad configuration."""
    return run_node(RigDriver, NODE_NAME, args, startup_check=startup_check)


if __name__ == '__main__':
    raise SystemExit(main())
