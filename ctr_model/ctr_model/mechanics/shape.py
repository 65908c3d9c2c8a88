"""The centerline: the outer tube's material frame integrated on SE(3) (MODEL.md, Centerline).

R' = R [u]x, p' = R e_z, R(0) = Rz(theta1(0)), p(0) = 0. On the overlap u is the
stiffness-weighted mean of the two precurvature vectors expressed in the outer tube's
material frame, with u_z = theta1'. Beyond the overlap the remaining tube bends with its
own precurvature; its frame is carried on without twist from the outer frame at the end
of the overlap, so the frames are continuous in s and in the translation (the inner
tube's own material frame there is this frame turned by alpha(L) about z).

Integration: fourth-order Magnus (two Gauss points per step) of the body twist
(u, e_z), each step exponentiated exactly in SE(3), steps never straddling a
point where the curvature jumps, and the step products accumulated by a parallel
prefix scan, all vectorised over steps and over a batch of solutions.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ['integration_grid', 'integrate', 'quaternions_from_matrices']

_G1 = 0.5 - math.sqrt(3.0) / 6.0
_G2 = 0.5 + math.sqrt(3.0) / 6.0
_C12 = math.sqrt(3.0) / 12.0


@lru_cache(maxsize=256)
def _grid(length: float, samples: int, breakpoints: tuple, max_step: float):
    s_out = np.linspace(0.0, length, samples)
    inner = [b for b in breakpoints if 0.0 < b < length]
    knots = np.unique(np.concatenate([s_out, inner]))
    gaps = np.diff(knots)
    pieces = np.maximum(1, np.ceil(gaps / max_step - 1e-9)).astype(int)
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)
    fraction = (np.arange(pieces.sum()) - first) / np.repeat(pieces, pieces)
    nodes = np.append(np.repeat(knots[:-1], pieces) + fraction * np.repeat(gaps, pieces), knots[-1])
    index = np.searchsorted(knots, s_out)
    # Output point i is knot index[i]; knot k sits at node sum(pieces[:k]).
    node_of_knot = np.concatenate([[0], np.cumsum(pieces)])
    index = node_of_knot[index]
    nodes.flags.writeable = False
    index.flags.writeable = False
    return nodes, index


def integration_grid(length: float, samples: int, breakpoints, max_step: float):
    """Nodes from 0 to ``length`` (m) holding ``samples`` equally spaced output points and
    every breakpoint, with no step longer than ``max_step``; returns (nodes, output indices).
    Cached: a node solves the same grid over and over."""
    return _grid(float(length), max(int(samples), 2), tuple(float(b) for b in breakpoints),
                 float(max_step))


def _cross(a, b):
    """Cross product along the last axis (np.cross is slow for small batches)."""
    out = np.empty(np.broadcast(a, b).shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _se3_exp(omega, v):
    """exp of body twists (omega, v), shape (..., 3) each -> (..., 4, 4).

    R = I + A [w] + B [w]^2 and t = v + B w x v + C w x (w x v), with [w]^2 = w w^T - |w|^2 I.
    """
    lead = omega.shape[:-1]
    omega = omega.reshape(-1, 3)
    v = np.broadcast_to(v, lead + (3,)).reshape(-1, 3)
    x, y, z = omega[:, 0], omega[:, 1], omega[:, 2]
    theta2 = x * x + y * y + z * z
    small = theta2 < 1e-6
    if np.any(small):
        safe2 = np.where(small, 1.0, theta2)
        theta = np.sqrt(safe2)
        sin, cos = np.sin(theta), np.cos(theta)
        a = np.where(small, 1.0 - theta2 / 6.0 + theta2 ** 2 / 120.0, sin / theta)
        b = np.where(small, 0.5 - theta2 / 24.0 + theta2 ** 2 / 720.0, (1.0 - cos) / safe2)
        c = np.where(small, 1.0 / 6.0 - theta2 / 120.0 + theta2 ** 2 / 5040.0, (theta - sin) / (safe2 * theta))
    else:
        theta = np.sqrt(theta2)
        sin, cos = np.sin(theta), np.cos(theta)
        a, b, c = sin / theta, (1.0 - cos) / theta2, (theta - sin) / (theta2 * theta)
    out = np.zeros((omega.shape[0], 16))
    diag = 1.0 - b * theta2
    bx, by, bz = b * x, b * y, b * z
    ax, ay, az = a * x, a * y, a * z
    bxy, bxz, byz = bx * y, bx * z, by * z
    out[:, 0] = diag + bx * x
    out[:, 5] = diag + by * y
    out[:, 10] = diag + bz * z
    out[:, 1] = bxy - az
    out[:, 4] = bxy + az
    out[:, 2] = bxz + ay
    out[:, 8] = bxz - ay
    out[:, 6] = byz - ax
    out[:, 9] = byz + ax
    wv = _cross(omega, v)
    t = v + b[:, None] * wv + c[:, None] * _cross(omega, wv)
    out[:, 3], out[:, 7], out[:, 11] = t[:, 0], t[:, 1], t[:, 2]
    out[:, 15] = 1.0
    return out.reshape(lead + (4, 4))


def _prefix_products(steps):
    """Inclusive cumulative matrix products along axis -3 (Hillis-Steele scan)."""
    out = steps.copy()
    n = out.shape[-3]
    shift = 1
    while shift < n:
        out[..., shift:, :, :] = out[..., :-shift, :, :] @ out[..., shift:, :, :]
        shift *= 2
    return out


def _total_product(steps):
    """Product of all matrices along axis -3 (pairwise tree reduction)."""
    out = steps
    while out.shape[-3] > 1:
        n = out.shape[-3]
        if n % 2:
            last = out[..., -1:, :, :]
            out = np.concatenate([out[..., 0:n - 1:2, :, :] @ out[..., 1:n:2, :, :], last], axis=-3)
        else:
            out = out[..., 0::2, :, :] @ out[..., 1::2, :, :]
    return out[..., 0, :, :]


def integrate(nodes, curvature, base_rotation, tip_only=False):
    """Poses along ``nodes`` (m) for a batch of solutions.

    curvature(s) -> (B, len(s), 3): u in the material frame at arc lengths s (1/m).
    base_rotation: (B,) angle (rad) of Rz at s = 0.
    Returns (B, len(nodes), 4, 4) homogeneous poses, or (B, 4, 4) at the tip if tip_only.
    """
    h = np.diff(nodes)
    n = len(h)
    u12 = curvature(np.concatenate([nodes[:-1] + _G1 * h, nodes[:-1] + _G2 * h]))
    u1, u2 = u12[..., :n, :], u12[..., n:, :]
    hh = h[None, :, None]
    ez = np.array([0.0, 0.0, 1.0])
    omega = 0.5 * hh * (u1 + u2) + _C12 * hh ** 2 * _cross(u1, u2)
    v = hh * ez + _C12 * hh ** 2 * _cross(u1 - u2, ez)
    steps = _se3_exp(omega, v)
    base_rotation = np.asarray(base_rotation, dtype=float)
    base = np.zeros(base_rotation.shape + (4, 4))
    cz, sz = np.cos(base_rotation), np.sin(base_rotation)
    base[..., 0, 0], base[..., 0, 1], base[..., 1, 0], base[..., 1, 1] = cz, -sz, sz, cz
    base[..., 2, 2] = base[..., 3, 3] = 1.0
    if tip_only:
        return base @ _total_product(steps)
    poses = np.empty(steps.shape[:-3] + (len(nodes), 4, 4))
    poses[..., 0, :, :] = base
    poses[..., 1:, :, :] = base[..., None, :, :] @ _prefix_products(steps)
    return poses


def quaternions_from_matrices(rot):
    """Unit quaternions (x, y, z, w), w >= 0, from rotation matrices (..., 3, 3)."""
    r = rot
    four_w2 = 1.0 + r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2]
    if np.all(four_w2 > 0.25):
        # Rotations short of about 150 degrees (a robot's frames almost always): w is
        # large, dividing by it is well conditioned.
        q = np.empty(r.shape[:-2] + (4,))
        w4 = 2.0 * np.sqrt(four_w2)
        q[..., 0] = (r[..., 2, 1] - r[..., 1, 2]) / w4
        q[..., 1] = (r[..., 0, 2] - r[..., 2, 0]) / w4
        q[..., 2] = (r[..., 1, 0] - r[..., 0, 1]) / w4
        q[..., 3] = 0.25 * w4
        return q / np.linalg.norm(q, axis=-1, keepdims=True)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    # Shepperd: build the quaternion from whichever of 4 w^2, 4 x^2, 4 y^2, 4 z^2 is
    # largest, so the division is always well conditioned.
    diag = np.stack([1.0 + m00 + m11 + m22, 1.0 + m00 - m11 - m22,
                     1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22], -1)
    d21, d02, d10 = r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]
    s01, s02, s12 = r[..., 0, 1] + r[..., 1, 0], r[..., 0, 2] + r[..., 2, 0], r[..., 1, 2] + r[..., 2, 1]
    # Rows: candidates (x, y, z, w) scaled by 4 q_pick, for pick = w, x, y, z.
    cand = np.stack([np.stack([d21, d02, d10, diag[..., 0]], -1),
                     np.stack([diag[..., 1], s01, s02, d21], -1),
                     np.stack([s01, diag[..., 2], s12, d02], -1),
                     np.stack([s02, s12, diag[..., 3], d10], -1)], -2)
    pick = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cand, pick[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.where(q[..., 3:4] < 0.0, -1.0, 1.0)
