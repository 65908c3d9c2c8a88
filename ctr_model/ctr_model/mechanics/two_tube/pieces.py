"""The robot in pieces: where a tube ends or its curved section starts (docs/model.md §8.1).

Arc length s runs from the base plate; the points 0, S1 (the outer tube's curved start),
L1 (its end), L1 + d - l2 (the inner tube's curved start) and L1 + d (its end) cut the
robot [0, tip] into pieces on which the curvature is u = W f(s), W a constant 3 x 4
matrix and f = (1, cos alpha, sin alpha, alpha'). A piece is of one of three kinds:
beyond the overlap (DISTAL: alpha constant, so u constant), on the overlap where c = 0
(STRAIGHT: alpha linear) or on the overlap where c > 0 (CURVED: the elliptic closed form;
at most one such piece, ending where the overlap ends). A Layout is cached per tube set
and translation; for one-sided translation derivatives it is also built for d + 0 and
d - 0, where pieces of zero length are kept.
"""
from __future__ import annotations

import math
from enum import IntEnum
from functools import lru_cache

import numpy as np

from .accuracy import chebyshev_count
from ..chebyshev import cheb_nodes
from ..tubes import TubeSet
from .twist import twist_coefficients

__all__ = ['ModelKind', 'TORSION', 'RIGID', 'IN_PLANE', 'STRAIGHT', 'CURVED', 'DISTAL', 'SNAP', 'Piece',
           'Layout', 'layout', 'exact_piece_u']

SNAP = 1e-12           # m: piece ends closer than this are the same point

STRAIGHT, CURVED, DISTAL = 0, 1, 2  # overlap with c = 0, overlap with c > 0, beyond the overlap


class ModelKind(IntEnum):
    """The model inside the family, as the pieces, the centerline and the Jacobian take it (the
    public API takes the names, models.MODELS). Two rules depend on it: which curvature map W a
    piece has (Piece.w_of: the in-plane model has its own) and whether the twist varies along
    the curved overlap (Layout.twist_varies: the torsion model's, with c > 0).
    """

    TORSION = 0     # the twist varies along the overlap (the elliptic closed form)
    RIGID = 1       # the twist is the base rotation everywhere
    IN_PLANE = 2    # the inner precurvature projected into the outer tube's plane


TORSION, RIGID, IN_PLANE = ModelKind


class Piece:
    """One piece [s0, s1] (m) of constant W; slopes ds/dd of its ends (for the Jacobian)."""

    __slots__ = ('kind', 's0', 's1', 'slope0', 'slope1', 'w', 'turns')

    def __init__(self, kind, s0, s1, slope0, slope1, w, turns):
        self.kind, self.s0, self.s1, self.slope0, self.slope1 = kind, s0, s1, slope0, slope1
        self.w = w          # (2, 3, 4): torsion and rigid models [0], in_plane [1]
        self.turns = turns  # u depends on alpha here (the inner tube is curved)

    @property
    def length(self) -> float:
        return self.s1 - self.s0

    def w_of(self, kind: ModelKind) -> np.ndarray:
        """(3, 4): this piece's W for the model ``kind`` (u = W [1, cos alpha, sin alpha, alpha'])."""
        return self.w[1 if kind == IN_PLANE else 0]


