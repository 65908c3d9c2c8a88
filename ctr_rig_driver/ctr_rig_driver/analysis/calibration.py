"""Least-squares calibration of the model's effective parameters against recorded readings.

Measurement model (angles in rad)::

    reading_i = twist(input_i; G scale) - h   (forward, increasing input)
    reading_i = twist(input_i; G scale) + h   (reverse)

``twist`` is the mechanics core's distal twist (``ctr_model.mechanics.sweep``, inputs in
protocol order so a branch is followed as the rig follows it; under a tip load or for N
tubes the general path along the same order, ``elastic.twist_path``) with the shear modulus
of every tube multiplied by the scale; ``h`` is the hysteresis half-width, so the loop width
(largest forward/reverse difference of a saturated loop) is ``2 h``.

Uncertainties are standard uncertainties (one sigma) from the Jacobian at the optimum and
the residual variance: cov = f^2 s^2 (J^T J)^-1, s^2 = sum(r^2) / (n - 2), where
f = sqrt((1 + rho) / (1 - rho)) >= 1 accounts for the lag-1 serial correlation rho of the
residuals (stick-slip noise and the loop's rounded corners are correlated along the sweep,
so n readings carry fewer than n independent errors). With only the 1 degree scale as
error (hysteresis and noise off) the quantization errors are deterministic, not random,
and the scale can sit a few of these sigmas from the truth.

Usable offline (no rclpy)::

    from ctr_rig_driver.analysis.calibration import fit
    result = fit(tubes, inputs, directions, readings)
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from typing import Iterable

import numpy as np
from scipy.optimize import least_squares

from ctr_model.mechanics import TubeSet, sweep
from ctr_model.reading import serial_inflation

from ..elastic import twist_path, with_shear_modulus_scale
from ..rig import DEGREE

__all__ = ['CalibrationResult', 'model_twist', 'unloaded', 'fit', 'calibrate_steps']


@dataclass(frozen=True)
class CalibrationResult:
    """A fit's outcome. Angles in rad unless the name says deg."""

    shear_modulus_scale: float
    shear_modulus_scale_uncertainty: float
    hysteresis_half_width: float
    hysteresis_half_width_uncertainty: float
    correlation: float
    """Correlation coefficient of the two estimates."""
    residual_autocorrelation: float
    """Lag-1 correlation of the residuals in protocol order (clipped to [0, 0.99])."""
    uncertainty_inflation: float
    """sqrt((1 + rho) / (1 - rho)): the factor applied to the i.i.d. uncertainties."""
    rms_before: float
    """RMS of reading - model with scale 1 and no hysteresis (the model as configured)."""
    max_before: float
    rms_after: float
    max_after: float
    samples: int
    translation: float
    converged: bool
    message: str

    @property
    def loop_width(self) -> float:
        """2 h, rad."""
        return 2.0 * self.hysteresis_half_width

    def as_dict(self) -> dict:
        """JSON-friendly: the fitted values plus degree versions of the angles."""
        out = asdict(self)
        for name in ('hysteresis_half_width', 'hysteresis_half_width_uncertainty',
                     'rms_before', 'max_before', 'rms_after', 'max_after'):
            out[name + '_deg'] = math.degrees(out.pop(name))
        out['loop_width_deg'] = math.degrees(self.loop_width)
        out['model'] = 'reading = twist(input; G scale) -/+ h (forward/reverse)'
        return out

    def describe(self) -> str:
        """Two lines for a terminal."""
        return (f'shear modulus scale {self.shear_modulus_scale:.4f} '
                f'+/- {self.shear_modulus_scale_uncertainty:.4f}, hysteresis half-width '
                f'{math.degrees(self.hysteresis_half_width):.2f} '
                f'+/- {math.degrees(self.hysteresis_half_width_uncertainty):.2f} deg\n'
                f'RMS error {math.degrees(self.rms_before):.2f} deg before, '
                f'{math.degrees(self.rms_after):.2f} deg after ({self.samples} readings)')


def model_twist(tubes, inputs: Iterable[float], translation: float = 0.0,
                scale: float = 1.0, load=None) -> np.ndarray:
    """The core's distal twist (rad) for ``inputs`` (rad, in the order given), with every
    tube's shear modulus scaled by ``scale``, under ``load`` (``elastic.Load``, one per
    input, or None: no load). Two unloaded tubes: the exact sweep; otherwise the general
    path followed input by input (``elastic.twist_path``).
    """
    inputs = np.asarray(list(inputs) if not isinstance(inputs, np.ndarray) else inputs, float)
    scaled = with_shear_modulus_scale(tubes, scale)
    if isinstance(tubes, TubeSet) and unloaded(load):
        return np.asarray(sweep(scaled, inputs, translation).distal_twist)
    return twist_path(scaled, inputs, translation, load)


