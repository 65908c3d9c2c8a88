"""What the disk reads: a history-dependent model on top of the elastic distal twist.

The elastic model (``solve``, ``sweep``) gives the distal twist x of the frictionless tubes.
The disk shows a reading y that also depends on the path the twist took: friction at the
distal contact and NiTi hysteresis hold the pointer back in the direction of travel. The
history is that of the ELASTIC distal twist x, not of the input psi, because the friction
that causes it sits at the distal contact, where the tubes' relative twist is x: whatever
moves x (rotation, translation, a snap between branches) moves the history with it.
Derivation: docs/model_reading.md.

Forms (``ReadingModel.kind``), all rate-independent (the state after a monotone move depends
only on where it ends, so any step size gives the same result):

* ``none``: y = x, exactly.
* ``prandtl_ishlinskii``: y = w0 x + sum_i w_i p_i, p_i the output of a play (backlash)
  operator of constant threshold r_i >= 0 rad on x; weights >= 0.
* ``moment_friction``: the same sum over generalized plays whose thresholds r_i s_i(x)
  follow the distal contact (``MomentContact``): Coulomb friction torque proportional to the
  bending interaction moment M(x) there, times the torsional compliance C(x) that turns the
  torque into twist. Per play, ``scalings`` picks s_i: 'moment_compliance' (M C, both from
  the elastic model), 'moment' (M, the compliance lumped into the weight) or 'constant'
  (1: material hysteresis that does not scale with the contact moment). Each s_i is
  normalised to 1 at its largest, where the tubes fight most (x + phase = pi).

A play keeps its output within [x - r s(x), x + r s(x)] and otherwise does not move. A
monotone move of x clips it to those bounds at the end point; that is exact as long as
x -+ r s(x) increase with x, which the model checks (r times the steepest slope of s below
1). Minor loops, wiping-out and return-point memory follow from the plays.

All angles in rad, curvatures in 1/m. Pure functions on frozen dataclasses; no ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Iterable, Mapping

import numpy as np
from scipy.optimize import brentq

from .tubes import TubeError

__all__ = ['READING_KINDS', 'SCALINGS', 'MomentContact', 'ReadingModel', 'ReadingState',
           'relaxed_state', 'advance', 'readings_along', 'elastic_for_reading', 'reading_slope']

READING_KINDS = ('none', 'prandtl_ishlinskii', 'moment_friction')
SCALINGS = ('moment_compliance', 'moment', 'constant')
PREFIX = 'reading.'
_CONTACT = ('curvatures', 'phase', 'stability_number', 'transmission_number')
_NAMES = ('model', 'thresholds', 'weights', 'linear_weight', 'scalings') + \
    tuple('contact.' + n for n in _CONTACT)
TWO_PI = 2.0 * math.pi

# A play this close (rad) to its bound counts as engaged for reading_slope: a state written
# out and read back, or built by a caller, need not sit on the bound bit for bit.
_ENGAGED_TOL = 1e-12
# Compliance table: points over one period of the shifted twist, and Jacobi steps per point.
# Linear interpolation between points keeps s <= 1 and its slope exact (the check above).
_TABLE_POINTS = 1024
_JACOBI_STEPS = 128


# --------------------------------------------------------------------------- validation helpers

def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TubeError(name, f'expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise TubeError(name, f'must be finite, got {value}')
    return value


def _sequence(name: str, values: Any, what: str) -> list:
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Iterable):
        raise TubeError(name, f'expected a list of {what}, got {values!r}')
    return list(values)


def _numbers(name: str, values: Any) -> tuple[float, ...]:
    values = _sequence(name, values, 'numbers')
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise TubeError(name, f'expected a list of numbers, got {values!r}')
        v = float(v)
        if not math.isfinite(v):
            raise TubeError(name, f'must be finite, got {v}')
        out.append(v)
    return tuple(out)


def _is_empty(value: Any) -> bool:
    return not isinstance(value, (str, bytes)) and hasattr(value, '__len__') and len(value) == 0


# --------------------------------------------------------------------------- the distal contact

@dataclass(frozen=True)
class MomentContact:
    """The distal contact of the overlap, where moment friction acts.

    curvatures: (kappa_outer, kappa_inner), 1/m, >= 0: each tube's precurvature there (0
        where its straight part is).
    phase: rad, phi_inner - phi_outer: the shifted twist there is a = x + phase.
    stability_number: lambda = sqrt(c) times the curved overlap (``Overlap.stability_number``).
    transmission_number: sqrt(c) times the effective transmission length
        (``Overlap.tau_effective``); with lambda it fixes the shape of the compliance.
    ``from_tubes`` fills all four from the elastic model.
    """

    curvatures: tuple
    phase: float = 0.0
    stability_number: float = 0.0
    transmission_number: float = 0.0

    def __post_init__(self):
        k = _numbers('reading.contact.curvatures', self.curvatures)
        if len(k) != 2:
            raise TubeError('reading.contact.curvatures', f'expected [outer, inner] (1/m), got {list(k)}')
        for v in k:
            if v < 0.0:
                raise TubeError('reading.contact.curvatures', f'must not be negative, got {v}')
        if k[0] + k[1] <= 0.0:
            raise TubeError('reading.contact.curvatures', 'both 0: no bending moment at the '
                            'contact, so no moment friction (use prandtl_ishlinskii)')
        lam = _number('reading.contact.stability_number', self.stability_number)
        tau = _number('reading.contact.transmission_number', self.transmission_number)
        if lam < 0.0:
            raise TubeError('reading.contact.stability_number', f'must not be negative, got {lam}')
        if tau < 0.0:
            raise TubeError('reading.contact.transmission_number', f'must not be negative, got {tau}')
        object.__setattr__(self, 'curvatures', k)
        object.__setattr__(self, 'phase', _number('reading.contact.phase', self.phase))
        object.__setattr__(self, 'stability_number', lam)
        object.__setattr__(self, 'transmission_number', tau)

    @classmethod
    def from_tubes(cls, tubes, translation: float = 0.0) -> 'MomentContact':
        """The contact at the distal end of the overlap of ``tubes`` (a TubeSet) at
        ``translation`` (m), from the elastic model."""
        from .torsion import overlap

        ov = overlap(tubes, translation)
        end = ov.overlap_length
        k1 = ov.kappa1 if end >= ov.outer_curved_start else 0.0
        k2 = ov.kappa2 if end >= ov.inner_curved_start else 0.0
        return cls((float(k1), float(k2)), float(ov.phase), float(ov.stability_number),
                   float(ov.tau_effective * ov.sqrt_c))

    def check_compliance(self) -> None:
        """Raise unless the compliance is bounded: one equilibrium for every input (with
        several, it grows without bound at the folds near pi)."""
        lam, tau = self.stability_number, self.transmission_number
        if lam >= math.pi or math.cos(lam) - tau * math.sin(lam) <= 0.0:
            raise TubeError('reading.contact.stability_number', f'{lam:g} (transmission number '
                            f'{tau:g}) gives several equilibria near pi, where the compliance '
                            'is unbounded (use the moment scaling)')

    def _table(self):
        self.check_compliance()
        return _table(*self.curvatures, self.stability_number, self.transmission_number)

    def as_parameters(self) -> dict:
        return {'reading.contact.curvatures': [float(v) for v in self.curvatures],
                'reading.contact.phase': float(self.phase),
                'reading.contact.stability_number': float(self.stability_number),
                'reading.contact.transmission_number': float(self.transmission_number)}

    def moment(self, elastic_twist) -> np.ndarray:
        """M(x) / max M: |kappa1 e1 - kappa2 R(x + phase) e1| / (kappa1 + kappa2), in [0, 1]."""
        return _moment(np.asarray(elastic_twist, dtype=float) + self.phase, *self.curvatures)

    def compliance(self, elastic_twist) -> np.ndarray:
        """C(x) / max C: the torsional compliance seen at the distal end, d x / d torque there,
        from the Jacobi field of the elastic equilibrium at x (1 where lambda is 0)."""
        grid, table, _ = self._table()
        a = _wrap(np.asarray(elastic_twist, dtype=float) + self.phase)
        return np.interp(a, grid, table[1])

    def scaling(self, name: str, elastic_twist) -> np.ndarray:
        """s(x) of scaling ``name`` (one of SCALINGS) at elastic twist(s) x (rad), in [0, 1]."""
        x = np.asarray(elastic_twist, dtype=float)
        if name == 'constant':
            return np.ones(x.shape)
        if name == 'moment':
            return self.moment(x)
        grid, table, _ = self._table()
        return np.interp(_wrap(x + self.phase), grid, table[0])

    def scaling_slope(self, name: str, elastic_twist: float, direction: float) -> float:
        """ds/dx at x, one-sided in ``direction`` (+1 or -1) where s has a kink."""
        if name == 'constant':
            return 0.0
        a = float(elastic_twist) + self.phase
        if name == 'moment':
            k1, k2 = self.curvatures
            m = float(_moment(a, k1, k2))
            if m == 0.0:  # equal curvatures, planes aligned: the kink of |sin(a / 2)|
                return direction * 0.5
            return k1 * k2 * math.sin(a) / ((k1 + k2) ** 2 * m)
        grid, table, _ = self._table()
        h = grid[1] - grid[0]
        u = (_wrap(a) - grid[0]) / h
        j = int(math.floor(u))
        if direction < 0 and u == j:
            j -= 1  # on a knot, moving down: the segment below
        j %= _TABLE_POINTS
        return float((table[0][j + 1] - table[0][j]) / h)

    def steepest(self, name: str) -> float:
        """The largest |ds/dx| of scaling ``name``: r |ds/dx| < 1 keeps a play exact."""
        if name == 'constant':
            return 0.0
        k1, k2 = self.curvatures
        if name == 'moment':
            # |d M / d a| <= the speed of kappa2 R(a) e1 (and, by symmetry, kappa1).
            return min(k1, k2) / (k1 + k2)
        return self._table()[2]


def _wrap(a):
    return np.mod(np.asarray(a, dtype=float) + math.pi, TWO_PI) - math.pi


def _moment(a, k1: float, k2: float):
    # (k1 - k2)^2 + 4 k1 k2 sin^2(a / 2) = k1^2 + k2^2 - 2 k1 k2 cos a: never negative this way.
    return np.sqrt((k1 - k2) ** 2 + 4.0 * k1 * k2 * np.sin(0.5 * np.asarray(a)) ** 2) / (k1 + k2)


def _jacobi_compliance(lam: float, tau: float, a_distal: np.ndarray) -> np.ndarray:
    """w / w' at the distal end for w'' = cos(a(xi)) w on xi = sqrt(c) (s - s_c) in [0, lambda],
    w(0) = tau, w'(0) = 1: sqrt(c) g_e times the compliance d a_L / d torque (torsion.py's
    closed-form profile, exact transfer matrices of piecewise-constant coefficients)."""
    from .torsion import _elliptic

    if lam == 0.0:
        return np.ones(a_distal.shape)
    dx = lam / _JACOBI_STEPS
    x_mid = lam - (np.arange(_JACOBI_STEPS) + 0.5) * dx  # from s_c towards the distal end
    _, _, cos_b = _elliptic((a_distal - math.pi)[:, None], x_mid[None, :])
    q = -cos_b  # cos(a) with a = b + pi
    w = np.full(a_distal.shape, tau)
    dw = np.ones(a_distal.shape)
    for i in range(_JACOBI_STEPS):
        qi = q[:, i]
        r = np.sqrt(np.abs(qi))
        h = r * dx
        grow = qi > 0
        r_safe = np.where(r > 0.0, r, 1.0)
        c_ = np.where(grow, np.cosh(h), np.cos(h))
        s_over = np.where(r > 0.0, np.where(grow, np.sinh(h), np.sin(h)) / r_safe, dx)
        s_times = np.where(grow, r * np.sinh(h), -r * np.sin(h))
        w, dw = w * c_ + dw * s_over, w * s_times + dw * c_
    return w / dw


@lru_cache(maxsize=32)
def _table(k1: float, k2: float, lam: float, tau: float):
    """(grid of a over [-pi, pi], [M C / max, C / max] on it, steepest |d(M C)/da|)."""
    grid = np.linspace(-math.pi, math.pi, _TABLE_POINTS + 1)
    compliance = _jacobi_compliance(lam, tau, grid)
    compliance = compliance / np.max(compliance)
    both = _moment(grid, k1, k2) * compliance
    both = both / np.max(both)
    both[-1], compliance[-1] = both[0], compliance[0]  # one period exactly
    steepest = float(np.max(np.abs(np.diff(both))) / (grid[1] - grid[0]))
    return grid, np.vstack([both, compliance]), steepest


def _check_scalings(scalings) -> None:
    for name in scalings:
        if name not in SCALINGS:
            raise TubeError('reading.scalings', f'unknown scaling {name!r} (expected one '
                            f'of {", ".join(SCALINGS)})')


# --------------------------------------------------------------------------- the model

@dataclass(frozen=True)
class ReadingModel:
    """How the disk reading follows the elastic distal twist. Validated on construction;
    errors are TubeError naming the ``reading.*`` parameter, one line.

    kind: 'none' (reading = elastic twist), 'prandtl_ishlinskii' or 'moment_friction'.
    thresholds: rad, one per play, >= 0 (moment friction: where its scaling is 1).
    weights: one per play, >= 0.
    linear_weight: w0 >= 0, the weight of the elastic twist itself.
    scalings: moment friction only, one of SCALINGS per play (default: all 'moment').
    contact: moment friction only, the MomentContact the scalings are taken at.

    For 'none' the other fields are checked but not used, so a parameter file can switch a
    calibrated model off by its ``reading.model`` alone.
    """

    kind: str = 'none'
    thresholds: tuple = ()
    weights: tuple = ()
    linear_weight: float = 0.0
    scalings: tuple = ()
    contact: MomentContact | None = None

    def __post_init__(self):
        if self.kind not in READING_KINDS:
            raise TubeError('reading.model', f'unknown model {self.kind!r} (expected one of '
                            f'{", ".join(READING_KINDS)})')
        thresholds = _numbers('reading.thresholds', self.thresholds)
        weights = _numbers('reading.weights', self.weights)
        w0 = _number('reading.linear_weight', self.linear_weight)
        scalings = tuple(_sequence('reading.scalings', self.scalings, 'names'))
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
        _check_scalings(scalings)
        if self.contact is not None and not isinstance(self.contact, MomentContact):
            raise TubeError('reading.contact', f'expected a MomentContact, got '
                            f'{type(self.contact).__name__}')
        object.__setattr__(self, 'thresholds', thresholds)
        object.__setattr__(self, 'weights', weights)
        object.__setattr__(self, 'linear_weight', w0)
        if self.kind == 'moment_friction':
            if not scalings:
                scalings = ('moment',) * len(thresholds)
            if len(scalings) != len(thresholds):
                raise TubeError('reading.scalings', f'{len(scalings)} scalings for '
                                f'{len(thresholds)} thresholds (one per threshold)')
        elif self.kind == 'none':
            pass  # checked above, not used
        elif scalings and set(scalings) != {'constant'}:
            raise TubeError('reading.scalings', 'only moment_friction scales its thresholds')
        else:
            scalings = ()  # constant: the only scaling a play without a contact has
        object.__setattr__(self, 'scalings', scalings)
        if self.kind == 'none':
            return
        if w0 + sum(weights) <= 0.0:
            raise TubeError('reading.weights', 'the linear weight and the weights are all 0: '
                            'the reading would never move')
        if self.kind == 'moment_friction':
            if self.contact is None and set(scalings) - {'constant'}:
                raise TubeError('reading.contact.curvatures', 'missing (moment friction scales '
                                'its thresholds at the distal contact)')
            for r, name in zip(thresholds, scalings):
                steep = self.contact.steepest(name) if name != 'constant' else 0.0
                if r * steep >= 1.0:
                    raise TubeError('reading.thresholds', f'{r:g} rad times the steepest slope '
                                    f'of its {name} scaling, {steep:g}, is not below 1: the '
                                    'play would depend on the step size')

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
        monotone move (moment friction: where every scaling is 1). The saturated loop's
        forward/reverse difference is twice this."""
        return 0.0 if self.kind == 'none' else float(np.dot(self.weights, self.thresholds))

    def threshold_scale(self, elastic_twist) -> np.ndarray:
        """s_i(x) for every play, shape x.shape + (size,): 1 except for moment friction."""
        x = np.asarray(elastic_twist, dtype=float)
        out = np.ones(x.shape + (self.size,))
        if self.kind == 'moment_friction':
            for name in set(self.scalings) - {'constant'}:
                cols = [i for i, s in enumerate(self.scalings) if s == name]
                out[..., cols] = self.contact.scaling(name, x)[..., None]
        return out

    # -- parameters ---------------------------------------------------------------------
    def as_parameters(self) -> dict:
        """ROS parameter values under ``reading.*`` (floats, float and string lists). 'none'
        gives only ``reading.model`` (rcl cannot type an empty array in a parameter file)."""
        out: dict[str, Any] = {'reading.model': self.kind}
        if self.kind == 'none':
            return out
        out['reading.thresholds'] = [float(r) for r in self.thresholds]
        out['reading.weights'] = [float(w) for w in self.weights]
        out['reading.linear_weight'] = float(self.linear_weight)
        if self.kind == 'moment_friction':
            out['reading.scalings'] = list(self.scalings)
            if self.contact is not None:
                out.update(self.contact.as_parameters())
        return out

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], tubes=None,
                        translation: float = 0.0) -> 'ReadingModel':
        """From ROS parameter values named ``reading.*`` (other names are ignored, so a node
        may pass all its parameters). Missing ``reading.model`` means 'none'. Moment
        friction takes each ``reading.contact.*`` value not given (or given as an empty
        list) from ``tubes`` (a TubeSet) at ``translation`` (m)."""
        ours = {k[len(PREFIX):]: v for k, v in values.items()
                if isinstance(k, str) and k.startswith(PREFIX)}
        ours = {k: v for k, v in ours.items() if not _is_empty(v)}
        unknown = sorted(set(ours) - set(_NAMES))
        if unknown:
            raise TubeError(PREFIX + unknown[0], f'unknown reading parameter (expected one of '
                            f'{", ".join(PREFIX + n for n in _NAMES)})')
        kind = ours.get('model', 'none')
        if not isinstance(kind, str):
            raise TubeError('reading.model', f'expected a string, got {kind!r}')
        if kind not in READING_KINDS:
            raise TubeError('reading.model', f'unknown model {kind!r} (expected one of '
                            f'{", ".join(READING_KINDS)})')
        if kind != 'none' and 'thresholds' not in ours and 'linear_weight' not in ours:
            raise TubeError('reading.thresholds', f'missing (reading.model is {kind})')
        scalings = tuple(_sequence('reading.scalings', ours.get('scalings', ()), 'names'))
        _check_scalings(scalings)
        contact = None
        given = {n: ours['contact.' + n] for n in _CONTACT if 'contact.' + n in ours}
        if kind == 'moment_friction' and set(scalings) != {'constant'}:
            if len(given) < len(_CONTACT):
                if tubes is None:
                    missing = next(n for n in _CONTACT if n not in given)
                    raise TubeError('reading.contact.' + missing, 'missing (give it, or the tube '
                                    'set to take the contact from)')
                base = MomentContact.from_tubes(tubes, translation)
                given = {n: given.get(n, getattr(base, n)) for n in _CONTACT}
            contact = MomentContact(**given)
        return cls(kind, ours.get('thresholds', ()), ours.get('weights', ()),
                   ours.get('linear_weight', 0.0), scalings, contact)


