"""rclpy-side tube parameters, shared by the model node and the rig driver.

The core (``ctr_model.mechanics``, ``ctr_model.params``) stays ROS-free; this module is
the thin layer that turns a node's parameters into a :class:`TubeSet`:

- :func:`declare_tube_parameters` declares ``tubes.outer.*``, ``tubes.inner.*`` (every
  field of :class:`Tube`, see ``tube_parameter_names()``) and ``translation_limits`` with
  descriptors (description, units, a plausibility range). The defaults are the paper's
  rig (``config/rig.yaml``), so a node started without a parameter file models that rig.
  Integer values (``straight_length: 0`` in a file, ``ros2 param set ... 4``) are read as
  floating point values, as ``ctr_model.params`` does.
- :func:`tube_set_from_node` builds the TubeSet from the node's current parameters,
  optionally with a proposed change applied (nothing is set on the node).
- :func:`check_tube_change` validates a proposed change as a whole tube set and returns
  a ``SetParametersResult`` whose reason is one line ``parameter: reason``.
- :func:`coerce_numeric_parameters` is a pre-set callback (``node.add_pre_set_parameters_callback``)
  that turns integers into doubles for the double parameters.
- :func:`check_params_file_at_start` validates every ``--params-file FILE`` in the ROS
  arguments before the node is created (rcl would otherwise fail with a long traceback on
  bad YAML, and silently ignore a file whose sections all name other nodes): a problem
  is printed as one line on stderr and the process exits with status 2.

Errors are :class:`TubeError` (a ValueError) whose ``str()`` is ``parameter: reason``.
"""
from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.parameter import Parameter

from .mechanics.tubes import TUBE_FIELDS, TubeError, TubeSet
from .params import (TUBE_PREFIXES, ParameterFileError, array_problem, load_parameters,
                     tube_parameter_names, tube_set_from_parameters)
from .params import RosYamlLoader

__all__ = ['TUBE_DEFAULTS', 'TRANSLATION_LIMITS_DEFAULT', 'TUBE_FIELD_INFO', 'EXIT_BAD_CONFIG',
           'tube_descriptor', 'declare_tube_parameters', 'tube_values', 'tube_set_from_node',
           'check_tube_change', 'coerce_numeric_parameters', 'params_files', 'params_file_problem',
           'check_params_file_at_start', 'parameter_error_line', 'TubeError', 'ParameterSpec',
           'spec_descriptor', 'declare_spec', 'init_ros']

EXIT_BAD_CONFIG = 2
"""Exit status of a node whose configuration cannot be used (bad file, impossible tubes)."""

# The paper's rig (Bai & Xing 2012, Table I tubes #2 and #3, Table II materials), as in
# config/rig.yaml (a test keeps the two equal).
TUBE_DEFAULTS: dict[str, float] = {
    'tubes.outer.outer_diameter': 2.591e-3,
    'tubes.outer.wall_thickness': 0.292e-3,
    'tubes.outer.youngs_modulus': 7.0e10,
    'tubes.outer.shear_modulus': 2.3e10,
    'tubes.outer.precurvature': 4.2372881356,
    'tubes.outer.curved_length': 0.2,
    'tubes.outer.precurvature_angle': 0.0,
    'tubes.outer.straight_length': 0.0,
    'tubes.outer.transmission_length': 0.0,
    'tubes.inner.outer_diameter': 1.600e-3,
    'tubes.inner.wall_thickness': 0.200e-3,
    'tubes.inner.youngs_modulus': 7.0e10,
    'tubes.inner.shear_modulus': 2.3e10,
    'tubes.inner.precurvature': 3.4013605442,
    'tubes.inner.curved_length': 0.2,
    'tubes.inner.precurvature_angle': 0.0,
    'tubes.inner.straight_length': 0.0,
    'tubes.inner.transmission_length': 0.0,
}
TRANSLATION_LIMITS_DEFAULT: list[float] = [-0.1, 0.1]

# field -> (description, units, (range low, range high)): the range is a plausibility
# bound for a bench-top NiTi rig (the descriptor shows it to `ros2 param describe`);
# the physics (positive sizes, the inner tube fits, ...) is checked by TubeSet.
TUBE_FIELD_INFO: dict[str, tuple[str, str, tuple[float, float]]] = {
    'outer_diameter': ('outer diameter of the tube', 'm', (0.0, 0.1)),
    'wall_thickness': ('wall thickness (at most half the outer diameter)', 'm', (0.0, 0.05)),
    'youngs_modulus': ("Young's modulus E (bending stiffness k = E I)", 'Pa', (0.0, 1.0e12)),
    'shear_modulus': ('shear modulus G (torsional stiffness g = G J)', 'Pa', (0.0, 1.0e12)),
    'precurvature': ('precurvature of the distal curved section', '1/m', (-1.0e4, 1.0e4)),
    'curved_length': ('length of the distal curved section', 'm', (0.0, 10.0)),
    'precurvature_angle': ("direction of the precurvature vector in the tube's own frame",
                           'rad', (-2.0 * math.pi, 2.0 * math.pi)),
    'straight_length': ('length of the proximal straight section', 'm', (0.0, 10.0)),
    'transmission_length': ('straight length between the actuator and the base plate '
                            '(0: rigid transmission)', 'm', (0.0, 10.0)),
}
assert set(TUBE_FIELD_INFO) == set(TUBE_FIELDS), 'TUBE_FIELD_INFO must cover every Tube field'

