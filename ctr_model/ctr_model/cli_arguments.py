"""The CLI's values (``python -m ctr_model``): numbers with units, joints by name, a joint's sweep.

A value is a number, SI when bare, or a number with a unit of its quantity: an angle takes
``deg`` or ``rad``, a length ``mm`` or ``m`` (``90deg``, ``-12mm``, ``1.5708``); a force, a
moment and an acceleration are bare numbers in N, N m and m/s^2. ``--joint NAME=VALUE`` names
one joint of the parameter file's tubes (``<tube>_rotation``, ``<tube>_translation``, the
contract's names); ``--joint-sweep NAME=START:STOP:STEP`` sweeps one, the stop included
(``middle_rotation=0:360deg:1deg``). Every problem is an :class:`ArgumentProblem`: the argument
and the reason, for one line.
"""
from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass
from typing import Callable

import numpy as np
from ctr_msgs_py.contract import joint_unit, joints_of, rotation_joint, translation_joint

from .mechanics import TubeError, TubeSet, TubeStack, solve

__all__ = ['Quantity', 'ANGLE', 'LENGTH', 'FORCE', 'MOMENT', 'ACCELERATION', 'ArgumentProblem',
           'number', 'value_of', 'joint_setting', 'joint_sweep', 'Joints', 'sweep_values', 'MAX_SWEEP_INPUTS']

MAX_SWEEP_INPUTS = 10_000_000
"""A sweep's inputs at the most."""


@dataclass(frozen=True)
class Quantity:
    """What a value measures: its kind (``angle``), its units (suffix -> to SI) and its SI unit."""

    kind: str
    units: dict
    si: str

    @property
    def name(self) -> str:
        return ('an ' if self.kind[0] in 'aeiou' else 'a ') + self.kind

    def hint(self) -> str:
        if not self.units:
            return f'a bare number in {self.si}'
        return f'{" or ".join(self.units)}; a bare number is {self.si}'


ANGLE = Quantity('angle', {'deg': math.radians, 'rad': float}, 'rad')
LENGTH = Quantity('length', {'mm': lambda v: v / 1000.0, 'm': float}, 'm')
FORCE = Quantity('force', {}, 'N')
MOMENT = Quantity('moment', {}, 'N m')
ACCELERATION = Quantity('acceleration', {}, 'm/s^2')
_WITH_UNITS = (ANGLE, LENGTH)
_UNIT_OF = {unit: q for q in _WITH_UNITS for unit in q.units}
_SUFFIXED = re.compile(r'\s*(?P<number>.*?[0-9.])\s*(?P<unit>[A-Za-z_]+)\s*\Z')


class ArgumentProblem(ValueError):
    """A bad command-line value: ``argument`` (e.g. ``--joint``) and ``reason``, one line."""

    def __init__(self, argument: str, reason: str):
        self.argument = argument
        self.reason = reason
        super().__init__(f'argument {argument}: {reason}')


def _split(text: str) -> tuple[float, str | None]:
    """(number, unit or None) of ``text``, or ValueError with the reason."""
    try:
        return float(text), None
    except ValueError:
        pass
    match = _SUFFIXED.match(text)
    if match:
        try:
            return float(match['number']), match['unit']
        except ValueError:
            pass
    raise ValueError(f'expected a number, got {text!r}')


def number(text: str, quantity: Quantity, what: str) -> tuple[float, str | None]:
    """(``text`` in SI, its unit or None), or ValueError with the reason. ``what`` is what the
    value is, for the reason (``a rotation``, ``middle_translation``).
    """
    value, unit = _split(text)
    if unit is not None:
        if unit not in quantity.units:
            other = _UNIT_OF.get(unit)
            expected = f'{quantity.name} ({quantity.hint()})' if quantity.units else quantity.hint()
            if other is None:
                raise ValueError(f'unknown unit {unit!r} in {text!r}: {what} is {expected}')
            raise ValueError(f'{unit!r} is a unit of {other.kind}, but {what} is {expected}')
        value = quantity.units[unit](value)
    if not math.isfinite(value):
        raise ValueError(f'must be finite, got {text}')
    return value + 0.0, unit


