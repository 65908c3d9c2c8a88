"""What the disk reads: a history-dependent model on top of the elastic distal twist.

The elastic model (``solve``, ``sweep``) gives the distal twist x of the frictionless tubes.
The disk shows a reading y that also depends on the path the twist took: friction at the
distal contact and NiTi hysteresis hold the pointer back in the direction of travel. The
hysteresis acts on the path of the ELASTIC distal twist x, not on the input psi, because the
friction that causes it sits at the distal contact, where the tubes' relative twist is x:
a translation or a snap between branches that moves x moves the reading's history with it.
Derivation: docs/model_reading.md.

Forms (``ReadingModel.kind``), all rate-independent (the state after a monotone move depends
only on where it ends, so any step size gives the same result):

* ``none``: y = x, exactly (no history).
* ``prandtl_ishlinskii``: y = w0 x + sum_i w_i p_i, p_i the output of a play (backlash)
  operator of threshold r_i >= 0 rad on x, weights >= 0.
* ``moment_friction``: the same sum over generalized plays whose thresholds follow the
  bending interaction moment at the distal contact, r_i(x) = r_i m(x) with
  m(x) = |kappa1 e1 - kappa2 R(x + phase) e1| / (kappa1 + kappa2) <= 1 (1 where the tubes
  fight most, x + phase = pi): Coulomb friction torque proportional to the contact force.

A play of threshold r(x) keeps its output within [x - r(x), x + r(x)] and otherwise does not
move; a monotone move of x clips it to those bounds at the end point, which is exact as long
as x -+ r(x) are increasing in x (checked: the thresholds times the steepest slope of m stay
below 1). Minor loops, wiping-out and return-point memory follow from the plays.

All angles in rad. Pure functions on frozen dataclasses; no ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np
from scipy.optimize import brentq

from .tubes import TubeError

__all__ = ['READING_KINDS', 'ReadingModel', 'ReadingState', 'relaxed_state', 'advance',
           'readings_along', 'elastic_for_reading', 'reading_slope', 'moment_scale',
           'contact_from_tubes']

READING_KINDS = ('none', 'prandtl_ishlinskii', 'moment_friction')
PREFIX = 'reading.'
_NAMES = ('model', 'thresholds', 'weights', 'linear_weight', 'contact_curvatures', 'contact_phase')

# A play this close (rad) to its bound counts as engaged for reading_slope: a state written
# out and read back, or built by a caller, need not sit on the bound bit for bit.
_ENGAGED_TOL = 1e-12


# --------------------------------------------------------------------------- validation helpers

def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TubeError(name, f'expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise TubeError(name, f'must be finite, got {value}')
    return value


def _numbers(name: str, values: Any) -> tuple[float, ...]:
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Iterable):
        raise TubeError(name, f'expected a list of numbers, got {values!r}')
    values = list(values)
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TubeError(name, f'expected a list of numbers, got {values!r}')
        v = float(v)
        if not math.isfinite(v):
            raise TubeError(name, f'must be finite, got {v}')
        out.append(v)
    return tuple(out)


# --------------------------------------------------------------------------- the model

@dataclass(frozen=True)
class ReadingModel:
    """How the disk reading follows the elastic distal twist. Validated on construction;
    errors are TubeError naming the ``reading.*`` parameter, one line.

    kind: 'none' (reading = elastic twist), 'prandtl_ishlinskii' or 'moment_friction'.
    thresholds: rad, one per play, >= 0 (moment friction: the threshold where the tubes fight
        most; elsewhere it is scaled by ``moment_scale``).
    weights: one per play, >= 0.
    linear_weight: w0 >= 0, the weight of the elastic twist itself.
    contact_curvatures: (kappa_outer, kappa_inner), 1/m, >= 0: the precurvatures of the two
        tubes at the distal contact (moment friction only; ``contact_from_tubes``).
    contact_phase: rad, phi_inner - phi_outer, the precurvature directions' offset there.

    For 'none' the other fields are still checked but not used, so a parameter file can
    switch a calibrated model off by its ``reading.model`` alone.
    """

    kind: str = 'none'
    thresholds: tuple = ()
    weights: tuple = ()
    linear_weight: float = 0.0
    contact_curvatures: tuple = (0.0, 0.0)
    contact_phase: float = 0.0

    def __post_init__(self):
        if self.kind not in READING_KINDS:
            raise TubeError('reading.model', f'unknown model {self.kind!r} (expected one of '
                            f'{", ".join(READING_KINDS)})')
        thresholds = _numbers('reading.thresholds', self.thresholds)
        weights = _numbers('reading.weights', self.weights)
        w0 = _number('reading.linear_weight', self.linear_weight)
        curvatures = _numbers('reading.contact_curvatures', self.contact_curvatures)
        phase = _number('reading.contact_phase', self.contact_phase)
        for r in thresholds:
            if r < 0.0:
                raise TubeError('reading.thresholds', f'must not be negative, got {r}')
        for w in weights:
            if w < 0.0:
                raise TubeError('reading.weights', f'must not be negative, got {w}')
        if w0 < 0.0:
            raise TubeError('reading.linear_weight', f'must not be negative, got {w0}')
        if len(weights) != len(thresholds):
            raise TubeError('reading.weights', f'{len(weights)} weights for '
                            f'{len(thresholds)} thresholds (one weight per threshold)')
        if len(curvatures) != 2:
            raise TubeError('reading.contact_curvatures', f'expected [outer, inner] (1/m), got '
                            f'{list(curvatures)}')
        for k in curvatures:
            if k < 0.0:
                raise TubeError('reading.contact_curvatures', f'must not be negative, got {k}')
        object.__setattr__(self, 'thresholds', thresholds)
        object.__setattr__(self, 'weights', weights)
        object.__setattr__(self, 'linear_weight', w0)
        object.__setattr__(self, 'contact_curvatures', curvatures)
        object.__setattr__(self, 'contact_phase', phase)
        if self.kind == 'none':
            return
        if w0 + sum(weights) <= 0.0:
            raise TubeError('reading.weights', 'the linear weight and the weights are all 0: '
                            'the reading would never move')
        if self.kind == 'moment_friction':
            k1, k2 = curvatures
            if k1 + k2 <= 0.0:
                raise TubeError('reading.contact_curvatures', 'both 0: no bending moment at the '
                                'contact, so no moment friction (use prandtl_ishlinskii)')
            steepest = min(k1, k2) / (k1 + k2)
            if thresholds and max(thresholds) * steepest >= 1.0:
                raise TubeError('reading.thresholds', f'the largest, {max(thresholds):g} rad, '
                                f'times the steepest slope of the moment scaling, {steepest:g}, '
                                'is not below 1: the plays would depend on the step size')

    # -- derived ------------------------------------------------------------------------
    @property
    def size(self) -> int:
        """Number of plays (0 for 'none')."""
        return 0 if self.kind == 'none' else len(self.thresholds)

    @property
    def gain(self) -> float:
        """d reading / d elastic twist once every play moves: w0 + sum(w) (1 for 'none')."""
        return 1.0 if self.kind == 'none' else self.linear_weight + sum(self.weights)

    @property
    def saturated_lag(self) -> float:
        """rad: sum(w_i r_i), how far the reading trails gain * elastic twist after a long
        monotone move (moment friction: where the tubes fight most). The saturated loop's
        forward/reverse difference is twice this."""
        return 0.0 if self.kind == 'none' else float(np.dot(self.weights, self.thresholds))

    def threshold_scale(self, elastic_twist) -> np.ndarray:
        """m(x), the factor on every threshold at elastic twist(s) x (rad): 1 except for
        moment friction."""
        x = np.asarray(elastic_twist, dtype=float)
        if self.kind != 'moment_friction':
            return np.ones(x.shape)
        return moment_scale(x, self.contact_curvatures, self.contact_phase)

    # -- parameters ---------------------------------------------------------------------
    def as_parameters(self) -> dict:
        """ROS parameter values under ``reading.*`` (floats and float lists). 'none' gives
        only ``reading.model`` (rcl cannot type an empty array in a parameter file)."""
        out: dict[str, Any] = {'reading.model': self.kind}
        if self.kind == 'none':
            return out
        out['reading.thresholds'] = [float(r) for r in self.thresholds]
        out['reading.weights'] = [float(w) for w in self.weights]
        out['reading.linear_weight'] = float(self.linear_weight)
        if self.kind == 'moment_friction':
            out['reading.contact_curvatures'] = [float(k) for k in self.contact_curvatures]
            out['reading.contact_phase'] = float(self.contact_phase)
        return out

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], tubes=None,
                        translation: float = 0.0) -> 'ReadingModel':
        """From ROS parameter values named ``reading.*`` (other names are ignored, so a
        node may pass all its parameters). Missing ``reading.model`` means 'none'.
        Moment friction without ``reading.contact_curvatures`` (or with an empty list) takes
        them and the phase from ``tubes`` (a TubeSet) at ``translation`` (m)."""
        ours = {k[len(PREFIX):]: v for k, v in values.items()
                if isinstance(k, str) and k.startswith(PREFIX)}
        unknown = sorted(set(ours) - set(_NAMES))
        if unknown:
            raise TubeError(PREFIX + unknown[0], f'unknown reading parameter (expected '
                            f'{", ".join(PREFIX + n for n in _NAMES)})')
        kind = ours.get('model', 'none')
        if not isinstance(kind, str):
            raise TubeError('reading.model', f'expected a string, got {kind!r}')
        if kind not in READING_KINDS:
            raise TubeError('reading.model', f'unknown model {kind!r} (expected one of '
                            f'{", ".join(READING_KINDS)})')
        thresholds = ours.get('thresholds', ())
        weights = ours.get('weights', ())
        if kind != 'none' and 'thresholds' not in ours and 'linear_weight' not in ours:
            raise TubeError('reading.thresholds', f'missing (reading.model is {kind})')
        curvatures = ours.get('contact_curvatures', ())
        phase = ours.get('contact_phase', 0.0)
        empty = not isinstance(curvatures, (str, bytes)) and hasattr(curvatures, '__len__') \
            and len(curvatures) == 0
        if empty:
            if kind == 'moment_friction':
                if tubes is None:
                    raise TubeError('reading.contact_curvatures', 'missing (give them, or the '
                                    'tube set to take them from)')
                curvatures, tube_phase = contact_from_tubes(tubes, translation)
                phase = ours.get('contact_phase', tube_phase)
            else:
                curvatures = (0.0, 0.0)
        return cls(kind, thresholds, weights, ours.get('linear_weight', 0.0), curvatures, phase)


def moment_scale(elastic_twist, contact_curvatures, contact_phase: float = 0.0) -> np.ndarray:
    """m(x) = |kappa1 e1 - kappa2 R(x + phase) e1| / (kappa1 + kappa2), in [0, 1]: the
    bending interaction moment of the tubes at the distal contact relative to its largest
    value (planes opposed). x rad, curvatures 1/m."""
    k1, k2 = (float(k) for k in contact_curvatures)
    theta = np.asarray(elastic_twist, dtype=float) + contact_phase
    # (k1 - k2)^2 + 4 k1 k2 sin^2(theta / 2): never negative, accurate near the minimum.
    return np.sqrt((k1 - k2) ** 2 + 4.0 * k1 * k2 * np.sin(0.5 * theta) ** 2) / (k1 + k2)


def _moment_scale_slope(x: float, curvatures, phase: float, direction: float) -> float:
    """dm/dx at x, one-sided in ``direction`` where m has its kink (m = 0, equal curvatures)."""
    k1, k2 = curvatures
    theta = x + phase
    m = float(moment_scale(x, curvatures, phase))
    if m == 0.0:
        return direction * 0.5
    return k1 * k2 * math.sin(theta) / ((k1 + k2) ** 2 * m)


def contact_from_tubes(tubes, translation: float = 0.0) -> tuple[tuple[float, float], float]:
    """((kappa_outer, kappa_inner) 1/m, phase rad) at the distal end of the overlap: each
    tube's precurvature if its curved section reaches that point, else 0."""
    from .torsion import overlap

    ov = overlap(tubes, translation)
    end = ov.overlap_length
    k1 = ov.kappa1 if end >= ov.outer_curved_start else 0.0
    k2 = ov.kappa2 if end >= ov.inner_curved_start else 0.0
    return (float(k1), float(k2)), float(ov.phase)


