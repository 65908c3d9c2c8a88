"""A plain scipy shooting solver of N concentric tubes under a tip load: the baseline a user writes.

The same equations and conventions as the reference (tests/ntube_reference.py), written as a user
writes them for a sweep, with no search for other equilibria and no polishing:

* state p, R (9 entries), m (base frame), each tube's angle theta_i and twist rate u_iz against the
  twist-free frame R; a numpy right-hand side;
* ``solve_ivp`` DOP853 at rtol 1e-8, atol 1e-11, split at every tube end and curved-section start;
* ``scipy.optimize.root(method='hybr')`` (its own finite-difference Jacobian) on the N + 2 base
  unknowns ((R^T m)_x, (R^T m)_y at s = 0 in N m, then u_iz(0) of every tube in 1/m);
* warm-started from a previous solution's unknowns, or cold: the torsionally rigid model's base moment
  (its own hybr solve on m(0), from zero) with zero twist rates;
* a 101-sample centerline from the final integration's dense output.

SI units; tubes outermost first, as mappings or objects with the reference's field names; rotations
(rad) and translations (m) one per tube; wrench (Fx, Fy, Fz, Mx, My, Mz) at the tip in base-frame
components (dead; M about the tip point); gravity (gx, gy, gz) in m/s^2 with each tube's density.
Nothing is printed at import.
"""
from __future__ import annotations

import dataclasses
import math
import statistics
import time
from collections.abc import Mapping

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

RTOL = 1e-8
ATOL = 1e-11
SAMPLES = 101


def _get(tube, name, default=None):
    value = tube.get(name, default) if isinstance(tube, Mapping) else getattr(tube, name, default)
    if value is None:
        raise ValueError(f'tube has no {name}')
    return float(value)


class _Rod:
    """Tube properties, ends, segments and loads of one configuration."""

    def __init__(self, tubes, rotations, translations, wrench, gravity):
        n = self.n = len(tubes)
        od = np.array([_get(t, 'outer_diameter') for t in tubes])
        wall = np.array([_get(t, 'wall_thickness') for t in tubes])
        idm = od - 2 * wall
        second = math.pi / 64 * (od ** 4 - idm ** 4)
        self.ei = np.array([_get(t, 'youngs_modulus') for t in tubes]) * second
        self.gj = np.array([_get(t, 'shear_modulus') for t in tubes]) * 2 * second
        self.kappa = np.array([_get(t, 'precurvature') for t in tubes])
        self.phi = np.array([_get(t, 'precurvature_angle', 0.0) for t in tubes])
        curved = np.array([_get(t, 'curved_length') for t in tubes])
        trans = np.array([_get(t, 'transmission_length', 0.0) for t in tubes])
        self.alpha = np.asarray(rotations, dtype=float)
        self.d = np.asarray(translations, dtype=float)
        self.ends = _get(tubes[0], 'straight_length', 0.0) + curved[0] + self.d
        self.length = float(self.ends.max())
        self.tip = max(i for i in range(n) if self.length - self.ends[i] <= 1e-12)
        self.starts = self.ends - curved
        self.t_eff = np.where(trans > 0, trans - self.d, 0.0)
        w = np.zeros(6) if wrench is None else np.asarray(wrench, dtype=float).reshape(6)
        self.force, self.moment = w[:3], w[3:]
        self.g = np.zeros(3) if gravity is None else np.asarray(gravity, dtype=float)
        if np.any(self.g != 0):
            area = math.pi / 4 * (od ** 2 - idm ** 2)
            self.lin = np.array([_get(t, 'density') for t in tubes]) * area
        else:
            self.lin = np.zeros(n)
        cuts = sorted({0.0, self.length, *self.ends, *[c for c in self.starts if 0 < c < self.length]})
        self.cuts = [c for k, c in enumerate(cuts) if k == 0 or c - cuts[k - 1] > 1e-12]
        self.cuts[-1] = self.length
        self.segments = []
        for a, b in zip(self.cuts[:-1], self.cuts[1:]):
            mid = 0.5 * (a + b)
            on = mid < self.ends
            ek = np.where(on & (mid > self.starts), self.ei * self.kappa, 0.0)
            self.segments.append((a, b, on, ek))

    def rhs(self, s, y, on, ek, rigid):
        n = self.n
        r = y[3:12].reshape(3, 3)
        t = r[:, 2]
        mu = r.T @ y[12:15]
        ang = y[15:15 + n] + self.phi
        c, sn = np.cos(ang), np.sin(ang)
        k = self.ei[on].sum()
        ux = (mu[0] + ek @ c) / k
        uy = (mu[1] + ek @ sn) / k
        force = self.force + self.g * (self.lin @ np.maximum(self.ends - s, 0.0))
        dy = np.zeros_like(y)
        dy[0:3] = t
        dy[3:12] = np.column_stack([-uy * t, ux * t, uy * r[:, 0] - ux * r[:, 1]]).ravel()
        dy[12:15] = -np.cross(t, force)
        if not rigid:
            uz = y[15 + n:]
            dy[15:15 + n] = np.where(on, uz, 0.0)
            dy[15 + n:] = np.where(on, ek * (sn * ux - c * uy) / self.gj, 0.0)
        return dy

    def shoot(self, x, rigid=False, dense=False):
        n = self.n
        y = np.zeros(15 + 2 * n)
        y[3:12] = np.eye(3).ravel()
        if rigid:
            y[12:15] = x
            y[15:15 + n] = self.alpha
        else:
            uz = np.asarray(x[2:])
            y[12:15] = [x[0], x[1], self.gj @ uz]
            y[15:15 + n] = self.alpha + self.t_eff * uz
            y[15 + n:] = uz
        pieces = []
        for a, b, on, ek in self.segments:
            sol = solve_ivp(self.rhs, (a, b), y, method='DOP853', rtol=RTOL, atol=ATOL,
                            dense_output=dense, args=(on, ek, rigid))
            y = sol.y[:, -1]
            pieces.append((a, b, sol.sol))
        return y, pieces

    def residual(self, x, rigid=False):
        n = self.n
        y, _ = self.shoot(x, rigid)
        r = y[3:12].reshape(3, 3)
        excess = r.T @ (y[12:15] - self.moment)
        if rigid:
            return excess
        uz = y[15 + n:].copy()
        uz[self.tip] -= (r.T @ self.moment)[2] / self.gj[self.tip]
        return np.concatenate([excess[:2], uz])


