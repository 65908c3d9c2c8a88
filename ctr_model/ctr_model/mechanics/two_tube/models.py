"""The exact two-tube family's three models and its solve (docs/model.md §3).

* ``in_plane``: the curvature planes held together: the inner tube's precurvature is
  projected into the outer tube's plane (kappa2 cos(psi)), exact at psi = 0 (aligned) and
  pi (opposed), where it is the paper's in-plane formula; the distal twist is psi.
* ``rigid``: torsionally rigid, each tube keeps its base rotation along its length; the
  curvature is the stiffness-weighted mean of the rotated precurvature vectors.
* ``torsion``: the boundary-value model with the corrected equation (twist.py, torsion.py),
  every equilibrium with its stability, and the branch a continuous input follows.

``ModelKind`` names the three inside the family (the public API takes their names,
``MODELS``); ``solve_exact`` is what ``mechanics.solver.solve`` hands a checked input to.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..solution import Solution
from ..tubes import TubeError, TubeSet
from .centerline import centerline
from .jacobian import jacobian as _jacobian
from .pieces import ModelKind, layout
from .torsion import Equilibrium, branches

__all__ = ['MODELS', 'ModelKind', 'MODEL_KINDS', 'check_model', 'in_plane_curvature', 'rigid_curvature',
           'torsion_equilibria', 'solve_exact']


MODELS = ('torsion', 'rigid', 'in_plane')
MODEL_KINDS = {'torsion': ModelKind.TORSION, 'rigid': ModelKind.RIGID, 'in_plane': ModelKind.IN_PLANE}
_EMPTY = np.empty(0)
_EMPTY3 = np.empty((0, 3))
_EMPTY4 = np.empty((0, 4))
for _a in (_EMPTY, _EMPTY3, _EMPTY4):
    _a.flags.writeable = False


def check_model(model: str) -> str:
    """``model`` if it names one of MODELS, else TubeError."""
    if model not in MODELS:
        raise TubeError('model', f'unknown model {model!r} (expected one of {", ".join(MODELS)})')
    return model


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


def torsion_equilibria(tubes: TubeSet, rotation: float, translation: float, previous=None):
    """(a_L, interval, list of Equilibrium, branch index, Overlap, snaps) for the torsion model.

    Without ``previous`` the branch is the one reached by moving the input continuously
    from 0; with it, the one reached from ``previous`` (a Solution of the same tubes).
    """
    br = branches(tubes, translation)
    ov = br.ov
    target = rotation + ov.phase
    if br.unique:  # one equilibrium for every input: no history to follow
        root, interval = br.invert(target)
        return root, interval, (Equilibrium(root - ov.phase, True),), 0, ov, 0
    if previous is not None and previous.state and previous.tubes == tubes and previous.model == 'torsion':
        a_prev, j_prev = previous.state
        t_prev = previous.rotation + ov.phase
        if previous.translation != translation:
            # A translation step: stay on the equilibrium nearest the previous distal value.
            a_prev, j_prev = br.start_near(t_prev, a_prev)
        a_l, j, snaps = br.follow(a_prev, t_prev, target, j_from=j_prev)
    elif previous is not None and previous.path == 'general' and previous.model == 'torsion':
        # From a loaded (general-path) solution of these tubes (docs/model.md §14.6): the
        # stable equilibrium at its input nearest its distal twist, then on along the branch.
        t_prev = previous.rotation - (previous.rotations[0] if previous.rotations else 0.0) + ov.phase
        a_prev, j_prev = br.start_near(t_prev, previous.distal_twist + ov.phase)
        a_l, j, snaps = br.follow(a_prev, t_prev, target, j_from=j_prev)
    else:
        start = ov.phase
        a0, j0 = br.start(start)
        a_l, j, snaps = br.follow(a0, start, target, j_from=j0)
    roots, intervals = br.roots(target)
    stable = br.is_stable(intervals)
    equilibria = tuple(Equilibrium(float(r - ov.phase), bool(st)) for r, st in zip(roots, stable))
    assert roots.size, 'the followed equilibrium a_l is a root at this input'
    branch = int(np.argmin(np.abs(roots - a_l)))
    return a_l, j, equilibria, branch, ov, snaps


def solve_exact(tubes: TubeSet, rotation: float, translation: float, samples: int, model: str,
                kind: ModelKind, previous: Solution | None, tolerance: float, jacobian: bool,
                started: float) -> Solution:
    """The exact two-tube solve of a checked input (``mechanics.solver.solve`` checks it).

    samples: 0 or >= 2; kind: MODEL_KINDS[model]; tolerance: m; started: perf_counter() at
    the call, for Solution.solve_time.
    """
    snaps = 0
    if model == 'torsion':
        a_l, j, equilibria, branch, ov, snaps = torsion_equilibria(tubes, rotation, translation, previous)
        state = (a_l, j)
        alpha_l = a_l - ov.phase
    else:
        ov = branches(tubes, translation).ov
        a_l = alpha_l = rotation
        equilibria, branch, state = (Equilibrium(rotation, True),), 0, ()
    keep = {} if jacobian else None
    if samples or jacobian:
        lay = layout(tubes, translation)
        s_out, twist_profile, positions, quaternions = centerline(
            lay, kind, alpha_l, a_l, samples or 2, tolerance, keep)
    if not samples:
        s_out = twist_profile = _EMPTY
        positions, quaternions = _EMPTY3, _EMPTY4
    jac = _jacobian(tubes, translation, kind, keep, lay) if jacobian else None
    return Solution(model, rotation, translation, float(alpha_l), equilibria, branch,
                    ov.stability_number, ov.stability_margin, s_out, twist_profile, positions,
                    quaternions, time.perf_counter() - started, tubes, state, jac, snapped=bool(snaps))
