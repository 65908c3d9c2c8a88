"""An independent, slow solver of the twist problem and centerline, for the tests only.

It shares nothing with the core but the tube section properties: geometry of the
overlap, coefficients, the boundary-value problem (shooting on alpha'(0) from the base
with scipy's DOP853 at rtol 1e-13, every root of the residual found by scanning and
brentq) and the centerline (R and p integrated as 12 ODEs, not on SE(3)).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

RTOL = 1e-13
ATOL = 1e-15


class Reference:
    def __init__(self, tubes, translation=0.0):
        o, i = tubes.outer, tubes.inner
        self.d = d = translation
        self.l1 = o.length
        self.l2_end = o.length + d
        self.length = min(self.l1, self.l2_end)
        self.tip = max(self.l1, self.l2_end)
        self.k1, self.k2 = o.youngs_modulus * o.second_moment, i.youngs_modulus * i.second_moment
        self.g1 = o.shear_modulus * 2 * o.second_moment
        self.g2 = i.shear_modulus * 2 * i.second_moment
        self.kap1, self.kap2 = o.precurvature, i.precurvature
        self.phi1, self.phi2 = o.precurvature_angle, i.precurvature_angle
        self.start1 = o.straight_length
        self.start2 = self.l2_end - i.curved_length
        lt2 = i.transmission_length - d if i.transmission_length > 0 else 0.0
        self.tau = (lt2 * self.g1 + o.transmission_length * self.g2) / (self.g1 + self.g2)
        self.lt1 = o.transmission_length
        cuts = {0.0, self.length, self.tip}
        for b in (self.start1, self.start2, self.l1, self.l2_end):
            if 0.0 < b < self.tip:
                cuts.add(b)
        self.cuts = sorted(cuts)

    def kappas(self, s):
        k1 = self.kap1 if (self.start1 <= s <= self.l1) else 0.0
        k2 = self.kap2 if (self.start2 <= s <= self.l2_end) else 0.0
        return k1, k2

    def c(self, s):
        k1, k2 = self.kappas(s)
        big_k = self.k1 * self.k2 * k1 * k2 / (self.k1 + self.k2)
        return big_k * (self.g1 + self.g2) / (self.g1 * self.g2)

    def _shoot(self, psi, p0, dense=False):
        y = np.array([psi + self.tau * p0, p0])
        pieces = []
        for a, b in zip(self.cuts[:-1], self.cuts[1:]):
            if a >= self.length:
                break
            mid = 0.5 * (a + b)
            c = self.c(mid)
            dphi = self.phi2 - self.phi1
            sol = solve_ivp(lambda s, z: [z[1], c * math.sin(z[0] + dphi)], (a, b), y,
                            method='DOP853', rtol=RTOL, atol=ATOL, dense_output=dense)
            y = sol.y[:, -1]
            pieces.append(sol)
        return y, pieces

    def residual(self, psi, p0):
        return self._shoot(psi, p0)[0][1]

    def equilibria(self, psi, points=161):
        """Every base slope p0 with alpha'(L) = 0, and the distal twist of each.

        |alpha'| <= 2 sqrt(c) on a pendulum with a turning point, so the scan covers it."""
        c_max = max(self.c(0.5 * (a + b)) for a, b in zip(self.cuts[:-1], self.cuts[1:]))
        half = 3.0 * math.sqrt(c_max) + 5.0
        grid = np.linspace(-half, half, points)
        values = [self.residual(psi, p) for p in grid]
        roots = []
        for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
            if fa == 0.0:
                roots.append(a)
            elif fa * fb < 0.0:
                roots.append(brentq(lambda p: self.residual(psi, p), a, b, xtol=1e-16))
        return [(p, self._shoot(psi, p)[0][0]) for p in roots]

    def tip_pose(self, psi, p0):
        """Tip position (m) and rotation matrix for base slope p0, integrating R and p."""
        _, pieces = self._shoot(psi, p0, dense=True)

        def alpha_at(s):
            s = min(s, self.length)
            for sol in pieces:
                if sol.t[0] <= s <= sol.t[-1]:
                    return sol.sol(s)
            return pieces[-1].sol(pieces[-1].t[-1])

        alpha_l = alpha_at(self.length)[0]
        share = self.g2 / (self.g1 + self.g2)
        theta0 = -self.lt1 * share * p0
        rot = np.array([[math.cos(theta0), -math.sin(theta0), 0], [math.sin(theta0), math.cos(theta0), 0],
                        [0, 0, 1]])
        y = np.concatenate([rot.ravel(), np.zeros(3)])

        def rhs(s, z):
            r = z[:9].reshape(3, 3)
            k1, k2 = self.kappas(s)
            w1 = self.k1 if s <= self.l1 else 0.0
            w2 = self.k2 if s <= self.l2_end else 0.0
            if s <= self.length:
                al, dal = alpha_at(s)
                uz = -share * dal
            else:
                al, uz = alpha_l, 0.0
            ux = (w1 * k1 * math.cos(self.phi1) + w2 * k2 * math.cos(al + self.phi2)) / (w1 + w2)
            uy = (w1 * k1 * math.sin(self.phi1) + w2 * k2 * math.sin(al + self.phi2)) / (w1 + w2)
            uhat = np.array([[0, -uz, uy], [uz, 0, -ux], [-uy, ux, 0]])
            return np.concatenate([(r @ uhat).ravel(), r[:, 2]])

        for a, b in zip(self.cuts[:-1], self.cuts[1:]):
            sol = solve_ivp(rhs, (a, b), y, method='DOP853', rtol=RTOL, atol=ATOL)
            y = sol.y[:, -1]
        return y[9:], y[:9].reshape(3, 3)