# --------------------------------------------------------------------------- the state

@dataclass(frozen=True)
class ReadingState:
    """Where the history stands: the elastic twist (rad) it was last moved to, the predicted
    reading there (rad) and each play's output (rad, in the model's threshold order)."""

    elastic_twist: float
    reading: float
    plays: tuple = ()

    @property
    def offset(self) -> float:
        """reading - elastic twist, rad."""
        return self.reading - self.elastic_twist


def _check_state(model: ReadingModel, state: ReadingState) -> None:
    if not isinstance(state, ReadingState):
        raise TubeError('state', f'expected a ReadingState, got {type(state).__name__}')
    if len(state.plays) != model.size:
        raise TubeError('state', f'has {len(state.plays)} plays, the model {model.size}')


def _reading(model: ReadingModel, plays: np.ndarray, x: float) -> float:
    """y = w0 x + sum w_i p_i, written as gain x + sum w_i (p_i - x) so that centred plays
    give gain * x bit for bit."""
    if model.kind == 'none':
        return float(x)
    w = np.asarray(model.weights)
    return float(model.gain * x + np.dot(w, plays - x))


def _bounds(model: ReadingModel, x):
    """(lower, upper) bounds of every play at elastic twist(s) x: x -+ r_i m(x)."""
    x = np.asarray(x, dtype=float)
    r = np.asarray(model.thresholds)
    half = np.multiply.outer(model.threshold_scale(x), r)
    return x[..., None] - half, x[..., None] + half