class Layout:
    """The pieces of one tube set at one translation.

    side 0: the pieces at d (zero-length ones dropped). side +1 / -1: the pieces as they
    are for d + 0 / d - 0, zero-length ones kept, for one-sided translation derivatives.
    """

    def __init__(self, tubes: TubeSet, d: float, side: int = 0):
        o, i = tubes.outer, tubes.inner
        l1 = o.length
        l2 = l1 + d
        st1 = o.straight_length
        st2 = l2 - i.curved_length
        co = twist_coefficients(tubes, d)
        kappa1, phi1, kappa2, phi2 = co.kappa1, co.phi1, co.kappa2, co.phi2
        k1, k2 = co.k1, co.k2
        share = co.share
        phase = phi2 - phi1
        self.d, self.side = d, side
        self.share, self.phase = share, phase
        self.outer_length = l1
        self.outer_transmission = o.transmission_length
        self.c = co.c
        self.sqrt_c = math.sqrt(self.c)
        self.tau = co.tau
        self.tau_slope = co.tau_slope

        def key(mark):
            return (mark[0], side * mark[1])

        # Ends closer than rounding (e.g. 0.2 - 0.03 - 0.12 against 0.05) are one point:
        # a piece of length 1e-17 m would hide that the pieces differ on either side.
        snapped = []
        for value in (0.0, st1, l1, st2, l2):
            near = [v for v in snapped if abs(v - value) <= SNAP]
            snapped.append(near[0] if near else value)
        _, st1, l1, st2, l2 = snapped
        marks = [(0.0, 0.0), (st1, 0.0), (l1, 0.0), (st2, 1.0), (l2, 1.0)]
        first, last = key((0.0, 0.0)), max(key((l1, 0.0)), key((l2, 1.0)))
        self.tip = max(l1, l2)
        self.tip_slope = last[1] * side if side else (1.0 if d > 0.0 else 0.0)
        seen = {}
        for m in marks:
            if first <= key(m) <= last:
                seen.setdefault(key(m), m)
        points = [seen[k] for k in sorted(seen)]
        if side == 0:  # one point per position
            points = [p for n, p in enumerate(points) if n == 0 or p[0] != points[n - 1][0]]

        def less(m, b):
            return key(m) < key(b)

        pieces = []
        for a, b in zip(points[:-1], points[1:]):
            mid = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))
            outer_on = less(mid, (l1, 0.0))
            inner_on = less(mid, (l2, 1.0))
            kap1 = kappa1 if outer_on and less((st1, 0.0), mid) else 0.0
            kap2 = kappa2 if inner_on and less((st2, 1.0), mid) else 0.0
            overlap = outer_on and inner_on
            w1 = k1 if outer_on else 0.0
            w2 = k2 if inner_on else 0.0
            tot = w1 + w2
            a1, a2 = w1 * kap1 / tot, w2 * kap2 / tot
            uz = -share if overlap else 0.0
            w = np.zeros((2, 3, 4))
            c1, s1_, c2, s2 = math.cos(phi1), math.sin(phi1), math.cos(phi2), math.sin(phi2)
            w[0, 0] = (a1 * c1, a2 * c2, -a2 * s2, 0.0)
            w[0, 1] = (a1 * s1_, a2 * s2, a2 * c2, 0.0)
            cp, sp = math.cos(phase), math.sin(phase)
            w[1, 0] = (a1 * c1, a2 * cp * c1, -a2 * sp * c1, 0.0)
            w[1, 1] = (a1 * s1_, a2 * cp * s1_, -a2 * sp * s1_, 0.0)
            w[:, 2, 3] = uz
            w.flags.writeable = False
            if overlap:
                kind = CURVED if (kap1 > 0.0 and kap2 > 0.0) else STRAIGHT
            else:
                kind = DISTAL
            pieces.append(Piece(kind, a[0], b[0], a[1], b[1], w, kap2 > 0.0))
        self.pieces = tuple(pieces)
        self._nodes, self._nodes_x = {}, {}
        self.jacobian_plan = None   # per model kind, filled by jacobian_plan.plan on first use
        curved = [n for n, p in enumerate(pieces) if p.kind == CURVED]
        self.curved = curved[0] if curved else None
        if self.curved is None:
            self.overlap_end = min(l1, l2)
            self.curved_start = self.overlap_end
        else:
            p = pieces[self.curved]
            self.curved_start, self.overlap_end = p.s0, p.s1

    def curved_map(self, model_kind: ModelKind) -> np.ndarray:
        """(4, 12): [1, cos b, sin b, alpha'] (b = a - pi, the elliptic variable) to
        [u, u permuted (1, 2, 0), u permuted (2, 0, 1), (-u_y, u_x, 0)] on the curved piece.
        """
        w = self.curved_piece.w_of(model_kind)
        cp, sp = math.cos(self.phase), math.sin(self.phase)
        # alpha = b + pi - phase: cos alpha = -(cos b cp + sin b sp), sin alpha = cos b sp - sin b cp
        wb = np.stack([w[:, 0], -cp * w[:, 1] + sp * w[:, 2], -sp * w[:, 1] - cp * w[:, 2], w[:, 3]], 1)
        perm = np.zeros((3, 12))
        perm[:, 0:3] = np.eye(3)
        perm[:, 3:6] = np.eye(3)[:, (1, 2, 0)]
        perm[:, 6:9] = np.eye(3)[:, (2, 0, 1)]
        perm[1, 9] = -1.0
        perm[0, 10] = 1.0
        out = wb.T @ perm
        out.flags.writeable = False
        return out

    def twist_varies(self, kind: ModelKind) -> bool:
        """Whether the twist varies along the curved overlap for the model ``kind`` (torsion,
        with c > 0): the one rule for where the frame is collocated on Chebyshev nodes (or
        chained, magnus.py) and the Jacobian solves the Jacobi field; elsewhere every piece
        is exact.
        """
        return kind == TORSION and self.curved is not None and self.c > 0.0

    def nodes(self, tolerance: float) -> int:
        """Chebyshev node count for this tolerance (cached)."""
        m = self._nodes.get(tolerance)
        if m is None:
            m = self._nodes[tolerance] = chebyshev_count(self, tolerance)
        return m

    def nodes_x(self, m: int) -> np.ndarray:
        """x = sqrt(c) (L - s) at the m Chebyshev nodes of the curved piece (cached)."""
        x = self._nodes_x.get(m)
        if x is None:
            x = self._nodes_x[m] = self.stability_number * (1.0 - cheb_nodes(m)[0])
            x.flags.writeable = False
        return x

    @property
    def curved_piece(self):
        return None if self.curved is None else self.pieces[self.curved]

    @property
    def stability_number(self) -> float:
        return self.sqrt_c * (self.overlap_end - self.curved_start) if self.curved is not None else 0.0


@lru_cache(maxsize=256)
def layout(tubes: TubeSet, d: float, side: int = 0) -> Layout:
    return Layout(tubes, d, side)


def exact_piece_u(kind: int, s0: float, w, turning: bool, alpha0: float, rate0: float,
                  alpha_end: float, s_c: float) -> list:
    """u (1/m, 3 floats) at the start of an exact piece (docs/model.md §8.1).

    w: the piece's W as rows of floats, u = W [1, cos a, sin a, r]: a straight overlap
    (STRAIGHT) has the twist alpha0 + rate0 (s0 - s_c) and rate rate0, other pieces the
    distal twist alpha_end and rate 0; where the frame turns at the twist rate (turning),
    u_z gains rate0. Floats: the pieces are few, numpy's fixed cost would dominate.
    """
    if kind == STRAIGHT:
        a0, r = alpha0 + rate0 * (s0 - s_c), rate0
    else:
        a0, r = alpha_end, 0.0
    ca, sa = math.cos(a0), math.sin(a0)
    u = [wi[0] + wi[1] * ca + wi[2] * sa + wi[3] * r for wi in w]
    if turning:
        u[2] += rate0
    return u
