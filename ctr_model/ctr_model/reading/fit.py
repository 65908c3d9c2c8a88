"""Fitting a reading model to recorded disk readings (pure numpy/scipy, no ROS).

Once the thresholds are fixed, both forms are linear in the weights: the reading is
w0 x + sum_i w_i p_i, and the play outputs p_i along the recorded path are known columns.
So the weights are a non-negative least-squares problem (``scipy.optimize.nnls``) on the
play basis built along the elastic path in protocol order, from a relaxed first sample
(and relaxed again where another run starts, ``relaxed_at``: runs may be combined).
The elastic model's shear-modulus scale enters nonlinearly (it moves the path itself);
``fit_with_shear_modulus_scale`` wraps the NNLS in a 1-D search over it.

Uncertainties are standard (one sigma), from the active set (weights > 0; those at the
bound 0 get none) as in a linear fit: cov = f^2 s^2 (J^T J)^-1, s^2 = sum(r^2) / (n - p),
J the active columns (plus d reading / d scale in the joint fit), inflated by
f = sqrt((1 + rho) / (1 - rho)) >= 1 for the lag-1 serial correlation rho of the residuals
(stick-slip and the disk's scale make neighbouring residuals alike), as
``ctr_rig_driver.calibrate`` does. Single weights of a dense threshold grid are strongly
correlated; the gain and the saturated lag (linear combinations) are the meaningful ones.
Angles in rad.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Callable

import numpy as np
from scipy.optimize import minimize_scalar, nnls

from ..mechanics import TubeError
from .contact import SCALINGS, MomentContact
from .model import ReadingModel, plays_along, relaxed_state

__all__ = ['ReadingFit', 'default_thresholds', 'fit_prandtl_ishlinskii', 'fit_moment_friction',
           'fit_with_shear_modulus_scale', 'serial_inflation', 'DEFAULT_ELEMENTS']

DEFAULT_ELEMENTS = 14
# The default thresholds reach this many times the largest |reading - elastic twist|. A
# uniform spread of thresholds up to r_max trails by about r_max / 2 once saturated, so
# twice the largest offset covers the loop; the margin covers an offset partly from
# noise or a loop not yet saturated in the recording.
THRESHOLD_REACH = 2.5


@dataclass(frozen=True)
class ReadingFit:
    """A fitted reading model with its statistics. Angles in rad.

    model: the fitted ReadingModel.
    linear_weight_uncertainty, weight_uncertainties: standard uncertainties (NaN for a
        weight at its bound 0: not estimated).
    gain (w0 + sum w) and saturated_lag (sum w_i r_i, rad) with their uncertainties.
    shear_modulus_scale and its uncertainty: the elastic scale if it was fitted (else None).
    rms, max_abs: reading - fitted model over the fitted samples; rms_elastic,
    max_abs_elastic: reading - elastic twist (the 'none' model), same samples.
    residual_autocorrelation: lag-1 correlation of the residuals (clipped to [0, 0.99]);
    uncertainty_inflation: sqrt((1 + rho) / (1 - rho)).
    samples: fitted (finite) readings; active: weights (linear included) above 0.
    """

    model: ReadingModel
    linear_weight_uncertainty: float
    weight_uncertainties: tuple
    gain: float
    gain_uncertainty: float
    saturated_lag: float
    saturated_lag_uncertainty: float
    rms: float
    max_abs: float
    rms_elastic: float
    max_abs_elastic: float
    residual_autocorrelation: float
    uncertainty_inflation: float
    samples: int
    active: int
    shear_modulus_scale: float | None = None
    shear_modulus_scale_uncertainty: float | None = None

    def as_dict(self) -> dict:
        """JSON-friendly values: the model as its ``reading.*`` parameters plus the statistics."""
        out = asdict(self)
        out['model'] = self.model.as_parameters()
        out['weight_uncertainties'] = list(self.weight_uncertainties)
        return out


def _arrays(elastic_path, readings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = np.asarray(elastic_path, dtype=float).ravel()
    y = np.asarray(readings, dtype=float).ravel()
    if x.shape != y.shape:
        raise TubeError('readings', f'{y.size} readings for {x.size} elastic twists')
    if not np.all(np.isfinite(x)):
        raise TubeError('elastic_path', 'must be finite')
    keep = np.isfinite(y)
    return x, y, keep


def default_thresholds(elastic_path, readings, elements: int = DEFAULT_ELEMENTS) -> tuple:
    """``elements`` thresholds (rad) evenly spaced over (0, r_max], r_max = THRESHOLD_REACH
    times the largest |reading - elastic twist| (no threshold 0: that play is the linear term).
    """
    x, y, keep = _arrays(elastic_path, readings)
    if isinstance(elements, bool) or not isinstance(elements, (int, np.integer)) or elements < 1:
        raise TubeError('elements', f'expected an integer >= 1, got {elements!r}')
    if not np.any(keep):
        raise TubeError('readings', 'no finite readings')
    reach = THRESHOLD_REACH * float(np.max(np.abs(y[keep] - x[keep])))
    if reach <= 0.0:
        raise TubeError('readings', 'equal to the elastic twist everywhere: no hysteresis '
                        'to fit (use reading.model none)')
    return tuple((reach * np.arange(1, elements + 1) / elements).tolist())


def _runs(relaxed_at, count: int) -> tuple[int, ...]:
    starts = [0] if relaxed_at is None else list(relaxed_at)
    ok = all(isinstance(i, (int, np.integer)) and not isinstance(i, bool) for i in starts)
    if not ok or not starts or starts[0] != 0 or any(b <= a for a, b in zip(starts, starts[1:])) \
            or starts[-1] >= count:
        raise TubeError('relaxed_at', f'expected increasing sample indices from 0, below '
                        f'{count}, got {list(starts) if ok else relaxed_at!r}')
    return tuple(int(i) for i in starts) + (count,)


def _design(model: ReadingModel, x: np.ndarray, runs: tuple) -> np.ndarray:
    """Columns [x, p_1, ..., p_n] along the path, relaxed at the start of each run."""
    plays = np.concatenate([
        plays_along(model, np.asarray(relaxed_state(model, x[a]).plays), x[a:b])
        for a, b in zip(runs[:-1], runs[1:])])
    return np.column_stack([x, plays])


def serial_inflation(r: np.ndarray) -> tuple[float, float]:
    """(rho, f) for residuals r in recorded order: rho their lag-1 serial correlation, clipped
    to [0, 0.99], and f = sqrt((1 + rho) / (1 - rho)) >= 1, the AR(1) factor by which the
    uncertainties of a least-squares fit grow when neighbouring residuals are alike (n
    readings then carry fewer than n independent errors). The one rule for every fit here
    and in the rig's calibration.
    """
    rho = float(np.corrcoef(r[:-1], r[1:])[0, 1]) if r.size > 3 and np.std(r) > 0 else 0.0
    rho = min(max(rho if math.isfinite(rho) else 0.0, 0.0), 0.99)
    return rho, math.sqrt((1.0 + rho) / (1.0 - rho))


def _solve(template: ReadingModel, x, y, keep, runs):
    """NNLS weights of ``template``'s plays on the path; returns (coefficients, design)."""
    a = _design(template, x, runs)
    coef, _ = nnls(a[keep], y[keep], maxiter=50 * a.shape[1])
    return coef, a


