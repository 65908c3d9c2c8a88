"""Rigid motions: SE(3) exponentials, quaternions and pose rows (shared by every model family).

Conventions (docs/model.md §2, §8.5): quaternions are (x, y, z, w) with w >= 0 for output; a
pose is (q, p), the frame's rotation and its origin in the base frame; a body twist is
(omega, v), here (u, e_z) along the robot. Single solves carry poses as rows
[q, p, 1] (8 values) multiplied by 8 x 8 maps (pose_map), few numpy calls for few pieces;
the Magnus chain uses 4 x 4 homogeneous matrices; batches (sweeps) use quaternion arrays
(qmul, qrot, exact_end); the Jacobian's complex step runs the same closed form for one piece
on Python numbers (exact_end_of) and turns its rows with rotation_of. The quaternion rule
R(q) is written once (ROTATION_RULE, and rotation_of on Python numbers).
"""
from __future__ import annotations

import cmath
import math

import numpy as np

__all__ = ['LEVI_CIVITA', 'SKEW', 'ROTATION_RULE', 'QUAT_MONOMIALS', 'ROTATION_OF_MONOMIALS',
           'TANGENT_OF_MONOMIALS', 'rotation_of', 'exp_se3', 'quaternions_from_flat',
           'quaternions_from_matrices', 'prefix_products_inplace', 'rz_matrix', 'pose_map', 'exact_local',
           'qmul', 'qrot', 'exact_end', 'exact_end_of']

# The Levi-Civita symbol as (o, i, j, sign): (a x b)_o = sum sign a_i b_j
LEVI_CIVITA = ((0, 1, 2, 1.0), (0, 2, 1, -1.0), (1, 2, 0, 1.0), (1, 0, 2, -1.0), (2, 0, 1, 1.0),
               (2, 1, 0, -1.0))
# [w]x as a linear map of w: skew(w) = (w @ SKEW).reshape(3, 3), [w]x_ij = -eps_ijk w_k
SKEW = np.zeros((3, 9))
for _o, _i, _j, _sign in LEVI_CIVITA:
    SKEW[_j, 3 * _o + _i] = -_sign
SKEW.flags.writeable = False
ONES4 = np.ones(4)

# The quaternion rule, written once: R(q) for q = (x, y, z, w) = (v, w),
#   R = (w^2 - |v|^2) I + 2 v v^T + 2 w [v]x   (|q|^2 R for q not unit),
# as the monomials q_i q_j (i <= j) of each entry of R (row-major). rotation_of is the same
# rule on Python numbers for unit q (w^2 - |v|^2 = 1 - 2 (|v|^2 - v_e^2) on the diagonal);
# every matrix form below is built from ROTATION_RULE.
_QI = (0, 0, 0, 0, 1, 1, 1, 2, 2, 3)     # the monomial n is q_QI[n] q_QJ[n]
_QJ = (0, 1, 2, 3, 1, 2, 3, 2, 3, 3)
ROTATION_RULE = (((0, 1), (4, -1), (8, -1)), ((1, 2), (3, 2)), ((2, 2), (6, 2)),
                 ((5, -2), (7, 2)), ((0, -1), (4, 1), (8, -1)), ((5, 2), (7, 2)),
                 ((2, 2), (6, -2)), ((0, -1), (4, -1), (8, 1)), ((1, -2), (3, 2)),
                 ((0, 1), (4, 1), (8, 1)))
"""Per monomial n (q_QI[n] q_QJ[n]): the entries e of R (row-major) it enters, with its coefficient."""

# Rotation matrices from quaternion arrays by monomials: with mono = q @ QUAT_MONOMIALS,
# (mono[:, :10] * mono[:, 10:]) @ ROTATION_OF_MONOMIALS is R row-major.
QUAT_MONOMIALS = np.zeros((4, 20))
QUAT_MONOMIALS[_QI, np.arange(10)] = 1.0
QUAT_MONOMIALS[_QJ, 10 + np.arange(10)] = 1.0
ROTATION_OF_MONOMIALS = np.zeros((10, 9))
for _n, _terms in enumerate(ROTATION_RULE):
    for _e, _c in _terms:
        ROTATION_OF_MONOMIALS[_n, _e] = _c
