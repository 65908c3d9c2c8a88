"""Chebyshev-Lobatto nodes on [0, 1] and the matrices built on them: barycentric
interpolation, differentiation and integration (the spectral frame, the Magnus chain's
Gauss points and the Jacobi field of the Jacobian all use them).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ['cheb_nodes', 'interp_matrix', 'diff_matrix', 'integration_matrix']


@lru_cache(maxsize=64)
def cheb_nodes(m: int):
    """Chebyshev-Lobatto points on t in [0, 1] and their barycentric weights."""
    j = np.arange(m)
    t = 0.5 * (1.0 - np.cos(math.pi * j / (m - 1)))
    w = np.where(j % 2 == 0, 1.0, -1.0)
    w[0] *= 0.5
    w[-1] *= 0.5
    t.flags.writeable = w.flags.writeable = False
    return t, w


def interp_matrix(nodes, weights, t):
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


def diff_matrix(nodes, weights):
    """Chebyshev differentiation on t: derivative at nodes = matrix @ values at nodes."""
    m = len(nodes)
    diff = nodes[:, None] - nodes[None, :]
    np.fill_diagonal(diff, 1.0)
    mat = (weights[None, :] / weights[:, None]) / diff
    np.fill_diagonal(mat, 0.0)
    mat[np.arange(m), np.arange(m)] = -mat.sum(axis=1)
    return mat


def integration_matrix(m: int) -> np.ndarray:
    """(m, m): integral from 0 to the node t_j of a function = matrix @ its values at the nodes
    (t in [0, 1]; the inverse of differentiation with the value 0 at t = 0).
    """
    d = diff_matrix(*cheb_nodes(m))
    d[0] = 0.0
    d[0, 0] = 1.0
    e = np.eye(m)
    e[0] = 0.0
    return np.linalg.inv(d) @ e
