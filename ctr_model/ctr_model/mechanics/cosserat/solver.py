"""The general path of solve(): N tubes, a tip wrench and gravity (docs/model.md §14).

A point on a branch of equilibria is found by the compiled shooting integrator (kernel.py)
from a start; this module decides the starts. It follows the branch from the previous
solution (or, without one, from every rotation at 0 with no load, then the load raised),
by continuation in one parameter t along the straight line between the two inputs, and
where the branch ends (a fold: the shooting Jacobian's determinant changes sign, or the
continuation cannot go on) it finds the equilibrium the robot snaps to: the nearest stable
one in the base unknowns.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..tubes import TubeError
from . import kernel
from .accuracy import GENERAL_MIN_TOLERANCE, GENERAL_TOLERANCE, RESIDUAL_TOLERANCE
from .layout import Layout, layout
from .stack import TubeStack

__all__ = ['GENERAL_TOLERANCE', 'GENERAL_MIN_TOLERANCE', 'Point', 'Inputs', 'find_point', 'follow',
           'cold_start', 'load_magnitudes']

MAX_ITERATIONS = 40
MAX_ROTATION_STEP = 0.5      # rad: the largest change of any rotation in one continuation step
MIN_PARAMETER_STEP = 1e-4    # of t in [0, 1]: where steps this short fail, the branch has ended
MAX_REFINEMENTS = 6          # step halvings for accuracy at one point
SNAP_SIZES = (0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)   # of |y| + 1, scaled
LEAP = 3.0                   # how much further than its first step Newton may go on a branch


@dataclass(frozen=True)
class Inputs:
    """A point of the input space: rotations (rad) and translations (m) outermost first,
    the tip force (N) and moment (N m) in base components, gravity (m/s^2).
    """

    rotations: tuple
    translations: tuple
    force: tuple
    moment: tuple
    gravity: tuple

    @property
    def flat(self) -> tuple:
        """Every component in one tuple (rotations, translations, force, moment, gravity)."""
        return self.rotations + self.translations + self.force + self.moment + self.gravity

    @classmethod
    def of_flat(cls, values, n: int) -> 'Inputs':
        values = tuple(values)
        return cls(values[:n], values[n:2 * n], values[2 * n:2 * n + 3], values[2 * n + 3:2 * n + 6],
                   values[2 * n + 6:])

    def toward(self, other: 'Inputs', t: float) -> 'Inputs':
        return Inputs.of_flat([a + (b - a) * t for a, b in zip(self.flat, other.flat)], len(self.rotations))

    @property
    def loaded(self) -> bool:
        return any(self.force) or any(self.moment) or any(self.gravity)


@dataclass(frozen=True, eq=False)
class Point:
    """One equilibrium as the kernel found it (SI units).

    y: base unknowns ((R^T m)_xy(0), theta_i'(0); rigid: m(0)); jac: d residual / d y;
    xend: the end state; capture: theta_1, theta_N where their overlap ends; nodes, node_s:
    the stored steps; stable, det: the stability test and the shooting Jacobian's
    determinant; error: the estimated position (m) and angle (rad) errors.
    """

    inputs: Inputs
    lay: Layout
    model: int
    y: np.ndarray
    jac: np.ndarray
    xend: np.ndarray
    capture: np.ndarray
    nodes: np.ndarray
    node_s: np.ndarray
    stable: bool
    det: float
    error: tuple
    conjugate_at: float
    predictor: np.ndarray | None
    dunknowns: np.ndarray
    steps: np.ndarray
    step_key: tuple
    came_from: tuple | None = None     # (y, inputs) of the point the continuation came from


def load_magnitudes(stack: TubeStack, inputs: Inputs) -> tuple[float, float, float]:
    """|F| (N), |M| (N m) and the tubes' whole weight (N) of one input: what sets the steps."""
    return _load_magnitudes(stack, inputs.force, inputs.moment, inputs.gravity, max(inputs.translations))


@lru_cache(maxsize=64)
def _load_magnitudes(stack, force, moment, gravity, extension):
    inputs = Inputs((), (extension,), force, moment, gravity)
    force = math.sqrt(sum(f * f for f in inputs.force))
    moment = math.sqrt(sum(m * m for m in inputs.moment))
    weight = 0.0
    g = math.sqrt(sum(v * v for v in inputs.gravity))
    if g:
        length = stack.outer_length + max(inputs.translations)
        for t, rho in zip(stack.tubes, stack.densities):
            if rho is not None:
                weight += rho * math.pi / 4 * (t.outer_diameter ** 2 - t.inner_diameter ** 2) * length * g
    return force, moment, weight


def _arrays(stack: TubeStack):
    return stack.torsional_stiffnesses, stack.precurvature_angles


def _angle(tube) -> float:
    return tube.precurvature_angle + (math.pi if tube.precurvature < 0.0 else 0.0)


def find_point(stack: TubeStack, model: int, inputs: Inputs, y0, jac0, tolerance: float,
               direction: Inputs | None = None, direct: bool = False) -> Point | None:
    """The equilibrium Newton reaches from y0 (chord on jac0 if given), refined until the
    step-doubling estimate meets ``tolerance``; None where Newton does not converge (or, with
    ``direct``, where it leapt away from y0's branch). With ``direction`` (a change of the
    inputs), the point carries d y / d t along it.
    """
    gj, phi = _arrays(stack)
    nt = stack.count
    ny = 3 if model == kernel.RIGID else nt + 2
    alpha = np.array(inputs.rotations, dtype=float)
    force = np.array(inputs.force, dtype=float)
    moment = np.array(inputs.moment, dtype=float)
    gravity = np.array(inputs.gravity, dtype=float)
    loads = load_magnitudes(stack, inputs)
    lay = layout(stack, tuple(inputs.translations))
    accuracy = tolerance
    y = np.array(y0, dtype=float)
    jac = np.zeros((ny, ny)) if jac0 is None else jac0.copy()
    scale = _scale(stack, model)
    have = jac0 is not None
    nx = 15 + 2 * nt
    for _ in range(MAX_REFINEMENTS):
        steps = lay.steps(accuracy, *loads)
        hom = _homotopy(stack, lay, model, direction, y)
        count = int(steps.sum()) + len(steps)
        nodes = np.empty((count, 14 + 2 * nt))
        node_s = np.empty(count)
        xend = np.empty(nx)
        capture = np.zeros(2)
        info = np.zeros(11)
        predictor = np.zeros(ny)
        dunknowns = np.zeros((ny, nx))
        first = np.zeros(ny)
        kernel.solve_point(model, nt, lay.length, steps, lay.bending, lay.weight, lay.curvature_moment,
                           lay.present, lay.ends, lay.star, lay.tip, gj, phi, lay.transmission, alpha, force,
                           moment, gravity, y, jac, have, MAX_ITERATIONS, RESIDUAL_TOLERANCE,
                           hom[0], hom[1], hom[2], hom[3], hom[4], direction is not None,
                           nodes, node_s, xend, capture, info, predictor, dunknowns, first, scale)
        if not info[0]:
            return None
        if direct:
            # Newton from a start on the branch moves about as its first step says (a few
            # times it, with a stale chord); one that went much further leapt to another
            # branch across a fold: not this branch's point
            if info[9] > 1e-9 + LEAP * info[10]:
                return None
            direct = False
        have = True
        if info[7] <= tolerance and info[8] <= tolerance:
            return Point(inputs, lay, model, y, jac, xend, capture, nodes, node_s,
                         bool(info[3] and info[4]), float(info[6]), (float(info[7]), float(info[8])),
                         float(info[5]), predictor if direction is not None else None, dunknowns, steps,
                         (accuracy, *loads))
        accuracy *= 1.0 / 16.0   # RK4: half the step, a sixteenth of the error
    raise TubeError('tip_tolerance', f'{tolerance:g} is not reached in {MAX_REFINEMENTS} refinements '
                    f'(estimated error {max(info[7], info[8]):.3g})')


def difference(a: Inputs, b: Inputs) -> Inputs:
    """a - b, componentwise (a direction in the input space)."""
    return Inputs.of_flat([x - z for x, z in zip(a.flat, b.flat)], len(a.rotations))


def _homotopy(stack, lay, model, direction: Inputs | None, y):
    """The tangent direction of a change of the inputs: the base state's change (rotations;
    a compliant transmission's length with its translation), the pieces' length rates, and
    the loads' rates.
    """
    nt = stack.count
    nx = 15 + 2 * nt
    init = np.zeros(nx)
    rates = np.zeros(len(lay.length))
    if direction is None:
        return init, rates, np.zeros(3), np.zeros(3), np.zeros(3)
    for i in range(nt):
        dalpha = direction.rotations[i]
        dd = direction.translations[i]
        compliant = stack.tubes[i].transmission_length > 0.0 and model != kernel.RIGID
        init[15 + i] = dalpha - (dd * y[2 + i] if compliant else 0.0)
        if dd:
            rates += lay.rates[i] * dd
    return (init, rates, np.array(direction.force, dtype=float), np.array(direction.moment, dtype=float),
            np.array(direction.gravity, dtype=float))


@lru_cache(maxsize=32)
def _scale(stack: TubeStack, model: int) -> np.ndarray:
    """Scales of the base unknowns for distances between equilibria: moments over the
    bending stiffness and twist rates, both in 1/m.
    """
    bend = stack.bending_sum
    if model == kernel.RIGID:
        return np.full(3, 1.0 / bend)
    return np.concatenate(([1.0 / bend, 1.0 / bend], np.ones(stack.count)))


def _first_step(origin: Inputs, target: Inputs) -> float:
    span = max(abs(a - b) for a, b in zip(target.rotations, origin.rotations))
    return 1.0 if span <= MAX_ROTATION_STEP else MAX_ROTATION_STEP / span


def follow(stack: TubeStack, model: int, start: Point, target: Inputs, tolerance: float,
           predictive: bool = False):
    """Continue from ``start`` to ``target`` along the straight line of inputs.

    The first try is the whole way (at most MAX_ROTATION_STEP of rotation) from start's
    unknowns, extrapolated along a sweep's last two points; later steps start from the secant
    of the last two points, or from the predictor d y / d t where one is known (``predictive``:
    from the start). Where a step fails or leaves the branch, it is retried from the predictor,
    then halved. Returns (point, snapped, others): the equilibrium reached, whether the branch
    ended on the way and the tubes snapped, and the other equilibria met where they snapped.
    """
    snapped = False
    others: list = []
    point = start
    origin = start.inputs
    direction = difference(target, origin)
    t = 0.0
    dt = _first_step(origin, target)
    predictor = None
    if predictive:
        point = find_point(stack, model, point.inputs, point.y, point.jac, tolerance, direction) or point
        predictor = point.predictor
    secant = _secant(start, target) if dt == 1.0 and predictor is None else None
    behind = None                     # (t, y) of the point before this one on this line
    while t < 1.0:
        t_next = min(1.0, t + dt)
        here = origin.toward(target, t_next) if t_next < 1.0 else target
        if secant is not None:
            y0, secant = secant, None   # the first try of a sweep's step: on the line of the last two
        elif predictor is not None:
            y0 = point.y + predictor * (t_next - t)
        elif behind is not None:
            y0 = point.y + (point.y - behind[1]) * ((t_next - t) / (t - behind[0]))
        else:
            y0 = point.y
        found = find_point(stack, model, here, y0, point.jac, tolerance,
                           direction if predictor is not None else None, direct=True)
        if found is not None and _same_branch(point, found):
            object.__setattr__(found, 'came_from', (point.y, point.inputs))   # a fresh point of ours
            behind = (t, point.y)
            point, t, predictor = found, t_next, found.predictor
            dt = min(2.0 * dt, _first_step(origin, target))
            continue
        if predictor is None:
            point = find_point(stack, model, point.inputs, point.y, point.jac, tolerance, direction) or point
            predictor = point.predictor
            if predictor is not None:
                continue
        dt *= 0.5
        if dt >= MIN_PARAMETER_STEP:
            continue
        # The branch ends between t and t + 2 dt: the tubes snap (docs/model.md §14.6).
        beyond = origin.toward(target, min(1.0, t + 4.0 * dt))
        point, found_others = snap(stack, model, point, beyond, tolerance)
        others.extend(found_others)
        snapped = True
        origin = point.inputs
        direction = difference(target, origin)
        t, dt, predictor, behind = 0.0, _first_step(origin, target), None, None
    return point, snapped, others


def _secant(start: Point, target: Inputs):
    """Where start was reached by a step along the same line as the one to target (a sweep),
    the unknowns extrapolated along the last two points, else None.
    """
    if start.came_from is None:
        return None
    y_before, before = start.came_from
    here = start.inputs.flat
    last = [a - b for a, b in zip(here, before.flat)]
    now = [a - b for a, b in zip(target.flat, here)]
    norm = sum([v * v for v in last])
    if norm == 0.0:
        return None
    ratio = sum([a * b for a, b in zip(now, last)]) / norm
    size = 1e-9 * max(1.0, max(map(abs, now)))
    for a, b in zip(now, last):
        if abs(a - ratio * b) > size:
            return None
    return start.y + ratio * (start.y - y_before)


def _same_branch(before: Point, after: Point) -> bool:
    """A step stays on its branch when the shooting Jacobian's determinant keeps its sign
    (it passes 0 at a fold, where the branch turns back).
    """
    return before.det == 0.0 or after.det == 0.0 or (before.det > 0.0) == (after.det > 0.0)


def snap(stack: TubeStack, model: int, fold: Point, beyond: Inputs, tolerance: float):
    """The stable equilibrium nearest the fold's base unknowns at the input just past it (or
    nearest an unstable equilibrium's, at its own input).

    Starts: the fold's unknowns pushed along the direction the fold lets go (the shooting
    Jacobian's null direction), both ways, by several sizes; where that finds no stable
    equilibrium (an unstable start that is no fold), along the next singular directions.
    Returns (point, the other equilibria found).
    """
    scale = _scale(stack, model)
    _, _, vt = np.linalg.svd(fold.jac * (1.0 / scale)[None, :])
    size = float(np.max(np.abs(fold.y * scale))) + 1.0
    found: list[Point] = []
    for direction in vt[::-1]:
        for sign in (1.0, -1.0):
            for c in SNAP_SIZES:
                p = find_point(stack, model, beyond, fold.y + sign * c * size * direction / scale, None,
                               tolerance)
                if p is None or any(np.max(np.abs((p.y - q.y) * scale)) < 1e-6 for q in found):
                    continue
                found.append(p)
        if any(p.stable for p in found):
            break
    stable = [p for p in found if p.stable]
    if not stable:
        raise TubeError('rotation', 'the branch ends here and no stable equilibrium was found to snap to')
    dist = [float(np.max(np.abs((p.y - fold.y) * scale))) for p in stable]
    best = stable[int(np.argmin(dist))]
    return best, [p for p in found if p is not best]


def cold_start(stack: TubeStack, model: int, target: Inputs, tolerance: float):
    """From every rotation at 0 with no load: the untwisted start (the stable equilibrium
    nearest zero torsion), then the rotations, then the load raised (docs/model.md §14.6).
    """
    nt = stack.count
    zero = (0.0,) * 3
    base = Inputs((0.0,) * nt, tuple(target.translations), zero, zero, zero)
    ny = 3 if model == kernel.RIGID else nt + 2
    p = find_point(stack, model, base, np.zeros(ny), None, tolerance)
    snapped = False
    others: list = []
    if p is None or not p.stable:
        p, others = snap_to_any(stack, model, base, tolerance, near=p)
    for stage in (Inputs(tuple(target.rotations), tuple(target.translations), zero, zero, zero), target):
        if stage != p.inputs:
            # the load is raised from the predictor: a whole step from the unloaded state
            # would rarely hold the branch
            p, s, o = follow(stack, model, p, stage, tolerance, predictive=stage is target)
            snapped |= s
            others += o
    return p, snapped, others


def snap_to_any(stack, model, inputs: Inputs, tolerance: float, near: Point | None = None):
    """Where Newton from zero torsion finds no stable equilibrium: the stable one nearest
    zero torsion, from the unstable one it found pushed along its unstable direction (as at
    a fold), else from a spread of starts.
    """
    nt = stack.count
    ny = 3 if model == kernel.RIGID else nt + 2
    scale = _scale(stack, model)
    if near is not None:
        try:
            best, others = snap(stack, model, near, inputs, tolerance)
        except TubeError:
            pass
        else:
            return best, others
    found = []
    rng = np.random.default_rng(0)
    for k in range(24):
        y0 = rng.normal(size=ny) * (k / 6.0) / scale
        p = find_point(stack, model, inputs, y0, None, tolerance)
        if p is not None and not any(np.max(np.abs((p.y - q.y) * scale)) < 1e-6 for q in found):
            found.append(p)
    stable = [p for p in found if p.stable]
    if not stable:
        raise TubeError('rotation', 'no stable equilibrium found at rotation 0 with no load')
    best = min(stable, key=lambda p: float(np.max(np.abs(p.y * scale))))
    return best, [p for p in found if p is not best]
