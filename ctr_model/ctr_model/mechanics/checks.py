"""One-line checks of the core's inputs: a finite number (``finite_number``, from tubes.py), a
list of them, a rotation, a tolerance.

Errors are TubeError naming the parameter and the reason (one line), as everywhere in the
core. Shared by every model family (and by the reading model, ``ctr_model.reading``).
"""
from __future__ import annotations

import math
from typing import Any, Iterable, Mapping

import numpy as np

from .tubes import TubeError, finite_number

__all__ = ['FLOAT_ROTATION_LIMIT', 'TIP_TOLERANCE', 'MIN_TOLERANCE', 'finite_number', 'listed',
           'finite_numbers', 'rotation', 'rotations', 'tip_tolerance']

FLOAT_ROTATION_LIMIT = 1.0e9
"""rad: the core's guard, where a float still resolves the twist (its step there is 1e-7 rad);
commands stop far below it (ctr_msgs_py.validate.MAX_COMMAND_ROTATION)."""

TIP_TOLERANCE = 1e-9   # m: default bound on the tip position's integration error
MIN_TOLERANCE = 1e-13  # m: below this rounding, not the steps, limits the tip

def listed(name: str, values: Any, what: str) -> list:
    """``values`` as a list, if it is an iterable other than a string or a mapping."""
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Iterable):
        raise TubeError(name, f'expected a list of {what}, got {values!r}')
    return list(values)


def finite_numbers(name: str, values: Any) -> tuple[float, ...]:
    """``values`` as a tuple of finite floats, each by the rule of ``finite_number``."""
    values = listed(name, values, 'numbers')
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TubeError(name, f'expected a list of numbers, got {values!r}')
        out.append(finite_number(name, v))
    return tuple(out)


def rotation(value, name: str = 'rotation') -> float:
    """One input rotation (rad) as a float: finite and within +-FLOAT_ROTATION_LIMIT; errors
    name ``name`` (a tube's joint, for N tubes).
    """
    value = finite_number(name, value)
    if abs(value) > FLOAT_ROTATION_LIMIT:
        raise TubeError(name, f'{value:g} rad is beyond +-{FLOAT_ROTATION_LIMIT:g} rad, where a '
                        'float no longer resolves the twist')
    return value


def rotations(values) -> np.ndarray:
    """Input rotations (rad) as a flat float array, the rule of ``rotation`` for each: at least
    one, all finite, all within +-FLOAT_ROTATION_LIMIT.
    """
    psi = np.asarray(values, dtype=float).ravel()
    if psi.size == 0:
        raise TubeError('rotations', 'no inputs to sweep')
    if not np.all(np.isfinite(psi)):
        raise TubeError('rotations', 'must be finite')
    if np.max(np.abs(psi)) > FLOAT_ROTATION_LIMIT:
        raise TubeError('rotations', f'beyond +-{FLOAT_ROTATION_LIMIT:g} rad')
    return psi


def tip_tolerance(tolerance) -> float:
    """A tip tolerance (m) as a float: a number >= MIN_TOLERANCE."""
    try:
        value = float(tolerance)
    except (TypeError, ValueError):
        raise TubeError('tip_tolerance', f'expected a number, got {tolerance!r}') from None
    if isinstance(tolerance, bool) or not (math.isfinite(value) and value >= MIN_TOLERANCE):
        raise TubeError('tip_tolerance', f'expected a length >= {MIN_TOLERANCE:g} m, got {tolerance!r}')
    return value