def _elastic(value, name: str = 'elastic_twist') -> float:
    return _number(name, value.item() if isinstance(value, np.ndarray) and value.size == 1 else value)


def relaxed_state(model: ReadingModel, elastic_twist: float) -> ReadingState:
    """Every play centred on the elastic twist x (rad), as a reset rig starts: the reading is
    gain * x (x itself when the weights sum to 1, as a plant-like operator's do)."""
    x = _elastic(elastic_twist)
    plays = np.full(model.size, x)
    return ReadingState(x, _reading(model, plays, x), tuple(plays.tolist()))


def advance(model: ReadingModel, state: ReadingState, elastic_twist: float) -> ReadingState:
    """The state after the elastic twist moves monotonically from ``state.elastic_twist`` to
    ``elastic_twist`` (rad). Once per step at any step size gives the same result."""
    _check_state(model, state)
    x = _elastic(elastic_twist)
    if model.kind == 'none':
        return ReadingState(x, x, ())
    lo, hi = _bounds(model, x)
    plays = np.minimum(np.maximum(np.asarray(state.plays, dtype=float), lo), hi)
    return ReadingState(x, _reading(model, plays, x), tuple(plays.tolist()))


def readings_along(model: ReadingModel, state: ReadingState, elastic_path) -> tuple[np.ndarray, ReadingState]:
    """Advance through ``elastic_path`` (rad, in order; each step a monotone move) and return
    (the reading at every sample, rad; the final state). Same numbers as calling ``advance``
    once per sample."""
    _check_state(model, state)
    path = np.asarray(elastic_path, dtype=float).ravel()
    if not np.all(np.isfinite(path)):
        raise TubeError('elastic_path', 'must be finite')
    if path.size == 0:
        return np.empty(0), state
    if model.kind == 'none':
        return path.copy(), ReadingState(float(path[-1]), float(path[-1]), ())
    plays = _plays_along(model, np.asarray(state.plays, dtype=float), path)
    w = np.asarray(model.weights)
    readings = model.gain * path + (plays - path[:, None]) @ w if plays.shape[1] else model.gain * path
    # The last reading through the scalar formula so it equals advance()'s bit for bit.
    final = ReadingState(float(path[-1]), _reading(model, plays[-1], float(path[-1])),
                         tuple(plays[-1].tolist()))
    readings[-1] = final.reading
    return readings, final