def _result(template: ReadingModel, x, y, keep, coef, a, extra_column=None,
            scale=None) -> ReadingFit:
    model = replace(template, linear_weight=float(coef[0]), weights=tuple(coef[1:].tolist()))
    residual = (y - a @ coef)[keep]
    n = int(keep.sum())
    active = coef > 0.0
    columns = a[keep][:, active]
    if extra_column is not None:
        columns = np.column_stack([extra_column[keep], columns])
    p = columns.shape[1]
    s2 = float(residual @ residual) / max(n - p, 1)
    rho, inflation = serial_inflation(residual)
    cov = np.linalg.pinv(columns.T @ columns) * s2 * inflation ** 2
    offset = 1 if extra_column is not None else 0
    full = np.full((coef.size, coef.size), np.nan)  # covariance of all coefficients, NaN off the active set
    idx = np.flatnonzero(active)
    full[np.ix_(idx, idx)] = cov[offset:, offset:]
    sd = np.sqrt(np.maximum(np.diag(full), 0.0))
    sd[~active] = np.nan

    def combo(c):
        c = np.asarray(c, dtype=float)[idx]
        sub = full[np.ix_(idx, idx)]
        return float(math.sqrt(max(c @ sub @ c, 0.0))) if idx.size else 0.0

    gain_c = np.ones(coef.size)
    lag_c = np.concatenate([[0.0], model.thresholds])
    elastic = (y - x)[keep]
    scale_sd = None
    if extra_column is not None:
        scale_sd = float(math.sqrt(max(cov[0, 0], 0.0)))
    return ReadingFit(
        model=model,
        linear_weight_uncertainty=float(sd[0]),
        weight_uncertainties=tuple(sd[1:].tolist()),
        gain=model.gain, gain_uncertainty=combo(gain_c),
        saturated_lag=model.saturated_lag, saturated_lag_uncertainty=combo(lag_c),
        rms=float(np.sqrt(np.mean(residual ** 2))), max_abs=float(np.max(np.abs(residual))),
        rms_elastic=float(np.sqrt(np.mean(elastic ** 2))),
        max_abs_elastic=float(np.max(np.abs(elastic))),
        residual_autocorrelation=rho, uncertainty_inflation=inflation,
        samples=n, active=int(active.sum()),
        shear_modulus_scale=scale, shear_modulus_scale_uncertainty=scale_sd)


