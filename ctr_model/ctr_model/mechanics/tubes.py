"""Tubes and tube sets: geometry, stiffness and validation (docs/model.md §1, §2).

All quantities are SI: lengths in m, moduli in Pa, curvatures in 1/m, angles in rad.
Tube 1 is the outer tube (fixed to the frame), tube 2 the inner tube (rotated and
translated at its base).
"""
from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields, replace
from typing import Any, Mapping

import numpy as np

__all__ = ['Tube', 'TubeSet', 'TubeError', 'TUBE_FIELDS', 'DEFAULT_TRANSLATION_LIMITS', 'finite_number']

DEFAULT_TRANSLATION_LIMITS = (-0.1, 0.1)
"""m: the paper's ball screw travel, the limits of a TubeSet given none."""


class TubeError(ValueError):
    """A tube or tube set that cannot exist. ``str()`` is one line naming the parameter."""

    def __init__(self, parameter: str, reason: str):
        self.parameter = parameter
        self.reason = reason
        super().__init__(f'{parameter}: {reason}')


def finite_number(name: str, value) -> float:
    """Return value as a finite float, or raise TubeError naming it.

    The one rule for every number the core takes: an int or a float (numpy's too; ROS users
    write 1 for 1.0), not a bool or a string, which are mistakes worth naming.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TubeError(name, f'expected a number, got {value!r}')
    number = float(value)
    if not math.isfinite(number):
        raise TubeError(name, f'must be finite, got {number}')
    return number


@dataclass(frozen=True)
class Tube:
    """One pre-curved tube of uniform section.

    outer_diameter, wall_thickness: m. youngs_modulus, shear_modulus: Pa.
    precurvature: 1/m, over the distal ``curved_length`` (m); the proximal
    ``straight_length`` (m) is straight. precurvature_angle: rad, direction of the
    precurvature vector [cos, sin] * precurvature in the tube's own frame.
    transmission_length: m, straight length between the actuator and the base plate
    (0 means a rigid transmission).
    """

    outer_diameter: float
    wall_thickness: float
    youngs_modulus: float
    shear_modulus: float
    precurvature: float
    curved_length: float
    precurvature_angle: float = 0.0
    straight_length: float = 0.0
    transmission_length: float = 0.0

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, finite_number(f.name, getattr(self, f.name)))
        for name in ('outer_diameter', 'wall_thickness', 'youngs_modulus', 'shear_modulus'):
            if getattr(self, name) <= 0.0:
                raise TubeError(name, f'must be positive, got {getattr(self, name)}')
        for name in ('curved_length', 'straight_length', 'transmission_length'):
            if getattr(self, name) < 0.0:
                raise TubeError(name, f'must not be negative, got {getattr(self, name)}')
        if 2.0 * self.wall_thickness > self.outer_diameter:
            raise TubeError('wall_thickness', f'{self.wall_thickness} m is thicker than the '
                            f'radius {self.outer_diameter / 2} m')
        if self.length <= 0.0:
            raise TubeError('curved_length', 'the tube has no length (curved + straight is 0)')

    @property
    def inner_diameter(self) -> float:
        """m."""
        return self.outer_diameter - 2.0 * self.wall_thickness

    @property
    def length(self) -> float:
        """Straight plus curved length, m."""
        return self.straight_length + self.curved_length

    @property
    def second_moment(self) -> float:
        """I = pi/64 (d_o^4 - d_i^4), m^4."""
        return math.pi / 64.0 * (self.outer_diameter ** 4 - self.inner_diameter ** 4)

    @property
    def polar_moment(self) -> float:
        """J = 2 I, m^4."""
        return 2.0 * self.second_moment

    @property
    def bending_stiffness(self) -> float:
        """k = E I, N m^2."""
        return self.youngs_modulus * self.second_moment

    @property
    def torsional_stiffness(self) -> float:
        """g = G J, N m^2."""
        return self.shear_modulus * self.polar_moment

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], prefix: str = 'tube') -> 'Tube':
        """Build from a mapping of the field names; errors name ``prefix.field``."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise TubeError(f'{prefix}.{unknown[0]}', 'unknown tube parameter')
        required = [f.name for f in fields(cls) if f.default is MISSING]
        for name in required:
            if name not in values:
                raise TubeError(f'{prefix}.{name}', 'missing')
        try:
            return cls(**dict(values))
        except TubeError as err:
            raise TubeError(f'{prefix}.{err.parameter}', err.reason) from None

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


TUBE_FIELDS = tuple(f.name for f in fields(Tube))


