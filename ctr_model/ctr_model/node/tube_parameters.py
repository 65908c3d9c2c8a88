"""The tube parameters of a node: specs, declaration and checks as a whole tube set.

Every node that models the tubes (the model node, the rig driver, the twist controller)
declares ``tubes.outer.*``, ``tubes.inner.*`` and ``translation_limits`` here, with the
paper's rig (``config/rig.yaml``) as defaults, so a node started without a parameter file
models that rig. A value is checked twice: alone by its spec (type, plausibility range),
then with the others as a :class:`TubeSet` (the inner tube fits, walls are thinner than
the radius, ...), at start-up and for every runtime change.

An N-tube file (``tubes.names`` and one section per tube, docs/model.md §14.1;
``config/three_tubes.yaml``) is declared by :class:`NodeTubes`, which takes either kind of
file: ``tubes.names`` (read-only: the tube count sets the node's joints and topics) and, per
tube, ``tubes.<name>.<field>``, ``tubes.<name>.translation_limits`` and
``tubes.<name>.density`` (0: the tube's weight is not modelled), with the file's values as
their defaults; checked alone by their specs, then as a :class:`TubeStack`. For a two-tube
file :class:`NodeTubes` is the functions below, unchanged.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from functools import lru_cache
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from ctr_msgs_py.node import declare_parameters, proposed_values, refuse_bad_changes
from ctr_msgs_py.parameters import ConfigError, ParameterSpec

from ..mechanics import TUBE_FIELDS, TubeError, TubeSet, TubeStack
from ..params import (STACK_FIELDS, TUBE_PREFIXES, default_tube_parameters, is_stack, tube_parameter_names,
                      tube_set_from_parameters, tube_stack_from_parameters)

__all__ = ['tube_specs', 'declare_tube_parameters', 'tube_set_from_node', 'check_tube_change',
           'touches_tubes', 'check_tube_values', 'NAMES', 'NAMES_SPEC', 'stack_specs', 'NodeTubes',
           'check_any_tube_values']

# field -> (description, units, plausibility range for a bench-top NiTi rig); the physics
# (positive sizes, the inner tube fits, ...) is checked by TubeSet.
_FIELDS: dict[str, tuple[str, str, tuple[float, float]]] = {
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
assert set(_FIELDS) == set(TUBE_FIELDS), 'every Tube field needs a description'

_TUBE_WORD = {'tubes.outer': 'outer tube (fixed to the frame)',
              'tubes.inner': 'inner tube (rotated and translated)'}


@lru_cache(maxsize=1)
def tube_specs() -> dict[str, ParameterSpec]:
    """Full name -> spec of every tube parameter; defaults from the rig's parameter file."""
    defaults = default_tube_parameters()
    specs = {}
    for prefix in TUBE_PREFIXES:
        for name, (text, units, bounds) in _FIELDS.items():
            full = f'{prefix}.{name}'
            specs[full] = ParameterSpec(float(defaults[full]), f'{_TUBE_WORD[prefix]}: {text}',
                                        units, bounds)
    specs['translation_limits'] = ParameterSpec(
        [float(v) for v in defaults['translation_limits']],
        '[lower, upper] limits of the inner tube translation (ball screw end stops); '
        'commands outside are rejected', 'm',
        note='two finite values, lower <= upper, lower above minus the outer tube length')
    return specs


def _as_tube_set(values: Mapping[str, Any]) -> TubeSet:
    try:
        return tube_set_from_parameters(values)
    except TubeError as exc:
        raise ConfigError(exc.parameter, exc.reason) from None


def check_tube_values(values: Mapping[str, Any]) -> None:
    """Start-up check: the tube parameters among ``values`` (a node's merged parameters),
    each by its spec and then with the defaults for the rest as one TubeSet.
    """
    specs = tube_specs()
    merged = {name: spec.default for name, spec in specs.items()}
    for name, value in values.items():
        if name in specs:
            merged[name] = specs[name].check(name, value)
        elif name.startswith(tuple(p + '.' for p in TUBE_PREFIXES)):
            merged[name] = value   # an unknown tube field: the TubeSet names it
    _as_tube_set(merged)


