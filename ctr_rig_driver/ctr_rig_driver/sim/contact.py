"""Where the simulated rig's moment friction acts: the distal contact of the two tubes.

The rig's second hysteresis (``hysteresis_model: moment_friction``, :class:`MomentFriction`
in ``hysteresis``) is Coulomb friction at the contact where the overlap ends (the tube
ends: both tubes end there at translation 0, the one that ends first otherwise). The
concentrated bending moment that one tube exerts on the other there is carried by a
contact force couple, so the largest friction torque is proportional to that moment, and
the distal twist can stick anywhere within that torque times the torsional compliance
seen there. Both follow from the elastic equilibrium at the frictionless distal twist x:

* moment: M(a) ~ |kappa1 e1 - kappa2 R(a) e1| = sqrt(kappa1^2 + kappa2^2 - 2 kappa1 kappa2 cos a),
  a = x + phi2 - phi1, each kappa the tube's precurvature at the contact (0 where straight):
  largest where the precurvature planes are opposed (a = pi, the tubes fight most);
* compliance: C(a) = d alpha(L) / d T, the change of the distal twist under a small distal
  torque at a fixed input, w(L) / (g_e w'(L)) for the Jacobi field w'' = c cos(a(s)) w on the
  curved overlap with w = tau_eff, w' = 1 where it starts (the straight overlap and the
  transmission twist linearly). It is integrated here, along the twist profile integrated
  here too (a'' = c sin a backwards from a(L), a'(L) = 0), by classical Runge-Kutta over
  a grid of distal values, vectorised: the plant uses the elastic model's coefficients
  (``ctr_model.mechanics.overlap``) and nothing of the core's reading model, so the
  check of that model against this rig is not circular.

The friction shape is s(x) = M C / max(M C) in [0, 1], tabulated once per translation over
one period of a (1 degree apart, linear in between). Where the tubes have several
equilibria for some input, C is unbounded at the folds; the shape then uses M alone.
Angles rad, lengths m. No ROS.
"""
from __future__ import annotations

import math
import numpy as np

from ctr_model.mechanics import overlap

__all__ = ['DistalContact', 'TABLE_POINTS']

TABLE_POINTS = 360   # grid of a over one period: 1 degree apart
_RK_STEPS = 200      # Runge-Kutta steps along the curved overlap (lambda ~ 1: error ~1e-10)
_TRANSLATION_KEY = 1e-4  # m: the shape is taken at the translation rounded to this
TWO_PI = 2.0 * math.pi


def _jacobi_ratio(c: float, length: float, tau_effective: float, a_distal: np.ndarray) -> np.ndarray:
    """w(L) / w'(L) for every distal value in ``a_distal`` (rad): classical RK4 of
    [a, a', u, u', v, v'] from the distal end (a' = 0; u = 1, u' = 0; v = 0, v' = 1)
    back to the start of the curved overlap, where w = A u + B v must meet (tau_eff, 1).
    """
    h = -length / _RK_STEPS
    y = np.zeros((6, a_distal.size))
    y[0] = a_distal
    y[2] = 1.0
    y[5] = 1.0

    def f(y):
        sin_a, cos_a = np.sin(y[0]), np.cos(y[0])
        return np.stack([y[1], c * sin_a, y[3], c * cos_a * y[2], y[5], c * cos_a * y[4]])

    for _ in range(_RK_STEPS):
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    u, du, v, dv = y[2], y[3], y[4], y[5]
    det = u * dv - v * du
    # w(L) = A, w'(L) = B with A u + B v = tau_eff and A u' + B v' = 1 at the start
    a_coef = (tau_effective * dv - v) / det
    b_coef = (u - tau_effective * du) / det
    return a_coef / b_coef


class DistalContact:
    """The friction shape s(x) of a tube set (``TubeSet``, the rig's true tubes) at the
    distal contact, per translation. ``shape(x, translation)`` in [0, 1]; ``steepest``
    the largest |ds/dx| over every translation seen so far.
    """

    def __init__(self, tubes):
        self.tubes = tubes
        self.steepest = 0.0
        self._tables: dict[int, tuple] = {}

    def shape(self, elastic_twist: float, translation: float = 0.0) -> float:
        """s(x) at the frictionless distal twist x (rad) and the translation (m)."""
        grid, table, phase = self._table(round(float(translation) / _TRANSLATION_KEY))
        a = (float(elastic_twist) + phase + math.pi) % TWO_PI - math.pi
        return float(np.interp(a, grid, table))

    def table(self, translation: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
        """(grid of a over [-pi, pi], s on it, phase phi2 - phi1) at ``translation`` (m)."""
        return self._table(round(float(translation) / _TRANSLATION_KEY))

    def _table(self, key: int):
        if key not in self._tables:
            self._tables[key] = self._build(key)
        return self._tables[key]

    def _build(self, key: int):
        ov = overlap(self.tubes, key * _TRANSLATION_KEY)
        end = ov.overlap_length
        k1 = ov.kappa1 if end > ov.outer_curved_start else 0.0
        k2 = ov.kappa2 if end > ov.inner_curved_start else 0.0
        grid = np.linspace(-math.pi, math.pi, TABLE_POINTS + 1)
        moment = np.sqrt(np.maximum(k1 * k1 + k2 * k2 - 2.0 * k1 * k2 * np.cos(grid), 0.0))
        if k1 + k2 == 0.0:
            moment = np.ones_like(grid)  # no bending at the contact: a constant (material) width
        shape = moment
        if ov.c > 0.0 and ov.stability_margin > 0.0:
            shape = moment * _jacobi_ratio(ov.c, ov.curved_overlap, ov.tau_effective, grid)
        shape = shape / np.max(shape)
        shape[-1] = shape[0]  # one period exactly
        steep = float(np.max(np.abs(np.diff(shape))) / (grid[1] - grid[0]))
        self.steepest = max(self.steepest, steep)
        return grid, shape, float(ov.phase)