def _template(kind: str, thresholds, scalings=(), contact=None) -> ReadingModel:
    """Unit weights, only to build the basis; the thresholds and the contact are checked here.
    Moment friction repeats the thresholds once per scaling.
    """
    thresholds = tuple(thresholds)
    if kind == 'moment_friction':
        scalings = tuple(scalings)
        if not scalings:
            raise TubeError('scalings', 'none given (expected some of ' + ', '.join(SCALINGS) + ')')
        names = tuple(name for name in scalings for _ in thresholds)
        thresholds = thresholds * len(scalings)
        return ReadingModel(kind, thresholds, (1.0,) * len(thresholds), 1.0, names, contact)
    return ReadingModel(kind, thresholds, (1.0,) * len(thresholds), 1.0)


def _fit(template: ReadingModel, elastic_path, readings, relaxed_at) -> ReadingFit:
    x, y, keep = _arrays(elastic_path, readings)
    runs = _runs(relaxed_at, x.size)
    if keep.sum() < template.size + 2:
        raise TubeError('readings', f'{int(keep.sum())} finite readings for '
                        f'{template.size + 1} weights')
    coef, a = _solve(template, x, y, keep, runs)
    if not np.any(coef > 0.0):
        raise TubeError('readings', 'every fitted weight is 0: the readings do not follow '
                        'the elastic twist')
    return _result(template, x, y, keep, coef, a)


def fit_prandtl_ishlinskii(elastic_path, readings, thresholds=None,
                           elements: int = DEFAULT_ELEMENTS, relaxed_at=None) -> ReadingFit:
    """Fit a Prandtl-Ishlinskii reading model by NNLS.

    elastic_path: elastic distal twist (rad) at each recorded step, in protocol order; the
        first sample is taken as relaxed (a reset rig).
    readings: the disk readings (rad) at those steps; NaN ones are left out of the fit but
        the path still passes through them.
    thresholds: rad; default ``default_thresholds(elastic_path, readings, elements)``.
    relaxed_at: sample indices where a run starts from a relaxed (reset) rig, to fit
        several runs laid end to end; default (0,): one run.
    """
    if thresholds is None:
        thresholds = default_thresholds(elastic_path, readings, elements)
    return _fit(_template('prandtl_ishlinskii', thresholds), elastic_path, readings, relaxed_at)


