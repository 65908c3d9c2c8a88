"""The distal contact where moment friction acts (docs/model.md §12).

Coulomb friction at the distal end of the overlap scales with the bending interaction
moment M(x) there, and the torque becomes twist through the torsional compliance C(x) that
the elastic equilibrium presents at the distal end (from its Jacobi field). MomentContact
holds what fixes both (the two curvatures there, the phase, lambda and the transmission
number) and gives the scalings s(x) of a moment-friction play's threshold, each normalised
to 1 at its largest. Angles in rad, curvatures in 1/m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..mechanics import TubeError, finite_number, finite_numbers, jacobi_transfer, overlap

TWO_PI = 2.0 * math.pi

__all__ = ['SCALINGS', 'MomentContact', 'check_scalings']

SCALINGS = ('moment_compliance', 'moment', 'constant')
# Compliance table: points over one period of the shifted twist, and Jacobi steps per point.
# Linear interpolation between points keeps s <= 1 and its slope exact (ReadingModel's check).
_TABLE_POINTS = 1024
_JACOBI_STEPS = 128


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
        k = finite_numbers('reading.contact.curvatures', self.curvatures)
        if len(k) != 2:
            raise TubeError('reading.contact.curvatures', f'expected [outer, inner] (1/m), got {list(k)}')
        for v in k:
            if v < 0.0:
                raise TubeError('reading.contact.curvatures', f'must not be negative, got {v}')
        if k[0] + k[1] <= 0.0:
            raise TubeError('reading.contact.curvatures', 'both 0: no bending moment at the '
                            'contact, so no moment friction (use prandtl_ishlinskii)')
        lam = finite_number('reading.contact.stability_number', self.stability_number)
        tau = finite_number('reading.contact.transmission_number', self.transmission_number)
        if lam < 0.0:
            raise TubeError('reading.contact.stability_number', f'must not be negative, got {lam}')
        if tau < 0.0:
            raise TubeError('reading.contact.transmission_number', f'must not be negative, got {tau}')
        object.__setattr__(self, 'curvatures', k)
        object.__setattr__(self, 'phase', finite_number('reading.contact.phase', self.phase))
        object.__setattr__(self, 'stability_number', lam)
        object.__setattr__(self, 'transmission_number', tau)

    @classmethod
    def from_tubes(cls, tubes, translation: float = 0.0) -> 'MomentContact':
        """The contact at the distal end of the overlap of ``tubes`` (a TubeSet) at
        ``translation`` (m), from the elastic model.
        """
        ov = overlap(tubes, translation)
        end = ov.overlap_length
        k1 = ov.kappa1 if end >= ov.outer_curved_start else 0.0
        k2 = ov.kappa2 if end >= ov.inner_curved_start else 0.0
        return cls((float(k1), float(k2)), float(ov.phase), float(ov.stability_number),
                   float(ov.tau_effective * ov.sqrt_c))

    def check_compliance(self) -> None:
        """Raise unless the compliance is bounded: one equilibrium for every input (with
        several, it grows without bound at the folds near pi).
        """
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
        from the Jacobi field of the elastic equilibrium at x (1 where lambda is 0).
        """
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
    w(0) = tau, w'(0) = 1: sqrt(c) g_e times the compliance d a_L / d torque.
    """
    if lam == 0.0:
        return np.ones(a_distal.shape)
    w, dw, _ = jacobi_transfer(lam, tau, a_distal, _JACOBI_STEPS)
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


def check_scalings(scalings) -> None:
    for name in scalings:
        if name not in SCALINGS:
            raise TubeError('reading.scalings', f'unknown scaling {name!r} (expected one '
                            f'of {", ".join(SCALINGS)})')
