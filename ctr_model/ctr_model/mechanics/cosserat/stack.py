"""N concentric tubes, outermost first, with their joints' ranges (docs/model.md §14.1).

A TubeStack is the general sibling of the two-tube TubeSet: any number N >= 2 of tubes,
each with a name, its own translation range and optionally a density (for its weight under
gravity). Every tube is rotated (alpha_i, rad) and translated (d_i, m) at its carriage.
Tube i's distal end is at s = L1 + d_i, L1 the outer tube's straight plus curved length, so
all tips are flush at d = 0.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Mapping

import numpy as np

from ..tubes import DEFAULT_TRANSLATION_LIMITS, Tube, TubeError, TubeSet, finite_number

__all__ = ['TubeStack', 'NAME_PATTERN', 'TWO_TUBE_NAMES']

NAME_PATTERN = re.compile(r'[A-Za-z][A-Za-z0-9_]*\Z')
"""A tube's name: a ROS name token (it names the joints <name>_rotation, <name>_translation)."""
TWO_TUBE_NAMES = ('outer', 'inner')
"""The names of a two-tube TubeSet's tubes."""
RESERVED_NAMES = ('names',)


def _limits(name: str, value) -> tuple[float, float]:
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__') or len(value) != 2:
        raise TubeError(name, f'expected [lower, upper], got {value!r}')
    low, high = (finite_number(name, v) for v in value)
    if low > high:
        raise TubeError(name, f'lower {low} m is above upper {high} m')
    return low, high


