"""What the disk reads: a history-dependent model on top of the elastic distal twist.

The elastic model (``solve``, ``sweep``) gives the distal twist x of the frictionless tubes.
The disk shows a reading y that also depends on the path the twist took: friction at the
distal contact and NiTi hysteresis hold the pointer back in the direction of travel. The
history is that of the ELASTIC distal twist x, not of the input psi, because the friction
that causes it sits at the distal contact, where the tubes' relative twist is x: whatever
moves x (rotation, translation, a snap between branches) moves the history with it.
Derivation: docs/model.md §12.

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

The distal contact and its scalings are in reading_contact.py, the slope and the inverse
control uses in reading_inverse.py, the fit to recorded readings in reading_fit.py. All
angles in rad, curvatures in 1/m. Pure functions on frozen dataclasses; no ROS.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..mechanics import TubeError, finite_number, finite_numbers, listed
from .contact import SCALINGS, MomentContact, check_scalings

__all__ = ['READING_KINDS', 'SCALINGS', 'MomentContact', 'ReadingModel', 'ReadingState',
           'relaxed_state', 'advance', 'readings_along']

READING_KINDS = ('none', 'prandtl_ishlinskii', 'moment_friction')
PREFIX = 'reading.'
_CONTACT = ('curvatures', 'phase', 'stability_number', 'transmission_number')
_NAMES = ('model', 'thresholds', 'weights', 'linear_weight', 'scalings') + \
    tuple('contact.' + n for n in _CONTACT)


def _is_empty(value: Any) -> bool:
    return not isinstance(value, (str, bytes)) and hasattr(value, '__len__') and len(value) == 0


# --------------------------------------------------------------------------- the model

@dataclass(frozen=True)
class ReadingModel:
    """How the disk reading follows the elastic distal twist (docs/model.md §12).

    Validated on construction. For ``'none'`` the other fields are checked but not used, so
    a parameter file can switch a calibrated model off by its ``reading.model`` alone.

    Parameters
    ----------
    kind : {'none', 'prandtl_ishlinskii', 'moment_friction'}, optional
        'none': the reading is the elastic twist; default.
    thresholds : tuple of float, optional
        rad, one per play, >= 0 (moment friction: where its scaling is 1).
    weights : tuple of float, optional
        One per play, >= 0 (dimensionless).
    linear_weight : float, optional
        w0 >= 0, the weight of the elastic twist itself.
    scalings : tuple of str, optional
        Moment friction only: one of SCALINGS per play (default: all 'moment').
    contact : MomentContact, optional
        Moment friction only: the distal contact the scalings are taken at.

    Raises
    ------
    TubeError
        Naming the ``reading.*`` parameter, one line.

    Examples
    --------
    >>> model = ReadingModel('prandtl_ishlinskii', thresholds=(0.05, 0.1), weights=(0.5, 0.5))
    >>> state = relaxed_state(model, 0.0)
    >>> advance(model, state, 0.3).reading                  # rad, below 0.3 on the rising branch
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
        thresholds = finite_numbers('reading.thresholds', self.thresholds)
        weights = finite_numbers('reading.weights', self.weights)
        w0 = finite_number('reading.linear_weight', self.linear_weight)
        scalings = tuple(listed('reading.scalings', self.scalings, 'names'))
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
        check_scalings(scalings)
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
        forward/reverse difference is twice this.
        """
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
        gives only ``reading.model`` (rcl cannot type an empty array in a parameter file).
        """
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
        list) from ``tubes`` (a TubeSet) at ``translation`` (m).
        """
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
        scalings = tuple(listed('reading.scalings', ours.get('scalings', ()), 'names'))
        check_scalings(scalings)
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
    reading there (rad) and each play's output (rad, in the model's threshold order).
    """

    elastic_twist: float
    reading: float
    plays: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, 'elastic_twist', finite_number('state.elastic_twist', self.elastic_twist))
        object.__setattr__(self, 'reading', finite_number('state.reading', self.reading))
        object.__setattr__(self, 'plays', finite_numbers('state.plays', self.plays))

    @property
    def offset(self) -> float:
        """reading - elastic twist, rad."""
        return self.reading - self.elastic_twist


def check_state(model: ReadingModel, state: ReadingState) -> None:
    if not isinstance(model, ReadingModel):
        raise TubeError('model', f'expected a ReadingModel, got {type(model).__name__}')
    if not isinstance(state, ReadingState):
        raise TubeError('state', f'expected a ReadingState, got {type(state).__name__}')
    if len(state.plays) != model.size:
        raise TubeError('state', f'has {len(state.plays)} plays, the model {model.size}')