def unloaded(load) -> bool:
    """Whether ``load`` (a Load, a list of them or None) is no load at all."""
    if load is None:
        return True
    if isinstance(load, (list, tuple)):
        return all(x is None or x.zero for x in load)
    return load.zero


def fit(tubes, inputs, directions, readings, translation: float = 0.0,
        scale_bounds: tuple[float, float] = (0.2, 5.0), load=None) -> CalibrationResult:
    """Fit the shear-modulus scale and the hysteresis half-width to readings.

    Args:
        tubes: The model's tubes (as configured; scale 1 is the model as it stands).
        inputs: (n,) input rotations, rad, in protocol order.
        directions: (n,) +1 forward (increasing input), -1 reverse.
        readings: (n,) disk readings, rad; NaN entries are left out.
        translation: inner tube translation, m.
        load: the run's load (``elastic.Load``, one per input, or None), as ``model_twist``.
    """
    x = np.asarray(inputs, float)
    d = np.asarray(directions, float)
    y = np.asarray(readings, float)
    if not (x.shape == d.shape == y.shape):
        raise ValueError('inputs, directions, readings: expected arrays of the same length')
    keep = np.isfinite(y) & np.isfinite(x)
    if keep.sum() < 3:
        raise ValueError(f'readings: need at least 3 finite readings to fit 2 parameters, '
                         f'got {int(keep.sum())}')

    def residual(p):
        twist = model_twist(tubes, x, translation, p[0], load)
        return (y - (twist - d * p[1]))[keep]

    def jacobian(p):
        # d r / d scale by central differences (the twist is smooth in the scale);
        # d r / d h = direction, exactly.
        step = 1e-4 * max(1.0, abs(p[0]))
        up = model_twist(tubes, x, translation, p[0] + step, load)
        down = model_twist(tubes, x, translation, p[0] - step, load)
        return np.column_stack([-(up - down)[keep] / (2.0 * step), d[keep]])

    before = residual(np.array([1.0, 0.0]))
    h0 = float(np.mean(-d[keep] * before))  # the offset alone, as a start
    result = least_squares(residual, x0=np.array([1.0, h0]), jac=jacobian,
                           bounds=([scale_bounds[0], -math.pi], [scale_bounds[1], math.pi]),
                           x_scale=np.array([0.1, DEGREE]), method='trf')
    r = result.fun
    n, p = r.size, 2
    dof = max(n - p, 1)
    s2 = float(r @ r) / dof
    jac = jacobian(result.x)
    # Serial correlation: friction noise and the hysteresis loop's rounded corners make
    # neighbouring residuals alike: the AR(1) inflation of every fit (ctr_model.reading).
    rho, inflation = serial_inflation(r)
    try:
        cov = np.linalg.inv(jac.T @ jac) * s2 * inflation ** 2
        u = np.sqrt(np.maximum(np.diag(cov), 0.0))
        corr = float(cov[0, 1] / (u[0] * u[1])) if u[0] > 0 and u[1] > 0 else 0.0
    except np.linalg.LinAlgError:
        u = np.array([math.inf, math.inf])
        corr = float('nan')
    return CalibrationResult(
        shear_modulus_scale=float(result.x[0]),
        shear_modulus_scale_uncertainty=float(u[0]),
        hysteresis_half_width=float(result.x[1]),
        hysteresis_half_width_uncertainty=float(u[1]),
        correlation=corr,
        residual_autocorrelation=rho,
        uncertainty_inflation=inflation,
        rms_before=float(np.sqrt(np.mean(before ** 2))),
        max_before=float(np.max(np.abs(before))),
        rms_after=float(np.sqrt(np.mean(r ** 2))),
        max_after=float(np.max(np.abs(r))),
        samples=int(n),
        translation=float(translation),
        converged=bool(result.success),
        message=str(result.message),
    )


def calibrate_steps(steps, tubes) -> CalibrationResult:
    """Fit the shear-modulus scale and hysteresis half-width to the settled steps of an
    analysis (``steps.Steps``), under the load of each (a loaded run: the loaded model);
    ValueError with fewer than 3.
    """
    sel = steps.settled
    if sel.sum() < 3:
        raise ValueError(f'calibration: only {int(sel.sum())} settled steps')
    return fit(tubes, steps.input[sel], steps.direction[sel], steps.reading[sel],
               float(np.median(steps.translation[sel])), load=steps.load_of(sel))