@dataclass(frozen=True, eq=False)
class TubeStack:
    """N >= 2 tubes, outermost first, with names, translation ranges (m) and densities.

    tubes: Tube instances, outermost first. names: one per tube, ROS name tokens, unique.
    translation_limits: one (lower, upper) per tube, m. densities: one per tube, kg/m^3, or
    None for a tube whose weight is not modelled. ``from_tube_set`` gives a two-tube TubeSet's
    stack (names outer, inner; the outer's translation fixed at 0).
    """

    tubes: tuple
    names: tuple
    translation_limits: tuple
    densities: tuple = ()

    def __post_init__(self):
        tubes = tuple(self.tubes)
        names = tuple(self.names)
        n = len(tubes)
        if n < 2:
            raise TubeError('tubes.names', f'expected at least two tubes, got {n}')
        if len(names) != n:
            raise TubeError('tubes.names', f'{len(names)} names for {n} tubes')
        for name in names:
            if not isinstance(name, str) or not NAME_PATTERN.match(name):
                raise TubeError('tubes.names', f'{name!r} is not a valid name (a letter, then letters, '
                                'digits or _)')
            if name in RESERVED_NAMES:
                raise TubeError('tubes.names', f'{name!r} is reserved')
        if len(set(names)) != n:
            twice = sorted({x for x in names if names.count(x) > 1})
            raise TubeError('tubes.names', f'{twice[0]!r} is named twice')
        for name, tube in zip(names, tubes):
            if not isinstance(tube, Tube):
                raise TubeError(f'tubes.{name}', 'expected a Tube')
        limits = tuple(self.translation_limits)
        if len(limits) != n:
            raise TubeError('translation_limits', f'{len(limits)} ranges for {n} tubes')
        limits = tuple(_limits(f'tubes.{name}.translation_limits', lim) for name, lim in zip(names, limits))
        densities = tuple(self.densities) if self.densities else (None,) * n
        if len(densities) != n:
            raise TubeError('densities', f'{len(densities)} densities for {n} tubes')
        checked = []
        for name, rho in zip(names, densities):
            if rho is not None:
                rho = finite_number(f'tubes.{name}.density', rho)
                if rho <= 0.0:
                    raise TubeError(f'tubes.{name}.density', f'must be positive, got {rho}')
            checked.append(rho)
        l1 = tubes[0].length
        for k in range(1, n):
            outside, inside = tubes[k - 1], tubes[k]
            if inside.outer_diameter > outside.inner_diameter:
                raise TubeError(f'tubes.{names[k]}.outer_diameter',
                                f'{inside.outer_diameter} m does not fit in {names[k - 1]} '
                                f'(bore {outside.inner_diameter} m)')
        for name, tube, (low, high) in zip(names, tubes, limits):
            if low <= -l1:
                raise TubeError(f'tubes.{name}.translation_limits',
                                f'lower {low} m puts the distal end behind the base plate '
                                f'(the outer tube is {l1} m long)')
            if tube.transmission_length > 0.0 and tube.transmission_length - high <= 0.0:
                raise TubeError(f'tubes.{name}.transmission_length',
                                f'{tube.transmission_length} m is used up by the largest translation '
                                f'{high} m')
        object.__setattr__(self, 'tubes', tubes)
        object.__setattr__(self, 'names', names)
        object.__setattr__(self, 'translation_limits', limits)
        object.__setattr__(self, 'densities', tuple(checked))

    def __hash__(self) -> int:
        # computed once: caches keyed by the stack hash it on every solve
        try:
            return self.__dict__['_hash']
        except KeyError:
            value = hash((self.tubes, self.names, self.translation_limits, self.densities))
            self.__dict__['_hash'] = value
            return value

    def __eq__(self, other) -> bool:
        if self is other:
            return True
        if not isinstance(other, TubeStack):
            return NotImplemented
        return (self.tubes, self.names, self.translation_limits, self.densities) == (
            other.tubes, other.names, other.translation_limits, other.densities)

    @property
    def count(self) -> int:
        return len(self.tubes)

    @cached_property
    def torsional_stiffnesses(self) -> np.ndarray:
        """(N,) GJ_i, N m^2 (the stack's own array: do not write)."""
        return _frozen([t.torsional_stiffness for t in self.tubes])

    @cached_property
    def precurvature_angles(self) -> np.ndarray:
        """(N,) each tube's precurvature direction, rad, a negative precurvature turned by pi."""
        return _frozen([t.precurvature_angle + (math.pi if t.precurvature < 0.0 else 0.0)
                        for t in self.tubes])

    @cached_property
    def bending_sum(self) -> float:
        """sum_i EI_i, N m^2."""
        return sum(t.bending_stiffness for t in self.tubes)

    @property
    def outer_length(self) -> float:
        """L1, m: the outer tube's straight plus curved length (tips flush at d = 0)."""
        return self.tubes[0].length

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every tube's rotation, then every tube's translation, outermost first."""
        return tuple(f'{n}_rotation' for n in self.names) + tuple(f'{n}_translation' for n in self.names)

    def check_translations(self, translations) -> tuple[float, ...]:
        """The translations (m, outermost first) as floats, or a TubeError naming the joint:
        each within its limits, each distal end past the base plate, each compliant
        transmission still positive, and compliant carriages in order (an inner tube's
        carriage behind the one outside it).
        """
        values = _sequence('translation', translations, self.count)
        out = []
        l1 = self.outer_length
        for name, tube, v, (low, high) in zip(self.names, self.tubes, values, self.translation_limits):
            d = finite_number(f'{name}_translation', v)
            if not low <= d <= high:
                raise TubeError(f'{name}_translation', f'{d} m is outside the limits [{low}, {high}] m')
            if l1 + d <= 0.0:
                raise TubeError(f'{name}_translation', f'{d} m puts the distal end behind the base plate')
            out.append(d)
        for k in range(1, self.count):
            t_out, t_in = self.tubes[k - 1].transmission_length, self.tubes[k].transmission_length
            if t_out > 0.0 and t_in > 0.0 and t_in - out[k] <= t_out - out[k - 1]:
                raise TubeError(f'{self.names[k]}_translation',
                                f'{out[k]} m puts the carriage of {self.names[k]} at or in front of the '
                                f'carriage of {self.names[k - 1]} ({t_in - out[k]:.6g} m against '
                                f'{t_out - out[k - 1]:.6g} m behind the base plate)')
        return tuple(out)

    def check_rotations(self, rotations) -> tuple[float, ...]:
        from ..checks import rotation
        values = _sequence('rotation', rotations, self.count)
        return tuple(rotation(v, f'{name}_rotation') for name, v in zip(self.names, values))

    def two_tube_set(self) -> TubeSet | None:
        """The TubeSet of a two-tube stack whose outer tube stays at translation 0 (the exact
        path's robot), else None.
        """
        if self.count != 2 or self.translation_limits[0] != (0.0, 0.0):
            return None
        return TubeSet(self.tubes[0], self.tubes[1], self.translation_limits[1])

    @classmethod
    def from_tube_set(cls, tubes: TubeSet) -> 'TubeStack':
        return cls((tubes.outer, tubes.inner), TWO_TUBE_NAMES, ((0.0, 0.0), tubes.translation_limits))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'TubeStack':
        """From ``{'tubes': {'names': [n1, ...], n1: {<Tube fields>, 'translation_limits': [lo, hi],
        'density': rho}, ...}}`` (names outermost first).
        """
        spec = values.get('tubes')
        if not isinstance(spec, Mapping):
            raise TubeError('tubes', 'missing (expected tubes.names and one section per tube)')
        names = spec.get('names')
        if isinstance(names, (str, bytes)) or not isinstance(names, (list, tuple)):
            raise TubeError('tubes.names', f'expected a list of names, got {names!r}')
        tubes, limits, densities = [], [], []
        for name in names:
            if not isinstance(name, str):
                raise TubeError('tubes.names', f'expected names, got {name!r}')
            section = spec.get(name)
            if not isinstance(section, Mapping):
                raise TubeError(f'tubes.{name}', 'missing')
            section = dict(section)
            limits.append(section.pop('translation_limits', DEFAULT_TRANSLATION_LIMITS))
            densities.append(section.pop('density', None))
            tubes.append(Tube.from_mapping(section, prefix=f'tubes.{name}'))
        unknown = sorted(k for k in spec if k != 'names' and k not in names)
        if unknown:
            raise TubeError(f'tubes.{unknown[0]}', 'not in tubes.names')
        stack = cls(tuple(tubes), tuple(names), tuple(limits), tuple(densities))
        # In a parameter file of N tubes an inner tube's straight_length is what reaches back
        # from its curved section to its carriage: it must reach the base plate at the
        # largest translation (the mechanics ignores what lies behind the plate).
        for name, tube, (_, high) in zip(stack.names[1:], stack.tubes[1:], stack.translation_limits[1:]):
            behind = tube.length - (stack.outer_length + high)
            if behind < 0.0:
                raise TubeError(f'tubes.{name}.straight_length',
                                f'{tube.straight_length} m does not reach back to the base plate at the '
                                f'largest translation {high} m ({-behind:.6g} m short)')
        return stack

    def as_dict(self) -> dict:
        tubes: dict = {'names': list(self.names)}
        for name, tube, lim, rho in zip(self.names, self.tubes, self.translation_limits, self.densities):
            tubes[name] = {**tube.as_dict(), 'translation_limits': list(lim),
                           **({} if rho is None else {'density': rho})}
        return {'tubes': tubes}


def _frozen(values) -> np.ndarray:
    # writable: read-only arrays would make numba compile the kernels a second time; the
    # arrays are the stack's own (the properties say so), nobody writes them
    return np.array(values, dtype=float)


def _sequence(name: str, values, count: int) -> list:
    if isinstance(values, (str, bytes, Mapping)) or not hasattr(values, '__len__'):
        raise TubeError(name, f'expected {count} values (one per tube, outermost first), got {values!r}')
    values = list(values)
    if len(values) != count:
        raise TubeError(name, f'expected {count} values (one per tube, outermost first), got {len(values)}')
    return values


def tip_tube(ends) -> int:
    """The tube whose distal end is the robot's tip: the one that reaches furthest, the
    innermost of those on a tie.
    """
    top = max(ends)
    return max(i for i, e in enumerate(ends) if e == top)

