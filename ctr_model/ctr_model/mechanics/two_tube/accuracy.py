"""How accurate a centerline is asked to be, and what that costs (docs/model.md §8.2, §8.4).

One tolerance, the bound on every centerline point's integration error (m, 1e-9 by
default), decides the discretisation of the only piece that needs one, the curved
overlap: the Chebyshev node count of its spectral frame (chebyshev_count, from the
distance of u's nearest pole) and, for long curved overlaps, the step count of the
Magnus chain (curved_steps, from a bound on u's derivatives). Half of the tolerance goes
to each. The layout (pieces.py) caches the node count per tolerance.
"""
from __future__ import annotations

import math

__all__ = ['SPECTRAL_MAX_NODES', 'uses_chain', 'chebyshev_count', 'curved_steps']

MAX_STEPS = 1 << 14    # Magnus steps on the curved overlap at most
MAX_NODES = 512        # Chebyshev nodes at most
MIN_NODES = 6          # and at least
MAGNUS_SHARE = 0.5     # of the tolerance, for the Magnus truncation (bound with SAFETY)
SAFETY = 1.0           # on the leading-order Magnus bound
NODE_SHARE = 0.5       # of the tolerance, for the Chebyshev nodes (interpolation, collocation)
SPECTRAL_MAX_NODES = 40   # beyond this the Magnus chain is cheaper than one dense solve


def uses_chain(m: int) -> bool:
    """Whether a curved overlap of m nodes is integrated by the Magnus chain rather than
    one dense collocation solve (a solve with a Jacobian always collocates: it reuses it).
    """
    return m > SPECTRAL_MAX_NODES


def curved_steps(lay, rate_max: float, sin_max: float, tolerance: float) -> int:
    """Magnus steps on the curved overlap so that the tip's truncation error stays within
    MAGNUS_SHARE * tolerance (m), from bounds on u's derivatives (docs/model.md §8.4).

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


def chebyshev_count(lay, tolerance: float) -> int:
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