# --------------------------------------------------------------------------- the state

@dataclass(frozen=True)
class ReadingState:
    """Where the history stands: the elastic twist (rad) it was last moved to, the predicted
    reading there (rad) and each play's output (rad, in the model's threshold order)."""

    elastic_twist: float
    reading: float
    plays: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, 'elastic_twist', _number('state.elastic_twist', self.elastic_twist))
        object.__setattr__(self, 'reading', _number('state.reading', self.reading))
        object.__setattr__(self, 'plays', _numbers('state.plays', self.plays))

    @property
    def offset(self) -> float:
        """reading - elastic twist, rad."""
        return self.reading - self.elastic_twist


def _check_state(model: ReadingModel, state: ReadingState) -> None:
    if not isinstance(model, ReadingModel):
        raise TubeError('model', f'expected a ReadingModel, got {type(model).__name__}')
    if not isinstance(state, ReadingState):
        raise TubeError('state', f'expected a ReadingState, got {type(state).__name__}')
    if len(state.plays) != model.size:
        raise TubeError('state', f'has {len(state.plays)} plays, the model {model.size}')


def _reading(model: ReadingModel, plays: np.ndarray, x: float) -> float:
    """y = w0 x + sum w_i p_i, written as gain x + sum w_i (p_i - x) so that centred plays
    give gain * x bit for bit."""
    if model.kind == 'none':
        return float(x)
    return float(model.gain * x + np.dot(np.asarray(model.weights), plays - x))


