"""The twist along the overlap: its coefficients and its closed form (docs/model.md §3.3, §5-§7).

With a = alpha + (phi2 - phi1) (the relative twist shifted by the precurvature
directions) the corrected Euler-Lagrange equation is a'' = c(s) sin(a), with
c piecewise constant along the overlap [0, L]:

* c > 0 on [s_c, L], where both tubes are curved. Because both curved sections are
  distal and the overlap ends where the first tube ends, this is always one interval
  that ends at the overlap end, so the torque-free condition a'(L) = 0 makes it a
  pendulum with a turning point at L: the closed form of docs/model.md §6.1.
* c = 0 on [0, s_c] (one of the tubes straight): a is linear there.

Base condition: a(0) - tau a'(0) = psi + phi2 - phi1 (tau = 0: rigid transmission).

Shooting from the distal end, the input that holds a given distal value a_L is an
explicit function, ``input_for(a_L) = a(0) - tau a'(0)``, with no integration
(docs/model.md §6.2); torsion.py finds its roots and follows its branches.

Closed form on [s_c, L] with b = a - pi, x = sqrt(c) (L - s), b_L reduced to
[-pi, pi], k = sin(b_L / 2), k' = cos(b_L / 2), m = k^2:

    sin(b/2) = k cd(x | m)   <=>   tan(b/2) = k cn(x | m) / k'
    b'(s) = 2 sqrt(c) k k' sn(x | m) / dn(x | m)

The tangent form stays well conditioned near the separatrix (k' -> 0, inputs near 0),
where inverting sin(b/2) ~ +-1 would lose half the digits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.special import ellipj

from ..tubes import Tube, TubeSet

__all__ = ['TWO_PI', 'TwistCoefficients', 'twist_coefficients', 'Overlap', 'overlap',
           'effective_precurvature', 'elliptic_modulus', 'jacobi_elliptic', 'elliptic', 'closed_form_nodes',
           'closed_form_batch', 'twist_state', 'input_for', 'input_for_scalar', 'jacobi_transfer',
           'jacobi_positive']

TWO_PI = 2.0 * math.pi


def effective_precurvature(tube: Tube) -> tuple[float, float]:
    """(kappa >= 0, angle): a negative precurvature is the same tube turned by pi."""
    if tube.precurvature < 0.0:
        return -tube.precurvature, tube.precurvature_angle + math.pi
    return tube.precurvature, tube.precurvature_angle


@dataclass(frozen=True)
class Overlap:
    """The coefficients of the twist problem for one tube set and translation.

    Lengths in m, stiffnesses in N m^2, c in 1/m^2, angles in rad.
    """

    translation: float
    outer_length: float        # L1, m
    overlap_length: float      # L = min(L1, L1 + d): where the overlap ends
    tip_length: float          # max(L1, L1 + d): arc length of the robot's tip
    curved_start: float        # s_c: start of the interval where both tubes are curved
    outer_curved_start: float  # where the outer tube's curved section starts
    inner_curved_start: float  # where the inner tube's curved section starts (may be < 0)
    k1: float
    k2: float
    g1: float
    g2: float
    kappa1: float
    kappa2: float
    phi1: float
    phi2: float
    c: float                   # c on [s_c, L]; 0 where either tube is straight
    tau: float                 # transmission compliance length, m (docs/model.md §5)
    torque_share_outer: float  # g2 / (g1 + g2): theta1' = -torque_share_outer * alpha' (zero total torque)

    @property
    def sqrt_c(self) -> float:
        return math.sqrt(self.c)

    @property
    def curved_overlap(self) -> float:
        return self.overlap_length - self.curved_start

    @property
    def stability_number(self) -> float:
        """lambda = sqrt(c) * (length of the overlap where c > 0)."""
        return self.sqrt_c * self.curved_overlap

    @property
    def tau_effective(self) -> float:
        """tau plus the straight overlap before s_c, which twists linearly like a transmission."""
        return self.tau + self.curved_start

    @property
    def stability_margin(self) -> float:
        """cos(lambda) - tau_eff sqrt(c) sin(lambda): > 0 means one equilibrium for every input."""
        lam = self.stability_number
        return math.cos(lam) - self.tau_effective * self.sqrt_c * math.sin(lam)

    @property
    def phase(self) -> float:
        """phi2 - phi1: a = alpha + phase."""
        return self.phi2 - self.phi1



class TwistCoefficients(NamedTuple):
    """The material coefficients of the twist problem at one translation (docs/model.md §3.3, §5).

    kappa, phi: the tubes' effective precurvatures (1/m, >= 0) and their directions (rad);
    k = E I and g = G J (N m^2); c (1/m^2) where both curved sections overlap (0 if either
    tube is straight); tau (m) the transmission compliance length and tau_slope its rate
    d tau / d d; share = g2 / (g1 + g2), with theta1' = -share alpha' (zero total torque).
    """

    kappa1: float
    phi1: float
    kappa2: float
    phi2: float
    k1: float
    k2: float
    g1: float
    g2: float
    c: float
    tau: float
    tau_slope: float
    share: float


def twist_coefficients(tubes: TubeSet, d: float) -> TwistCoefficients:
    """The coefficients of the twist problem at translation ``d`` (m, already checked): the one
    place c and tau are computed (Overlap and the pieces' Layout both take them from here).

    c = k1 k2 kappa1 kappa2 / (k1 + k2) (g1 + g2) / (g1 g2) (docs/model.md §3.3);
    tau = (Lt2 g1 + Lt1 g2) / (g1 + g2), Lt2 = the inner transmission less d (§5).
    """
    outer, inner = tubes.outer, tubes.inner
    kappa1, phi1 = effective_precurvature(outer)
    kappa2, phi2 = effective_precurvature(inner)
    k1, k2 = outer.bending_stiffness, inner.bending_stiffness
    g1, g2 = outer.torsional_stiffness, inner.torsional_stiffness
    c = 0.0
    if kappa1 > 0.0 and kappa2 > 0.0:
        c = k1 * k2 * kappa1 * kappa2 / (k1 + k2) * (g1 + g2) / (g1 * g2)
    # The inner carriage holds the inner tube's base: advancing it by d shortens its
    # transmission by d (0 stays rigid); TubeSet has checked it stays positive.
    lt2 = inner.transmission_length - d if inner.transmission_length > 0.0 else 0.0
    tau = (lt2 * g1 + outer.transmission_length * g2) / (g1 + g2)
    tau_slope = -g1 / (g1 + g2) if inner.transmission_length > 0.0 else 0.0
    return TwistCoefficients(kappa1, phi1, kappa2, phi2, k1, k2, g1, g2, c, tau, tau_slope, g2 / (g1 + g2))


def overlap(tubes: TubeSet, translation: float) -> Overlap:
    """The coefficients of the twist problem at ``translation`` (m), checked against the limits.

    The curved overlap's start is not snapped to the other piece ends (pieces.Layout does
    that, for the pieces): c is 0 where the curved overlap is empty.
    """
    d = tubes.check_translation(translation)
    outer, inner = tubes.outer, tubes.inner
    l1 = outer.length
    length = min(l1, l1 + d)
    tip = max(l1, l1 + d)
    outer_start = outer.straight_length
    inner_start = l1 + d - inner.curved_length
    co = twist_coefficients(tubes, d)
    curved_start = min(max(0.0, outer_start, inner_start), length)
    c = co.c
    if curved_start >= length or co.kappa1 == 0.0 or co.kappa2 == 0.0:
        c = 0.0
        curved_start = length
    return Overlap(d, l1, length, tip, curved_start, outer_start, inner_start,
                   co.k1, co.k2, co.g1, co.g2, co.kappa1, co.kappa2, co.phi1, co.phi2, c, co.tau, co.share)


# --- the closed form (docs/model.md §6.1), the one place it is written ----------------------
#
# Every face evaluates, for distal value(s) b_L and x = sqrt(c) (L - s):
#   turns = the nearest integer to b_L / (2 pi), wrapped = b_L - 2 pi turns in [-pi, pi],
#   k = sin(wrapped / 2), k' = cos(wrapped / 2), sn, cn, dn = jacobi_elliptic(x, k, k'),
#   b = 2 atan2(k cn, k') + 2 pi turns, b' / sqrt(c) = 2 k k' sn / dn,
#   cos b = (k'^2 - (k cn)^2) / (k'^2 + (k cn)^2), sin b = 2 k' k cn / (k'^2 + (k cn)^2).
# The faces differ in what they are given (one b_L or many, one x or many), so in how they
# spend numpy calls, and in the order of a few roundings (cos b divided by k'^2 + (k cn)^2 or
# multiplied by its reciprocal; the products of sin b and b'), kept as each has always been
# so that every value stays the same to the bit; never in the formula. The array faces share
# elliptic_modulus and jacobi_elliptic; the two faces on one distal value (input_for_scalar,
# closed_form_nodes) take turns, k, k' and dn's bound on Python numbers in their own three
# lines, because a function call there costs about 1 % of a solve (counted by
# benchmarks/count_instructions.py). The nearest integer is taken half to even (np.round,
# round) everywhere but in closed_form_nodes, which rounds half up (floor(x + 1/2)): at the
# exact half-integers b_L / (2 pi) = n + 1/2 (a_L = 2 pi (n + 1), n != -1) the two turns give
# the same b to rounding, but not the same bits, and a solve's values there have always been
# the half-up ones.

def elliptic_modulus(b_distal):
    """(turns, k, k') for distal values b_L (arrays), turns rounded half to even."""
    turns = np.round(b_distal / TWO_PI)
    wrapped = b_distal - TWO_PI * turns
    return turns, np.sin(0.5 * wrapped), np.cos(0.5 * wrapped)


def jacobi_elliptic(x, k, kp):
    """sn, cn, dn of x for m = k^2 (k = sin(b_L/2), kp = k' = cos(b_L/2); arrays broadcast).

    dn >= |k'| holds exactly; near the separatrix m rounds to 1 and scipy returns the
    hyperbolic limit, whose dn falls below |k'| once x passes K(m) (long curved overlaps).
    The bound keeps b'/sqrt(c) = 2 k k' sn/dn within its true range [-2, 2] there.
    """
    sn, cn, dn, _ = ellipj(x, np.minimum(k * k, 1.0))
    return sn, cn, np.maximum(dn, np.abs(kp))


def elliptic(b_distal, x, with_cos=True):
    """(b, b'/sqrt(c), cos b) at x = sqrt(c)(L - s), for distal values b_distal (arrays broadcast)."""
    b_distal = np.asarray(b_distal, dtype=float)
    turns, k, kp = elliptic_modulus(b_distal)
    sn, cn, dn = jacobi_elliptic(x, k, kp)
    kcn = k * cn
    half = np.arctan2(kcn, kp)
    b = 2.0 * half + TWO_PI * turns
    slope = 2.0 * k * kp * sn / dn
    if not with_cos:
        return b, slope, None
    dn2 = kp * kp + kcn * kcn
    cos_b = (kp * kp - kcn * kcn) / dn2
    return b, slope, cos_b


def closed_form_nodes(b_distal: float, x: np.ndarray, sqrt_c: float, rows: np.ndarray):
    """One distal value at many x (the curved piece's Chebyshev nodes): fills rows[1:4] with
    cos b, sin b and b' = alpha' (rad/m) and returns (half = atan2(k cn, k') per node, turns);
    b = 2 half + 2 pi turns. In place, for few numpy calls (the spectral frame's per-solve part).
    """
    turns = math.floor(b_distal / TWO_PI + 0.5)
    wrapped = b_distal - TWO_PI * turns
    k, kp = math.sin(0.5 * wrapped), math.cos(0.5 * wrapped)
    sn, cn, dn, _ = ellipj(x, min(k * k, 1.0))
    np.maximum(dn, abs(kp), out=dn)     # the bound of jacobi_elliptic
    kcn = cn * k
    inv = kcn * kcn
    inv += kp * kp
    np.reciprocal(inv, out=inv)
    cos_b, sin_b, rate = rows[1], rows[2], rows[3]
    np.multiply(kcn, kcn, out=cos_b)
    np.subtract(kp * kp, cos_b, out=cos_b)
    cos_b *= inv
    np.multiply(kcn, inv, out=sin_b)
    sin_b *= 2.0 * kp
    np.divide(sn, dn, out=rate)
    rate *= 2.0 * k * kp * sqrt_c
    return np.arctan2(kcn, kp), turns


def closed_form_batch(b_distal: np.ndarray, x: np.ndarray, sqrt_c: float):
    """Many distal values (B,) at many x (m,): f = [1, cos b, sin b, alpha'] (B, m, 4),
    half = atan2(k cn, k') (B, m) and turns (B, 1).
    """
    turns, k, kp = elliptic_modulus(b_distal)
    k, kp = k[:, None], kp[:, None]
    sn, cn, dn = jacobi_elliptic(x[None, :], k, kp)
    kcn = k * cn
    inv = 1.0 / (kp * kp + kcn * kcn)
    f = np.empty(sn.shape + (4,))
    f[..., 0] = 1.0
    f[..., 1] = (kp * kp - kcn * kcn) * inv
    f[..., 2] = 2.0 * kp * kcn * inv
    f[..., 3] = sqrt_c * 2.0 * k * kp * sn / dn
    return f, np.arctan2(kcn, kp), turns[:, None]


def twist_state(ov: Overlap, a_distal, s):
    """a(s) and a'(s) (rad, rad/m) on the overlap for distal values ``a_distal``.

    ``a_distal`` and ``s`` broadcast; s in [0, L].
    """
    a_distal = np.asarray(a_distal, dtype=float)
    s = np.asarray(s, dtype=float)
    if ov.c == 0.0:
        return np.broadcast_to(a_distal, np.broadcast(a_distal, s).shape).copy(), \
            np.zeros(np.broadcast(a_distal, s).shape)
    rc = ov.sqrt_c
    sc = ov.curved_start
    x = rc * (ov.overlap_length - np.maximum(s, sc))
    b, slope, _ = elliptic(a_distal - math.pi, x, with_cos=False)
    a = b + math.pi
    da = rc * slope
    # Linear over the straight part [0, s_c): same slope as at s_c.
    straight = s < sc
    a = np.where(straight, a - da * (sc - s), a)
    return a, da


def input_for(ov: Overlap, a_distal):
    """The shifted input psi + phi2 - phi1 that holds distal value(s) ``a_distal``: a(0) - tau a'(0)."""
    a_distal = np.asarray(a_distal, dtype=float)
    if ov.c == 0.0:
        return a_distal.copy()
    b, slope, _ = elliptic(a_distal - math.pi, ov.stability_number, with_cos=False)
    return b + math.pi - ov.sqrt_c * slope * ov.tau_effective


def input_for_scalar(ov: Overlap, a_distal: float) -> float:
    """input_for for one float: the closed form's face on Python numbers (the hot path of a
    single solve's root refinement).
    """
    if ov.c == 0.0:
        return a_distal
    b_distal = a_distal - math.pi
    turns = round(b_distal / TWO_PI)
    wrapped = b_distal - TWO_PI * turns
    k = math.sin(0.5 * wrapped)
    kp = math.cos(0.5 * wrapped)
    sn, cn, dn, _ = ellipj(ov.stability_number, min(k * k, 1.0))
    dn = max(dn, abs(kp))    # the bound of jacobi_elliptic
    b = 2.0 * math.atan2(k * cn, kp) + TWO_PI * turns
    return b + math.pi - ov.sqrt_c * (2.0 * k * kp * sn / dn) * ov.tau_effective


def jacobi_transfer(lam: float, tau_number: float, a_distal, steps: int):
    """The Jacobi field w'' = cos(a) w on xi = sqrt(c) (s - s_c) in [0, lambda], w(0) = tau_number
    (= sqrt(c) tau_eff), w'(0) = 1, for each distal value a_distal (docs/model.md §7.2, §7.4).

    Returns (w, w') at the distal end and whether w stayed positive at every step end.
    cos(a) is frozen at each of ``steps`` equal steps' midpoint and the step carried by
    its exact transfer matrix (cos/sin or cosh/sinh).
    """
    a_distal = np.atleast_1d(np.asarray(a_distal, dtype=float))
    dx = lam / steps
    x_mid = lam - (np.arange(steps) + 0.5) * dx  # from s_c towards the distal end
    _, _, cos_b = elliptic((a_distal - math.pi)[:, None], x_mid[None, :])
    q = -cos_b  # cos(a) with a = b + pi
    w = np.full(a_distal.shape, float(tau_number))
    dw = np.ones(a_distal.shape)
    positive = w >= 0.0
    for i in range(steps):
        qi = q[:, i]
        r = np.sqrt(np.abs(qi))
        h = r * dx
        grow = qi > 0
        r_safe = np.where(r > 0.0, r, 1.0)
        c_ = np.where(grow, np.cosh(h), np.cos(h))
        s_over = np.where(r > 0.0, np.where(grow, np.sinh(h), np.sin(h)) / r_safe, dx)
        s_times = np.where(grow, r * np.sinh(h), -r * np.sin(h))
        w, dw = w * c_ + dw * s_over, w * s_times + dw * c_
        positive &= w > 0.0
    return w, dw, positive


def jacobi_positive(ov: Overlap, a_distal, steps: int = 96):
    """Whether the Jacobi field w stays positive on (0, L] for each distal value.

    w'' = c cos(a) w, w(0) = tau, w'(0) = 1 (docs/model.md §7.2). On [0, s_c] w is linear
    (w(s_c) = tau_eff, w' = 1); on the curved part it is propagated by jacobi_transfer.
    Together with w'(L) > 0, which is d input / d a_L > 0, this is the second variation
    being positive: stability. By Sturm comparison w cannot vanish when lambda <= pi/2,
    so that case is free.
    """
    a_distal = np.atleast_1d(np.asarray(a_distal, dtype=float))
    lam = ov.stability_number
    if ov.c == 0.0 or lam <= 0.5 * math.pi:
        return np.ones(a_distal.shape, dtype=bool)
    return jacobi_transfer(lam, ov.tau_effective * ov.sqrt_c, a_distal, steps)[2]
