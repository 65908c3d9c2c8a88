"""The curved overlap on Chebyshev nodes: the twist there and the frame collocated on them
(docs/model.md §8.2, §8.3).

On the curved piece (c > 0) the twist is the elliptic closed form of twist.py, evaluated at
the M Chebyshev-Lobatto nodes of t = (s - s_c) / length (M from accuracy.chebyshev_count).
The frame's SU(2) matrix S (R = R(S)) obeys S' = S G(u), G = -i (u . sigma) / 2; its first
row y = (a, b) is collocated at the nodes: one complex linear solve gives the frame at the
nodes relative to the piece's start, exact up to the spectral error of the nodes; the
positions follow by Chebyshev integration of R e_z. Single solves (collocate) and batches
(collocate_batch, for sweeps) run the same collocation.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.linalg.lapack import zgesv

from ..chebyshev import cheb_nodes, diff_matrix, integration_matrix
from .pieces import Layout, ModelKind
from ..se3 import QUAT_MONOMIALS, ROTATION_OF_MONOMIALS, TANGENT_OF_MONOMIALS
from ..tubes import TubeError
from .twist import TWO_PI, closed_form_batch, closed_form_nodes

__all__ = ['node_twist', 'node_twist_batch', 'Collocation', 'collocation', 'collocate', 'collocate_batch']

# R (9, m) from the monomials (m, 10) in one product: ROTATION_OF_MONOMIALS transposed
ROTATION_OF_MONOMIALS_BY_ROWS = np.ascontiguousarray(ROTATION_OF_MONOMIALS.T)
ROTATION_OF_MONOMIALS_BY_ROWS.flags.writeable = False

# z = [Re a, Im a, Re b, Im b] (the first row (a, b) of the SU(2) matrix) -> q = (x, y, z, w)
Z2Q = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0]])
Z2Q.flags.writeable = False


def node_twist(lay: Layout, m: int, a_distal: float):
    """The twist at the curved piece's m nodes for one distal value a_distal (the shifted a_L).

    Returns f = [1, cos b, sin b, alpha'] (m, 4; a transposed C-ordered (4, m): the Jacobian
    reads it by rows), half = atan2(k cn, k') (m,) and the offset with alpha = 2 half + offset
    at the nodes (b = a - pi: the closed form, twist.closed_form_nodes).
    """
    rows = np.empty((4, m))     # f is its transpose
    rows[0] = 1.0
    half, turns = closed_form_nodes(a_distal - math.pi, lay.nodes_x(m), lay.sqrt_c, rows)
    return rows.T, half, TWO_PI * turns + math.pi - lay.phase


def node_twist_batch(lay: Layout, m: int, a_distal):
    """node_twist for a batch of distal values (B,): f (B, m, 4) and alpha (B, m) at the nodes."""
    a_distal = np.asarray(a_distal, dtype=float)
    f, half, turns = closed_form_batch(a_distal - math.pi, lay.nodes_x(m), lay.sqrt_c)
    alpha = 2.0 * half + (TWO_PI * turns + math.pi - lay.phase)
    return f, alpha


class Collocation:
    """The collocation of the SU(2) frame equation on one layout's curved piece, m nodes.

    Unknowns interleaved (a_0, b_0, a_1, b_1, ...); rows 2j, 2j+1: the equations for a, b
    at node j (j = 0: the initial values a = 1, b = 0). A = kron(D, I2) - length G(u_j) on
    the 2 x 2 diagonal blocks; the per-solve part is the 4 (m - 1) block entries.
    """

    def __init__(self, lay: Layout, m: int):
        cp = lay.curved_piece
        length = cp.length
        d = diff_matrix(*cheb_nodes(m))
        n2 = 2 * m
        a0 = np.kron(d, np.eye(2)).astype(complex)
        a0[0:2, :] = 0.0
        a0[0, 0] = a0[1, 1] = 1.0
        j = np.arange(1, m)
        rows = np.stack([2 * j, 2 * j, 2 * j + 1, 2 * j + 1], 1).ravel()
        cols = np.stack([2 * j, 2 * j + 1, 2 * j, 2 * j + 1], 1).ravel()
        self.m = m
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
        self.integ = length * integration_matrix(m)   # p(t_j) = integ @ (R e_z at the nodes)
        self.w_u = {kind: lay.curved_map(kind)[:, :3] for kind in ModelKind}   # u = f @ w_u
        for arr in (self.idx, self.idx_t, self.base, self.a0, self.a0t, self.gmap, self.rhs, self.integ,
                    *self.w_u.values()):
            arr.flags.writeable = False


@lru_cache(maxsize=128)
def collocation(lay: Layout, m: int) -> Collocation:
    return Collocation(lay, m)


def collocate(co: Collocation, u, rotations: bool = False):
    """The frames at the m nodes, relative to the piece's start, for u (m, 3) at the nodes.

    Returns frames (m, 8): rows [q, p, 1]; and the rotation matrices there if ``rotations``
    (else None), as (9, m): R_j[b, c] at [3 b + c, j] (the Jacobian's node sums read them
    by rows). Raises TubeError if LAPACK finds the collocation singular.
    """
    m = co.m
    at = co.a0t.copy()   # A^T in C order: A in Fortran order, solved in place
    at.ravel()[co.idx_t] = co.base + (u[1:] @ co.gmap).ravel()
    _, _, y, info = zgesv(at.T, co.rhs, overwrite_a=1)
    if info:
        raise TubeError('tubes', f'the frame\'s collocation on the curved overlap is singular '
                        f'(LAPACK zgesv info {info})')
    frames = np.empty((m, 8))
    np.matmul(y.view(float).reshape(m, 4), Z2Q, out=frames[:, :4])
    mono = frames[:, :4] @ QUAT_MONOMIALS
    mono = mono[:, :10] * mono[:, 10:]
    if rotations:
        rot = ROTATION_OF_MONOMIALS_BY_ROWS.dot(mono.T)
        tangent = rot[2::3].T
    else:
        rot, tangent = None, mono @ TANGENT_OF_MONOMIALS
    np.matmul(co.integ, tangent, out=frames[:, 4:7])
    frames[:, 7] = 1.0
    return frames, rot


def collocate_batch(lay: Layout, m: int, u):
    """The curved piece's relative frames at its m nodes for a batch of u (B, m, 3):
    q (B, m, 4) and p (B, m, 3), one collocation solve each.
    """
    co = collocation(lay, m)
    b = u.shape[0]
    n2 = 2 * m
    a = np.broadcast_to(co.a0, (b, n2, n2)).copy()
    a.reshape(b, -1)[:, co.idx] = co.base + (u[:, 1:] @ co.gmap).reshape(b, -1)
    y = np.linalg.solve(a, np.broadcast_to(co.rhs, (b, n2))[..., None])[..., 0]
    q = y.view(float).reshape(b, m, 4) @ Z2Q   # from Re a, Im a, Re b, Im b per node
    mono = q @ QUAT_MONOMIALS
    return q, co.integ @ ((mono[..., :10] * mono[..., 10:]) @ TANGENT_OF_MONOMIALS)