def _bounds(model: ReadingModel, x):
    """(lower, upper) bounds of every play at elastic twist(s) x: x -+ r_i s_i(x)."""
    x = np.asarray(x, dtype=float)
    half = model.threshold_scale(x) * np.asarray(model.thresholds)
    return x[..., None] - half, x[..., None] + half


def _elastic(value, name: str = 'elastic_twist') -> float:
    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.item()
    return _number(name, value)


def relaxed_state(model: ReadingModel, elastic_twist: float) -> ReadingState:
    """Every play centred on the elastic twist x (rad), as a reset rig starts: the reading is
    gain * x (x itself when the weights sum to 1, as a plant-like operator's do)."""
    if not isinstance(model, ReadingModel):
        raise TubeError('model', f'expected a ReadingModel, got {type(model).__name__}')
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
    (the reading at every sample, rad; the final state). The same numbers as calling
    ``advance`` once per sample."""
    _check_state(model, state)
    path = np.asarray(elastic_path, dtype=float).ravel()
    if not np.all(np.isfinite(path)):
        raise TubeError('elastic_path', 'must be finite')
    if path.size == 0:
        return np.empty(0), state
    if model.kind == 'none':
        return path.copy(), ReadingState(float(path[-1]), float(path[-1]), ())
    plays = _plays_along(model, np.asarray(state.plays, dtype=float), path)
    readings = model.gain * path + (plays - path[:, None]) @ np.asarray(model.weights)
    # Each reading through the scalar formula would be slow; the last one is, so the final
    # state equals advance()'s bit for bit.
    final = ReadingState(float(path[-1]), _reading(model, plays[-1], float(path[-1])),
                         tuple(plays[-1].tolist()))
    readings[-1] = final.reading
    return readings, final


def _plays_along(model: ReadingModel, plays: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Every play's output at every sample of ``path``, shape (len(path), size)."""
    lo, hi = _bounds(model, path)
    out = np.empty(lo.shape)
    p = plays.astype(float).copy()
    # Sequential along the path (a play's memory), vectorised over the plays.
    for t in range(path.size):
        np.maximum(p, lo[t], out=p)
        np.minimum(p, hi[t], out=p)
        out[t] = p
    return out


