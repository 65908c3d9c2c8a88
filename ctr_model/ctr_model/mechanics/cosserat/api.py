"""solve() on the general path: the Solution of N tubes under a load (docs/model.md §14)."""
from __future__ import annotations

import math
import time
from functools import lru_cache

import numpy as np

from ..tubes import TubeError
from . import kernel
from .jacobian import joint_jacobian
from .solver import GENERAL_MIN_TOLERANCE, GENERAL_TOLERANCE, Inputs, Point, cold_start, find_point, follow
from .stack import TubeStack

__all__ = ['GeneralResult', 'solve_general', 'GENERAL_TOLERANCE', 'point_from_exact']

_MODELS = {'torsion': kernel.TORSION, 'rigid': kernel.RIGID}


class GeneralResult:
    """What the general path adds to a Solution (SI units, base frame).

    tube_twists (N,): theta_i(e_i) - alpha_i, each tube's twist at its distal end against the
    twist-free frame from the base plate; tube_twist_profiles (samples, N): theta_i(s) - alpha_i
    (NaN beyond the tube's end); base_force, base_moment (3,): the internal force and moment
    at the base plate (what the robot exerts on it, N and N m); tip_material_orientation (4,):
    the tip tube's material frame at its end (x, y, z, w); snapped: the branch ended between
    the previous input and this one.
    """

    __slots__ = ('tube_twists', 'tube_twist_profiles', 'base_force', 'base_moment',
                 'tip_material_orientation', 'snapped', 'names', 'point')

    def __init__(self, tube_twists, tube_twist_profiles, base_force, base_moment, tip_material_orientation,
                 snapped, names, point):
        for a in (tube_twists, tube_twist_profiles, base_force, base_moment, tip_material_orientation):
            a.setflags(write=False)
        self.tube_twists = tube_twists
        self.tube_twist_profiles = tube_twist_profiles
        self.base_force = base_force
        self.base_moment = base_moment
        self.tip_material_orientation = tip_material_orientation
        self.snapped = snapped
        self.names = names
        self.point = point

    @property
    def base_twist_rates(self) -> np.ndarray:
        """(N,) rad/m: theta_i'(0) (0 in the rigid model)."""
        y = self.point.y
        if self.point.model == kernel.RIGID:
            return np.zeros(len(self.tube_twists))
        return np.array(y[2:])


def _load(name: str, value, width: int) -> tuple:
    if value is None:
        return (0.0,) * width
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__') or len(value) != width:
        raise TubeError(name, f'expected {width} numbers, got {value!r}')
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TubeError(name, f'expected {width} numbers, got {value!r}')
        v = float(v)
        if not math.isfinite(v):
            raise TubeError(name, f'must be finite, got {value!r}')
        out.append(v)
    return tuple(out)


def loads(wrench, gravity) -> tuple[tuple, tuple, tuple]:
    """(force, moment, gravity) as tuples of floats, checked: wrench (fx, fy, fz, mx, my, mz)
    in N and N m, gravity (gx, gy, gz) in m/s^2; None is zero.
    """
    w = _load('wrench', wrench, 6)
    g = _load('gravity', gravity, 3)
    return w[:3], w[3:], g


def point_from_exact(stack: TubeStack, model: int, solution, tolerance: float) -> Point | None:
    """A general-path Point at an exact-path Solution's input: Newton from its base twist
    rates (unloaded: no base moment), so that the general path follows on from it.
    """
    rates = solution.base_twist_rates
    ny = 3 if model == kernel.RIGID else stack.count + 2
    y0 = np.zeros(ny)
    if model != kernel.RIGID:
        y0[2:] = rates
    zero = (0.0,) * 3
    rotations, translations = tuple(solution.rotations), tuple(solution.translations)
    if not rotations:   # a TubeSet's exact Solution records the inner's joints only (the outer at 0)
        rotations, translations = (0.0, solution.rotation), (0.0, solution.translation)
    here = Inputs(rotations, translations, zero, zero, zero)
    return find_point(stack, model, here, y0, None, tolerance)