def reading_of(model: ReadingModel, plays: np.ndarray, x: float) -> float:
    """y = w0 x + sum w_i p_i, written as gain x + sum w_i (p_i - x) so that centred plays
    give gain * x bit for bit.
    """
    if model.kind == 'none':
        return float(x)
    return float(model.gain * x + np.dot(np.asarray(model.weights), plays - x))


def play_bounds(model: ReadingModel, x):
    """(lower, upper) bounds of every play at elastic twist(s) x: x -+ r_i s_i(x)."""
    x = np.asarray(x, dtype=float)
    half = model.threshold_scale(x) * np.asarray(model.thresholds)
    return x[..., None] - half, x[..., None] + half


def _elastic(value, name: str = 'elastic_twist') -> float:
    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.item()
    return finite_number(name, value)


def relaxed_state(model: ReadingModel, elastic_twist: float) -> ReadingState:
    """The state of a reset rig: every play centred on the elastic twist.

    Parameters
    ----------
    model : ReadingModel
    elastic_twist : float
        x (rad), the elastic distal twist where the rig was reset (``Solution.distal_twist``).

    Returns
    -------
    ReadingState
        Its reading is gain * x (x itself when the weights sum to 1, as a plant-like
        operator's do).

    Raises
    ------
    TubeError
        If ``model`` is not a ReadingModel or x is not a finite number.

    Examples
    --------
    >>> state = relaxed_state(model, sol.distal_twist)
    """
    if not isinstance(model, ReadingModel):
        raise TubeError('model', f'expected a ReadingModel, got {type(model).__name__}')
    x = _elastic(elastic_twist)
    plays = np.full(model.size, x)
    return ReadingState(x, reading_of(model, plays, x), tuple(plays.tolist()))


def advance(model: ReadingModel, state: ReadingState, elastic_twist: float) -> ReadingState:
    """The state after the elastic twist moves monotonically to ``elastic_twist``.

    Rate-independent: once per step at any step size gives the same result.

    Parameters
    ----------
    model : ReadingModel
    state : ReadingState
        The state before the move (of this model).
    elastic_twist : float
        rad, where the move from ``state.elastic_twist`` ends.

    Returns
    -------
    ReadingState
        ``.reading`` (rad) is what the disk reads there.

    Raises
    ------
    TubeError
        A state of another model, or a twist that is not a finite number.

    Examples
    --------
    >>> state = advance(model, state, later.distal_twist)
    >>> state.reading
    """
    check_state(model, state)
    x = _elastic(elastic_twist)
    if model.kind == 'none':
        return ReadingState(x, x, ())
    lo, hi = play_bounds(model, x)
    plays = np.minimum(np.maximum(np.asarray(state.plays, dtype=float), lo), hi)
    return ReadingState(x, reading_of(model, plays, x), tuple(plays.tolist()))


def readings_along(model: ReadingModel, state: ReadingState, elastic_path) -> tuple[np.ndarray, ReadingState]:
    """Advance through a path of elastic twists, each step a monotone move.

    Parameters
    ----------
    model : ReadingModel
    state : ReadingState
        The state before the path's first sample.
    elastic_path : array_like
        rad, the elastic twist at each sample, in order (e.g. ``Sweep.distal_twist``).

    Returns
    -------
    readings : numpy.ndarray
        (N,) rad, the reading at every sample: the same numbers as ``advance`` once per
        sample.
    state : ReadingState
        After the last sample (equal to ``advance``'s bit for bit).

    Raises
    ------
    TubeError
        A path that is not finite, or a state of another model.

    Examples
    --------
    >>> readings, end = readings_along(model, relaxed_state(model, path[0]), path)
    """
    check_state(model, state)
    path = np.asarray(elastic_path, dtype=float).ravel()
    if not np.all(np.isfinite(path)):
        raise TubeError('elastic_path', 'must be finite')
    if path.size == 0:
        return np.empty(0), state
    if model.kind == 'none':
        return path.copy(), ReadingState(float(path[-1]), float(path[-1]), ())
    plays = plays_along(model, np.asarray(state.plays, dtype=float), path)
    readings = model.gain * path + (plays - path[:, None]) @ np.asarray(model.weights)
    # Each reading through the scalar formula would be slow; the last one is, so the final
    # state equals advance()'s bit for bit.
    final = ReadingState(float(path[-1]), reading_of(model, plays[-1], float(path[-1])),
                         tuple(plays[-1].tolist()))
    readings[-1] = final.reading
    return readings, final


def plays_along(model: ReadingModel, plays: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Every play's output at every sample of ``path``, shape (len(path), size)."""
    lo, hi = play_bounds(model, path)
    out = np.empty(lo.shape)
    p = plays.astype(float).copy()
    # Sequential along the path (a play's memory), vectorised over the plays.
    for t in range(path.size):
        np.maximum(p, lo[t], out=p)
        np.minimum(p, hi[t], out=p)
        out[t] = p
    return out
