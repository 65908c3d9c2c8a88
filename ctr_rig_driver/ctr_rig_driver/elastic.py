"""The rig's elastic twist from the mechanics core, for any tubes, joints and tip load.

What the simulated rig, the analysis and the calibration all need of the core on tubes of
any count (docs/model.md §14): the joints a parameter file's tubes have, the tubes with
scaled shear moduli, one solve at named joint values under a load, and the twist along a
path of inputs (the branch followed as the rig follows it). Pure Python (no ROS).

Joints are named as in the contract (docs/model.md §14.1): ``<tube>_rotation`` (rad) and
``<tube>_translation`` (m). A two-tube ``TubeSet`` has the inner tube's two only (the outer
is fixed to the frame): ``inner_rotation`` and ``inner_translation``; a ``TubeStack`` every
tube's, rotations first, outermost first. A load is a tip wrench (fx, fy, fz, mx, my, mz),
N and N m in the base frame, and gravity (gx, gy, gz), m/s^2, on the tubes that have a
density; a zero wrench and a zero gravity are no load (the exact path where it applies).
"""
from __future__ import annotations

from dataclasses import replace
from typing import Iterable, Mapping, Sequence

import numpy as np

from ctr_model.mechanics import TubeSet, TubeStack, solve

__all__ = ['ROTATION', 'TRANSLATION', 'joint_names', 'innermost_joints', 'translation_limits',
           'with_shear_modulus_scale', 'Load', 'solve_at', 'twist_path']

ROTATION = '_rotation'
TRANSLATION = '_translation'


def _names(tubes) -> tuple[str, ...]:
    return ('inner',) if isinstance(tubes, TubeSet) else tuple(tubes.names)


def joint_names(tubes) -> tuple[str, ...]:
    """Every joint of ``tubes``: rotations, then translations, outermost first (a TubeSet:
    the inner tube's two).
    """
    names = _names(tubes)
    return tuple(n + ROTATION for n in names) + tuple(n + TRANSLATION for n in names)


def innermost_joints(tubes) -> tuple[str, str]:
    """(rotation joint, translation joint) of the innermost tube: the disk's input."""
    name = _names(tubes)[-1]
    return name + ROTATION, name + TRANSLATION


def translation_limits(tubes) -> dict[str, tuple[float, float]]:
    """Each translation joint's limits (m)."""
    if isinstance(tubes, TubeSet):
        return {'inner' + TRANSLATION: tuple(tubes.translation_limits)}
    return {n + TRANSLATION: tuple(lim) for n, lim in zip(tubes.names, tubes.translation_limits)}


def with_shear_modulus_scale(tubes, scale: float):
    """``tubes`` (TubeSet or TubeStack) with every tube's shear modulus times ``scale``."""
    if isinstance(tubes, TubeSet):
        return tubes.with_shear_modulus_scale(scale)
    if scale == 1.0:
        return tubes
    return TubeStack(tuple(replace(t, shear_modulus=t.shear_modulus * scale) for t in tubes.tubes),
                     tubes.names, tubes.translation_limits, tubes.densities)


class Load:
    """A dead tip load and gravity: ``wrench`` (6 floats, N and N m) and ``gravity`` (3, m/s^2).

    ``Load()`` is no load. ``solve_arguments`` is what ``solve`` takes for it (two unloaded
    tubes keep the exact path).
    """

    __slots__ = ('wrench', 'gravity')

    def __init__(self, wrench: Sequence[float] | None = None, gravity: Sequence[float] | None = None):
        self.wrench = tuple(float(v) + 0.0 for v in (wrench if wrench is not None else (0.0,) * 6))
        self.gravity = tuple(float(v) + 0.0 for v in (gravity if gravity is not None else (0.0,) * 3))
        if len(self.wrench) != 6 or len(self.gravity) != 3:
            raise ValueError(f'load: expected 6 wrench and 3 gravity components, got '
                             f'{len(self.wrench)} and {len(self.gravity)}')

    @property
    def zero(self) -> bool:
        return not any(self.wrench) and not any(self.gravity)

    def solve_arguments(self) -> dict:
        """What ``solve`` takes for this load: None for a zero wrench and a zero gravity, as
        the model node gives them (two unloaded tubes keep the exact path).
        """
        return {'wrench': self.wrench if any(self.wrench) else None,
                'gravity': self.gravity if any(self.gravity) else None}

    def __eq__(self, other) -> bool:
        return isinstance(other, Load) and (self.wrench, self.gravity) == (other.wrench, other.gravity)

    def __hash__(self) -> int:
        return hash((self.wrench, self.gravity))

    def __repr__(self) -> str:
        return f'Load(wrench={list(self.wrench)}, gravity={list(self.gravity)})'


def solve_at(tubes, values: Mapping[str, float], load: Load | None = None, *, samples: int = 0,
             model: str = 'torsion', previous=None):
    """The core's solve of ``tubes`` at joint ``values`` ({joint: value}; a joint not named
    at 0) under ``load``, following ``previous``'s branch. TubeError on a bad input.
    """
    load = load or Load()
    if isinstance(tubes, TubeSet):
        rotation = values.get('inner' + ROTATION, 0.0)
        translation = values.get('inner' + TRANSLATION, 0.0)
    else:
        rotation = tuple(values.get(n + ROTATION, 0.0) for n in tubes.names)
        translation = tuple(values.get(n + TRANSLATION, 0.0) for n in tubes.names)
    return solve(tubes, rotation, translation, samples=samples, model=model, previous=previous,
                 **load.solve_arguments())


def twist_path(tubes, inputs: Iterable[float], translation: float = 0.0, load=None,
               *, held: Mapping[str, float] | None = None, model: str = 'torsion',
               start=None) -> np.ndarray:
    """The distal twist (rad) along ``inputs`` (the innermost tube's rotation, rad, in the
    order given) at the innermost tube's ``translation`` (m), the other joints at ``held``
    (default 0), under ``load`` (a Load, or one per input; None: no load); each input
    reached from the previous one's solution (the first from ``start``, default from
    rotation 0). An input repeated under the same load reuses its solution.
    """
    inputs = [float(x) for x in inputs]
    loads = load if isinstance(load, (list, tuple)) else [load or Load()] * len(inputs)
    if len(loads) != len(inputs):
        raise ValueError(f'load: {len(loads)} loads for {len(inputs)} inputs')
    rotation_joint, translation_joint = innermost_joints(tubes)
    values = dict(held or {})
    values[translation_joint] = float(translation)
    out = []
    previous = start
    last = None
    for x, here in zip(inputs, loads):
        here = here or Load()
        if previous is None or (x, here) != last:
            values[rotation_joint] = x
            previous = solve_at(tubes, values, here, model=model, previous=previous)
            last = (x, here)
        out.append(float(previous.distal_twist))
    return np.asarray(out, dtype=float)