def declare_tube_parameters(node) -> TubeSet:
    """Declare every tube parameter and ``translation_limits`` on ``node``; return the
    TubeSet. Raises ConfigError (``parameter: reason``) for a value that cannot be used.
    """
    return _as_tube_set(declare_parameters(node, tube_specs()))


def tube_set_from_node(node, changes: Iterable[Parameter] = ()) -> TubeSet:
    """The TubeSet of ``node``'s parameters, with the proposed ``changes`` applied.

    Nothing is set on the node. Raises TubeError naming the offending parameter.
    """
    changes = list(changes)
    for parameter in changes:
        if parameter.name in tube_specs() and parameter.value is None:
            raise TubeError(parameter.name, 'cannot be unset')
    values = proposed_values(node, tube_specs(), changes)
    values['translation_limits'] = list(values['translation_limits'])
    return tube_set_from_parameters(values)


def touches_tubes(parameters: Iterable[Parameter]) -> bool:
    """Whether any of ``parameters`` is a tube parameter or ``translation_limits``."""
    names = set(tube_parameter_names())
    return any(p.name in names for p in parameters)


def check_tube_change(node, parameters: Sequence[Parameter]) -> SetParametersResult:
    """On-set check of a proposed change: each tube value by its spec, then the whole
    tube set; unsuccessful with one line ``parameter: reason``.
    """
    if not touches_tubes(parameters):
        return SetParametersResult(successful=True)
    result = refuse_bad_changes(tube_specs(), parameters)
    if not result.successful:
        return result
    try:
        tube_set_from_node(node, parameters)
    except TubeError as exc:
        return SetParametersResult(successful=False, reason=str(exc))
    return SetParametersResult(successful=True)


# --- N tubes (docs/model.md §14.1) -------------------------------------------------------------

NAMES = 'tubes.names'
NAMES_SPEC = ParameterSpec(
    [], 'the tubes, outermost first, each with its section tubes.<name>.* (an N-tube file, '
    'docs/model.md §14.1); empty: a two-tube file (tubes.outer.*, tubes.inner.*, '
    'translation_limits)', list_of=str, read_only=True,
    note='set at start: the tubes name the joints and their command topics')

_STACK_EXTRA: dict[str, tuple[str, str, tuple[float, float]]] = {
    'density': ('density, for its weight under gravity (0: its weight is not modelled)', 'kg/m^3',
                (0.0, 1.0e5)),
}


def stack_specs(stack: TubeStack) -> dict[str, ParameterSpec]:
    """Full name -> spec of every parameter of an N-tube file's tubes, ``stack``'s values as
    the defaults (``tubes.names`` aside: NAMES_SPEC).
    """
    specs = {}
    count = stack.count
    for k, (name, tube, limits, density) in enumerate(zip(stack.names, stack.tubes,
                                                          stack.translation_limits, stack.densities)):
        where = ('outermost' if k == 0 else 'innermost' if k == count - 1 else f'{k + 1} of {count}')
        word = f'tube {name} ({where}, outermost first)'
        for field, (text, units, bounds) in _FIELDS.items():
            specs[f'tubes.{name}.{field}'] = ParameterSpec(float(getattr(tube, field)), f'{word}: {text}',
                                                           units, bounds)
        specs[f'tubes.{name}.translation_limits'] = ParameterSpec(
            [float(v) for v in limits], f'{word}: [lower, upper] limits of its translation '
            f'({name}_translation); commands outside are rejected', 'm',
            note='two finite values, lower <= upper, lower above minus the outer tube length')
        text, units, bounds = _STACK_EXTRA['density']
        specs[f'tubes.{name}.density'] = ParameterSpec(0.0 if density is None else float(density),
                                                       f'{word}: {text}', units, bounds)
    assert set(STACK_FIELDS) == set(_FIELDS) | {'translation_limits'} | set(_STACK_EXTRA)
    return specs


