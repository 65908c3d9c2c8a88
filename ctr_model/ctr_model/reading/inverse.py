"""What control needs from the reading model: its slope and its inverse (docs/model.md §12).

reading_slope: d reading / d elastic twist for a small move in a direction from a state.
elastic_for_reading: the elastic twist at which a monotone move from a state makes the disk
read a target, exactly (piecewise linear) for Prandtl-Ishlinskii, a bracketed monotone root
for moment friction. Angles in rad.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..mechanics import TubeError, finite_number
from .model import ReadingModel, ReadingState, check_state, play_bounds, reading_of

__all__ = ['reading_slope', 'elastic_for_reading']

# A play this close (rad) to its bound counts as engaged for reading_slope: a state written
# out and read back, or built by a caller, need not sit on the bound bit for bit.
_ENGAGED_TOL = 1e-12


def reading_slope(model: ReadingModel, state: ReadingState, direction: float) -> float:
    """d reading / d elastic twist for a small move from ``state`` in ``direction`` (> 0:
    increasing twist, < 0: decreasing): the linear weight plus the weights of the plays that
    move with it (moment friction: times 1 -+ r_i ds_i/dx). 0 while every play sticks and
    the linear weight is 0.
    """
    check_state(model, state)
    s = finite_number('direction', direction)
    if s == 0.0:
        raise TubeError('direction', 'must be positive or negative, got 0')
    s = 1.0 if s > 0.0 else -1.0
    if model.kind == 'none':
        return 1.0
    x = state.elastic_twist
    p = np.asarray(state.plays, dtype=float)
    lo, hi = play_bounds(model, x)
    engaged = (p <= lo + _ENGAGED_TOL) if s > 0 else (p >= hi - _ENGAGED_TOL)
    follow = np.ones(model.size)
    if model.kind == 'moment_friction':
        for i, name in enumerate(model.scalings):
            if name != 'constant':
                follow[i] = 1.0 - s * model.thresholds[i] * model.contact.scaling_slope(name, x, s)
    return float(model.linear_weight + np.sum(np.asarray(model.weights) * follow * engaged))


def elastic_for_reading(model: ReadingModel, state: ReadingState, target_reading: float) -> float:
    """The elastic twist at which a monotone move from ``state`` makes the reading a target:
    the inverse control uses.

    Exact (piecewise linear) for Prandtl-Ishlinskii, a bracketed monotone root for moment
    friction. Where the reading sticks (every play inside its bounds and no linear weight)
    it is the nearest twist: the current one for the current reading, otherwise the first
    one that reaches the target.

    Parameters
    ----------
    model : ReadingModel
    state : ReadingState
        Where the move starts.
    target_reading : float
        rad, the reading wanted.

    Returns
    -------
    float
        rad, the elastic twist x with ``advance(model, state, x).reading == target_reading``
        (to rounding).

    Raises
    ------
    TubeError
        A target that is not a finite number, or a state of another model.

    Examples
    --------
    >>> x = elastic_for_reading(model, state, 1.2)
    >>> advance(model, state, x).reading                    # 1.2
    """
    check_state(model, state)
    target = finite_number('target_reading', target_reading)
    if model.kind == 'none':
        return target
    if target == state.reading:
        return state.elastic_twist
    s = 1.0 if target > state.reading else -1.0
    if model.kind == 'prandtl_ishlinskii':
        # Mirror a downward move into an upward one (negation is exact).
        u = _pi_upward(model, s * np.asarray(state.plays, dtype=float), s * state.elastic_twist,
                       s * state.reading, s * target)
        return s * u
    return _moment_root(model, state, target, s)


def _pi_upward(model: ReadingModel, plays: np.ndarray, x0: float, y0: float, target: float) -> float:
    """Upward move from (plays, x0, y0) to reading ``target`` > y0 for a PI model.

    Play i starts moving at b_i = p_i + r_i, so y(x) = y0 + w0 (x - x0) + sum w_i max(0, x - b_i):
    piecewise linear with slopes that only grow; solve on the segment holding the target.
    """
    w = np.asarray(model.weights)
    b = np.maximum(plays + np.asarray(model.thresholds), x0)
    order = np.argsort(b, kind='stable')
    knots = np.concatenate([[x0], b[order]])
    slopes = model.linear_weight + np.concatenate([[0.0], np.cumsum(w[order])])  # after each knot
    values = y0 + np.concatenate([[0.0], np.cumsum(slopes[:-1] * np.diff(knots))])
    k = int(np.searchsorted(values, target, side='left'))  # first knot at or above the target
    if k < values.size and values[k] == target:
        return float(knots[k])
    k -= 1  # the segment after knots[k] holds it; its slope is slopes[k] > 0
    return float(knots[k] + (target - values[k]) / slopes[k])


def _moment_root(model: ReadingModel, state: ReadingState, target: float, s: float) -> float:
    p = np.asarray(state.plays, dtype=float)
    x0 = state.elastic_twist
    r = np.asarray(model.thresholds)

    def miss(x):
        lo, hi = play_bounds(model, x)
        return reading_of(model, np.minimum(np.maximum(p, lo), hi), x) - target

    # Past every p_i + s r_i all plays move (s_i <= 1), and then the reading is within
    # sum(w r) of gain * x: that end brackets the root.
    far = s * max(float(np.max(s * (p + s * r), initial=s * x0)),
                  s * (target + s * model.saturated_lag) / model.gain)
    far = far + s * 1e-9 * (1.0 + abs(far))
    for _ in range(60):  # a guard only: the bound above brackets already
        if s * miss(far) >= 0.0:
            break
        far = x0 + 2.0 * (far - x0)
    lo_x, hi_x = (x0, far) if s > 0 else (far, x0)
    return float(brentq(miss, lo_x, hi_x, xtol=1e-15, rtol=8.9e-16, maxiter=200))
