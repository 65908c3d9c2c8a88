"""The tube parameters of a node: specs, declaration and checks as a whole tube set.

Every node that models the tubes (the model node, the rig driver, the twist controller)
declares ``tubes.outer.*``, ``tubes.inner.*`` and ``translation_limits`` here, with the
paper's rig (``config/rig.yaml``) as defaults, so a node started without a parameter file
models that rig. A value is checked twice: alone by its spec (type, plausibility range),
then with the others as a :class:`TubeSet` (the inner tube fits, walls are thinner than
the radius, ...), at start-up and for every runtime change.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from functools import lru_cache
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from ctr_msgs_py.node import declare_parameters, proposed_values, refuse_bad_changes
from ctr_msgs_py.parameters import ConfigError, ParameterSpec

from ..mechanics import TUBE_FIELDS, TubeError, TubeSet
from ..params import TUBE_PREFIXES, default_tube_parameters, tube_parameter_names, tube_set_from_parameters

__all__ = ['tube_specs', 'declare_tube_parameters', 'tube_set_from_node', 'check_tube_change',
           'touches_tubes', 'check_tube_values']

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