def solve_general(tubes, stack: TubeStack, rotations: tuple, translations: tuple, *, model: str,
                  samples: int, tolerance: float | None, previous, jacobian: bool, force: tuple,
                  moment: tuple, gravity: tuple, started: float):
    """The Solution of ``stack`` at these inputs on the general path (see solve())."""
    from ..solution import Solution
    from ..two_tube.torsion import Equilibrium
    if model not in _MODELS:
        raise TubeError('model', f'{model!r} holds the curvature planes of two unloaded tubes together; '
                        'for N tubes or a load use torsion or rigid')
    kind = _MODELS[model]
    tol = GENERAL_TOLERANCE if tolerance is None else tolerance
    if tol < GENERAL_MIN_TOLERANCE:
        raise TubeError('tip_tolerance', f'{tol:g} is below {GENERAL_MIN_TOLERANCE:g}, where rounding, '
                        'not the steps, limits the general path')
    target = Inputs(rotations, translations, force, moment, gravity)
    start = None
    if previous is not None and previous.tubes == tubes and previous.model == model:
        if previous.path == 'general':
            start = previous.general.point
        else:
            start = point_from_exact(stack, kind, previous, tol)
    others: list = []
    if start is None:
        point, snapped, others = cold_start(stack, kind, target, tol)
    else:
        point, snapped, others = follow(stack, kind, start, target, tol)
    return _solution(tubes, stack, model, kind, point, snapped, others, samples, jacobian, started,
                     Solution, Equilibrium)


def _solution(tubes, stack, model, kind, point: Point, snapped, others, samples, jacobian, started,
              Solution, Equilibrium):
    nt = stack.count
    inputs = point.inputs
    lay = point.lay
    y = point.y
    alpha = np.array(inputs.rotations)
    ends = lay.tube_ends
    tip_length = lay.tip_length
    s_out = _sample_points(tip_length, samples) if samples else _NO_SAMPLES
    positions = np.empty((samples, 3))
    quaternions = np.empty((samples, 4))
    profiles = np.empty((samples, nt))
    twist_profile = np.empty(samples)
    tip_material = np.empty((1, 4))
    kernel.outputs(nt, point.nodes, point.node_s, len(point.node_s), s_out, ends, point.xend, point.capture,
                   alpha, lay.tip, positions, quaternions, profiles, twist_profile, tip_material)
    for a in (twist_profile, positions, quaternions):
        a.setflags(write=False)
    x = point.xend
    weight = float(np.dot(lay.weight, lay.length))
    base_force = np.array(inputs.force) + np.array(inputs.gravity) * weight
    if kind == kernel.RIGID:
        base_moment = np.array(y[:3])
    else:
        base_moment = np.array([y[0], y[1], float(np.dot(stack.torsional_stiffnesses, y[2:]))])
    twists = x[15:15 + nt] - alpha
    distal = float(point.capture[1] - point.capture[0])
    equilibria = (Equilibrium(distal, point.stable),) + tuple(
        Equilibrium(float(o.capture[1] - o.capture[0]), o.stable) for o in others if o.inputs == inputs)
    general = GeneralResult(twists, profiles, base_force, base_moment, tip_material[0], bool(snapped),
                            stack.names, point)
    number, margin = _two_tube_numbers(tubes, stack, inputs)
    jac = joint_jacobian(stack, point) if jacobian else None
    elapsed = time.perf_counter() - started
    return Solution(model, float(inputs.rotations[-1]), float(inputs.translations[-1]), distal, equilibria,
                    0, number, margin, s_out, twist_profile, positions, quaternions, elapsed,
                    tubes, (), jac, path='general', rotations=tuple(inputs.rotations),
                    translations=tuple(inputs.translations), wrench=inputs.force + inputs.moment,
                    gravity=tuple(inputs.gravity), general=general, snapped=bool(snapped))


_NO_SAMPLES = np.empty(0)
_NO_SAMPLES.setflags(write=False)


@lru_cache(maxsize=16)
def _sample_points(length: float, samples: int) -> np.ndarray:
    """The samples' arc lengths, 0 to the tip (m), read-only (shared by the Solutions)."""
    s = np.linspace(0.0, length, samples)
    s.setflags(write=False)
    return s


def _two_tube_numbers(tubes, stack: TubeStack, inputs: Inputs):
    """lambda and the stability margin of the unloaded tube set, for two tubes with the outer
    at translation 0 (they describe the tubes, not the load); None for N tubes.
    """
    if stack.count != 2:
        return None, None
    from ..two_tube.twist import overlap
    pair = stack.two_tube_set()
    if pair is None or inputs.translations[0] != 0.0:
        return None, None
    ov = overlap(pair, inputs.translations[1])
    return ov.stability_number, ov.stability_margin