TANGENT_OF_MONOMIALS = ROTATION_OF_MONOMIALS[:, 2::3].copy()   # R e_z
for _a in (QUAT_MONOMIALS, ROTATION_OF_MONOMIALS, TANGENT_OF_MONOMIALS):
    _a.flags.writeable = False


# --- 4 x 4 matrices (the Magnus chain) ---------------------------------------------------

def _quat_to_matrix_map():
    """C (16, 16): the 4 x 4 homogeneous matrix (translation 0) = (q q^T).ravel() @ C.

    ROTATION_RULE on the products q_i q_j of q q^T: a monomial with w (q_k w) is split
    evenly between q_k w and w q_k, any other off the diagonal (q_r q_s of entry (r, s))
    stands at q_r q_s; the corner 1 is |q|^2.
    """
    c = np.zeros((4, 4, 4, 4))
    for i in range(4):
        c[i, i, 3, 3] = 1.0
    for n, terms in enumerate(ROTATION_RULE):
        i, j = _QI[n], _QJ[n]
        for e, coef in terms:
            r, s = divmod(e, 3)
            if i == j:
                c[i, i, r, s] += coef
            elif j == 3:
                c[i, j, r, s] += 0.5 * coef
                c[j, i, r, s] += 0.5 * coef
            else:
                c[r, s, r, s] += coef
    return c.reshape(16, 16)


_Q2M = _quat_to_matrix_map()


