"""``solve()``: the one call that predicts a robot for one input (docs/model.md §3, §14).

It checks what every model family shares (the tubes, the rotation, the model, the samples,
the tolerance, the Jacobian flag) and hands the solve to its family: two unloaded tubes to
the exact two-tube family (``two_tube.models.solve_exact``, bit for bit as it always was),
every other case (a TubeStack of N tubes, a tip wrench, gravity) to the general Cosserat
family (``cosserat.api.solve_general``). A two-tube TubeStack without a load takes the exact
path too, its outer rotation applied as a rigid turn (``two_tube.extras.turned``).
"""
from __future__ import annotations

import time
from functools import lru_cache

import numpy as np

from . import checks
from .checks import TIP_TOLERANCE
from .solution import Solution
from .tubes import TubeError, TubeSet
from .two_tube.models import MODEL_KINDS, check_model, solve_exact

__all__ = ['solve']


def solve(tubes, rotation, translation=0.0, *, samples: int = 101, model: str = 'torsion',
          previous: Solution | None = None, tip_tolerance: float | None = None, jacobian: bool = False,
          wrench=None, gravity=None) -> Solution:
    """Predict the twists and the centerline for one input.

    Parameters
    ----------
    tubes : TubeSet or TubeStack
        Two tubes with the outer fixed (TubeSet), or N >= 2 tubes outermost first, each with
        its own range (TubeStack, docs/model.md §14.1).
    rotation : float or sequence of float
        TubeSet: the inner tube's base rotation psi (rad). TubeStack: each tube's rotation
        (rad), outermost first (for two tubes a number means the inner's, the outer's at 0).
        Each within +-1e9 rad.
    translation : float or sequence of float, optional
        The same for the translations (m), each within its limits and the constraints
        between tube ends (docs/model.md §14.1); default 0.
    samples : int, optional
        Centerline points, base to tip: 0 (no centerline, fastest) or >= 2; default 101.
    model : {'torsion', 'rigid', 'in_plane'}, optional
        The model (docs/model.md §3); default ``'torsion'``. ``in_plane`` is for two unloaded
        tubes only.
    previous : Solution, optional
        A solve of the same tubes to continue from: the branch followed is the one reached
        by moving the input (and the load) from ``previous``'s; default: from rotation 0 with
        no load (the load then raised).
    tip_tolerance : float, optional
        Bound on the integration error: m for every centerline point on the exact path
        (>= 1e-13, default 1e-9); m for the tip and rad for the tip tangent and every twist on
        the general path (>= 1e-10, default 1e-6).
    jacobian : bool, optional
        Also the derivatives: on the exact path of a TubeSet d (tip pose, distal twist) /
        d (rotation, translation) (``Jacobian``, docs/model.md §13), otherwise d (tip pose,
        twists) / d (every joint) and the tip compliance (``JointJacobian``, §14.7).
    wrench : sequence of 6 float, optional
        A dead load at the tip (fx, fy, fz, mx, my, mz), N and N m, base-frame components: the
        force at the tip point and the moment about it.
    gravity : sequence of 3 float, optional
        m/s^2, on the weight of the tubes that have a density.

    Returns
    -------
    Solution
        The twists, every equilibrium found, the stability, the centerline and (with
        ``jacobian=True``) the derivatives; ``Solution.path`` says which path answered.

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
    >>> three = load_tube_set('config/three_tubes.yaml')
    >>> solve(three, (0, 1.0, 2.0), (0, 0.02, 0.05), wrench=(0, -0.098, 0, 0, 0, 0),
    ...       gravity=(0, -9.81, 0)).tube_twists                # (3,) rad
    """
    started = time.perf_counter()
    if wrench is None and gravity is None and isinstance(tubes, TubeSet):
        # two unloaded tubes: the exact path, unchanged
        rotation = checks.rotation(rotation)
        check_model(model)
        translation = tubes.check_translation(translation)
        samples = _samples(samples)
        tolerance = _exact_tolerance(tip_tolerance)
        _check_flag(jacobian)
        return solve_exact(tubes, rotation, translation, samples, model, MODEL_KINDS[model], previous,
                           tolerance, jacobian, started)
    return _solve_any(tubes, rotation, translation, samples, model, previous, tip_tolerance, jacobian,
                      wrench, gravity, started)


