"""The reading-model parameters of a node: ``reading.*`` specs, declaration and the model.

``reading.model`` is ``none`` by default: the disk reading is the elastic twist, exactly.
The other values (thresholds, weights, linear weight, scalings, contact) are those of
:meth:`ctr_model.mechanics.ReadingModel.from_parameters` (docs/model.md §12.6), which
checks them as a whole.

The distal contact of moment friction is given as a whole or not at all: with
``reading.contact.curvatures`` empty (the default) the contact is taken from the tubes at
the translation of each prediction, and the three scalar ``reading.contact.*`` values must
then stay 0; with the curvatures given, the four values are used as they are (as
``calibrate`` writes them).
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any


from ctr_msgs_py.node import declare_parameters, proposed_values
from ctr_msgs_py.parameters import ConfigError, ParameterSpec

from ..mechanics import TubeError
from ..reading import READING_KINDS, ReadingModel

__all__ = ['READING_PARAMETERS', 'declare_reading_parameters', 'reading_values', 'touches_reading',
           'reading_model']

_CONTACT_SCALARS = ('reading.contact.phase', 'reading.contact.stability_number',
                    'reading.contact.transmission_number')

READING_PARAMETERS: dict[str, ParameterSpec] = {
    'reading.model': ParameterSpec(
        'none', 'what the disk reads: none (the elastic twist), prandtl_ishlinskii or '
        'moment_friction (docs/model.md §12)', one_of=READING_KINDS),
    'reading.thresholds': ParameterSpec(
        [], 'threshold of each play (moment friction: where its scaling is 1)', 'rad',
        list_of=float, note='each >= 0'),
    'reading.weights': ParameterSpec([], 'weight of each play', list_of=float, note='each >= 0'),
    'reading.linear_weight': ParameterSpec(0.0, 'weight of the elastic twist itself', note='>= 0'),
    'reading.scalings': ParameterSpec(
        [], 'moment friction: the scaling of each play (moment_compliance, moment or constant; '
        'default moment)', list_of=str),
    'reading.contact.curvatures': ParameterSpec(
        [], 'moment friction: [outer, inner] precurvature at the distal contact (empty: the '
        'contact from the tubes at each translation)', '1/m', list_of=float),
    'reading.contact.phase': ParameterSpec(
        0.0, 'moment friction: phi_inner - phi_outer at the distal contact', 'rad',
        note='with reading.contact.curvatures only'),
    'reading.contact.stability_number': ParameterSpec(
        0.0, 'moment friction: lambda of the overlap at the contact',
        note='with reading.contact.curvatures only'),
    'reading.contact.transmission_number': ParameterSpec(
        0.0, 'moment friction: sqrt(c) times the effective transmission length',
        note='with reading.contact.curvatures only'),
}


def declare_reading_parameters(node) -> dict:
    """Declare every ``reading.*`` parameter on ``node``; return their start-up values."""
    return declare_parameters(node, READING_PARAMETERS)


def reading_values(node, changes: Iterable = ()) -> dict:
    """``node``'s ``reading.*`` values with the proposed ``changes`` (Parameters) applied."""
    return proposed_values(node, READING_PARAMETERS, list(changes))


def touches_reading(parameters: Iterable) -> bool:
    """Whether any of ``parameters`` is a ``reading.*`` parameter."""
    return any(p.name.startswith('reading.') for p in parameters)


def reading_model(values: Mapping[str, Any], tubes, translation: float) -> ReadingModel:
    """The reading model of ``values`` (``reading.*`` names; others are ignored) for
    ``tubes`` at ``translation`` (m). Raises ConfigError ``reading.name: reason``.
    """
    ours = {k: v for k, v in values.items() if isinstance(k, str) and k.startswith('reading.')}
    if not list(ours.get('reading.contact.curvatures', []) or []):
        for name in _CONTACT_SCALARS:
            if ours.pop(name, 0.0) != 0.0:
                raise ConfigError(name, 'given without reading.contact.curvatures (give the '
                                  'contact as a whole, or none of it to take it from the tubes)')
    # rclpy gives arrays as array.array or lists
    ours = {k: (v if isinstance(v, str) or not hasattr(v, '__len__') else list(v))
            for k, v in ours.items()}
    try:
        return ReadingModel.from_parameters(ours, tubes, translation)
    except TubeError as exc:
        raise ConfigError(exc.parameter, exc.reason) from None
