"""One-line checks of the core's inputs: a finite number, a list of them.

Errors are TubeError naming the parameter and the reason (one line), as everywhere in the
core.
"""
from __future__ import annotations

from typing import Any, Iterable, Mapping

import numpy as np

from .tubes import TubeError, finite_number

__all__ = ['number', 'sequence', 'numbers']


number = finite_number   # the one rule, beside TubeError


def sequence(name: str, values: Any, what: str) -> list:
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Iterable):
        raise TubeError(name, f'expected a list of {what}, got {values!r}')
    return list(values)


def numbers(name: str, values: Any) -> tuple[float, ...]:
    values = sequence(name, values, 'numbers')
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TubeError(name, f'expected a list of numbers, got {values!r}')
        out.append(finite_number(name, v))
    return tuple(out)