def _stack_values(values: Mapping[str, Any]) -> dict[str, Any]:
    """Flat parameter values as ``tube_stack_from_parameters`` takes them: lists as lists, a
    density of 0 (or none given) meaning no density.
    """
    out = {}
    for key, value in values.items():
        if key.endswith('.density') and value in (None, 0, 0.0):
            continue
        if key == NAMES or key.endswith('.translation_limits'):
            value = list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') else value
        out[key] = value
    return out


def _as_stack(values: Mapping[str, Any]) -> TubeStack:
    try:
        return tube_stack_from_parameters(_stack_values(values))
    except TubeError as exc:
        raise ConfigError(exc.parameter, exc.reason) from None


def check_any_tube_values(values: Mapping[str, Any]) -> TubeSet | TubeStack:
    """Start-up check of a node's merged parameters, a two-tube or an N-tube file (with
    ``tubes.names``): each tube value by its spec, then the whole set; the tubes, or
    ConfigError ``parameter: reason``.
    """
    if not is_stack(values):
        check_tube_values(values)
        merged = {name: spec.default for name, spec in tube_specs().items()}
        merged.update({k: v for k, v in values.items() if k in merged})
        return _as_tube_set(merged)
    NAMES_SPEC.check(NAMES, values[NAMES])
    ours = {k: v for k, v in values.items() if k.startswith('tubes.') or k == 'translation_limits'}
    stack = _as_stack(ours)
    specs = stack_specs(stack)
    for name, value in ours.items():
        if name in specs:
            specs[name].check(name, value)
    return stack


class NodeTubes:
    """The tube parameters of one node, from a two-tube file (:func:`tube_specs`) or an
    N-tube one (``tubes.names``, :func:`stack_specs`): :meth:`declare` them, read the tubes
    with proposed changes (:meth:`tubes`), check a change (:meth:`check_change`).
    """

    def __init__(self, specs: Mapping[str, ParameterSpec], stack: bool):
        self.specs = dict(specs)
        self.stack = stack

    @classmethod
    def declare(cls, node) -> tuple['NodeTubes', TubeSet | TubeStack]:
        """Declare ``tubes.names`` and the tube parameters of the file on ``node``; return them
        and the tubes. Raises ConfigError (``parameter: reason``).
        """
        names = declare_parameters(node, {NAMES: NAMES_SPEC})[NAMES]
        if not names:
            return cls(tube_specs(), False), declare_tube_parameters(node)
        given = {NAMES: list(names)}
        for name in names:
            for field in STACK_FIELDS:
                full = f'tubes.{name}.{field}'
                value = node.declare_parameter(full, None, ParameterDescriptor(dynamic_typing=True)).value
                node.undeclare_parameter(full)
                if value is not None:
                    given[full] = value
        stack = _as_stack(given)
        ours = cls(stack_specs(stack), True)
        values = declare_parameters(node, ours.specs)
        return ours, _as_stack({NAMES: list(names), **values})

    def tubes(self, node, changes: Iterable[Parameter] = ()) -> TubeSet | TubeStack:
        """``node``'s tubes with the proposed ``changes`` applied (nothing is set); TubeError
        naming the offending parameter.
        """
        if not self.stack:
            return tube_set_from_node(node, changes)
        changes = list(changes)
        for parameter in changes:
            if parameter.name in self.specs and parameter.value is None:
                raise TubeError(parameter.name, 'cannot be unset')
        values = proposed_values(node, self.specs, changes)
        values[NAMES] = list(node.get_parameter(NAMES).value)
        return tube_stack_from_parameters(_stack_values(values))

    def touches(self, parameters: Iterable[Parameter]) -> bool:
        """Whether any of ``parameters`` is one of these tube parameters."""
        if not self.stack:
            return touches_tubes(parameters)
        return any(p.name in self.specs for p in parameters)

    def check_change(self, node, parameters: Sequence[Parameter]) -> SetParametersResult:
        """On-set check of a proposed change: each value by its spec, then the tubes as a
        whole; unsuccessful with one line ``parameter: reason``.
        """
        if not self.stack:
            return check_tube_change(node, parameters)
        if not self.touches(parameters):
            return SetParametersResult(successful=True)
        result = refuse_bad_changes(self.specs, parameters)
        if not result.successful:
            return result
        try:
            self.tubes(node, parameters)
        except TubeError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)