_TUBE_WORD = {'tubes.outer': 'outer tube (fixed to the frame)',
              'tubes.inner': 'inner tube (rotated and translated)'}


def tube_descriptor(name: str) -> ParameterDescriptor:
    """The descriptor of one tube parameter (``tubes.outer.outer_diameter``, ...)."""
    if name == 'translation_limits':
        return ParameterDescriptor(
            name=name,
            description='[lower, upper] limits of the inner tube translation (ball screw end '
                        'stops); commands outside are rejected',
            additional_constraints='units: m; two finite values, lower <= upper, lower above '
                                   'minus the outer tube length')
    prefix, _, field_name = name.rpartition('.')
    if prefix not in TUBE_PREFIXES or field_name not in TUBE_FIELD_INFO:
        raise KeyError(f'{name!r} is not a tube parameter')
    text, units, (low, high) = TUBE_FIELD_INFO[field_name]
    return ParameterDescriptor(
        name=name,
        description=f'{_TUBE_WORD[prefix]}: {text}',
        additional_constraints=f'units: {units}',
        floating_point_range=[FloatingPointRange(from_value=float(low), to_value=float(high),
                                                 step=0.0)])


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _as_double(parameter: Parameter, expected: Parameter.Type) -> Parameter:
    """``parameter`` with integer values turned into doubles when ``expected`` is double."""
    value = parameter.value
    if expected == Parameter.Type.DOUBLE and parameter.type_ == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(value))
    if expected == Parameter.Type.DOUBLE_ARRAY and parameter.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in value])
    return parameter


def coerce_numeric_parameters(node, parameters: Sequence[Parameter]) -> list[Parameter]:
    """Pre-set callback body: integers given for declared double (array) parameters become
    doubles, so ``ros2 param set /ctr_model tubes.outer.precurvature 4`` works.

    Use as ``node.add_pre_set_parameters_callback(lambda ps: coerce_numeric_parameters(node, ps))``.
    """
    out = []
    for parameter in parameters:
        if node.has_parameter(parameter.name):
            current = node.get_parameter(parameter.name).type_
            parameter = _as_double(parameter, current)
        out.append(parameter)
    return out


def parameter_error_line(name: str, exc: Exception) -> str:
    """One line ``name: reason`` for an rclpy parameter exception raised for ``name``."""
    if isinstance(exc, TubeError):
        return str(exc)
    line = _parameter_exception_text(name, exc)
    return line.replace('\n', ' ')


def _parameter_exception_text(name: str, exc: Exception) -> str:
    text = str(exc.args[0]) if exc.args else str(exc)
    if text.endswith(f': {name}'):        # rclpy's ParameterException appends the name
        text = text[:-len(name) - 2]
    if isinstance(exc, InvalidParameterTypeException):
        return f'{name}: wrong type ({text})'
    if 'Reason: ' in text:
        text = text.split('Reason: ', 1)[-1]
    return f'{name}: {text}'


def _declare(node, name: str, default: Any, descriptor: ParameterDescriptor,
             expected: Parameter.Type) -> None:
    # Read integer overrides (e.g. `straight_length: 0` in a file) as doubles, as
    # ctr_model.params does; rclpy would refuse them as the wrong type.
    overrides = getattr(node, '_parameter_overrides', None)
    if isinstance(overrides, dict) and name in overrides:
        overrides[name] = _as_double(overrides[name], expected)
    try:
        node.declare_parameter(name, default, descriptor)
    except (ParameterException, InvalidParameterTypeException, InvalidParameterValueException,
            TypeError, ValueError) as exc:
        raise TubeError(name, parameter_error_line(name, exc).split(': ', 1)[-1]) from None