def value_of(quantity: Quantity, what: str) -> Callable[[str], float]:
    """An argparse ``type`` for one value of ``quantity``."""
    def parse(text: str) -> float:
        try:
            return number(text, quantity, what)[0]
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
    return parse


def _named(text: str, example: str) -> tuple[str, str]:
    name, sep, rest = text.partition('=')
    name = name.strip()
    if not sep or not name or not rest.strip():
        raise argparse.ArgumentTypeError(f'expected NAME=VALUE (e.g. {example}), got {text!r}')
    return name, rest.strip()


def joint_setting(text: str) -> tuple[str, str]:
    """argparse ``type`` of ``--joint``: ``NAME=VALUE`` -> (NAME, VALUE's text); the value is
    read once the tubes say what the joint is.
    """
    return _named(text, 'inner_rotation=90deg')


def joint_sweep(text: str) -> tuple[str, tuple[str, str, str]]:
    """argparse ``type`` of ``--joint-sweep``: ``NAME=START:STOP:STEP`` -> (NAME, the three texts)."""
    name, rest = _named(text, 'middle_rotation=0:360deg:1deg')
    parts = tuple(p.strip() for p in rest.split(':'))
    if len(parts) != 3 or not all(parts):
        raise argparse.ArgumentTypeError('expected NAME=START:STOP:STEP '
                                         f'(e.g. middle_rotation=0:360deg:1deg), got {text!r}')
    return name, parts


def sweep_values(start: float, stop: float, step: float) -> np.ndarray:
    """start, start +- step, ... up to stop (included within 1e-9 of a step), towards stop;
    TubeError ``step: reason`` for a step <= 0 or too many inputs.
    """
    if step <= 0.0:
        raise TubeError('step', f'must be positive, got {step}')
    count = int(math.floor(abs(stop - start) / step + 1e-9)) + 1
    if count > MAX_SWEEP_INPUTS:
        raise TubeError('step', f'{count} inputs is too many (at most {MAX_SWEEP_INPUTS})')
    direction = 1.0 if stop >= start else -1.0
    return start + direction * step * np.arange(count)


