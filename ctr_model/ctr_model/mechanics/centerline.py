"""The centerline at a stated tip tolerance (MODEL.md, Centerline; docs/model_jacobian_and_steps.md).

R' = R [u]x, p' = R e_z. The robot splits into pieces between the points where a tube
ends or its curved section starts. On each piece u = W f(s) with W a constant 3 x 4
matrix and f = (1, cos alpha, sin alpha, alpha'):

* beyond the overlap alpha is constant, so u is constant: one exact SE(3) exponential;
* on the overlap where c = 0 alpha is linear; u is constant or (inner tube curved, outer
  straight) turns about z at the twist rate r, which is constant in the frame turned
  back by Rz(-r s): again one exact exponential, followed by that turn;
* on the curved overlap (c > 0) alpha is the elliptic closed form, evaluated at M
  Chebyshev nodes (M from the distance of u's nearest pole and the tolerance). There the
  frame's SU(2) equation is collocated at the nodes (one complex linear solve: spectral
  accuracy), the positions follow by Chebyshev integration and the samples by
  barycentric interpolation (see Spectral). For a long curved overlap (more than
  SPECTRAL_MAX_NODES nodes) a fourth-order Magnus chain takes over, its step count from
  a bound on u's derivatives and the tolerance (see curved_steps, Plan).

Written for few numpy calls: for one solve their fixed cost, not the arithmetic, is what
a centerline costs. Sweeps run the same collocation batched (tip_poses).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.special import ellipj

from .tubes import TubeError, TubeSet

__all__ = ['TIP_TOLERANCE', 'Layout', 'layout', 'curved_steps', 'chebyshev_count', 'Plan', 'plan',
           'exp_se3', 'check_tolerance', 'clear_caches']

TIP_TOLERANCE = 1e-9   # m: default bound on the tip position's integration error
MIN_TOLERANCE = 1e-13  # m: below this rounding, not the steps, limits the tip
MAX_STEPS = 1 << 14    # Magnus steps on the curved overlap at most
MAX_NODES = 512        # Chebyshev nodes at most
MIN_NODES = 6          # and at least
SNAP = 1e-12           # m: piece ends closer than this are the same point
MAGNUS_SHARE = 0.5     # of the tolerance, for the Magnus truncation (bound with SAFETY)
SAFETY = 1.0           # on the leading-order Magnus bound
NODE_SHARE = 0.5       # of the tolerance, for the Chebyshev nodes (interpolation, collocation)

_SQ3 = math.sqrt(3.0)
_G1 = 0.5 - _SQ3 / 6.0
_G2 = 0.5 + _SQ3 / 6.0
_C12 = _SQ3 / 12.0
TWO_PI = 2.0 * math.pi

# [w]x as a linear map of w: skew(w) = (w @ _SKEW).reshape(3, 3)
_SKEW = np.zeros((3, 9))
for _i, _j, _k, _sign in ((2, 1, 0, 1.0), (1, 2, 0, -1.0), (0, 2, 1, 1.0), (2, 0, 1, -1.0),
                          (1, 0, 2, 1.0), (0, 1, 2, -1.0)):
    _SKEW[_k, 3 * _i + _j] = _sign
_EYE3 = np.eye(3)


def check_tolerance(tolerance) -> float:
    try:
        value = float(tolerance)
    except (TypeError, ValueError):
        raise TubeError('tip_tolerance', f'expected a number, got {tolerance!r}') from None
    if isinstance(tolerance, bool) or not (math.isfinite(value) and value >= MIN_TOLERANCE):
        raise TubeError('tip_tolerance', f'expected a length >= {MIN_TOLERANCE:g} m, got {tolerance!r}')
    return value


# --- the pieces ---------------------------------------------------------------------------

STRAIGHT, CURVED, DISTAL = 0, 1, 2  # overlap with c = 0, overlap with c > 0, beyond the overlap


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


def _effective(tube):
    if tube.precurvature < 0.0:
        return -tube.precurvature, tube.precurvature_angle + math.pi
    return tube.precurvature, tube.precurvature_angle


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
        kappa1, phi1 = _effective(o)
        kappa2, phi2 = _effective(i)
        k1, k2 = o.bending_stiffness, i.bending_stiffness
        g1, g2 = o.torsional_stiffness, i.torsional_stiffness
        share = g2 / (g1 + g2)
        phase = phi2 - phi1
        self.d, self.side = d, side
        self.share, self.phase = share, phase
        self.outer_length = l1
        self.outer_transmission = o.transmission_length
        if kappa1 > 0.0 and kappa2 > 0.0:
            self.c = k1 * k2 * kappa1 * kappa2 / (k1 + k2) * (g1 + g2) / (g1 * g2)
        else:
            self.c = 0.0
        self.sqrt_c = math.sqrt(self.c)
        lt2 = i.transmission_length - d if i.transmission_length > 0.0 else 0.0
        self.tau = (lt2 * g1 + o.transmission_length * g2) / (g1 + g2)
        self.tau_slope = -g1 / (g1 + g2) if i.transmission_length > 0.0 else 0.0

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
        self.jacobian_plan = None   # mechanics.jacobian fills it on first use
        curved = [n for n, p in enumerate(pieces) if p.kind == CURVED]
        self.curved = curved[0] if curved else None
        if self.curved is None:
            self.overlap_end = min(l1, l2)
            self.curved_start = self.overlap_end
        else:
            p = pieces[self.curved]
            self.curved_start, self.overlap_end = p.s0, p.s1

    def curved_map(self, model_kind: int) -> np.ndarray:
        """(4, 12): [1, cos b, sin b, alpha'] (b = a - pi, the elliptic variable) to
        [u, u permuted (1, 2, 0), u permuted (2, 0, 1), (-u_y, u_x, 0)] on the curved piece."""
        w = self.curved_piece.w[0 if model_kind != 2 else 1]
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
            x = self._nodes_x[m] = self.stability_number * (1.0 - _cheb_nodes(m)[0])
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


# --- accuracy: steps and nodes --------------------------------------------------------------

def curved_steps(lay: Layout, rate_max: float, sin_max: float, tolerance: float) -> int:
    """Magnus steps on the curved overlap so that the tip's truncation error stays within
    MAGNUS_SHARE * tolerance (m), from bounds on u's derivatives (the derivation is in
    docs/model_jacobian_and_steps.md).

    rate_max: max |alpha'| (rad/m) and sin_max: max |sin(a)| on the curved overlap; the
    pendulum a'' = c sin(a) bounds every higher derivative of alpha by them.
    """
    piece = lay.curved_piece
    if piece is None or piece.length <= 0.0:
        return 1
    c, sig = lay.c, lay.share
    w = piece.w[0]
    big_a = math.hypot(w[0, 0], w[1, 0])
    big_b = math.hypot(w[0, 1], w[1, 1])
    a1 = abs(rate_max)                    # |alpha'|
    sinb = min(abs(sin_max), 1.0)
    if a1 == 0.0 and sinb == 0.0:
        return 1                          # constant twist: u constant, one step is exact
    a2 = c * sinb                         # |alpha''| = c |sin a|
    a3 = c * a1                           # |alpha'''| <= c |cos a| |alpha'|
    a4 = c * (sinb * a1 * a1 + a2)        # |alpha''''|
    a5 = c * (a1 ** 3 + 3.0 * a1 * a2 + a3)
    b1 = a1                               # |d^j/ds^j e^(i alpha)|
    b2 = a2 + a1 * a1
    b3 = a3 + 3.0 * a1 * a2 + a1 ** 3
    b4 = a4 + 4.0 * a1 * a3 + 3.0 * a2 * a2 + 6.0 * a1 * a1 * a2 + a1 ** 4
    u0 = big_a + big_b + sig * a1
    u1, u2, u3, u4 = (big_b * b1 + sig * a2, big_b * b2 + sig * a3, big_b * b3 + sig * a4,
                      big_b * b4 + sig * a5)
    e_rot = (u4 / 4320.0 + u0 * u3 / 1080.0 + u1 * u2 / 720.0 + u0 * u0 * u2 / 720.0
             + u0 * u1 * u1 / 240.0 + u0 ** 3 * u1 / 720.0)
    e_pos = u3 / 1080.0 + u0 * u2 / 360.0 + u1 * u1 / 240.0 + u0 * u0 * u1 / 240.0
    length = piece.length
    lever = lay.tip - piece.s0
    per_h4 = SAFETY * length * (e_pos + e_rot * lever)  # tip error / h^4
    h = (MAGNUS_SHARE * tolerance / per_h4) ** 0.25
    n = max(1, math.ceil(length / h - 1e-9))
    return _ladder(min(n, MAX_STEPS))


def _ladder(n: int) -> int:
    """n rounded up to 1, 2, 3, 4, 6, 8, 12, 16, ...: few distinct grids to cache."""
    if n <= 4:
        return n
    p = 1 << (n - 1).bit_length()
    return 3 * p // 4 if n <= 3 * p // 4 else p


def chebyshev_count(lay: Layout, tolerance: float) -> int:
    """Chebyshev nodes on the curved overlap for a tip error within NODE_SHARE * tolerance.

    u (and so the frame, which solves a linear equation in u) is analytic but for poles
    where dn(x|m) = 0, at imaginary distance K'(m) >= pi/2 from the real x axis
    (x = sqrt(c)(L - s)). The Bernstein ellipse through the nearest possible pole has
    rho = beta + sqrt(1 + beta^2), beta = pi / lambda, and interpolation (and
    collocation) errors fall like rho^-(M-1) relative to the size of what is
    interpolated: |u| (1/m) over the piece, times the piece's length and lever arm (m).
    """
    piece = lay.curved_piece
    if piece is None:
        return 0
    lam = lay.stability_number
    if lam <= 0.0:
        return 2
    beta = math.pi / lam
    rho = beta + math.sqrt(1.0 + beta * beta)
    w = piece.w[0]
    scale = math.hypot(w[0, 0], w[1, 0]) + math.hypot(w[0, 1], w[1, 1]) + lay.share * 2.0 * lay.sqrt_c
    size = scale * piece.length * (lay.tip - piece.s0)     # m: what a relative error costs the tip
    allowed = NODE_SHARE * tolerance / size
    m = 1 + math.ceil(math.log(max(1.0 / allowed, 2.0)) / math.log(rho))
    # The frame also turns on the piece, by theta <= |u| length even where u hardly varies:
    # every derivative of it in t is bounded by theta^k, so interpolating it on m nodes of
    # [0, 1] errs by at most theta^m / (2^(2m - 1) m!).
    theta = scale * piece.length
    m_turn, bound = 1, theta / 2.0
    while bound > allowed and m_turn < MAX_NODES:
        m_turn += 1
        bound *= theta / (4.0 * m_turn)
    return int(min(max(m, m_turn + 2, MIN_NODES), MAX_NODES))


@lru_cache(maxsize=64)
def _cheb_nodes(m: int):
    """Chebyshev-Lobatto points on t in [0, 1] and their barycentric weights."""
    j = np.arange(m)
    t = 0.5 * (1.0 - np.cos(math.pi * j / (m - 1)))
    w = np.where(j % 2 == 0, 1.0, -1.0)
    w[0] *= 0.5
    w[-1] *= 0.5
    t.flags.writeable = w.flags.writeable = False
    return t, w


def _interp_matrix(nodes, weights, t):
    """Barycentric interpolation: values at t = matrix @ values at nodes."""
    t = np.asarray(t, dtype=float)
    diff = t[:, None] - nodes[None, :]
    exact = diff == 0.0
    diff = np.where(exact, 1.0, diff)
    q = weights[None, :] / diff
    mat = q / q.sum(axis=1, keepdims=True)
    hit = exact.any(axis=1)
    mat[hit] = exact[hit].astype(float)
    return mat


def _diff_matrix(nodes, weights):
    """Chebyshev differentiation on t: derivative at nodes = matrix @ values at nodes."""
    m = len(nodes)
    diff = nodes[:, None] - nodes[None, :]
    np.fill_diagonal(diff, 1.0)
    mat = (weights[None, :] / weights[:, None]) / diff
    np.fill_diagonal(mat, 0.0)
    mat[np.arange(m), np.arange(m)] = -mat.sum(axis=1)
    return mat


# --- SE(3) ----------------------------------------------------------------------------------

def _quat_to_matrix_map():
    """C (16, 16): the 4 x 4 homogeneous matrix (translation 0) = (q q^T).ravel() @ C.

    R = (w^2 - |v|^2) I + 2 v v^T + 2 w [v]x for q = (v, w); the corner 1 is |q|^2.
    """
    c = np.zeros((4, 4, 4, 4))
    x, y, z, w = range(4)
    for i, j in ((x, x), (y, y), (z, z), (w, w)):
        c[i, j, 3, 3] = 1.0
    for r in range(3):
        c[w, w, r, r] += 1.0
        for k in range(3):
            c[k, k, r, r] -= 1.0
    for r in range(3):
        for s in range(3):
            c[r, s, r, s] += 2.0
    # 2 w [v]x: (0, -z, y; z, 0, -x; -y, x, 0)
    for (r, s, k, sign) in ((0, 1, z, -1), (0, 2, y, 1), (1, 0, z, 1), (1, 2, x, -1), (2, 0, y, -1),
                            (2, 1, x, 1)):
        c[w, k, r, s] += sign
        c[k, w, r, s] += sign
    return c.reshape(16, 16)


_Q2M = _quat_to_matrix_map()


def exp_se3(omega, v):
    """exp of body twists (omega, v), each (P, 3) real or complex -> (P, 4, 4).

    The rotation comes from the unit quaternion (sin(theta/2) w/theta, cos(theta/2)) as
    one product of its monomials with a constant matrix; the translation is
    t = v + B w x v + C w x (w x v), B = (1 - cos theta)/theta^2 from half angles (no
    cancellation) and C = (theta - sin theta)/theta^3 = (1 - A)/theta^2, which multiplies a
    term of order theta^2 |v|. Complex arithmetic is analytic throughout (the Jacobian's
    tangents ride on it).
    """
    p = omega.shape[0]
    theta2 = np.einsum('ij,ij->i', omega, omega)
    theta2 += 1e-300  # theta = 0 gives sh = 1/2 and C = 0: both finite
    theta = np.sqrt(theta2)
    half = 0.5 * theta
    sh = np.sin(half)
    sh /= theta
    ch = np.cos(half)
    q = np.empty((p, 4), dtype=sh.dtype)
    np.multiply(omega, sh[:, None], out=q[:, :3])
    q[:, 3] = ch
    out = ((q[:, :, None] * q[:, None, :]).reshape(p, 16) @ _Q2M).reshape(p, 4, 4)
    b = 2.0 * sh * sh
    c = (1.0 - 2.0 * sh * ch) / theta2
    skew = (omega @ _SKEW).reshape(p, 3, 3)
    wv = skew @ v[:, :, None]
    t = wv * b[:, None, None]
    t += (skew @ wv) * c[:, None, None]
    t += v[:, :, None]
    out[:, :3, 3:] = t
    return out


# --- the plan: everything that depends on the grid, not on the input -----------------------

class Plan:
    """Cached arrays for one layout, sample count, step count and node count.

    Rows of the step table: the curved piece's steps (its Chebyshev intervals, each cut
    into equal steps no longer than length / n), then one row per exact piece, then one
    local row per sample on an exact piece. The chain runs over the pieces in order.
    Samples on the curved piece are interpolated (barycentric, spectral) from the poses
    at its Chebyshev nodes, which are chain nodes; the others are a chain node times
    their local row.
    """

    def __init__(self, lay: Layout, samples: int, n: int, m: int, model_kind: int):
        self.lay, self.samples, self.n, self.m, self.kind = lay, samples, n, m, model_kind
        pieces = lay.pieces
        # Torsion needs the elliptic profile on the curved piece; the other models have
        # constant alpha, so every piece is exact.
        self.magnus = model_kind == 0 and lay.curved is not None and lay.c > 0.0
        s_out = np.linspace(0.0, lay.tip, samples) if samples else np.empty(0)
        self.s = s_out
        piece_of = np.zeros(len(s_out), dtype=int)
        for k, p in enumerate(pieces):
            piece_of[s_out >= p.s0] = k
        cp = lay.curved_piece if self.magnus else None
        on_curved = (piece_of == lay.curved) if cp is not None else np.zeros(len(s_out), bool)
        self.curved_samples = np.flatnonzero(on_curved)
        self.exact_samples = np.flatnonzero(~on_curved)
        self.curved_rows = 0
        if cp is not None:
            t_nodes, w_nodes = _cheb_nodes(m)
            length = cp.length
            per = np.maximum(1, np.ceil(np.diff(t_nodes) * n - 1e-9).astype(int))
            t0 = np.repeat(t_nodes[:-1], per) + (np.arange(per.sum()) - np.repeat(np.cumsum(per) - per, per)) \
                * np.repeat(np.diff(t_nodes) / per, per)
            dt = np.repeat(np.diff(t_nodes) / per, per)
            g1, g2 = t0 + _G1 * dt, t0 + _G2 * dt
            i1 = _interp_matrix(t_nodes, w_nodes, g1)
            i2 = _interp_matrix(t_nodes, w_nodes, g2)
            h = dt * length
            kk = len(h)
            # P = h (u1 + u2) / 2, Q = C12 h (u2 - u1) and h Q: with the column map of
            # Layout.curved_map one product gives omega = P + P x Q and v = h e_z - h Q x e_z.
            pq = np.concatenate([0.5 * h[:, None] * (i1 + i2), _C12 * h[:, None] * (i2 - i1)])
            self.pq3 = np.concatenate([pq, h[:, None] * pq[kk:]])
            self.hz = np.zeros((kk, 3))
            self.hz[:, 2] = h
            self.h_curved = h
            self.curved_rows = kk
            self.m12 = lay.curved_map(model_kind)
            t_s = np.clip((s_out[self.curved_samples] - cp.s0) / length, 0.0, 1.0) if length > 0.0 \
                else np.zeros(len(self.curved_samples))
            self.dense = _interp_matrix(t_nodes, w_nodes, t_s)
            # Twist profile at the samples from alpha at the nodes (and alpha' at t = 0 for
            # the straight overlap before the curved piece).
            prof = np.zeros((len(s_out), m + 1))
            prof[self.curved_samples, :m] = self.dense
            for k, p in enumerate(pieces):
                sel = (piece_of == k) & ~on_curved
                if p.kind == STRAIGHT:
                    prof[sel, 0] = 1.0
                    prof[sel, m] = s_out[sel] - cp.s0
                elif p.kind == DISTAL:
                    prof[sel, m - 1] = 1.0
            self.profile = prof
            cheb_steps = np.concatenate([[0], np.cumsum(per)])
        # ---- exact pieces: one row each, then one local row per sample on them
        exact = [k for k, p in enumerate(pieces) if not (cp is not None and k == lay.curved)]
        self.exact_pieces = np.array(exact, dtype=int)
        ex_piece = list(exact) + [int(piece_of[i]) for i in self.exact_samples]
        ex_len = [pieces[k].length for k in exact] + [float(s_out[i] - pieces[piece_of[i]].s0)
                                                     for i in self.exact_samples]
        self.exact_piece_of_row = np.array([exact.index(k) for k in ex_piece], dtype=int)
        self.exact_len = np.array(ex_len)
        self.exact_len_col = self.exact_len[:, None]
        self.exact_rows = len(ex_len)
        self.w_exact = np.array([pieces[k].w[0 if model_kind != 2 else 1] for k in exact]).reshape(-1, 3, 4)
        self.s0_exact = np.array([pieces[k].s0 for k in exact])
        self.kind_exact = np.array([pieces[k].kind for k in exact], dtype=int)
        self.turns_exact = np.array([pieces[k].turns and pieces[k].kind == STRAIGHT for k in exact], dtype=bool)
        self.v_exact = np.zeros((len(ex_len), 3))
        self.v_exact[:, 2] = ex_len
        # The same as floats, for a single solve's few exact pieces.
        self.exact_scalar = tuple((int(pieces[k].kind), float(pieces[k].s0),
                                   tuple(tuple(float(x) for x in row) for row in self.w_exact[j]),
                                   bool(self.turns_exact[j])) for j, k in enumerate(exact))
        # ---- chain order and nodes (node 0 is the base)
        chain, start_node = [], []
        for k, p in enumerate(pieces):
            start_node.append(len(chain))
            if cp is not None and k == lay.curved:
                chain.extend(range(self.curved_rows))
            else:
                chain.append(self.curved_rows + exact.index(k))
        self.chain = np.array(chain, dtype=int)
        if cp is not None:
            self.cheb_nodes = start_node[lay.curved] + cheb_steps
        self.exact_node = np.array([start_node[piece_of[i]] for i in self.exact_samples], dtype=int)
        self.exact_row = self.curved_rows + len(exact) + np.arange(len(self.exact_samples))
        self.rows = self.curved_rows + self.exact_rows
        # Rows whose frame turns at the twist rate (straight overlap with the inner tube
        # curved): their rotation is followed by Rz(-r * length).
        turning = self.turns_exact[self.exact_piece_of_row] if self.exact_rows else np.zeros(0, bool)
        self.turn_rows = self.curved_rows + np.flatnonzero(turning)
        self.identity = np.eye(4)
        for arr in vars(self).values():
            if isinstance(arr, np.ndarray):
                arr.flags.writeable = False


@lru_cache(maxsize=256)
def plan(lay: Layout, samples: int, n: int, m: int, model_kind: int) -> Plan:
    return Plan(lay, samples, n, m, model_kind)


def clear_caches():
    """Forget every cached layout and plan (and the twist branches): a cold start."""
    from .torsion import branches
    for cached in (layout, plan, spectral, spectral_exact, _colloc, _cheb_nodes, branches):
        cached.cache_clear()


def quaternions(flat):
    """Unit quaternions (x, y, z, w), w >= 0, from homogeneous matrices (N, 16) row-major."""
    four_w2 = flat[:, 0] + flat[:, 5]
    four_w2 += flat[:, 10]
    four_w2 += 1.0
    if four_w2.min() > 0.25:
        # Rotations short of about 150 degrees: w is large, dividing by it is well conditioned.
        w4 = np.sqrt(four_w2)
        w4 *= 2.0
        q = np.empty((flat.shape[0], 4))
        np.subtract(flat[:, _QA], flat[:, _QB], out=q[:, :3])
        q[:, :3] /= w4[:, None]
        np.multiply(w4, 0.25, out=q[:, 3])
        q /= np.sqrt((q * q) @ _ONES4)[:, None]
        return q
    from .shape import quaternions_from_matrices
    return quaternions_from_matrices(flat.reshape(-1, 4, 4)[:, :3, :3])


_ONES4 = np.ones(4)
_QA = np.array([9, 2, 4])   # r21, r02, r10
_QB = np.array([6, 8, 1])   # r12, r20, r01


def _prefix_inplace(out):
    """Inclusive cumulative products along axis 0, in place (Hillis-Steele)."""
    n = out.shape[0]
    shift = 1
    while shift < n:
        out[shift:] = out[:-shift] @ out[shift:]
        shift *= 2
    return out


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def _turn_rows(steps, pl: Plan, rate):
    """Right-multiply the rotations of the turning rows by Rz(-rate * length)."""
    rr = pl.turn_rows
    gamma = rate * pl.exact_len[rr - pl.curved_rows]
    cg, sg = np.cos(gamma)[:, None], np.sin(gamma)[:, None]
    sub = steps[rr]
    c0, c1 = sub[:, :3, 0].copy(), sub[:, :3, 1].copy()
    sub[:, :3, 0] = c0 * cg - c1 * sg
    sub[:, :3, 1] = c0 * sg + c1 * cg
    steps[rr] = sub


def _exact_u(pl: Plan, alpha0: float, rate0: float, alpha_end: float, s_c: float) -> np.ndarray:
    """u (turned frame) at the start of each exact piece, (E, 3): floats, the pieces are few."""
    rows = []
    for kind, s0, w, turning in pl.exact_scalar:
        if kind == STRAIGHT:
            a0, r = alpha0 + rate0 * (s0 - s_c), rate0
        else:
            a0, r = alpha_end, 0.0
        ca, sa = math.cos(a0), math.sin(a0)
        u = [wi[0] + wi[1] * ca + wi[2] * sa + wi[3] * r for wi in w]
        if turning:
            u[2] += rate0
        rows.append(u)
    return np.array(rows)


def centerline_chain(lay: Layout, model_kind: int, alpha: float, a_distal: float, samples: int,
               tolerance: float):
    """(s, alpha at s, positions (N, 3), quaternions (N, 4)) for one solve.

    model_kind: 0 torsion, 1 rigid, 2 in_plane. alpha: the relative twist where it is
    constant (everywhere for rigid and in_plane, and for torsion when c = 0); a_distal:
    the shifted distal value a_L of the torsion model.

    Written for few numpy calls: for one solve their fixed cost, not the arithmetic, is
    what a centerline costs.
    """
    magnus = model_kind == 0 and lay.curved is not None and lay.c > 0.0
    if magnus:
        m = lay.nodes(tolerance)
        b_distal = a_distal - math.pi
        turns = math.floor(b_distal / TWO_PI + 0.5)
        wrapped = b_distal - TWO_PI * turns
        k, kp = math.sin(0.5 * wrapped), math.cos(0.5 * wrapped)
        sn, cn, dn, _ = ellipj(lay.nodes_x(m), min(k * k, 1.0))
        # f = [1, cos b, sin b, alpha'] at the nodes: tan(b/2) = k cn / k', b' = 2 sqrt(c) k k' sn/dn
        f = np.empty((m, 4))
        f[:, 0] = 1.0
        kcn = cn * k
        inv = kcn * kcn
        inv += kp * kp
        np.reciprocal(inv, out=inv)
        cos_b, sin_b, rate = f[:, 1], f[:, 2], f[:, 3]
        np.multiply(kcn, kcn, out=cos_b)
        np.subtract(kp * kp, cos_b, out=cos_b)
        cos_b *= inv
        np.multiply(kcn, inv, out=sin_b)
        sin_b *= 2.0 * kp
        np.divide(sn, dn, out=rate)
        rate *= 2.0 * k * kp * lay.sqrt_c
        n = curved_steps(lay, max(rate.max(), -rate.min()), max(sin_b.max(), -sin_b.min()), tolerance)
        pl = plan(lay, samples, n, m, model_kind)
        alpha_nodes = np.arctan2(kcn, kp)
        alpha_nodes *= 2.0
        alpha_nodes += TWO_PI * turns + math.pi - lay.phase
        alpha0, rate0, alpha_end = float(alpha_nodes[0]), float(rate[0]), a_distal - lay.phase
        g = pl.pq3 @ (f @ pl.m12)
        kk = pl.curved_rows
        omega = g[:kk, 3:6] * g[kk:2 * kk, 6:9]
        omega -= g[:kk, 6:9] * g[kk:2 * kk, 3:6]
        omega += g[:kk, 0:3]
        v = g[2 * kk:, 9:12] + pl.hz
        if pl.exact_rows:
            ue = _exact_u(pl, alpha0, rate0, alpha_end, lay.curved_start)
            omega = np.concatenate([omega, ue[pl.exact_piece_of_row] * pl.exact_len[:, None]])
            v = np.concatenate([v, pl.v_exact])
        profile = pl.profile @ np.append(alpha_nodes, rate0)
    else:
        pl = plan(lay, samples, 0, 0, model_kind)
        rate0 = 0.0
        ue = _exact_u(pl, alpha, 0.0, alpha, 0.0)
        omega = ue[pl.exact_piece_of_row] * pl.exact_len[:, None]
        v = pl.v_exact
        profile = np.full(samples, alpha)
    steps = exp_se3(omega, v)
    if len(pl.turn_rows) and rate0 != 0.0:
        _turn_rows(steps, pl, rate0)
    nodes = np.empty((len(pl.chain) + 1, 4, 4))
    np.take(steps, pl.chain, axis=0, out=nodes[1:])
    theta0 = -lay.outer_transmission * lay.share * rate0
    if theta0 != 0.0:
        nodes[0] = _rz(theta0)
        nodes[1] = nodes[0] @ nodes[1]
    else:
        nodes[0] = pl.identity
    _prefix_inplace(nodes[1:])
    if not len(pl.exact_samples):
        poses = pl.dense @ nodes[pl.cheb_nodes].reshape(-1, 16)
    else:
        poses = np.empty((samples, 16))
        poses[pl.exact_samples] = (nodes[pl.exact_node] @ steps[pl.exact_row]).reshape(-1, 16)
        if len(pl.curved_samples):
            poses[pl.curved_samples] = pl.dense @ nodes[pl.cheb_nodes].reshape(-1, 16)
    return pl.s, profile, poses[:, _POS], quaternions(poses)


_POS = np.array([3, 7, 11])
_IDENTITY_ADT = np.eye(6)
_IDENTITY_ADT.flags.writeable = False


# --- the spectral frame of the curved piece (single solves) --------------------------------------

SPECTRAL_MAX_NODES = 40   # beyond this the Magnus chain is cheaper than one dense solve

# z = [Re a, Im a, Re b, Im b] (the first row (a, b) of the SU(2) matrix) -> q = (x, y, z, w)
_Z2Q = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0]])
# monomials of z for R e_z = (-2 Re(ab), 2 Im(ab), |a|^2 - |b|^2)
_ZSEL = np.zeros((4, 16))
for _n, (_i, _j) in enumerate(((0, 2), (1, 3), (0, 3), (1, 2), (0, 0), (1, 1), (2, 2), (3, 3))):
    _ZSEL[_i, _n] = 1.0
    _ZSEL[_j, 8 + _n] = 1.0
_ZTAN = np.zeros((8, 3))
_ZTAN[0, 0], _ZTAN[1, 0] = -2.0, 2.0          # -2 (ar br - ai bi)
_ZTAN[2, 1], _ZTAN[3, 1] = 2.0, 2.0           # 2 (ar bi + ai br)
_ZTAN[4:8, 2] = (1.0, 1.0, -1.0, -1.0)


def _pose_map(q, p) -> np.ndarray:
    """(8, 8): a row [quaternion, position, 1] of a local pose times this matrix is the row
    of the pose (q, p) (x) local: q (x) q_local and p + R(q) p_local."""
    x, y, z, w = q
    out = _POSE_ZERO.copy()
    out.flat[_POSE_IDX] = (w, z, -y, -x, -z, w, x, -y, y, -x, w, -z, x, y, z, w,
                           1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w),
                           2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w),
                           2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y),
                           p[0], p[1], p[2])
    return out


_POSE_ZERO = np.zeros((8, 8))
_POSE_ZERO[7, 7] = 1.0
_POSE_IDX = np.array([0, 1, 2, 3, 8, 9, 10, 11, 16, 17, 18, 19, 24, 25, 26, 27,
                      36, 37, 38, 44, 45, 46, 52, 53, 54, 60, 61, 62])
_LOCAL_ZERO = np.zeros((6, 8))
_LOCAL_ZERO[1, 3] = _LOCAL_ZERO[4, 6] = _LOCAL_ZERO[5, 7] = 1.0
_LOCAL_IDX = np.array([0, 1, 2, 20, 21, 28, 29, 30])


def _adjoint_t(q, p, out):
    """Fill out (6, 6) with Ad^T of the pose (q, p): a twist row (w, v) @ Ad^T is
    (R w, R v + p x R w): blocks R^T, (skew(p) R)^T above, R^T below right."""
    x, y, z, w = q
    px, py, pz = p
    r = (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
         2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
         2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y))
    rt = (r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8])
    up = []
    for i in range(3):   # row i: p x (column i of R)
        cx, cy, cz = r[i], r[3 + i], r[6 + i]
        up += (py * cz - pz * cy, pz * cx - px * cz, px * cy - py * cx)
    out.flat[_ADT_IDX] = rt + rt + tuple(up)


_ADT_IDX = np.array([6 * i + j for i in range(3) for j in range(3)] + [6 * (3 + i) + 3 + j for i in range(3)
                                                                        for j in range(3)]
                    + [6 * i + 3 + j for i in range(3) for j in range(3)])


def _tip_map(p) -> np.ndarray:
    """(6, 6): a spatial twist row (w, v) @ map = (v + w x p, w), the velocity of the
    point p and the angular velocity (the Jacobian's rows)."""
    px, py, pz = p
    out = np.zeros((6, 6))
    out[3:, :3] = np.eye(3)
    out[:3, 3:] = np.eye(3)
    # w x p as a row: w @ skew(p), skew(p) = [[0, -pz, py], [pz, 0, -px], [-py, px, 0]]
    out[:3, :3] = [[0.0, -pz, py], [pz, 0.0, -px], [-py, px, 0.0]]
    return out


def _exact_local(u, turn_rate, template):
    """Rows [quaternion, position, 1] of the poses a distance delta (template[:, 4]) along a
    piece of constant u (turned frame), exactly: rotation exp(delta [u]) Rz(-turn_rate
    delta), position V(delta u) delta e_z, from f = [sin(th/2), cos(th/2), c2, c3, delta, 1]:
    q = (sin(th/2) n, cos(th/2)), p = c2 n x e_z + c3 n x (n x e_z) + delta e_z with
    c2 = (1 - cos th)/|u|, c3 = delta - sin(th)/|u|, th = delta |u|.
    """
    ux, uy, uz = u
    norm = math.sqrt(ux * ux + uy * uy + uz * uz)
    f = template.copy()
    deltas = template[:, 4]
    if norm == 0.0:
        f[:, 0] = 0.0
        f[:, 1] = 1.0
        f[:, 2] = 0.0
        f[:, 3] = 0.0
        nx = ny = nz = 0.0
    else:
        nx, ny, nz = ux / norm, uy / norm, uz / norm
        sh, ch = f[:, 0], f[:, 1]
        np.multiply(deltas, 0.5 * norm, out=sh)
        np.cos(sh, out=ch)
        np.sin(sh, out=sh)
        np.multiply(sh, sh, out=f[:, 2])
        f[:, 2] *= 2.0 / norm
        np.multiply(sh, ch, out=f[:, 3])
        f[:, 3] *= -2.0 / norm
        f[:, 3] += deltas
    basis = _LOCAL_ZERO.copy()
    basis.flat[_LOCAL_IDX] = (nx, ny, nz, ny, -nx, nx * nz, ny * nz, nz * nz - 1.0)
    out = f @ basis
    if turn_rate != 0.0:
        g = (-0.5 * turn_rate) * deltas
        s, c = np.sin(g), np.cos(g)
        x, y, z, w = out[:, 0].copy(), out[:, 1].copy(), out[:, 2].copy(), out[:, 3].copy()
        out[:, 0] = x * c + y * s
        out[:, 1] = y * c - x * s
        out[:, 2] = z * c + w * s
        out[:, 3] = w * c - z * s
    return out


def centerline(lay: Layout, model_kind: int, alpha: float, a_distal: float, samples: int,
               tolerance: float, keep: dict | None = None):
    """(s, alpha at s, positions (N, 3), quaternions (N, 4)) for one solve.

    model_kind: 0 torsion, 1 rigid, 2 in_plane. alpha: the relative twist where it is
    constant (everywhere for rigid and in_plane, and for torsion when c = 0); a_distal:
    the shifted distal value a_L of the torsion model. keep: a dict to fill with what
    the Jacobian reuses (the collocation's factors, the pieces' end poses).

    Written for few numpy calls: for one solve their fixed cost, not the arithmetic, is
    what a centerline costs.
    """
    magnus = model_kind == 0 and lay.curved is not None and lay.c > 0.0
    rate0 = 0.0
    alpha0 = alpha_end = alpha
    s_c = 0.0
    if magnus:
        m = lay.nodes(tolerance)
        if m > SPECTRAL_MAX_NODES and keep is None:
            return centerline_chain(lay, model_kind, alpha, a_distal, samples, tolerance)
        sp = spectral(lay, m, samples, model_kind)
        b_distal = a_distal - math.pi
        turns = math.floor(b_distal / TWO_PI + 0.5)
        wrapped = b_distal - TWO_PI * turns
        k, kp = math.sin(0.5 * wrapped), math.cos(0.5 * wrapped)
        sn, cn, dn, _ = ellipj(lay.nodes_x(m), min(k * k, 1.0))
        # f = [1, cos b, sin b, alpha'] at the nodes: tan(b/2) = k cn / k', b' = 2 sqrt(c) k k' sn/dn
        f = np.empty((m, 4))
        f[:, 0] = 1.0
        kcn = cn * k
        inv = kcn * kcn
        inv += kp * kp
        np.reciprocal(inv, out=inv)
        cos_b, sin_b, rate = f[:, 1], f[:, 2], f[:, 3]
        np.multiply(kcn, kcn, out=cos_b)
        np.subtract(kp * kp, cos_b, out=cos_b)
        cos_b *= inv
        np.multiply(kcn, inv, out=sin_b)
        sin_b *= 2.0 * kp
        np.divide(sn, dn, out=rate)
        rate *= 2.0 * k * kp * lay.sqrt_c
        co = sp.colloc
        at = co.a0t.copy()   # A^T in C order: A in Fortran order, solved in place
        u_nodes = f @ sp.w_u
        at.ravel()[co.idx_t] = co.base + (u_nodes[1:] @ co.gmap).ravel()
        lu, piv, y, _ = _zgesv(at.T, co.rhs, overwrite_a=1)
        z = y.view(float).reshape(m, 4)
        zz = z @ _ZSEL
        frames = np.empty((m, 8))
        np.matmul(z, _Z2Q, out=frames[:, :4])
        np.matmul(co.integ, (zz[:, :8] * zz[:, 8:]) @ _ZTAN, out=frames[:, 4:7])
        frames[:, 7] = 1.0
        prof_in = np.empty(m + 2)
        np.arctan2(kcn, kp, out=prof_in[:m])
        offset = TWO_PI * turns + math.pi - lay.phase
        prof_in[m] = offset
        rate0 = prof_in[m + 1] = float(rate[0])
        alpha0, alpha_end = 2.0 * float(prof_in[0]) + offset, a_distal - lay.phase
        s_c = lay.curved_start
        profile = sp.profile @ prof_in
    else:
        sp = spectral_exact(lay, samples, model_kind)
        profile = np.full(samples, alpha)
    theta0 = -lay.outer_transmission * lay.share * rate0
    if magnus and sp.single and theta0 == 0.0:   # the curved piece is the whole robot
        out = sp.pieces[0][2] @ frames
        if keep is not None:
            keep.update(magnus=True, rate0=rate0, alpha0=alpha0, alpha_end=alpha_end, theta0=0.0,
                        ends=[frames[-1]], exact_u=[None], m=m, f=f, y=y, frames=frames, z=z, u=u_nodes)
            end = frames[-1, :7].tolist()
            adt = np.zeros((2, 6, 6))
            adt[0] = _IDENTITY_ADT
            _adjoint_t(end[:4], end[4:], adt[1])
            keep.update(adt=adt, tip_map=_tip_map(end[4:]))
        out = out[:-1]
        quat = out[:, :4]
        norm = np.sqrt((quat * quat) @ _ONES4)
        norm = np.copysign(norm, quat[:, 3])   # w >= 0
        quat /= norm[:, None]
        return sp.s, profile, out[:, 4:7], quat
    if keep is not None:
        base_q = (0.0, 0.0, math.sin(0.5 * theta0), math.cos(0.5 * theta0))
        adt = np.zeros((len(sp.pieces) + 1, 6, 6))
        _adjoint_t(base_q, (0.0, 0.0, 0.0), adt[0])
        keep.update(magnus=magnus, rate0=rate0, alpha0=alpha0, alpha_end=alpha_end, theta0=theta0, ends=[],
                    exact_u=[], adt=adt)
        if magnus:
            keep.update(m=m, f=f, y=y, frames=frames, z=z, u=u_nodes)
    out = np.empty((samples, 8))
    pose = None if theta0 == 0.0 else _pose_map((0.0, 0.0, math.sin(0.5 * theta0), math.cos(0.5 * theta0)),
                                                 (0.0, 0.0, 0.0))
    last = len(sp.pieces) - 1
    for n_piece, (kind, sel, extra, info) in enumerate(sp.pieces):
        if kind == CURVED:
            both = extra @ frames    # the samples and, last, the piece's end
            if keep is not None:
                keep['exact_u'].append(None)
        else:
            s0, w, turning = info
            if kind == STRAIGHT:
                a0, r = alpha0 + rate0 * (s0 - s_c), rate0
            else:
                a0, r = alpha_end, 0.0
            ca, sa = math.cos(a0), math.sin(a0)
            uu = [wi[0] + wi[1] * ca + wi[2] * sa + wi[3] * r for wi in w]
            if turning:
                uu[2] += rate0
            both = _exact_local(uu, rate0 if turning else 0.0, extra)
            if keep is not None:
                keep['exact_u'].append(uu)
        if keep is not None:
            keep['ends'].append(both[-1].copy())
        if pose is not None:
            both = both @ pose
        if len(sel):
            out[sel] = both[:-1]
        if n_piece < last or keep is not None:
            end = both[-1].tolist()
            pose = _pose_map(end[:4], end[4:7])
            if keep is not None:
                _adjoint_t(end[:4], end[4:7], keep['adt'][n_piece + 1])
                keep['tip_map'] = _tip_map(end[4:7])
    quat = out[:, :4]
    norm = np.sqrt((quat * quat) @ _ONES4)
    norm = np.copysign(norm, quat[:, 3])   # w >= 0
    quat /= norm[:, None]
    return sp.s, profile, out[:, 4:7], quat


def _template(deltas, length):
    """(k + 1, 6) rows [., ., ., ., delta, 1] for the sample distances and the piece's end."""
    f = np.zeros((len(deltas) + 1, 6))
    f[:-1, 4] = deltas
    f[-1, 4] = length
    f[:, 5] = 1.0
    f.flags.writeable = False
    return f


class _ExactOnly:
    """The pieces of a layout without a curved piece (or a model of constant twist)."""

    def __init__(self, lay: Layout, samples: int, model_kind: int):
        s_out = np.linspace(0.0, lay.tip, samples)
        self.s = s_out
        piece_of = np.zeros(samples, dtype=int)
        for k, p in enumerate(lay.pieces):
            piece_of[s_out >= p.s0] = k
        pieces = []
        for k, p in enumerate(lay.pieces):
            sel = np.flatnonzero(piece_of == k)
            wk = p.w[0 if model_kind != 2 else 1]
            pieces.append((DISTAL if p.kind == CURVED else int(p.kind), sel, _template(s_out[sel] - p.s0, p.length),
                           (float(p.s0), tuple(tuple(float(x) for x in row) for row in wk), False)))
        self.pieces = tuple(pieces)
        self.s.flags.writeable = False


@lru_cache(maxsize=128)
def spectral_exact(lay: Layout, samples: int, model_kind: int) -> _ExactOnly:
    return _ExactOnly(lay, samples, model_kind)


from scipy.linalg.lapack import zgesv as _zgesv  # noqa: E402


# --- batches: tip poses for a sweep (and the Jacobian's tangents) ---------------------------------

def _qmul(q1, q2):
    """Hamilton products of quaternion arrays (..., 4), (x, y, z, w)."""
    x1, y1, z1, w1 = np.moveaxis(q1, -1, 0)
    x2, y2, z2, w2 = np.moveaxis(q2, -1, 0)
    return np.stack([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                     w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2], -1)


def _qrot(q, v):
    """R(q) v for quaternion arrays (..., 4) and vectors (..., 3)."""
    qv = q[..., :3]
    t = 2.0 * np.cross(qv, v)
    return v + q[..., 3:4] * t + np.cross(qv, t)


def _exact_end(u, rate, length):
    """Poses (q (B, 4), p (B, 3)) after a piece of constant u (B, 3) (turned frame) and
    length (B,) m, followed by the turn Rz(-rate * length) (rate (B,) or 0).

    Analytic in its arguments (no branches, complex-safe): u = 0 is reached through
    |u| = 1e-150, where every coefficient is finite and the limit is exact.
    """
    norm = np.sqrt(np.einsum('...i,...i->...', u, u) + 1e-300)
    n = u / norm[..., None]
    half = 0.5 * norm * length
    sh, ch = np.sin(half), np.cos(half)
    q = np.concatenate([n * sh[..., None], ch[..., None]], -1)
    c2 = 2.0 * sh * sh / norm
    c3 = length - 2.0 * sh * ch / norm
    nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
    p = np.stack([c2 * ny + c3 * nx * nz, -c2 * nx + c3 * ny * nz, length + c3 * (nz * nz - 1.0)], -1)
    g = -0.5 * rate * length
    zero = np.zeros_like(g)
    turn = np.stack([zero, zero, np.sin(g), np.cos(g)], -1)
    return _qmul(q, turn), p


def _features(lay: Layout, m: int, a_distal):
    """Batch of twists at the m nodes: f = [1, cos b, sin b, alpha'] (B, m, 4), alpha (B, m),
    and the elliptic pieces (B, m) the Jacobian needs: slope = b'/sqrt(c), sin b."""
    a_distal = np.asarray(a_distal, dtype=float)
    b_distal = a_distal - math.pi
    turns = np.round(b_distal / TWO_PI)
    wrapped = b_distal - TWO_PI * turns
    k = np.sin(0.5 * wrapped)[:, None]
    kp = np.cos(0.5 * wrapped)[:, None]
    sn, cn, dn, _ = ellipj(lay.nodes_x(m)[None, :], np.minimum(k * k, 1.0))
    kcn = k * cn
    inv = 1.0 / (kp * kp + kcn * kcn)
    f = np.empty(sn.shape + (4,))
    f[..., 0] = 1.0
    f[..., 1] = (kp * kp - kcn * kcn) * inv
    f[..., 2] = 2.0 * kp * kcn * inv
    slope = 2.0 * k * kp * sn / dn
    f[..., 3] = lay.sqrt_c * slope
    alpha = 2.0 * np.arctan2(kcn, kp) + (TWO_PI * turns + math.pi - lay.phase)[:, None]
    return f, alpha, slope


class _Colloc:
    """The collocation of the SU(2) frame equation on one layout's curved piece, m nodes.

    Unknowns interleaved (a_0, b_0, a_1, b_1, ...); rows 2j, 2j+1: the equations for a, b
    at node j (j = 0: the initial values a = 1, b = 0). A = kron(D, I2) - length G(u_j) on
    the 2 x 2 diagonal blocks; the per-solve part is the 4 (m - 1) block entries.
    """

    def __init__(self, lay: Layout, m: int):
        cp = lay.curved_piece
        length = cp.length
        t, w = _cheb_nodes(m)
        d = _diff_matrix(t, w)
        n2 = 2 * m
        a0 = np.kron(d, np.eye(2)).astype(complex)
        a0[0:2, :] = 0.0
        a0[0, 0] = a0[1, 1] = 1.0
        j = np.arange(1, m)
        rows = np.stack([2 * j, 2 * j, 2 * j + 1, 2 * j + 1], 1).ravel()
        cols = np.stack([2 * j, 2 * j + 1, 2 * j, 2 * j + 1], 1).ravel()
        self.idx = rows * n2 + cols             # into A (C order), matching (u[1:] @ gmap).ravel()
        self.idx_t = cols * n2 + rows           # into A^T (C order) = A in Fortran order
        self.base = a0.ravel()[self.idx]
        self.a0 = a0
        self.a0t = np.ascontiguousarray(a0.T)
        # columns G11, G21, G12, G22 of G = -i (u . sigma)/2, times -length, as maps of u
        self.gmap = -length * np.array([[0.0, -0.5j, -0.5j, 0.0], [0.0, 0.5, -0.5, 0.0],
                                        [-0.5j, 0.0, 0.0, 0.5j]])
        self.rhs = np.zeros(n2, dtype=complex)
        self.rhs[0] = 1.0
        di = d.copy()
        di[0] = 0.0
        di[0, 0] = 1.0
        e = np.eye(m)
        e[0] = 0.0
        self.integ = length * (np.linalg.inv(di) @ e)   # F(t_j) = int_0^t_j f ds
        self.w_u = {kind: lay.curved_map(kind)[:, :3] for kind in (0, 1, 2)}
        for arr in (self.idx, self.idx_t, self.base, self.a0, self.a0t, self.gmap, self.rhs, self.integ):
            arr.flags.writeable = False


@lru_cache(maxsize=128)
def _colloc(lay: Layout, m: int) -> _Colloc:
    return _Colloc(lay, m)


class Spectral:
    """Cached arrays for one layout's samples with the spectral frame on the curved piece.

    On the curved piece the frame's SU(2) matrix S (R = R(S)) obeys S' = S G(u),
    G = -i (u . sigma) / 2; its first row y = (a, b) is collocated at the m Chebyshev
    nodes (see _Colloc): one complex solve gives the relative frame at the nodes, exact
    up to the spectral error of the nodes; the positions follow by Chebyshev integration
    of R e_z; the samples by barycentric interpolation.
    """

    def __init__(self, lay: Layout, m: int, samples: int, model_kind: int):
        cp = lay.curved_piece
        length = cp.length
        t, w = _cheb_nodes(m)
        self.colloc = _colloc(lay, m)
        self.w_u = self.colloc.w_u[model_kind]
        self.m = m
        s_out = np.linspace(0.0, lay.tip, samples)
        self.s = s_out
        piece_of = np.zeros(samples, dtype=int)
        for k, p in enumerate(lay.pieces):
            piece_of[s_out >= p.s0] = k
        pieces = []
        for k, p in enumerate(lay.pieces):
            sel = np.flatnonzero(piece_of == k)
            if k == lay.curved:
                t_s = np.clip((s_out[sel] - p.s0) / length, 0.0, 1.0) if length > 0.0 else np.zeros(len(sel))
                dense = _interp_matrix(t, w, np.append(t_s, 1.0))
                dense.flags.writeable = False
                pieces.append((CURVED, sel, dense, None))
            else:
                wk = p.w[0 if model_kind != 2 else 1]
                pieces.append((int(p.kind), sel, _template(s_out[sel] - p.s0, p.length),
                               (float(p.s0), tuple(tuple(float(x) for x in row) for row in wk),
                                bool(p.turns and p.kind == STRAIGHT))))
        self.pieces = tuple(pieces)
        self.single = len(pieces) == 1
        # alpha at the samples = profile @ [atan2(k cn, k') at the nodes, offset, alpha'(s_c)]
        # with alpha_node = 2 atan2(.) + offset (and the straight overlap linear before s_c).
        prof = np.zeros((samples, m + 2))
        for kind, sel, dense_or_d, _ in pieces:
            if kind == CURVED:
                prof[sel, :m] = 2.0 * dense_or_d[:-1]
                prof[sel, m] = dense_or_d[:-1].sum(axis=1)
            elif kind == STRAIGHT:
                prof[sel, 0] = 2.0
                prof[sel, m] = 1.0
                prof[sel, m + 1] = s_out[sel] - cp.s0
            else:
                prof[sel, m - 1] = 2.0
                prof[sel, m] = 1.0
        self.profile = prof
        for arr in (self.s, self.profile):
            arr.flags.writeable = False


@lru_cache(maxsize=128)
def spectral(lay: Layout, m: int, samples: int, model_kind: int) -> Spectral:
    return Spectral(lay, m, samples, model_kind)


def spectral_frames(lay: Layout, m: int, u):
    """The curved piece's relative frames at its m nodes for a batch of u (B, m, 3):
    q (B, m, 4) and p (B, m, 3), one collocation solve each."""
    co = _colloc(lay, m)
    b = u.shape[0]
    n2 = 2 * m
    a = np.broadcast_to(co.a0, (b, n2, n2)).copy()
    a.reshape(b, -1)[:, co.idx] = co.base + (u[:, 1:] @ co.gmap).reshape(b, -1)
    y = np.linalg.solve(a, np.broadcast_to(co.rhs, (b, n2))[..., None])[..., 0]
    z = y.view(float).reshape(b, m, 4)        # Re a, Im a, Re b, Im b per node
    zz = z @ _ZSEL
    return z @ _Z2Q, co.integ @ ((zz[..., :8] * zz[..., 8:]) @ _ZTAN)


def tip_poses(lay: Layout, model_kind: int, alpha, a_distal, tolerance: float):
    """Tip frames (q (B, 4), p (B, 3)) for a batch: alpha (B,) the constant relative twist
    (rigid, in_plane, or torsion with c = 0), a_distal (B,) the torsion model's a_L."""
    alpha = np.asarray(alpha, dtype=float)
    b = alpha.shape[0]
    magnus = model_kind == 0 and lay.curved is not None and lay.c > 0.0
    rate0 = np.zeros(b)
    alpha0 = alpha_end = alpha
    s_c = 0.0
    curved = None
    if magnus:
        m = lay.nodes(tolerance)
        if m > SPECTRAL_MAX_NODES:  # long curved overlap: the Magnus chain, one input at a time
            out = [centerline_chain(lay, model_kind, float(x), float(a), 2, tolerance) for x, a in
                   zip(alpha, np.asarray(a_distal, dtype=float))]
            return np.array([o[3][-1] for o in out]), np.array([o[2][-1] for o in out])
        f, al, _ = _features(lay, m, a_distal)
        u = f @ lay.curved_map(model_kind)[:, :3]
        q_c, p_c = spectral_frames(lay, m, u)
        curved = (q_c[:, -1], p_c[:, -1])
        rate0 = f[:, 0, 3]
        alpha0 = al[:, 0]
        alpha_end = np.asarray(a_distal, dtype=float) - lay.phase
        s_c = lay.curved_start
    theta0 = -lay.outer_transmission * lay.share * rate0
    q = np.stack([np.zeros(b), np.zeros(b), np.sin(0.5 * theta0), np.cos(0.5 * theta0)], -1)
    p = np.zeros((b, 3))
    for n_piece, piece in enumerate(lay.pieces):
        if magnus and n_piece == lay.curved:
            ql, pl_ = curved
        else:
            w = piece.w[0 if model_kind != 2 else 1]
            if piece.kind == STRAIGHT:
                a0, r = alpha0 + rate0 * (piece.s0 - s_c), rate0
            else:
                a0, r = alpha_end, np.zeros(b)
            f0 = np.stack([np.ones(b), np.cos(a0), np.sin(a0), r], -1)
            uu = f0 @ w.T
            turning = piece.turns and piece.kind == STRAIGHT
            if turning:
                uu[:, 2] += rate0
            ql, pl_ = _exact_end(uu, rate0 if turning else np.zeros(b), np.full(b, piece.length))
        p = p + _qrot(q, pl_)
        q = _qmul(q, ql)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.where(q[:, 3:4] < 0.0, -1.0, 1.0), p