def declare_tube_parameters(node, *, defaults: Mapping[str, Any] | None = None) -> TubeSet:
    """Declare every tube parameter and ``translation_limits`` on ``node``; return the TubeSet.

    Values come from the node's overrides (``--params-file``, ``-p``) over ``defaults``
    (default: the paper's rig). Raises TubeError (``parameter: reason``) for a value of the
    wrong type, out of its range, or a tube set that cannot exist.
    """
    values = dict(TUBE_DEFAULTS)
    values['translation_limits'] = list(TRANSLATION_LIMITS_DEFAULT)
    values.update(defaults or {})
    for name in tube_parameter_names():
        expected = (Parameter.Type.DOUBLE_ARRAY if name == 'translation_limits'
                    else Parameter.Type.DOUBLE)
        default = values[name]
        default = [float(v) for v in default] if name == 'translation_limits' else float(default)
        _declare(node, name, default, tube_descriptor(name), expected)
    return tube_set_from_node(node)


def tube_values(node) -> dict[str, Any]:
    """The node's current tube parameters, flattened (``tubes.outer.outer_diameter``: value)."""
    out = {}
    for name in tube_parameter_names():
        value = node.get_parameter(name).value
        out[name] = list(value) if name == 'translation_limits' else value
    return out


def tube_set_from_node(node, changes: Iterable[Parameter] = ()) -> TubeSet:
    """The TubeSet of ``node``'s parameters, with the proposed ``changes`` applied.

    Nothing is set on the node. Raises TubeError naming the offending parameter.
    """
    values = tube_values(node)
    names = set(values)
    for parameter in changes:
        if parameter.name in names:
            value = parameter.value
            if parameter.name == 'translation_limits' and value is not None \
                    and not isinstance(value, (str, bytes)) and hasattr(value, '__len__'):
                value = list(value)
            if value is None:
                raise TubeError(parameter.name, 'cannot be unset')
            values[parameter.name] = value
    return tube_set_from_parameters(values)


def touches_tubes(parameters: Iterable[Parameter]) -> bool:
    """Whether any of ``parameters`` is a tube parameter or ``translation_limits``."""
    names = set(tube_parameter_names())
    return any(p.name in names for p in parameters)


def check_tube_change(node, parameters: Sequence[Parameter]) -> SetParametersResult:
    """Validate ``parameters`` (a proposed change) as a whole tube set.

    successful=True when the change leaves a valid tube set (or touches no tube parameter);
    otherwise successful=False and ``reason`` is one line ``parameter: reason``.
    """
    if not touches_tubes(parameters):
        return SetParametersResult(successful=True)
    try:
        tube_set_from_node(node, parameters)
    except TubeError as exc:
        return SetParametersResult(successful=False, reason=str(exc))
    return SetParametersResult(successful=True)


# --- --params-file at start ---------------------------------------------------------------


def _ros_arguments(argv: Sequence[str]) -> list[str]:
    """The arguments inside ``--ros-args ... [--]`` sections."""
    out: list[str] = []
    inside = False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif inside:
            out.append(arg)
    return out


def parameter_overrides(argv: Sequence[str]) -> dict[str, Any]:
    """``-p name:=value`` arguments, values read as YAML as rcl reads them."""
    args = _ros_arguments(argv)
    out: dict[str, Any] = {}
    for flag, text in zip(args, args[1:]):
        if flag in ('-p', '--param') and ':=' in text:
            name, _, value = text.partition(':=')
            name = name.rsplit(':', 1)[-1]   # [node_name:]param:=value
            try:
                out[name] = yaml.load(value, Loader=RosYamlLoader)
            except yaml.YAMLError:
                out[name] = value
    return out


def params_files(argv: Sequence[str]) -> tuple[list[str], str | None, str | None, str | None]:
    """(params files, node name remap, namespace remap, problem) from the ROS arguments."""
    args = _ros_arguments(argv)
    files: list[str] = []
    name = namespace = None
    i = 0
    while i < len(args):
        arg = args[i]
        if arg == '--params-file':
            if i + 1 >= len(args) or args[i + 1].startswith('-'):
                return files, name, namespace, '--params-file: expected a file name after it'
            files.append(args[i + 1])
            i += 2
            continue
        if arg in ('-r', '--remap') and i + 1 < len(args):
            lhs, _, rhs = args[i + 1].partition(':=')
            key = lhs.rsplit(':', 1)[-1]   # [node_name:]__node:=new_name
            if key in ('__node', '__name'):
                name = rhs
            elif key == '__ns':
                namespace = rhs if rhs.startswith('/') else '/' + rhs
            i += 2
            continue
        i += 1
    return files, name, namespace, None


