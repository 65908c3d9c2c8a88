"""The rclpy scaffolding every node of the project shares: parameters, start-up, ``main``.

- :func:`declare_parameters` declares a node's parameters from their
  :class:`~ctr_msgs_py.parameters.ParameterSpec` (descriptor with description, units,
  range and choices) and checks the start-up values with the same specs.
- :func:`accept_integers_for_doubles` and :func:`refuse_bad_changes` are the pre-set and
  on-set callbacks that keep runtime changes (``ros2 param set``) to the same rules.
- :func:`run_node` is the whole ``main()`` of a node: the parameter files and ``-p``
  values are checked before rcl sees them, the node is built and spun, and a bad
  configuration ends the process with one line and exit status 2, never a traceback.
- :class:`StopRequest` counts SIGINT/SIGTERM: every node and the runner stop on it.
"""
from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.duration import Duration
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from .param_file import ParameterFileError, array_problem, ros_arguments
from .parameters import EXIT_BAD_CONFIG, ConfigError, ParameterSpec

__all__ = ['descriptor', 'declare_parameters', 'proposed_values', 'accept_integers_for_doubles',
           'refuse_bad_changes', 'startup_problem', 'run_node', 'spin_until_stopped', 'StopRequest',
           'wait_acknowledged', 'ACK_TIMEOUT', 'EXIT_BAD_CONFIG']

SPIN_PERIOD = 0.1   # s: how soon a spinning node notices a stop request

StartupCheck = Callable[[Mapping[str, Any]], None]
"""Checks a node's start-up parameters (file sections and ``-p``, flattened); raises
ConfigError (or ValueError) ``parameter: reason``."""


