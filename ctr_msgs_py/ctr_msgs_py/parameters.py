"""Node parameters as data: what a parameter is, its range or choices, and the one check.

A :class:`ParameterSpec` holds everything a node says about one parameter: its default
(whose Python type is the parameter's type), description, units, inclusive ``bounds`` and
``one_of`` choices, as generate_parameter_library states ``bounds`` and ``one_of``. The
descriptor that ``ros2 param describe`` shows and :meth:`ParameterSpec.check`, used at
start-up and on every change, both read them, so a constraint is written once.

Pure Python (no rclpy): the simulated plant describes its parameters with these too.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ['ConfigError', 'ParameterSpec', 'check_all', 'EXIT_BAD_CONFIG']

EXIT_BAD_CONFIG = 2
"""Exit status of a process whose configuration cannot be used (bad file, bad value)."""


class ConfigError(ValueError):
    """A configuration that cannot be used; ``str()`` is one line ``parameter: reason``."""

    def __init__(self, parameter: str, reason: str):
        self.parameter = parameter
        self.reason = reason
        super().__init__(f'{parameter}: {reason}' if parameter else reason)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return 'bool'
    if _is_int(value):
        return 'int'
    if isinstance(value, float):
        return 'float'
    if isinstance(value, str):
        return 'str'
    if isinstance(value, (list, tuple)):
        return 'list'
    return type(value).__name__


def _number(value: float) -> str:
    return str(value) if _is_int(value) else f'{value:g}'


_WORDS = {'bool': 'a boolean', 'int': 'an integer', 'float': 'a number', 'str': 'a string'}


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter of a node.

    default: its value when nothing sets it; its type (bool, int, float, str, or a list of
        floats or strings) is the parameter's type. An integer is accepted for a float, and
        a float with an integral value for an integer.
    description: one line for ``ros2 param describe``.
    units: SI units of the value ('' for none).
    bounds: (low, high), inclusive, for numbers and for every item of a number list.
    one_of: the allowed values of a string parameter.
    list_of: the item type (str or float) of a list parameter whose default is empty.
    read_only: set at start only.
    note: a constraint the check cannot express (e.g. 'at most half the outer diameter'),
        shown in the descriptor; the node checks it where the whole configuration is known.
    """

    default: Any
    description: str
    units: str = ''
    bounds: tuple[float, float] | None = None
    one_of: tuple[str, ...] | None = None
    list_of: type | None = None
    read_only: bool = False
    note: str = ''

    @property
    def kind(self) -> str:
        """'bool', 'int', 'float', 'str', 'float_list' or 'str_list'."""
        kind = _kind(self.default)
        if kind == 'list':
            items = {_kind(v) for v in self.default} or {self.list_of.__name__ if self.list_of else ''}
            return 'str_list' if items == {'str'} else 'float_list'
        return kind

    def constraints(self) -> str:
        """The constraints in words (the descriptor's additional_constraints)."""
        parts = [f'units: {self.units}'] if self.units else []
        if self.one_of:
            parts.append('one of: ' + ', '.join(self.one_of))
        if self.note:
            parts.append(self.note)
        return '; '.join(parts)

    def check(self, name: str, value: Any) -> Any:
        """``value`` checked against this spec and converted to its type (int -> float
        where a float is expected); raises ConfigError ``name: reason``.
        """
        kind = self.kind
        if kind in ('float_list', 'str_list'):
            if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
                raise ConfigError(name, f'expected a list, got {value!r}')
            item = 'float' if kind == 'float_list' else 'str'
            return [self._scalar(name, item, v) for v in value]
        return self._scalar(name, kind, value)

    def _scalar(self, name: str, kind: str, value: Any) -> Any:
        units = f' {self.units}' if self.units else ''
        if kind == 'float':
            if not (_is_int(value) or isinstance(value, float)):
                raise ConfigError(name, f'expected a number, got {value!r}')
            value = float(value)
            if not math.isfinite(value):
                raise ConfigError(name, f'must be finite, got {value}')
        elif kind == 'int':
            if isinstance(value, float) and value.is_integer():
                value = int(value)          # 2.0 from a file or a calculation means 2
            if not _is_int(value):
                raise ConfigError(name, f'expected an integer, got {value!r}')
        elif _kind(value) != kind:
            raise ConfigError(name, f'expected {_WORDS.get(kind, kind)}, got {value!r}')
        if self.bounds is not None and kind in ('float', 'int'):
            low, high = self.bounds
            if not low <= value <= high:
                raise ConfigError(name, f'{value}{units} is outside the range '
                                        f'[{_number(low)}, {_number(high)}]{units}')
        if self.one_of is not None and value not in self.one_of:
            raise ConfigError(name, f'{value!r} is not one of {", ".join(self.one_of)}')
        return value


def check_all(specs: Mapping[str, ParameterSpec], values: Mapping[str, Any],
              prefix: str = '') -> dict[str, Any]:
    """Every ``prefix + name`` of ``specs`` present in ``values``, checked; ConfigError on
    the first bad one. Names in ``values`` that are not in ``specs`` are left alone.
    """
    out = {}
    for name, spec in specs.items():
        full = prefix + name
        if full in values:
            out[full] = spec.check(full, values[full])
    return out
