"""The three models and the one solve call (docs/model.md §3).

* ``in_plane``: the curvature planes held together: the inner tube's precurvature is
  projected into the outer tube's plane (kappa2 cos(psi)), exact at psi = 0 (aligned) and
  pi (opposed), where it is the paper's in-plane formula; the distal twist is psi.
* ``rigid``: torsionally rigid, each tube keeps its base rotation along its length; the
  curvature is the stiffness-weighted mean of the rotated precurvature vectors.
* ``torsion``: the boundary-value model with the corrected equation (twist.py, torsion.py),
  every equilibrium with its stability, and the branch a continuous input follows.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .accuracy import TIP_TOLERANCE, check_tolerance
from .centerline import centerline
from .jacobian import Jacobian, jacobian as _jacobian
from .pieces import layout
from .torsion import Equilibrium, branches
from .tubes import TubeError, TubeSet, finite_number

__all__ = ['MODELS', 'Solution', 'solve', 'in_plane_curvature', 'rigid_curvature']

MODELS = ('torsion', 'rigid', 'in_plane')
FLOAT_ROTATION_LIMIT = 1.0e9
"""rad: the core's guard, where a float still resolves the twist (its step there is 1e-7 rad);
commands stop far below it (ctr_msgs_py.validate.MAX_COMMAND_ROTATION)."""
MODEL_KINDS = {'torsion': 0, 'rigid': 1, 'in_plane': 2}
_EMPTY = np.empty(0)
_EMPTY3 = np.empty((0, 3))
_EMPTY4 = np.empty((0, 4))
for _a in (_EMPTY, _EMPTY3, _EMPTY4):
    _a.flags.writeable = False


def in_plane_curvature(tubes: TubeSet, opposed: bool = False) -> float:
    """The paper's in-plane assembly curvature (1/m), length- and stiffness-weighted.

    kappa = (k1 l1 kappa1 +- k2 l2 kappa2) / (k1 l1 + k2 l2), l_i the curved lengths;
    the minus sign when the planes are opposed (input pi).
    """
    o, i = tubes.outer, tubes.inner
    w1 = o.bending_stiffness * o.curved_length
    w2 = i.bending_stiffness * i.curved_length
    sign = -1.0 if opposed else 1.0
    return (w1 * o.precurvature + sign * w2 * i.precurvature) / (w1 + w2)


def rigid_curvature(tubes: TubeSet, rotation: float) -> tuple[float, float]:
    """Torsionally rigid assembly: (|u| in 1/m, plane angle phi = atan2(u_y, u_x) in rad)."""
    o, i = tubes.outer, tubes.inner
    k1, k2 = o.bending_stiffness, i.bending_stiffness
    a1 = o.precurvature_angle
    a2 = rotation + i.precurvature_angle
    ux = (k1 * o.precurvature * math.cos(a1) + k2 * i.precurvature * math.cos(a2)) / (k1 + k2)
    uy = (k1 * o.precurvature * math.sin(a1) + k2 * i.precurvature * math.sin(a2)) / (k1 + k2)
    return math.hypot(ux, uy), math.atan2(uy, ux)


@dataclass(frozen=True, eq=False)
class Solution:
    """One solve: the prediction for one input (SI units; angles in rad).

    distal_twist: alpha at the end of the overlap, what the rig's disk reads.
    equilibria: every equilibrium at this input, ascending by distal twist; ``branch``
    indexes the one followed. positions (N, 3) m and quaternions (N, 4) x, y, z, w are the
    centerline frames base to tip at arc lengths ``s``; ``twist_profile`` is alpha(s).
    """

    model: str
    rotation: float
    translation: float
    distal_twist: float
    equilibria: tuple
    branch: int
    stability_number: float
    stability_margin: float
    s: np.ndarray
    twist_profile: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    solve_time: float
    tubes: TubeSet = field(repr=False)
    # Continuation state (distal value a_L and its grid interval), for ``previous=``.
    state: tuple = field(default=(), repr=False)
    # solve(..., jacobian=True): d (tip pose, distal twist) / d (rotation, translation).
    jacobian: Jacobian | None = field(default=None, repr=False)

    @property
    def stable(self) -> bool:
        return bool(self.equilibria[self.branch].stable)

    @property
    def unique_for_all_inputs(self) -> bool:
        return self.stability_margin > 0.0

    @property
    def tip_position(self) -> np.ndarray | None:
        return self.positions[-1] if len(self.positions) else None

    @property
    def tip_orientation(self) -> np.ndarray | None:
        return self.quaternions[-1] if len(self.quaternions) else None

    def as_dict(self) -> dict:
        """Plain JSON-ready values (lists and floats)."""
        return {
            'model': self.model,
            'rotation': self.rotation,
            'translation': self.translation,
            'distal_twist': self.distal_twist,
            'tip_position': None if self.tip_position is None else self.tip_position.tolist(),
            'tip_orientation': None if self.tip_orientation is None else self.tip_orientation.tolist(),
            'lambda': self.stability_number,
            'stability_margin': self.stability_margin,
            'unique_for_all_inputs': self.unique_for_all_inputs,
            'stable': self.stable,
            'equilibria': [{'distal_twist': e.distal_twist, 'stable': e.stable} for e in self.equilibria],
            'branch': self.branch,
            's': self.s.tolist(),
            'twist_profile': self.twist_profile.tolist(),
            'centerline': self.positions.tolist(),
            'orientations': self.quaternions.tolist(),
            'solve_time': self.solve_time,
            **({} if self.jacobian is None else {'jacobian': self.jacobian.as_dict()}),
        }


def _check_rotation(rotation) -> float:
    value = finite_number('rotation', rotation)
    if abs(value) > FLOAT_ROTATION_LIMIT:
        raise TubeError('rotation', f'{value:g} rad is beyond +-{FLOAT_ROTATION_LIMIT:g} rad, where a '
                        'float no longer resolves the twist')
    return value


def _check_model(model: str) -> str:
    if model not in MODELS:
        raise TubeError('model', f'unknown model {model!r} (expected one of {", ".join(MODELS)})')
    return model


def torsion_equilibria(tubes: TubeSet, rotation: float, translation: float, previous=None):
    """(a_L, interval, list of Equilibrium, branch index) for the torsion model.

    Without ``previous`` the branch is the one reached by moving the input continuously
    from 0; with it, the one reached from ``previous`` (a Solution of the same tubes).
    """
    br = branches(tubes, translation)
    ov = br.ov
    target = rotation + ov.phase
    if br.unique:  # one equilibrium for every input: no history to follow
        root, interval = br.invert(target)
        return root, interval, (Equilibrium(root - ov.phase, True),), 0, ov
    if previous is not None and previous.state and previous.tubes == tubes and previous.model == 'torsion':
        a_prev, j_prev = previous.state
        t_prev = previous.rotation + ov.phase
        if previous.translation != translation:
            # A translation step: stay on the equilibrium nearest the previous distal value.
            a_prev, j_prev = br.start_near(t_prev, a_prev)
        a_l, j, _ = br.follow(a_prev, t_prev, target, j_from=j_prev)
    else:
        start = ov.phase
        a0, j0 = br.start(start)
        a_l, j, _ = br.follow(a0, start, target, j_from=j0)
    roots, intervals = br.roots(target)
    stable = br.is_stable(intervals)
    equilibria = tuple(Equilibrium(float(r - ov.phase), bool(st)) for r, st in zip(roots, stable))
    branch = int(np.argmin(np.abs(roots - a_l))) if roots.size else 0
    if not roots.size:  # cannot happen (a_l is a root), but never index an empty tuple
        equilibria = (Equilibrium(float(a_l - ov.phase), bool(br.is_stable(j))),)
    return a_l, j, equilibria, branch, ov


def solve(tubes: TubeSet, rotation: float, translation: float = 0.0, *, samples: int = 101,
          model: str = 'torsion', previous: Solution | None = None,
          tip_tolerance: float = TIP_TOLERANCE, jacobian: bool = False) -> Solution:
    """Predict the distal twist and centerline for one input.

    rotation: inner tube's base rotation psi (rad). translation: d (m), within the limits.
    samples: centerline points, base to tip (0: no centerline, fastest). tip_tolerance:
    bound (m) on the integration error of every centerline point (the discretisation
    follows it). jacobian: also d (tip pose, distal twist) / d (rotation, translation)
    (Solution.jacobian, see mechanics.jacobian.Jacobian).
    Raises TubeError (one line naming the parameter) on bad input.
    """
    started = time.perf_counter()
    if not isinstance(tubes, TubeSet):
        raise TubeError('tubes', 'expected a TubeSet')
    rotation = _check_rotation(rotation)
    _check_model(model)
    translation = tubes.check_translation(translation)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0 or samples == 1:
        raise TubeError('samples', f'expected 0 or an integer >= 2, got {samples!r}')
    tolerance = check_tolerance(tip_tolerance) if tip_tolerance != TIP_TOLERANCE else TIP_TOLERANCE
    if model == 'torsion':
        a_l, j, equilibria, branch, ov = torsion_equilibria(tubes, rotation, translation, previous)
        state = (a_l, j)
        alpha_l = a_l - ov.phase
    else:
        ov = branches(tubes, translation).ov
        a_l = alpha_l = rotation
        equilibria, branch, state = (Equilibrium(rotation, True),), 0, ()
    if not isinstance(jacobian, bool):
        raise TubeError('jacobian', f'expected True or False, got {jacobian!r}')
    keep = {} if jacobian else None
    if samples or jacobian:
        lay = layout(tubes, translation)
        s_out, twist_profile, positions, quaternions = centerline(
            lay, MODEL_KINDS[model], alpha_l, a_l, int(samples) or 2, tolerance, keep)
    if not samples:
        s_out = twist_profile = _EMPTY
        positions, quaternions = _EMPTY3, _EMPTY4
    jac = _jacobian(tubes, translation, MODEL_KINDS[model], keep, lay) if jacobian else None
    return Solution(model, rotation, translation, float(alpha_l), equilibria, branch,
                    ov.stability_number, ov.stability_margin, s_out, twist_profile, positions,
                    quaternions, time.perf_counter() - started, tubes, state, jac)