def descriptor(name: str, spec: ParameterSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of ``spec``: description, constraints and range."""
    d = ParameterDescriptor(name=name, description=spec.description,
                            additional_constraints=spec.constraints(),
                            read_only=spec.read_only)
    if spec.bounds is not None and spec.kind == 'float':
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.bounds[0]),
                                                     to_value=float(spec.bounds[1]), step=0.0)]
    elif spec.bounds is not None and spec.kind == 'int':
        d.integer_range = [IntegerRange(from_value=int(spec.bounds[0]),
                                        to_value=int(spec.bounds[1]), step=1)]
    return d


_LIST_TYPES = {'str_list': Parameter.Type.STRING_ARRAY, 'float_list': Parameter.Type.DOUBLE_ARRAY}


def declare_parameters(node, specs: Mapping[str, ParameterSpec], prefix: str = '') -> dict:
    """Declare ``prefix + name`` for every spec; return the checked start-up values.

    The start-up value (``--params-file``, ``-p``) is first read through an untyped
    declaration, checked and converted by its spec (an integer becomes a double where a
    double is expected), then declared with its type and descriptor. Raises ConfigError.
    """
    values = {}
    for name, spec in specs.items():
        full = prefix + name
        given = node.declare_parameter(full, spec.default,
                                       ParameterDescriptor(dynamic_typing=True)).value
        value = spec.check(full, given)
        node.undeclare_parameter(full)
        typed = value
        if value == [] and spec.kind in _LIST_TYPES:
            typed = _LIST_TYPES[spec.kind]   # rclpy cannot tell an empty list's type
        node.declare_parameter(full, typed, descriptor(full, spec), ignore_override=True)
        values[full] = value
    return values


def proposed_values(node, specs: Mapping[str, ParameterSpec],
                    changes: Sequence[Parameter] = ()) -> dict:
    """The values of ``node``'s parameters named in ``specs`` (full names), with the proposed
    ``changes`` applied (nothing is set on the node). A list declared empty reads as [].
    """
    values = {}
    for name, spec in specs.items():
        try:
            values[name] = node.get_parameter(name).value
        except ParameterUninitializedException:   # declared by its type only: an empty list
            values[name] = list(spec.default)
    for parameter in changes:
        if parameter.name in values:
            values[parameter.name] = parameter.value
    return values


def _as_double(parameter: Parameter) -> Parameter:
    value = parameter.value
    if parameter.type_ == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(value))
    if parameter.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(parameter.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in value])
    return parameter


def accept_integers_for_doubles(node, parameters: Sequence[Parameter]) -> list[Parameter]:
    """Pre-set callback: integers given for declared double (array) parameters become
    doubles, so ``ros2 param set /ctr_model tubes.outer.precurvature 4`` works.

    ``node.add_pre_set_parameters_callback(lambda ps: accept_integers_for_doubles(node, ps))``
    """
    # The declared type, from the descriptor: a list parameter declared empty has no value
    # to read a type from.
    doubles = (Parameter.Type.DOUBLE.value, Parameter.Type.DOUBLE_ARRAY.value)
    return [_as_double(p) if node.has_parameter(p.name)
            and node.describe_parameter(p.name).type in doubles else p for p in parameters]


def refuse_bad_changes(specs: Mapping[str, ParameterSpec],
                       parameters: Sequence[Parameter]) -> SetParametersResult:
    """On-set check of proposed changes against their specs (``specs`` keyed by full name):
    unsuccessful with a one-line ``parameter: reason`` for the first bad one.
    """
    for parameter in parameters:
        spec = specs.get(parameter.name)
        if spec is None:
            continue
        if parameter.type_ == Parameter.Type.NOT_SET:
            return SetParametersResult(successful=False, reason=f'{parameter.name}: cannot be unset')
        try:
            spec.check(parameter.name, parameter.value)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
    return SetParametersResult(successful=True)


def startup_problem(node_name: str, argv: Sequence[str],
                    check: StartupCheck | None = None) -> str | None:
    """One line saying what is wrong with the parameter files and ``-p`` values of
    ``argv`` for ``node_name``, or None. Each file must exist, be valid YAML in the ROS
    format and have a section for the node (its own or ``/**``); ``check`` then sees the
    merged values (files, then ``-p``).
    """
    args = ros_arguments(argv)
    if args.problem:
        return args.problem
    try:
        values = args.parameters(node_name)
    except ParameterFileError as exc:
        return str(exc)
    for name, value in args.overrides.items():
        problem = array_problem(name, value)
        if problem:
            return problem
    if check is None or not values:
        return None
    try:
        check(values)
    except ValueError as exc:
        parameter = getattr(exc, 'parameter', None)
        if parameter in args.overrides or not args.params_files:
            return f'{exc} (-p {parameter})' if parameter else str(exc)
        return f'{exc} (params-file {", ".join(args.params_files)})'
    return None


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def spin_until_stopped(node, stop: 'StopRequest') -> None:
    """Spin ``node`` until a stop is requested (SIGINT/SIGTERM) or ROS shuts down."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop and node.context.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD)
    finally:
        executor.shutdown(timeout_sec=0.5)


ACK_TIMEOUT = 1.0
"""s: how long a node that stops waits for its subscribers to acknowledge what it published."""


def wait_acknowledged(node, timeout: float = ACK_TIMEOUT) -> bool:
    """Wait until every subscriber has acknowledged what ``node``'s own publishers sent, at
    most ``timeout`` s in all; whether they all did. A reliable writer destroyed at once drops
    the samples still on their way (on a busy machine: the last prediction, a hand-read
    rig's last reading), and nothing would count them lost: no later message shows the gap.
    """
    deadline = time.monotonic() + timeout
    acked = True
    for publisher in node.publishers:
        if publisher.topic_name in ('/rosout', '/parameter_events'):
            continue
        left = max(deadline - time.monotonic(), 0.0)
        acked = publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and acked
    return acked


def run_node(factory: Callable[[], Any], node_name: str, args: Sequence[str] | None = None, *,
             startup_check: StartupCheck | None = None,
             spin: Callable[[Any, 'StopRequest'], None] = spin_until_stopped) -> int:
    """The ``main()`` of a node: check the start-up configuration, start ROS, build the
    node with ``factory()``, ``spin(node, stop)`` until SIGINT/SIGTERM, clean up. Returns
    the exit status: 0, or 2 with one line ``node_name: parameter: reason`` on stderr for a
    configuration that cannot be used.

    The signals only set ``stop`` (rclpy's own handlers are off): rclpy's would shut the
    context down and raise KeyboardInterrupt wherever the node happens to be, mid-publish
    or mid-wait, and a node stopped there can crash or leave half a prediction out.
    """
    argv = list(sys.argv if args is None else args)
    problem = startup_problem(node_name, argv, startup_check)
    if problem:
        print(f'{node_name}: {problem}', file=sys.stderr, flush=True)
        return EXIT_BAD_CONFIG
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl's own parse errors are multi-line RCLErrors
        print(f'{node_name}: cannot start ROS: {_one_line(exc)}', file=sys.stderr, flush=True)
        return EXIT_BAD_CONFIG
    node = None
    status = 0
    with StopRequest() as stop:
        try:
            node = factory()
            spin(node, stop)
        except ConfigError as exc:
            print(f'{node_name}: {exc}', file=sys.stderr, flush=True)
            status = EXIT_BAD_CONFIG
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            if node is not None:
                if stop.count < 2 and rclpy.ok():      # a second signal: the user insists
                    wait_acknowledged(node)
                node.destroy_node()
            rclpy.try_shutdown()
    return status


class StopRequest:
    """SIGINT and SIGTERM, counted: true once one arrived.

    ``with StopRequest() as stop:`` installs it for both signals and restores the previous
    handlers on exit. ``raise_after=n``: the (n+1)-th signal raises KeyboardInterrupt
    (the user insists).
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, raise_after: int | None = None):
        self.count = 0
        self.raise_after = raise_after
        self._previous: dict = {}

    def __call__(self, signum=None, frame=None) -> None:
        self.count += 1
        if self.raise_after is not None and self.count > self.raise_after:
            raise KeyboardInterrupt

    def __bool__(self) -> bool:
        return self.count > 0

    def __enter__(self) -> 'StopRequest':
        self._previous = {sig: signal.signal(sig, self) for sig in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