@dataclass(frozen=True)
class TubeSet:
    """The rig's two tubes and the inner tube's translation range.

    Arc length s runs from the base plate; the outer tube occupies [0, outer.length]. A
    translation d puts the inner tube's distal end at outer.length + d. Validated on
    construction; frozen and hashable (the core caches per tube set).

    Parameters
    ----------
    outer : Tube
        Tube 1, fixed to the frame.
    inner : Tube
        Tube 2, rotated and translated at its base; it must fit in the outer tube's bore.
    translation_limits : tuple of float, optional
        (lower, upper) m, the inner tube's translation range; default (-0.1, 0.1) m.

    Raises
    ------
    TubeError
        A set that cannot exist (one line naming the parameter): the inner tube does not
        fit, limits inverted or retracting the inner tube behind the base plate, an inner
        transmission used up by the largest translation.

    Examples
    --------
    >>> tubes = TubeSet(Tube(2.591e-3, 0.292e-3, 7e10, 2.3e10, 4.237, 0.2),
    ...                 Tube(1.6e-3, 0.2e-3, 7e10, 2.3e10, 3.401, 0.2))
    >>> tubes.with_changes(inner={'transmission_length': 0.3}).check_translation(0.02)
    """

    outer: Tube
    inner: Tube
    translation_limits: tuple = field(default=DEFAULT_TRANSLATION_LIMITS)

    def __post_init__(self):
        if not isinstance(self.outer, Tube) or not isinstance(self.inner, Tube):
            raise TubeError('tubes', 'outer and inner must be Tube instances')
        limits = tuple(self.translation_limits)
        if len(limits) != 2:
            raise TubeError('translation_limits', f'expected [lower, upper], got {list(limits)}')
        try:
            low, high = (float(v) for v in limits)
        except (TypeError, ValueError):
            raise TubeError('translation_limits', f'expected two numbers, got {list(limits)}') from None
        if not (math.isfinite(low) and math.isfinite(high)):
            raise TubeError('translation_limits', f'must be finite, got {[low, high]}')
        if low > high:
            raise TubeError('translation_limits', f'lower {low} m is above upper {high} m')
        if low <= -self.outer.length:
            raise TubeError('translation_limits', f'lower {low} m retracts the inner tube behind '
                            f'the base plate (outer tube length {self.outer.length} m)')
        if self.inner.outer_diameter > self.outer.inner_diameter:
            raise TubeError('tubes.inner.outer_diameter',
                            f'{self.inner.outer_diameter} m does not fit in the outer tube '
                            f'(bore {self.outer.inner_diameter} m)')
        if self.inner.transmission_length > 0.0 and self.inner.transmission_length - high <= 0.0:
            raise TubeError('tubes.inner.transmission_length',
                            f'{self.inner.transmission_length} m is used up by the largest '
                            f'translation {high} m')
        object.__setattr__(self, 'translation_limits', (low, high))

    def check_translation(self, translation: float) -> float:
        """Return ``translation`` as float, or raise TubeError naming it."""
        d = finite_number('translation', translation)
        low, high = self.translation_limits
        if not low <= d <= high:
            raise TubeError('translation', f'{d} m is outside the limits [{low}, {high}] m')
        return d

    def with_changes(self, **changes) -> 'TubeSet':
        """A copy with ``outer``/``inner`` given as mappings of changed fields, or limits."""
        outer = self.outer
        inner = self.inner
        if 'outer' in changes:
            outer = replace(outer, **changes.pop('outer'))
        if 'inner' in changes:
            inner = replace(inner, **changes.pop('inner'))
        return TubeSet(outer, inner, changes.pop('translation_limits', self.translation_limits))

    def with_shear_modulus_scale(self, scale: float) -> 'TubeSet':
        """A copy with both tubes' shear modulus multiplied by ``scale`` (the "true" tubes of
        a rig that differs from the model, and the parameter calibration fits).
        """
        if scale == 1.0:
            return self
        return self.with_changes(outer={'shear_modulus': self.outer.shear_modulus * scale},
                                 inner={'shear_modulus': self.inner.shear_modulus * scale})

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'TubeSet':
        """From ``{'tubes': {'outer': {...}, 'inner': {...}}, 'translation_limits': [lo, hi]}``."""
        tubes = values.get('tubes')
        if not isinstance(tubes, Mapping):
            raise TubeError('tubes', 'missing (expected tubes.outer and tubes.inner)')
        built = {}
        for which in ('outer', 'inner'):
            spec = tubes.get(which)
            if not isinstance(spec, Mapping):
                raise TubeError(f'tubes.{which}', 'missing')
            built[which] = Tube.from_mapping(spec, prefix=f'tubes.{which}')
        limits = values.get('translation_limits', DEFAULT_TRANSLATION_LIMITS)
        if isinstance(limits, (str, bytes)) or not hasattr(limits, '__len__'):
            raise TubeError('translation_limits', f'expected [lower, upper], got {limits!r}')
        return cls(built['outer'], built['inner'], tuple(limits))

    def as_dict(self) -> dict:
        return {'tubes': {'outer': self.outer.as_dict(), 'inner': self.inner.as_dict()},
                'translation_limits': list(self.translation_limits)}
