"""The robot in pieces for N tubes: where a tube ends or its curved section starts
(docs/model.md §14.1, §14.4).

Between two such points every tube is either present or not, and curved or straight, so
the equilibrium equations have constant coefficients but for the load. A Layout holds the
pieces of one stack at one set of translations as the arrays the compiled integrator takes,
with each piece's step count for a given step length. For one-sided translation derivatives
(where tube ends or curved starts meet) it is also built for d_j + 0 and d_j - 0, coincident
points ordered by which way they move and pieces of zero length kept.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..two_tube.pieces import SNAP
from ..two_tube.twist import effective_precurvature
from .stack import TubeStack, tip_tube

__all__ = ['Layout', 'layout', 'END', 'CURVE', 'PLATE']

STEP_SCALE = 4.0   # the a-priori step's constant (the step-doubling estimate checks it)
SAMPLE_SCALE = 1.6   # the samples' interpolation cap's (test_ntube holds every sample to the tolerance)
PLATE, CURVE, END = 0, 1, 2   # kinds of points: the base plate, a curved section's start, a tube's end
_KIND_NAMES = ('the base plate', 'the curved start of', 'the end of')


class Layout:
    """The pieces of a stack at translations ``d`` (m).

    Arrays (P pieces, N tubes): length (P,), bending (P,) the sum of the present tubes' EI
    (N m^2), weight (P,) their mass per length (kg/m), curvature_moment (P, N) EI_i kappa_i
    where tube i is curved (N m), present (P, N) 1/0, ends (P, N) 1 where tube i ends at the
    piece's end. tip: the tip tube's index; star: the piece at whose end the outer tube ends
    (where the distal twist is read). transmission (N,): each tube's compliant length
    T_i - d_i (0: rigid). rates (N, P): each piece length's rate with each translation (on a
    side layout, unambiguous for its direction where points meet). steps(): the RK4 step
    counts for a tolerance and a load.
    """

    __slots__ = ('d', 'side', 'direction', 'points', 'length', 'bending', 'weight',
                 'curvature_moment', 'present', 'ends', 'tip', 'star', 'transmission', 'rates',
                 'tip_length', 'tube_ends', 'coincident', 'curved_starts', 'marks', 'piece_rates', '_steps')

    def __init__(self, stack: TubeStack, d: tuple, side: int = 0, direction: int = -1):
        n = stack.count
        l1 = stack.outer_length
        ends = [l1 + di for di in d]
        kappa = [effective_precurvature(t)[0] for t in stack.tubes]
        starts = [e - t.curved_length for e, t in zip(ends, stack.tubes)]
        self.d, self.side, self.direction = tuple(d), side, direction
        self.tube_ends = np.array(ends)
        self.curved_starts = np.array(starts)
        # Points (position, key, kind, tube). On a side, the direction's tube's points move by
        # side * 0+ with d_j: the key orders them among coincident points.
        raw = [(0.0, PLATE, -1)]
        for i in range(n):
            raw.append((ends[i], END, i))
            if kappa[i] != 0.0 and starts[i] > -SNAP:
                raw.append((starts[i], CURVE, i))
        # Ends closer than rounding are one point (a piece of 1e-17 m would hide which side
        # the layout is on), as for two tubes.
        snapped = []
        for pos, _, _ in raw:
            near = [v for v in snapped if abs(v - pos) <= SNAP]
            snapped.append(near[0] if near else pos)
        points = [(s, float(side) if tube == direction else 0.0, kind, tube)
                  for s, (_, kind, tube) in zip(snapped, raw)]
        self.marks = tuple((s, tube) for s, (_, _, tube) in zip(snapped, raw))
        self.coincident = len(set(snapped)) < len(snapped)
        points.sort(key=lambda p: (p[0], p[1], p[2]))
        # Boundaries: points at one place (side 0: one position; on a side: one position and key)
        groups = []
        for p in points:
            here = (p[0],) if side == 0 else (p[0], p[1])
            if groups and groups[-1][0] == here:
                groups[-1][1].append(p)
            else:
                groups.append((here, [p]))
        plate = next(k for k, g in enumerate(groups) if any(q[2] == PLATE for q in g[1]))
        curved = [kappa[i] != 0.0 and starts[i] <= -SNAP for i in range(n)]
        present = [True] * n
        # a curved start behind (or, on this side, moving behind) the plate: curved from 0
        for _, group in groups[:plate]:
            for q in group:
                if q[2] == CURVE:
                    curved[q[3]] = True
        lengths, bend, weight, cm, pres, closing, rates, bounds = [], [], [], [], [], [], [], []
        for k in range(plate, len(groups) - 1):
            for q in groups[k][1]:
                if q[2] == CURVE:
                    curved[q[3]] = True
                elif q[2] == END:
                    present[q[3]] = False
            if not any(present):
                break
            a, b = groups[k][1][0], groups[k + 1][1][0]
            lengths.append(b[0] - a[0])
            ei = [t.bending_stiffness if present[i] else 0.0 for i, t in enumerate(stack.tubes)]
            bend.append(sum(ei))
            weight.append(sum(_line_density(t, rho) for t, rho, on in
                              zip(stack.tubes, stack.densities, present) if on))
            cm.append([ei[i] * kappa[i] if (present[i] and curved[i]) else 0.0 for i in range(n)])
            pres.append([1.0 if on else 0.0 for on in present])
            closing.append([1 if any(q[2] == END and q[3] == i for q in groups[k + 1][1]) else 0
                            for i in range(n)])
            rates.append([_rate(groups[k + 1][1], i) - _rate(groups[k][1], i) for i in range(n)])
            bounds.append(b[0])
        self.points = tuple(bounds)
        count = len(lengths)
        kmax = max(kappa) if any(kappa) else 0.0
        self.piece_rates = tuple(
            max([kappa[i] for i in range(n) if pr[i] and c[i] != 0.0]
                + [math.sqrt(c[i] * kmax / stack.torsional_stiffnesses[i]) for i in range(n) if pr[i]]
                + [0.0])
            for pr, c in zip(pres, cm))
        self._steps = {}
        self.length = np.array(lengths, dtype=float)
        self.bending = np.array(bend, dtype=float)
        self.weight = np.array(weight, dtype=float)
        self.curvature_moment = np.array(cm, dtype=float).reshape(count, n)
        self.present = np.array(pres, dtype=float).reshape(count, n)
        self.ends = np.array(closing, dtype=np.int64).reshape(count, n)
        self.rates = np.ascontiguousarray(np.array(rates, dtype=float).reshape(count, n).T)
        self.tip_length = max(ends)
        self.tip = tip_tube(ends)
        if side and direction >= 0:
            # flush tips are ordered too: the direction's tube leads on +, trails on -
            tops = [i for i in range(n) if abs(ends[i] - self.tip_length) <= SNAP]
            if direction in tops and len(tops) > 1:
                self.tip = direction if side > 0 else max(i for i in tops if i != direction)
        # the distal twist is read where the outer tube ends (the innermost's angle there, or
        # at its own end if it ends before: it is frozen past its end)
        self.star = int(np.flatnonzero(self.ends[:, 0])[0]) if count else 0
        self.transmission = np.array([t.transmission_length - di if t.transmission_length > 0.0 else 0.0
                                      for t, di in zip(stack.tubes, d)])

    def steps(self, tolerance: float, force: float, moment: float, weight: float) -> np.ndarray:
        """Each piece's RK4 step count for ``tolerance`` (m, rad) under a tip force and
        moment of these magnitudes (N, N m) and a weight (N) (docs/model.md §14.4).

        Per piece h = STEP_SCALE (tol / L)^(1/4) / Lambda, Lambda the largest rate of the
        solution there: the present tubes' precurvatures, their torsion wave numbers
        sqrt(EI kappa kappa_max / GJ), the load's curvature ((F (L - s0) + M + W L) / sum EI)
        and its wave number sqrt(F / sum EI); capped for the samples' cubic interpolation.
        Counts are even (the error estimate halves them); a piece of length 0 takes 1.
        """
        key = (tolerance, force, moment, weight)
        hit = self._steps.get(key)
        if hit is not None:
            return hit
        length = self.tip_length
        out = np.empty(len(self.length), dtype=np.int64)
        s0 = 0.0
        scale = min(STEP_SCALE * (tolerance / length) ** 0.25, SAMPLE_SCALE * (192.0 * tolerance) ** 0.25)
        for p, piece in enumerate(self.length):
            bend = self.bending[p]
            rate = max(self.piece_rates[p], (force * (length - s0) + moment + weight * length) / bend,
                       math.sqrt((force + weight) / bend), 1.0 / length)
            h = scale / rate
            out[p] = 1 if piece == 0.0 else max(2, 2 * math.ceil(piece / (2.0 * h)))
            s0 += piece
        if len(self._steps) > 16:
            self._steps.clear()
        self._steps[key] = out
        return out

    def one_sided(self, j: int) -> bool:
        """Whether a point of tube j meets another tube's point or the plate, so that the
        derivative in d_j differs on the two sides.
        """
        own = [s for s, tube in self.marks if tube == j]
        return any(abs(a - s) <= SNAP for a in own for s, tube in self.marks if tube != j)


def _rate(group, tube: int) -> float:
    """d (boundary position) / d d_tube: 1 where the boundary is one of the tube's points."""
    return 1.0 if any(q[3] == tube for q in group) else 0.0


def _line_density(tube, density) -> float:
    """kg/m: density times the wall's section area pi/4 (OD^2 - ID^2)."""
    if density is None:
        return 0.0
    return density * math.pi / 4.0 * (tube.outer_diameter ** 2 - tube.inner_diameter ** 2)


@lru_cache(maxsize=64)
def layout(stack: TubeStack, d: tuple, side: int = 0, direction: int = -1) -> Layout:
    """The cached Layout of ``stack`` at translations ``d``."""
    return Layout(stack, d, side, direction)