def _plays_along(model: ReadingModel, plays: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Every play's output at every sample of ``path``, shape (len(path), size)."""
    lo, hi = _bounds(model, path)
    out = np.empty(lo.shape)
    p = plays.astype(float).copy()
    # Sequential in the path (a play's memory), vectorised over the plays.
    for t in range(path.size):
        np.maximum(p, lo[t], out=p)
        np.minimum(p, hi[t], out=p)
        out[t] = p
    return out


# --------------------------------------------------------------------------- inverse and slope

def reading_slope(model: ReadingModel, state: ReadingState, direction: float) -> float:
    """d reading / d elastic twist for a small move from ``state`` in ``direction`` (> 0:
    increasing twist, < 0: decreasing): the linear weight plus the weights of the plays that
    move with it (moment friction: times 1 -+ r_i dm/dx). 0 while every play sticks and
    the linear weight is 0."""
    _check_state(model, state)
    s = _number('direction', direction)
    if s == 0.0:
        raise TubeError('direction', 'must be positive or negative, got 0')
    s = 1.0 if s > 0.0 else -1.0
    if model.kind == 'none':
        return 1.0
    x = state.elastic_twist
    p = np.asarray(state.plays, dtype=float)
    lo, hi = _bounds(model, x)
    engaged = (p <= lo + _ENGAGED_TOL) if s > 0 else (p >= hi - _ENGAGED_TOL)
    w = np.asarray(model.weights)
    if model.kind == 'moment_friction':
        dm = _moment_scale_slope(x, model.contact_curvatures, model.contact_phase, s)
        follow = 1.0 - s * np.asarray(model.thresholds) * dm
    else:
        follow = np.ones(model.size)
    return float(model.linear_weight + np.sum(w * follow * engaged))


def elastic_for_reading(model: ReadingModel, state: ReadingState, target_reading: float) -> float:
    """The elastic twist (rad) at which a monotone move from ``state`` makes the reading
    ``target_reading`` (rad): the inverse used by control. Exact (piecewise linear) for
    Prandtl-Ishlinskii, a bracketed monotone root for moment friction. Where the reading
    sticks (every play inside its bounds and no linear weight), it is the nearest twist:
    the current one for the current reading, otherwise the first one that reaches it."""
    _check_state(model, state)
    target = _number('target_reading', target_reading)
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
    piecewise linear with increasing slopes; solve on the segment holding the target."""
    w = np.asarray(model.weights)
    b = np.maximum(plays + np.asarray(model.thresholds), x0)
    order = np.argsort(b, kind='stable')
    knots = np.concatenate([[x0], b[order]])
    slopes = model.linear_weight + np.concatenate([[0.0], np.cumsum(w[order])])  # after each knot
    values = y0 + np.concatenate([[0.0], np.cumsum(slopes[:-1] * np.diff(knots))])
    k = int(np.searchsorted(values, target, side='left'))  # first knot at or above the target
    if k < values.size and values[k] == target:
        return float(knots[k])
    k -= 1  # the segment [knots[k], knots[k + 1]) holds it; its slope is slopes[k] > 0
    return float(knots[k] + (target - values[k]) / slopes[k])


def _moment_root(model: ReadingModel, state: ReadingState, target: float, s: float) -> float:
    p = np.asarray(state.plays, dtype=float)
    x0 = state.elastic_twist
    r = np.asarray(model.thresholds)

    def reading_at(x):
        lo, hi = _bounds(model, x)
        return _reading(model, np.minimum(np.maximum(p, lo), hi), x) - target

    # Past every p_i + s r_i all plays move (m <= 1), and then the reading is within
    # sum(w r) of gain * x: so this end brackets the root.
    far = s * max(float(np.max(s * (p + s * r), initial=s * x0)),
                  s * (target + s * model.saturated_lag) / model.gain)
    far = far + s * 1e-9 * (1.0 + abs(far))
    if s * far <= s * x0:
        far = x0 + s * 1e-9 * (1.0 + abs(x0))
    for _ in range(60):  # a guard only: the bound above already brackets
        if s * reading_at(far) >= 0.0:
            break
        far = x0 + 2.0 * (far - x0)
    lo_x, hi_x = (x0, far) if s > 0 else (far, x0)
    return float(brentq(reading_at, lo_x, hi_x, xtol=1e-15, rtol=8.9e-16, maxiter=200))