@dataclasses.dataclass
class BaselineResult:
    """unknowns (N + 2, SI), tip_position (m), tube_twists theta_i(e_i) - alpha_i (rad), centerline
    (101, 3) positions at s evenly spaced from 0 to L, success and nfev as hybr reports them."""

    unknowns: np.ndarray
    tip_position: np.ndarray
    tube_twists: np.ndarray
    centerline: np.ndarray
    success: bool
    nfev: int


def rigid_base_moment(tubes, rotations, translations, wrench=None, gravity=None) -> np.ndarray:
    """m(0) (N m) of the torsionally rigid model (theta_i = alpha_i), by hybr from zero."""
    rod = _Rod(tubes, rotations, translations, wrench, gravity)
    return root(lambda x: rod.residual(x, rigid=True), np.zeros(3), method='hybr').x


def baseline_solve(tubes, rotations, translations, wrench=None, gravity=None, start=None) -> BaselineResult:
    """One equilibrium by shooting. start: a previous result or its unknowns (warm); None: cold."""
    rod = _Rod(tubes, rotations, translations, wrench, gravity)
    if start is None:
        m0 = rigid_base_moment(tubes, rotations, translations, wrench, gravity)
        x0 = np.concatenate([m0[:2], np.zeros(rod.n)])
    else:
        x0 = np.asarray(getattr(start, 'unknowns', start), dtype=float)
    sol = root(rod.residual, x0, method='hybr')
    y, pieces = rod.shoot(sol.x, dense=True)
    samples = np.linspace(0.0, rod.length, SAMPLES)
    centerline = np.empty((SAMPLES, 3))
    for j, s in enumerate(samples):
        a, b, f = next(p for p in pieces if s <= p[1] + 1e-12)
        centerline[j] = f(min(max(s, a), b))[0:3]
    return BaselineResult(unknowns=sol.x, tip_position=y[0:3], tube_twists=y[15:15 + rod.n] - rod.alpha,
                          centerline=centerline, success=bool(sol.success), nfev=int(sol.nfev))


def time_baseline(tubes, rotations, translations, wrench=None, gravity=None, tube=None,
                  step=math.radians(0.5), repeats=5) -> dict:
    """Median times (s) of a cold solve and of a warm step (tube's rotation + step from the solution).

    tube: the tube index whose rotation steps (default the innermost). Times are this process's CPU
    time (``time.process_time``) and wall time, each the median of ``repeats``.
    """
    tube = len(tubes) - 1 if tube is None else tube
    stepped = np.array(rotations, dtype=float)
    stepped[tube] += step
    cold_cpu, cold_wall, warm_cpu, warm_wall = [], [], [], []
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        first = baseline_solve(tubes, rotations, translations, wrench, gravity)
        cold_cpu.append(time.process_time() - c0)
        cold_wall.append(time.perf_counter() - w0)
        c0, w0 = time.process_time(), time.perf_counter()
        baseline_solve(tubes, stepped, translations, wrench, gravity, start=first)
        warm_cpu.append(time.process_time() - c0)
        warm_wall.append(time.perf_counter() - w0)
    return {'cold_cpu_s': statistics.median(cold_cpu), 'cold_wall_s': statistics.median(cold_wall),
            'warm_cpu_s': statistics.median(warm_cpu), 'warm_wall_s': statistics.median(warm_wall)}
