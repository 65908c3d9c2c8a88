"""Vectorised sweeps of the input, following the branch in the order of the sweep.

Every equilibrium of every input is found at once (one bracket search and one
vectorised root refinement); a short pass then follows the branch: it stays on the run
it is on while that run has a root, and snaps where the run ends, as a rig does.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import checks
from ..checks import TIP_TOLERANCE
from ..solution import Solution
from .models import MODEL_KINDS, check_model
from .pieces import layout
from .tips import tip_poses
from .torsion import branches
from ..tubes import TubeSet

__all__ = ['Sweep', 'sweep']

_TIP_BATCH = 512


@dataclass(frozen=True, eq=False)
class Sweep:
    """A sweep's results, one entry per input (rad, m).

    snapped[i] is True where the followed branch ended between input i-1 and i and the
    tubes snapped to another equilibrium.
    """

    model: str
    translation: float
    rotations: np.ndarray
    distal_twist: np.ndarray
    n_equilibria: np.ndarray
    stable: np.ndarray
    snapped: np.ndarray
    tip_position: np.ndarray | None
    stability_number: float
    stability_margin: float


def sweep(tubes: TubeSet, rotations, translation: float = 0.0, *, model: str = 'torsion',
          with_tips: bool = False, start: Solution | None = None,
          tip_tolerance: float = TIP_TOLERANCE) -> Sweep:
    """Solve for every input in ``rotations``, in order, following the branch.

    Parameters
    ----------
    tubes : TubeSet
        The two tubes.
    rotations : array_like
        The inner tube's base rotations psi (rad), in the order the rig moves through them;
        at least one, each within +-1e9 rad.
    translation : float, optional
        The inner tube's translation d (m), the same for every input; default 0.
    model : {'torsion', 'rigid', 'in_plane'}, optional
        As ``solve``; default ``'torsion'``.
    with_tips : bool, optional
        Also the tip positions (m), integrated like ``solve``'s; default False.
    start : Solution, optional
        The first input is reached from this solve of the same tubes (default: from
        rotation 0); each next input from the previous one.
    tip_tolerance : float, optional
        Bound (m) on the tips' integration error; default 1e-9.

    Returns
    -------
    Sweep
        Per input: distal twist (rad), number of equilibria, stability, whether the tubes
        snapped on the way to it, and the tip position (m) with ``with_tips``.

    Raises
    ------
    TubeError
        On any bad input (one line ``parameter: reason``).

    Examples
    --------
    >>> sw = sweep(tubes, np.radians(np.arange(0, 361)), with_tips=True)
    >>> sw.distal_twist, sw.snapped, sw.tip_position      # (361,) rad, (361,) bool, (361, 3) m
    """
    check_model(model)
    tolerance = checks.tip_tolerance(tip_tolerance)
    d = tubes.check_translation(translation)
    psi = checks.rotations(rotations)
    br = branches(tubes, d)
    ov = br.ov
    count = psi.size
    if model != 'torsion':
        a_l = psi + ov.phase
        n_eq = np.ones(count, dtype=int)
        stable = np.ones(count, dtype=bool)
        snapped = np.zeros(count, dtype=bool)
    else:
        target = psi + ov.phase
        if br.unique:   # one root an input: the cached inverse cubic and Newton steps
            a_l, j = br.invert_many(target)
            n_eq = np.ones(count, dtype=int)
            stable = br.is_stable(j)
            snapped = np.zeros(count, dtype=bool)
        else:
            rows, j = br.brackets(target)
            roots = br.refine(target[rows], j)
            n_eq = np.bincount(rows, minlength=count)
            a_l, stable, snapped = _follow_branch(br, tubes, psi, target, rows, j, roots, n_eq, start)
    distal = a_l - ov.phase
    tips = None
    if with_tips:
        lay = layout(tubes, d)
        kind = MODEL_KINDS[model]
        tips = np.empty((count, 3))
        constant = distal if model == 'torsion' else psi
        for lo in range(0, count, _TIP_BATCH):
            sl = slice(lo, min(lo + _TIP_BATCH, count))
            tips[sl] = tip_poses(lay, kind, constant[sl], a_l[sl], tolerance)[1]
    return Sweep(model, d, psi, distal, n_eq, np.asarray(stable, dtype=bool), snapped, tips,
                 ov.stability_number, ov.stability_margin)


def _follow_branch(br, tubes, psi, target, rows, j, roots, n_eq, start):
    count = psi.size
    offsets = np.concatenate([[0], np.cumsum(n_eq)])
    a_l = np.empty(count)
    stable = np.empty(count, dtype=bool)
    snapped = np.zeros(count, dtype=bool)
    if start is not None and start.state and start.tubes == tubes:
        a_cur, j_cur, _ = br.follow(start.state[0], start.rotation + br.ov.phase, target[0],
                                    j_from=start.state[1])
    else:
        a0, j0 = br.start(br.ov.phase)
        a_cur, j_cur, _ = br.follow(a0, br.ov.phase, target[0], j_from=j0)
    run = br.run_of(j_cur)
    stable_j = br.is_stable(j)
    for i in range(count):
        lo, hi = offsets[i], offsets[i + 1]
        found = -1
        for k in range(lo, hi):
            if run[0] <= j[k] <= run[1]:
                found = k
                break
        if found >= 0:
            a_cur, j_cur = roots[found], int(j[found])
        elif i > 0:
            a_cur, j_cur, snaps = br.follow(a_cur, target[i - 1], target[i], j_from=j_cur)
            snapped[i] = snaps > 0
            run = br.run_of(j_cur)
        a_l[i] = a_cur
        stable[i] = bool(stable_j[found]) if found >= 0 else bool(br.is_stable(j_cur))
    return a_l, stable, snapped