def fit_moment_friction(elastic_path, readings, contact: MomentContact, scalings=SCALINGS,
                        thresholds=None, elements: int = DEFAULT_ELEMENTS,
                        relaxed_at=None) -> ReadingFit:
    """Fit a moment-friction reading model by NNLS; as ``fit_prandtl_ishlinskii``, at the
    distal ``contact`` (``MomentContact.from_tubes``). Every threshold (rad, where its
    scaling is 1) is tried with every scaling in ``scalings``; NNLS keeps what the readings
    need (the default offers the Jacobi-compliance, lumped-compliance and constant forms).
    """
    if thresholds is None:
        thresholds = default_thresholds(elastic_path, readings, elements)
    return _fit(_template('moment_friction', thresholds, scalings, contact), elastic_path,
                readings, relaxed_at)


def fit_with_shear_modulus_scale(elastic_path_for: Callable[[float], np.ndarray], readings,
                                 kind: str = 'prandtl_ishlinskii', scale_bounds=(0.5, 2.0),
                                 thresholds=None, elements: int = DEFAULT_ELEMENTS,
                                 contact=None, scalings=SCALINGS, relaxed_at=None,
                                 xtol: float = 1e-5) -> ReadingFit:
    """Fit the elastic model's shear-modulus scale and the reading model together.

    elastic_path_for(scale) -> the elastic distal twist (rad) along the recorded inputs with
    both shear moduli multiplied by ``scale`` (e.g. ``sweep`` on scaled tubes). The weights
    are NNLS at each scale; the scale minimises the residual sum of squares within
    ``scale_bounds``: a coarse log grid, then a bounded Brent search around its best point.
    Default thresholds come from the path at the geometric middle of the bounds and stay
    fixed during the search (so the objective is continuous). Moment friction needs
    ``contact``: a MomentContact, or a callable scale -> MomentContact (the compliance's
    shape depends on the shear modulus). The scale's uncertainty comes
    from the joint Jacobian (d reading / d scale by central differences, weights held).
    """
    if kind not in ('prandtl_ishlinskii', 'moment_friction'):
        raise TubeError('reading.model', f'cannot fit {kind!r} (expected prandtl_ishlinskii '
                        'or moment_friction)')
    low, high = (float(b) for b in scale_bounds)
    if not (0.0 < low < high and math.isfinite(high)):
        raise TubeError('scale_bounds', f'expected 0 < lower < upper, got {list(scale_bounds)}')
    y = np.asarray(readings, dtype=float).ravel()
    runs = _runs(relaxed_at, y.size)
    cache: dict[float, np.ndarray] = {}

    def path(scale: float) -> np.ndarray:
        if scale not in cache:
            cache[scale] = np.asarray(elastic_path_for(float(scale)), dtype=float).ravel()
        return cache[scale]

    middle = math.sqrt(low * high)
    if thresholds is None:
        thresholds = default_thresholds(path(middle), y, elements)
    def template(scale: float) -> ReadingModel:
        at = contact(scale) if callable(contact) else contact
        return _template(kind, thresholds, scalings, at)

    def sse(scale: float) -> float:
        x, yy, keep = _arrays(path(scale), y)
        coef, a = _solve(template(scale), x, yy, keep, runs)
        r = (yy - a @ coef)[keep]
        return float(r @ r)

    grid = np.geomspace(low, high, 13)
    values = [sse(s) for s in grid]
    best = int(np.argmin(values))
    lo_s, hi_s = grid[max(best - 1, 0)], grid[min(best + 1, grid.size - 1)]
    found = minimize_scalar(sse, bounds=(lo_s, hi_s), method='bounded',
                            options={'xatol': xtol * middle})
    scale = float(found.x) if found.fun <= values[best] else float(grid[best])
    x, yy, keep = _arrays(path(scale), y)
    coef, a = _solve(template(scale), x, yy, keep, runs)
    if not np.any(coef > 0.0):
        raise TubeError('readings', 'every fitted weight is 0: the readings do not follow '
                        'the elastic twist')
    h = 1e-4 * scale
    # d reading / d scale with the weights held: the path moves, and so may the contact.
    up = _design(template(scale + h), path(scale + h), runs) @ coef
    down = _design(template(scale - h), path(scale - h), runs) @ coef
    return _result(template(scale), x, yy, keep, coef, a, extra_column=(up - down) / (2.0 * h),
                   scale=scale)
