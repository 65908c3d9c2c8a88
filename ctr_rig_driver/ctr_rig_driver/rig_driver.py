"""The simulated rig driver: node ``ctr_rig_driver`` (MODEL.md section 5, issue 4).

Behaves like the driver of the physical rig, so code written against it (experiments,
controllers, the model node) runs unchanged on the real indexer and disk. It wraps the
plain-Python :class:`ctr_rig_driver.plant.RigPlant`.

Usage::

    rig_driver --ros-args --params-file config/rig.yaml -p plant.hysteresis_width:=0.0
    python -m ctr_rig_driver.rig_driver --ros-args -p plant.seed:=3

Subscribes (COMMAND_QOS), as the model node does:
    /ctr/joint_commands (sensor_msgs/JointState, one joint or both), /ctr/inner_rotation/command
    and /ctr/inner_translation/command (std_msgs/Float64, rad and m).
Publishes every 1 / ``publish_rate`` s (STATE_QOS), with one stamp for all three:
    /ctr/rig/joint_states (sensor_msgs/JointState): inner_rotation, inner_translation as the
        scales read them (multiples of plant.indexer_resolution and
        plant.translation_resolution), velocity = mean speed over the last step (rad/s, m/s);
    /ctr/rig/disk_reading (std_msgs/Float64): the disk, rad, a multiple of plant.disk_resolution;
    /ctr/rig/disk_reading_stamped (sensor_msgs/JointState, joint ``disk_reading``): the same
        reading with the stamp of the joint states it belongs to (pair them by stamp).
And every ``diagnostics_period`` s /diagnostics (one DiagnosticStatus ``ctr_rig_driver: rig``):
    moving/settled, at a stop, targets, commands accepted/rejected/clamped with the last
    message, the simulated ground truth (``sim.true_twist``) and every plant parameter. Level
    WARN while a clamped translation holds the screw at (or on its way to) a stop, or when
    commands were rejected since the previous report.
Service ``~/reset`` (std_srvs/Trigger): rotation back to 0 at once (translation kept), the
    hysteresis relaxed and the friction noise restarted from its seed: a fresh, repeatable run.

Commands. Validation is ``ctr_msgs_py.validate`` (the model node's): names, counts and finite
values; a bad command is rejected with its one-line message (warning, throttled to 1/s),
counted, and the last valid target is kept. One deliberate difference from the model node:
a finite translation past an end stop (``translation_limits``) is NOT rejected but drives
the ball screw to that stop and no further, with a warning and ``commands_clamped`` counted,
as the real screw would do; the rotation of the same JointState is applied.

Parameters (ranges in the descriptors; ``ros2 param describe`` shows them):
    tubes.outer.*, tubes.inner.*, translation_limits: the rig's tubes and end stops
        (ctr_model.node_params, the same parameters as the model node);
    plant.*: see PLANT_PARAMETERS (rates, resolutions, hysteresis, friction noise, seed,
        shear_modulus_scale for a "true" rig that differs from the model, model);
    publish_rate (Hz, 100), diagnostics_period (s, 0.5).
Changes are validated as a whole in the on-set callback (refused with ``name: reason``,
node unchanged). Rates and resolutions apply at once; a change of the tubes, hysteresis,
noise, seed or model rebuilds the plant where it stands (positions and targets kept,
hysteresis relaxed, noise restarted from the seed).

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

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ctr_model.mechanics import MODELS, TubeError
from ctr_model.node_params import (EXIT_BAD_CONFIG, ParameterSpec, check_tube_change,
                                   coerce_numeric_parameters, declare_spec,
                                   declare_tube_parameters, init_ros, tube_set_from_node)
from ctr_msgs_py import contract, convert, validate
from ctr_msgs_py.validate import CommandRejected, RejectionCounter

from .plant import CoreTwistModel, PlantParameters, RigPlant, scale_shear_modulus

NODE_NAME = 'ctr_rig_driver'
STATUS_NAME = f'{NODE_NAME}: rig'
HARDWARE_ID = 'simulated rig (ctr_rig_driver.plant)'
PLANT_PREFIX = 'plant.'
# Limits that let validate check names, counts and finiteness but never reject a finite
# translation: the driver clamps at its end stops instead.
_NO_LIMITS = (-sys.float_info.max, sys.float_info.max)




_DEFAULTS = PlantParameters()
PLANT_PARAMETERS: dict[str, ParameterSpec] = {
    'rotation_rate': ParameterSpec(_DEFAULTS.rotation_rate, 'speed of the indexer (inner tube rotation)',
                                   'rad/s', 1e-3, 1000.0),
    'indexer_resolution': ParameterSpec(_DEFAULTS.indexer_resolution,
                                        "step of the indexer's scale (0: reads exactly)", 'rad', 0.0,
                                        math.pi / 2),
    'translation_rate': ParameterSpec(_DEFAULTS.translation_rate, 'speed of the ball screw', 'm/s',
                                      1e-6, 1.0),
    'translation_resolution': ParameterSpec(_DEFAULTS.translation_resolution,
                                            "step of the ball screw's scale (0: reads exactly)", 'm',
                                            0.0, 0.01),
    'disk_resolution': ParameterSpec(_DEFAULTS.disk_resolution,
                                     'step of the graduated distal disk (0: reads exactly)', 'rad',
                                     0.0, math.pi / 2),
    'hysteresis_width': ParameterSpec(_DEFAULTS.hysteresis_width,
                                      'width of the saturated NiTi/friction hysteresis loop of the '
                                      'twist (Prandtl-Ishlinskii; 0: none); the default 13 deg measures '
                                      '14 deg with the default noise and disk', 'rad', 0.0, math.pi / 2),
    'hysteresis_elements': ParameterSpec(_DEFAULTS.hysteresis_elements,
                                         'play operators of the hysteresis (1: backlash, more: '
                                         'rounded loop)', '1', 1, 1000),
    'friction_noise': ParameterSpec(_DEFAULTS.friction_noise,
                                    'largest stick-slip error of the twist (0: off, else at least '
                                    '1e-4 rad)', 'rad', 0.0, 0.5),
    'seed': ParameterSpec(_DEFAULTS.seed, 'seed of the stick-slip noise (same seed, same readings)',
                          '1', 0, 2**31 - 1),
    'shear_modulus_scale': ParameterSpec(_DEFAULTS.shear_modulus_scale,
                                         "factor on both tubes' shear modulus in the rig's own "
                                         '("true") tubes, so the rig can differ from the model',
                                         '1', 0.1, 10.0),
    'model': ParameterSpec('torsion', 'mechanics model of the true distal twist: '
                           + ', '.join(MODELS), ''),
}
_LIVE = {'rotation_rate', 'indexer_resolution', 'translation_rate', 'translation_resolution',
         'disk_resolution'}  # applied in place; anything else rebuilds the plant

NODE_PARAMETERS: dict[str, ParameterSpec] = {
    'publish_rate': ParameterSpec(100.0, 'rate of the plant steps and of joint states and disk readings',
                                  'Hz', 1.0, 1000.0),
    'diagnostics_period': ParameterSpec(0.5, 'period of /diagnostics', 's', 0.02, 60.0),
}


class ConfigError(ValueError):
    """A configuration the driver cannot start with; ``str()`` is one line."""


class RigDriver(Node):
    """The simulated rig as a ROS 2 node."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            declare_tube_parameters(self)
        except TubeError as exc:
            raise ConfigError(str(exc)) from None
        for name, spec in PLANT_PARAMETERS.items():
            self._declare(PLANT_PREFIX + name, spec)
        for name, spec in NODE_PARAMETERS.items():
            self._declare(name, spec)
        try:
            self._model_tubes = tube_set_from_node(self)
            self._plant_params, self._model = self._plant_values()
        except (TubeError, ValueError) as exc:
            raise ConfigError(str(exc)) from None
        self.plant = self._build_plant(self._plant_params, self._model_tubes, self._model)

        self.accepted = 0
        self.clamped = 0
        self.last_clamp = ''
        self.rejections = RejectionCounter()
        self._rejected_reported = 0
        self._clamp_in_force = False
        self._was_at_stop = False

        qos = contract.COMMAND_QOS
        self.create_subscription(JointState, contract.JOINT_COMMANDS, self._on_joint_command, qos)
        self.create_subscription(Float64, contract.ROTATION_COMMAND, self._on_rotation, qos)
        self.create_subscription(Float64, contract.TRANSLATION_COMMAND, self._on_translation, qos)
        self._joint_pub = self.create_publisher(JointState, contract.RIG_JOINT_STATES,
                                                contract.STATE_QOS)
        self._disk_pub = self.create_publisher(Float64, contract.RIG_DISK_READING,
                                               contract.STATE_QOS)
        self._stamped_pub = self.create_publisher(JointState, contract.RIG_DISK_READING_STAMPED,
                                                  contract.STATE_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, contract.DIAGNOSTICS,
                                               contract.DIAGNOSTICS_QOS)
        self._reset_srv = None
        try:
            from std_srvs.srv import Trigger
            self._reset_srv = self.create_service(Trigger, '~/reset', self._on_reset)
        except ImportError:  # pragma: no cover - std_srvs is in common_interfaces
            self.get_logger().warning('std_srvs not available: no ~/reset service')

        self._step_timer = None
        self._diag_timer = None
        self._last_step = time.monotonic()
        self._start_timers()
        self.add_pre_set_parameters_callback(lambda ps: coerce_numeric_parameters(self, ps))
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        p = self._plant_params
        self.get_logger().info(
            f'simulated rig up: {self.get_parameter("publish_rate").value:g} Hz, hysteresis '
            f'{math.degrees(p.hysteresis_width):g} deg ({p.hysteresis_elements} elements), '
            f'friction noise {math.degrees(p.friction_noise):g} deg, seed {p.seed}, shear '
            f'modulus scale {p.shear_modulus_scale:g}, stops {list(p.translation_limits)} m')

    # ------------------------------------------------------------------ parameters

    def _declare(self, name: str, spec: ParameterSpec) -> None:
        try:
            declare_spec(self, name, spec)
        except TubeError as exc:
            raise ConfigError(str(exc)) from None

    def _plant_values(self, changes=()) -> tuple[PlantParameters, str]:
        """PlantParameters (and model name) from the node's parameters with ``changes``;
        ValueError ``plant.name: reason`` (or a tube parameter's) when they cannot be used."""
        values = {name: self.get_parameter(PLANT_PREFIX + name).value for name in PLANT_PARAMETERS}
        limits = list(self.get_parameter('translation_limits').value)
        for parameter in changes:
            if parameter.name.startswith(PLANT_PREFIX):
                values[parameter.name[len(PLANT_PREFIX):]] = parameter.value
            elif parameter.name == 'translation_limits':
                limits = list(parameter.value) if parameter.value is not None else limits
        model = values.pop('model')
        if model not in MODELS:
            raise ValueError(f'plant.model: {model!r} is not one of {", ".join(MODELS)}')
        try:
            return PlantParameters(translation_limits=tuple(limits), **values), model
        except ValueError as exc:
            text = str(exc)
            raise ValueError(text if text.startswith('translation_limits') else
                             PLANT_PREFIX + text) from None

    @staticmethod
    def _build_plant(params: PlantParameters, model_tubes, model: str) -> RigPlant:
        tubes = scale_shear_modulus(model_tubes, params.shear_modulus_scale)
        return RigPlant(params, twist_model=CoreTwistModel(tubes, model=model))

    def _check_parameters(self, parameters) -> SetParametersResult:
        result = check_tube_change(self, parameters)
        if not result.successful:
            return result
        for parameter in parameters:
            if parameter.type_ == Parameter.Type.NOT_SET and (
                    parameter.name.startswith(PLANT_PREFIX) or parameter.name in NODE_PARAMETERS):
                return SetParametersResult(successful=False,
                                           reason=f'{parameter.name}: cannot be unset')
        try:
            self._plant_values(parameters)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        names = {p.name for p in parameters}
        if names & {'publish_rate', 'diagnostics_period'}:
            self._start_timers()
        tubes_changed = any(n.startswith('tubes.') or n == 'translation_limits' for n in names)
        plant_names = {n[len(PLANT_PREFIX):] for n in names if n.startswith(PLANT_PREFIX)}
        if not tubes_changed and not plant_names:
            return
        params, model = self._plant_values()
        tubes = tube_set_from_node(self)
        if not tubes_changed and plant_names <= _LIVE:
            self._retune(params)
        else:
            self._rebuild(params, tubes, model)
        self._plant_params, self._model_tubes, self._model = params, tubes, model

    def _retune(self, params: PlantParameters) -> None:
        plant = self.plant
        plant.parameters = params
        plant.indexer.rate, plant.indexer.resolution = params.rotation_rate, params.indexer_resolution
        plant.screw.rate, plant.screw.resolution = params.translation_rate, params.translation_resolution
        plant.disk.resolution = params.disk_resolution
        self.get_logger().info('plant rates and resolutions updated in place')

    def _rebuild(self, params: PlantParameters, tubes, model: str) -> None:
        old = self.plant
        new = self._build_plant(params, tubes, model)
        new.reset(rotation=old.indexer.position, translation=old.screw.position)
        new.time = old.time
        result = new.command(rotation=old.indexer.target, translation=old.screw.target)
        if result.translation_clamped:
            self._note_clamp(old.screw.target, result.translation_target)
        self.plant = new
        self.get_logger().info('plant rebuilt where it stands: hysteresis relaxed, friction '
                               f'noise restarted from seed {params.seed}')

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
        self._command(contract.JOINT_COMMANDS, lambda: validate.from_joint_state(msg, _NO_LIMITS))

    def _on_rotation(self, msg: Float64) -> None:
        self._command(contract.ROTATION_COMMAND, lambda: validate.from_rotation(msg))

    def _on_translation(self, msg: Float64) -> None:
        self._command(contract.TRANSLATION_COMMAND,
                      lambda: validate.from_translation(msg, _NO_LIMITS))

    def _command(self, topic: str, parse) -> None:
        try:
            command = parse()
        except CommandRejected as exc:
            self.rejections.record(exc)
            self.get_logger().warning(
                f'rejected command on {topic} (#{self.rejections.total}, keeping the last valid '
                f'target): {exc}', throttle_duration_sec=1.0)
            return
        result = self.plant.command(rotation=command.rotation, translation=command.translation)
        self.accepted += 1
        if command.translation is not None:
            self._clamp_in_force = result.translation_clamped
            if result.translation_clamped:
                self._note_clamp(command.translation, result.translation_target)

    def _note_clamp(self, requested: float, target: float) -> None:
        low, high = self.plant.parameters.translation_limits
        which = 'upper' if target >= high else 'lower'
        self.clamped += 1
        self._clamp_in_force = True
        self.last_clamp = (f'{contract.INNER_TRANSLATION}: {requested} m is past the {which} '
                           f'end stop {target} m; driving to the stop, not beyond')
        # Throttled per stop (rclpy throttles per call site): each stop warns at most 1/s.
        if which == 'upper':
            self.get_logger().warning(self.last_clamp, throttle_duration_sec=1.0)
        else:
            self.get_logger().warning(self.last_clamp, throttle_duration_sec=1.0)

    def _on_reset(self, request, response):
        plant = self.plant
        translation = plant.screw.position
        plant.reset(rotation=0.0, translation=translation)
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
            sec, nanosec, contract.JOINT_NAMES,
            (reading.rotation_reading, reading.translation_reading),
            (reading.rotation_velocity, reading.translation_velocity)))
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
        r = self.plant.reading()
        p = self.plant.parameters
        parts = ['moving' if r.moving else 'settled']
        if r.at_upper_stop or r.at_lower_stop:
            parts.append(f'at the {"upper" if r.at_upper_stop else "lower"} end stop')
        new_rejections = self.rejections.total - self._rejected_reported
        self._rejected_reported = self.rejections.total
        if self._clamp_in_force:
            parts.append('translation clamped at an end stop')
        if new_rejections:
            parts.append(f'{new_rejections} command(s) rejected: {self.rejections.last}')
        level = 'WARN' if (self._clamp_in_force or new_rejections) else 'OK'
        values = {
            'state': 'moving' if r.moving else 'settled',
            'rotation': r.rotation_reading, 'translation': r.translation_reading,
            'rotation_target': r.rotation_target, 'translation_target': r.translation_target,
            'disk_reading': r.disk_reading,
            'at_lower_stop': r.at_lower_stop, 'at_upper_stop': r.at_upper_stop,
            'commands_accepted': self.accepted,
            'commands_rejected': self.rejections.total,
            'commands_clamped': self.clamped,
            'last_rejection': self.rejections.last, 'last_clamp': self.last_clamp,
            'rejected_by_subject': dict(self.rejections.by_subject),
            'sim.true_twist': r.true_twist, 'sim.time': r.time,
            'sim.model': self._model,
        }
        values.update({PLANT_PREFIX + k: v for k, v in p.as_dict().items()})
        values['hysteresis_width_deg'] = math.degrees(p.hysteresis_width)
        values['friction_noise_deg'] = math.degrees(p.friction_noise)
        return (STATUS_NAME, level, ', '.join(parts), HARDWARE_ID, values)

    def _publish_diagnostics(self) -> None:
        self._diag_pub.publish(convert.diagnostic_array_msg(self.get_clock().now().to_msg(),
                                                            [self.status()]))


def main(args: list[str] | None = None) -> int:
    """Run the driver until SIGINT or shutdown; 0, or 2 for a bad configuration."""
    init_ros(NODE_NAME, args)   # a bad configuration exits 2 with one line
    node = None
    status = 0
    try:
        node = RigDriver()
        rclpy.spin(node)
    except ConfigError as exc:
        print(f'{NODE_NAME}: {exc}', file=sys.stderr, flush=True)
        status = EXIT_BAD_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # SIGINT/SIGTERM shut the context down from rclpy's signal handler, possibly in the
        # middle of a callback, whose publish then fails: that is a normal stop.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