def _samples(samples) -> int:
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0 or samples == 1:
        raise TubeError('samples', f'expected 0 or an integer >= 2, got {samples!r}')
    return int(samples)


def _exact_tolerance(tip_tolerance) -> float:
    if tip_tolerance is None or tip_tolerance == TIP_TOLERANCE:
        return TIP_TOLERANCE
    return checks.tip_tolerance(tip_tolerance)


def _check_flag(jacobian) -> None:
    if not isinstance(jacobian, bool):
        raise TubeError('jacobian', f'expected True or False, got {jacobian!r}')


def _solve_any(tubes, rotation, translation, samples, model, previous, tip_tolerance, jacobian, wrench,
               gravity, started) -> Solution:
    """A TubeStack, or a load: the exact path where two unloaded tubes with the outer at
    translation 0 allow it, else the general one (docs/model.md §14).
    """
    from .cosserat.api import loads, solve_general
    from .cosserat.stack import TubeStack
    check_model(model)
    samples = _samples(samples)
    _check_flag(jacobian)
    tolerance = None if tip_tolerance is None else checks.tip_tolerance(tip_tolerance)
    force, moment, g = loads(wrench, gravity)
    if isinstance(tubes, TubeSet):
        stack = stack_of(tubes)
        rotations = (0.0, checks.rotation(rotation))
        translations = (0.0, tubes.check_translation(translation))
    elif isinstance(tubes, TubeStack):
        stack = tubes
        if stack.count == 2 and not hasattr(rotation, '__len__'):
            rotation = (0.0, rotation)
        if stack.count == 2 and not hasattr(translation, '__len__'):
            translation = (0.0, translation)
        rotations = stack.check_rotations(rotation)
        translations = stack.check_translations(translation)
    else:
        raise TubeError('tubes', 'expected a TubeSet or a TubeStack')
    weightless = not any(g) or all(rho is None for rho in stack.densities)
    unloaded = not any(force) and not any(moment) and weightless
    pair = tubes if isinstance(tubes, TubeSet) else stack.two_tube_set()
    # a stack's Jacobian has every joint's column, the outer's translation included: general path
    if unloaded and pair is not None and translations[0] == 0.0 and not (jacobian and pair is not tubes):
        from .two_tube.extras import turned
        exact = solve_exact(pair, rotations[1] - rotations[0], translations[1], samples, model,
                            MODEL_KINDS[model], _pair_previous(previous, pair),
                            _exact_tolerance(tip_tolerance), jacobian, started)
        return turned(exact, tubes, rotations, translations,
                      None if wrench is None else force + moment, None if gravity is None else g)
    return solve_general(tubes, stack, rotations, translations, model=model, samples=samples,
                         tolerance=tolerance, previous=previous, jacobian=jacobian, force=force,
                         moment=moment, gravity=g, started=started)


@lru_cache(maxsize=32)
def stack_of(tubes: TubeSet):
    """The TubeStack of a two-tube TubeSet (names outer, inner; the outer fixed at 0)."""
    from .cosserat.stack import TubeStack
    return TubeStack.from_tube_set(tubes)


def _pair_previous(previous, pair):
    """``previous`` as the exact path of ``pair`` sees it: a Solution of the pair itself, its
    input relative to the outer tube's rotation.
    """
    from dataclasses import replace
    if previous is None or previous.tubes is pair or previous.path == 'general':
        return previous
    if previous.rotations and previous.rotations[0] != 0.0:
        return replace(previous, tubes=pair, rotation=previous.rotation - previous.rotations[0])
    return replace(previous, tubes=pair)