def params_file_problem(node_name: str, argv: Sequence[str]) -> str | None:
    """One line describing what is wrong with the ``--params-file`` arguments, or None.

    Each file must exist, be valid YAML in the ROS format, and have a section that applies
    to ``node_name`` (its own or ``/**``); the tube parameters it sets must make a valid
    tube set (with the defaults for those it does not set).
    """
    files, remapped, namespace, problem = params_files(argv)
    if problem:
        return problem
    name = remapped or node_name
    merged: dict[str, Any] = {}
    for path in files:
        try:
            merged.update(load_parameters(path, name, namespace or '/'))
        except ParameterFileError as exc:
            return str(exc)
    # rcl applies -p after the files, and silently drops a -p whose type differs from the
    # file's value: check the tube parameters as the node will see them.
    overrides = parameter_overrides(argv)
    for name, value in overrides.items():
        problem = array_problem(name, value)
        if problem:
            return problem
    if not files and not overrides:
        return None
    tube_names = tuple(p + '.' for p in TUBE_PREFIXES)
    values: dict[str, Any] = dict(TUBE_DEFAULTS)
    values['translation_limits'] = list(TRANSLATION_LIMITS_DEFAULT)
    for source in (merged, overrides):
        values.update({k: v for k, v in source.items()
                       if k == 'translation_limits' or k.startswith(tube_names)})
    try:
        tube_set_from_parameters(values)
    except TubeError as exc:
        if exc.parameter in overrides or not files:
            return f'{exc} (-p {exc.parameter})'
        where = files[0] if len(files) == 1 else ', '.join(files)
        return f'{exc} (params-file {where})'
    return None


def check_params_file_at_start(node_name: str, argv: Sequence[str] | None = None) -> None:
    """Exit with status 2 and one line on stderr when a ``--params-file`` cannot be used.

    Call before ``rclpy.init``: ``check_params_file_at_start('ctr_model', sys.argv)``.
    """
    problem = params_file_problem(node_name, sys.argv if argv is None else argv)
    if problem:
        print(f'{node_name}: {problem}', file=sys.stderr, flush=True)
        raise SystemExit(EXIT_BAD_CONFIG)


# --- node-specific parameters, declared the same way by every node ---------------------

@dataclass(frozen=True)
class ParameterSpec:
    """One node parameter: default, description, units and an inclusive range (or none)."""

    default: Any
    description: str
    units: str = ''
    low: float | None = None
    high: float | None = None
    constraints: str = ''      # more for `ros2 param describe`, e.g. 'one of: a, b'
    read_only: bool = False


def spec_descriptor(name: str, spec: ParameterSpec) -> ParameterDescriptor:
    """ParameterDescriptor with the description, units, constraints and range of ``spec``."""
    notes = [f'units: {spec.units}'] if spec.units and spec.units != '1' else []
    notes += [spec.constraints] if spec.constraints else []
    d = ParameterDescriptor(name=name, description=spec.description,
                            additional_constraints='; '.join(notes), read_only=spec.read_only)
    if spec.low is not None and not isinstance(spec.default, bool):
        if isinstance(spec.default, int):
            d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                         to_value=float(spec.high), step=0.0)]
    return d


def declare_spec(node, name: str, spec: ParameterSpec) -> None:
    """Declare ``name``; an integer given for a double is read as a double, and a start-up
    value outside the range raises TubeError ``name: value is outside the range [lo, hi]``
    (rcl would otherwise fail with a long multi-line exception)."""
    overrides = getattr(node, '_parameter_overrides', None)
    given = overrides.get(name) if isinstance(overrides, dict) else None
    if given is not None and isinstance(spec.default, float) and given.type_ == Parameter.Type.INTEGER:
        overrides[name] = given = Parameter(name, Parameter.Type.DOUBLE, float(given.value))
    if (given is not None and spec.low is not None and not isinstance(spec.default, bool)
            and isinstance(given.value, (int, float)) and not isinstance(given.value, bool)
            and not spec.low <= given.value <= spec.high):
        units = '' if spec.units in ('', '1') else ' ' + spec.units
        raise TubeError(name, f'{given.value}{units} is outside the range '
                              f'[{spec.low:g}, {spec.high:g}]{units}')
    try:
        node.declare_parameter(name, spec.default, spec_descriptor(name, spec))
    except (ParameterException, InvalidParameterTypeException, InvalidParameterValueException,
            TypeError, ValueError) as exc:
        line = parameter_error_line(name, exc)
        raise TubeError(name, line[len(name) + 2:] if line.startswith(name + ': ') else line) from None


def init_ros(node_name: str, args: Sequence[str] | None = None) -> None:
    """Start ROS for a node's ``main()``: the parameter files and ``-p`` values are checked
    first (:func:`check_params_file_at_start`), then ``rclpy.init``; if either fails the
    process prints one line and exits with status 2 instead of a traceback."""
    import rclpy

    argv = list(sys.argv if args is None else args)
    check_params_file_at_start(node_name, argv)
    try:
        rclpy.init(args=argv)
    except Exception as exc:  # rcl's own parse errors are multi-line RCLErrors
        text = str(exc).strip()
        first = text.splitlines()[0] if text else repr(exc)
        print(f'{node_name}: cannot start ROS: {first}', file=sys.stderr, flush=True)
        raise SystemExit(EXIT_BAD_CONFIG) from None