# --------------------------------------------------------------------------- inverse and slope

def reading_slope(model: ReadingModel, state: ReadingState, direction: float) -> float:
    """d reading / d elastic twist for a small move from ``state`` in ``direction`` (> 0:
    increasing twist, < 0: decreasing): the linear weight plus the weights of the plays that
    move with it (moment friction: times 1 -+ r_i ds_i/dx). 0 while every play sticks and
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
    follow = np.ones(model.size)
    if model.kind == 'moment_friction':
        for i, name in enumerate(model.scalings):
            if name != 'constant':
                follow[i] = 1.0 - s * model.thresholds[i] * model.contact.scaling_slope(name, x, s)
    return float(model.linear_weight + np.sum(np.asarray(model.weights) * follow * engaged))


def elastic_for_reading(model: ReadingModel, state: ReadingState, target_reading: float) -> float:
    """The elastic twist (rad) at which a monotone move from ``state`` makes the reading
    ``target_reading`` (rad): the inverse used by control. Exact (piecewise linear) for
    Prandtl-Ishlinskii, a bracketed monotone root for moment friction. Where the reading
    sticks (every play inside its bounds and no linear weight) it is the nearest twist: the
    current one for the current reading, otherwise the first one that reaches the target."""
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
    piecewise linear with slopes that only grow; solve on the segment holding the target."""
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
        lo, hi = _bounds(model, x)
        return _reading(model, np.minimum(np.maximum(p, lo), hi), x) - target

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