class Joints:
    """The joints of a parameter file's tubes, and the CLI's inputs as ``solve()`` takes them.

    A TubeSet (two tubes, the outer fixed) has the inner tube's two joints; a TubeStack every
    tube's (``contract.joints_of``). ``--rotation`` and ``--translation`` are the innermost
    tube's joints. ``label`` turns the parameter of a core error back into the argument the
    value came from (``translation`` for --translation, the joint's name for --joint).
    """

    def __init__(self, tubes):
        self.tubes = tubes
        if isinstance(tubes, TubeSet):
            self.tube_names = ('inner',)
        elif isinstance(tubes, TubeStack):
            self.tube_names = tuple(tubes.names)
        else:
            raise TypeError(f'expected a TubeSet or a TubeStack, got {type(tubes).__name__}')
        self.names = joints_of(self.tube_names)
        innermost = self.tube_names[-1]
        self.innermost = {'rotation': rotation_joint(innermost), 'translation': translation_joint(innermost)}
        self.values = dict.fromkeys(self.names, 0.0)
        self.given_by: dict[str, str] = {}

    @staticmethod
    def quantity(joint: str) -> Quantity:
        return ANGLE if joint_unit(joint) == 'rad' else LENGTH

    def check_name(self, joint: str, argument: str) -> None:
        if joint not in self.names:
            raise ArgumentProblem(argument, f'unknown joint {joint!r} (the tubes\' joints: '
                                  f'{", ".join(self.names)})')

    def read(self, joint: str, text: str, argument: str) -> tuple[float, str | None]:
        """One joint's value from its text (SI, its unit or None)."""
        self.check_name(joint, argument)
        try:
            return number(text, self.quantity(joint), joint)
        except ValueError as err:
            raise ArgumentProblem(argument, f'{joint}={text}: {err}') from None

    def set(self, joint: str, value: float, argument: str) -> None:
        """Fix ``joint`` at ``value`` (SI), given by ``argument`` (``--joint``, ``--rotation``...)."""
        self.check_name(joint, argument)
        if joint in self.given_by:
            first = self.given_by[joint]
            reason = (f'{joint} is given twice' if first == argument == '--joint'
                      else f'{joint} is given by {first} too (give it once)')
            raise ArgumentProblem(argument, reason)
        self.given_by[joint] = argument
        self.values[joint] = value

    def set_all(self, settings, rotation: float | None, translation: float | None) -> None:
        """``--rotation``, ``--translation`` (the innermost tube's, None: not given) and every
        ``--joint`` (NAME, text) pair.
        """
        if rotation is not None:
            self.set(self.innermost['rotation'], rotation, '--rotation')
        if translation is not None:
            self.set(self.innermost['translation'], translation, '--translation')
        for joint, text in settings or ():
            self.set(joint, self.read(joint, text, '--joint')[0], '--joint')

    def sweep(self, spec) -> tuple[str, np.ndarray]:
        """``--joint-sweep`` (NAME, (start, stop, step) texts) -> (joint, its inputs, SI). Where
        the parts share one unit the steps are counted in it (0:90deg:1deg gives exactly the
        radians of 0, 1, ... 90 deg, as --joint would read them). A part without a unit beside
        parts with one is refused unless it is 0 (``10:360deg:1deg`` would be 10 rad).
        """
        joint, texts = spec
        argument = '--joint-sweep'
        self.check_name(joint, argument)
        if joint in self.given_by:
            raise ArgumentProblem(argument, f'{joint} is swept, so {self.given_by[joint]} cannot fix it')
        read = [self.read(joint, text, argument) for text in texts]
        units = {unit for _, unit in read if unit}
        quantity = self.quantity(joint)
        if units:
            bare = [text for text, (v, unit) in zip(texts, read) if not unit and v != 0.0]
            if bare:
                raise ArgumentProblem(argument, f'{bare[0]!r} has no unit beside parts that have one: give '
                                      f'each part its unit (a bare number is {quantity.si})')
        try:
            if len(units) == 1:
                unit = units.pop()
                to_si = quantity.units[unit]
                counted = sweep_values(*(_split(text)[0] for text in texts))
                return joint, np.array([to_si(v) + 0.0 for v in counted.tolist()])
            return joint, sweep_values(*(v for v, _ in read))
        except TubeError as err:
            raise ArgumentProblem(argument, f'{err.parameter} {err.reason}') from None

    def with_value(self, joint: str, value: float) -> dict:
        return {**self.values, joint: value}

    def inputs(self, values: dict | None = None) -> tuple:
        """(rotation, translation) for ``solve()``: numbers for a TubeSet, tuples (outermost
        first) for a TubeStack.
        """
        values = self.values if values is None else values
        rotations = tuple(values[rotation_joint(t)] for t in self.tube_names)
        translations = tuple(values[translation_joint(t)] for t in self.tube_names)
        if isinstance(self.tubes, TubeSet):
            return rotations[0], translations[0]
        return rotations, translations

    def check(self, values: dict) -> None:
        """The core's checks of these joint values (a sweep's last input, before its first
        line): a TubeStack's joint checks; for a TubeSet, an unloaded exact solve without
        samples (microseconds), which checks exactly what every solve of the set does.
        """
        rotation, translation = self.inputs(values)
        if isinstance(self.tubes, TubeSet):
            solve(self.tubes, rotation, translation, samples=0)
        else:
            self.tubes.check_rotations(rotation)
            self.tubes.check_translations(translation)

    def label(self, parameter: str) -> str:
        """The argument a core error's ``parameter`` came from: ``rotation``/``translation``
        where --rotation/--translation gave the innermost tube's joint, the joint's name where
        --joint or --joint-sweep did, else ``parameter`` itself.
        """
        kind = {'rotation': 'rotation', 'translation': 'translation'}.get(parameter)
        joint = self.innermost[kind] if kind else parameter
        if joint not in self.names:
            return parameter
        given = self.given_by.get(joint)
        if given in ('--rotation', '--translation'):
            return given[2:]
        return joint