def exp_se3(omega, v):
    """exp of body twists (omega, v), each (P, 3) real or complex -> (P, 4, 4).

    The rotation comes from the unit quaternion (sin(theta/2) w/theta, cos(theta/2)) as
    one product of its monomials with a constant matrix; the translation is
    t = v + B w x v + C w x (w x v), B = (1 - cos theta)/theta^2 from half angles (no
    cancellation) and C = (theta - sin theta)/theta^3 = (1 - A)/theta^2 with A = sin(theta)/theta,
    which multiplies a term of order theta^2 |v|. Complex arithmetic is analytic throughout (the Jacobian's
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
    skew = (omega @ SKEW).reshape(p, 3, 3)
    wv = skew @ v[:, :, None]
    t = wv * b[:, None, None]
    t += (skew @ wv) * c[:, None, None]
    t += v[:, :, None]
    out[:, :3, 3:] = t
    return out



def quaternions_from_flat(flat):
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
        q /= np.sqrt((q * q) @ ONES4)[:, None]
        return q
    return quaternions_from_matrices(flat.reshape(-1, 4, 4)[:, :3, :3])


_QA = np.array([9, 2, 4])   # r21, r02, r10
_QB = np.array([6, 8, 1])   # r12, r20, r01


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


def prefix_products_inplace(out):
    """Inclusive cumulative products along axis 0, in place (Hillis-Steele)."""
    n = out.shape[0]
    shift = 1
    while shift < n:
        out[shift:] = out[:-shift] @ out[shift:]
        shift *= 2
    return out


def rz_matrix(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0, 0.0], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])



def rotation_of(x, y, z, w) -> tuple:
    """The rotation matrix of the unit quaternion (x, y, z, w) on Python numbers, row-major
    (9 numbers): for the few frames the Jacobian and the markers turn one at a time.
    """
    return (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y))


# --- pose rows [q, p, 1] (single solves) -------------------------------------------------

def pose_map(q, p) -> np.ndarray:
    """(8, 8): a row [quaternion, position, 1] of a local pose times this matrix is the row
    of the pose (q, p) (x) local: q (x) q_local and p + R(q) p_local.
    """
    x, y, z, w = q
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_of(x, y, z, w)
    out = _POSE_ZERO.copy()
    out.flat[_POSE_IDX] = (w, z, -y, -x, -z, w, x, -y, y, -x, w, -z, x, y, z, w,
                           r00, r10, r20, r01, r11, r21, r02, r12, r22, p[0], p[1], p[2])
    return out


_POSE_ZERO = np.zeros((8, 8))
_POSE_ZERO[7, 7] = 1.0
_POSE_IDX = np.array([0, 1, 2, 3, 8, 9, 10, 11, 16, 17, 18, 19, 24, 25, 26, 27,
                      36, 37, 38, 44, 45, 46, 52, 53, 54, 60, 61, 62])
_LOCAL_ZERO = np.zeros((6, 8))
_LOCAL_ZERO[1, 3] = _LOCAL_ZERO[4, 6] = _LOCAL_ZERO[5, 7] = 1.0
_LOCAL_IDX = np.array([0, 1, 2, 20, 21, 28, 29, 30])


def exact_local(u, turn_rate, template):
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


# --- quaternion arrays (batches: sweeps' tips) --------------------------------------------

def qmul(q1, q2):
    """Hamilton products of quaternion arrays (..., 4), (x, y, z, w)."""
    x1, y1, z1, w1 = np.moveaxis(q1, -1, 0)
    x2, y2, z2, w2 = np.moveaxis(q2, -1, 0)
    return np.stack([w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
                     w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2], -1)


def qrot(q, v):
    """R(q) v for quaternion arrays (..., 4) and vectors (..., 3)."""
    qv = q[..., :3]
    t = 2.0 * np.cross(qv, v)
    return v + q[..., 3:4] * t + np.cross(qv, t)


def exact_end(u, length, turn=None):
    """Poses (q (N, 4), p (N, 3)) after a piece of constant u (N, 3) (turned frame) and
    length (N,) m, followed by the turn Rz(turn) (angle (N,) rad, or None for none).

    q = (sin(th/2) n, cos(th/2)), p = c2 n x e_z + c3 n x (n x e_z) + length e_z with
    th = length |u|, n = u / |u|, c2 = (1 - cos th) / |u|, c3 = length - sin(th) / |u|.
    Analytic in its arguments (no branches, complex-safe): u = 0 is reached through
    |u| = 1e-150, where every coefficient is finite and the limit is exact. exact_end_of is
    the same closed form for one piece on Python numbers (the Jacobian's complex step);
    tests/test_se3.py holds the two equal.
    """
    norm = np.sqrt((u * u).sum(axis=-1) + 1e-300)
    half = 0.5 * length * norm
    sh, ch = np.sin(half), np.cos(half)
    sn = sh / norm
    n = u / norm[..., None]
    q = np.empty(u.shape[:-1] + (4,), dtype=np.result_type(u, length))
    np.multiply(u, sn[..., None], out=q[..., :3])
    q[..., 3] = ch
    c2 = 2.0 * sh * sn
    c3 = length - 2.0 * sn * ch
    p = n * (c3 * n[..., 2])[..., None]
    p[..., 0] += c2 * n[..., 1]
    p[..., 1] -= c2 * n[..., 0]
    p[..., 2] += length - c3
    if turn is not None:    # q (x) (0, 0, sin g, cos g) = cos g q + sin g (y, -x, w, -z)
        g = 0.5 * turn
        q = q * np.cos(g)[..., None] + q[..., [1, 0, 3, 2]] * (np.sin(g)[..., None] * _TURN_SIGNS)
    return q, p


_TURN_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])


def exact_end_of(u, length, turn=None):
    """exact_end for one piece on Python numbers (complex included: the Jacobian's complex
    step): u (3 numbers), length, turn (or None); returns q (4) and p (3) as lists.
    """
    u0, u1, u2 = u
    norm = cmath.sqrt(u0 * u0 + u1 * u1 + u2 * u2 + 1e-300)
    half = 0.5 * length * norm
    sh, ch = cmath.sin(half), cmath.cos(half)
    sn = sh / norm
    n0, n1, n2 = u0 / norm, u1 / norm, u2 / norm
    c2 = 2.0 * sh * sn
    c3 = length - 2.0 * sn * ch
    t = c3 * n2
    q = [u0 * sn, u1 * sn, u2 * sn, ch]
    p = [n0 * t + c2 * n1, n1 * t - c2 * n0, n2 * t + length - c3]
    if turn is not None:    # q (x) (0, 0, sin g, cos g) = cos g q + sin g (y, -x, w, -z)
        cg, sg = cmath.cos(0.5 * turn), cmath.sin(0.5 * turn)
        x, y, z, w = q
        q = [cg * x + sg * y, cg * y - sg * x, cg * z + sg * w, cg * w - sg * z]
    return q, p
