"""``solve()``: the one call that predicts a robot for one input (docs/model.md §3).

It checks what every model family shares (the tubes, the rotation, the model, the samples,
the tolerance, the Jacobian flag) and hands the solve to its family. Today there is one,
the exact two-tube family (``two_tube.models.solve_exact``); a second family is dispatched
here.
"""
from __future__ import annotations

import time

import numpy as np

from . import checks
from .checks import TIP_TOLERANCE
from .solution import Solution
from .tubes import TubeError, TubeSet
from .two_tube.models import MODEL_KINDS, check_model, solve_exact

__all__ = ['solve']


def solve(tubes: TubeSet, rotation: float, translation: float = 0.0, *, samples: int = 101,
          model: str = 'torsion', previous: Solution | None = None,
          tip_tolerance: float = TIP_TOLERANCE, jacobian: bool = False) -> Solution:
    """Predict the distal twist and the centerline for one input.

    Parameters
    ----------
    tubes : TubeSet
        The two tubes and the translation limits.
    rotation : float
        The inner tube's base rotation psi (rad), within +-1e9 rad.
    translation : float, optional
        The inner tube's translation d (m), within ``tubes.translation_limits``; default 0.
    samples : int, optional
        Centerline points, base to tip: 0 (no centerline, fastest) or >= 2; default 101.
    model : {'torsion', 'rigid', 'in_plane'}, optional
        The model (docs/model.md §3); default ``'torsion'``.
    previous : Solution, optional
        A solve of the same tubes to continue from: the branch followed is the one reached
        by moving the input from ``previous``'s (torsion model); default: from rotation 0.
    tip_tolerance : float, optional
        Bound (m) on the integration error of every centerline point, >= 1e-13; default 1e-9.
    jacobian : bool, optional
        Also compute d (tip pose, distal twist) / d (rotation, translation) (``Jacobian``,
        docs/model.md §13); default False.

    Returns
    -------
    Solution
        The distal twist, every equilibrium, the stability figures, the centerline and (with
        ``jacobian=True``) the Jacobian.

    Raises
    ------
    TubeError
        On any bad input; its text is one line ``parameter: reason``.

    Examples
    --------
    >>> tubes = load_tube_set('config/rig.yaml')
    >>> sol = solve(tubes, 1.5708, samples=101)
    >>> later = solve(tubes, 1.6, previous=sol)               # follow sol's branch
    >>> solve(tubes, 1.5708, 0.02, jacobian=True).jacobian.tip  # (6, 2)
    """
    started = time.perf_counter()
    if not isinstance(tubes, TubeSet):
        raise TubeError('tubes', 'expected a TubeSet')
    rotation = checks.rotation(rotation)
    check_model(model)
    translation = tubes.check_translation(translation)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0 or samples == 1:
        raise TubeError('samples', f'expected 0 or an integer >= 2, got {samples!r}')
    tolerance = checks.tip_tolerance(tip_tolerance) if tip_tolerance != TIP_TOLERANCE else TIP_TOLERANCE
    if not isinstance(jacobian, bool):
        raise TubeError('jacobian', f'expected True or False, got {jacobian!r}')
    return solve_exact(tubes, rotation, translation, int(samples), model, MODEL_KINDS[model], previous,
                       tolerance, jacobian, started)
