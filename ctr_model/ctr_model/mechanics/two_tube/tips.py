"""Tip poses for a batch of inputs (sweeps): the single solve's pieces, vectorised over inputs.

The curved overlap is collocated for the whole batch at once (spectral.collocate_batch,
the same collocation as a single solve, so sweep tips equal solve tips to rounding); each
exact piece is one closed-form pose per input (se3.exact_end); the pieces are composed as
quaternion arrays. A curved overlap too long for the spectral frame goes through the Magnus
chain one input at a time.
"""
from __future__ import annotations

import numpy as np

from .accuracy import uses_chain
from .magnus import centerline_chain
from .pieces import STRAIGHT, Layout
from ..se3 import exact_end, qmul, qrot
from .spectral import collocate_batch, node_twist_batch

__all__ = ['tip_poses']


def tip_poses(lay: Layout, model_kind: int, alpha, a_distal, tolerance: float):
    """Tip frames (q (B, 4), p (B, 3)) for a batch: alpha (B,) the constant relative twist
    (rigid, in_plane, or torsion with c = 0), a_distal (B,) the torsion model's a_L.
    """
    alpha = np.asarray(alpha, dtype=float)
    b = alpha.shape[0]
    magnus = lay.twist_varies(model_kind)
    rate0 = np.zeros(b)
    alpha0 = alpha_end = alpha
    s_c = 0.0
    curved = None
    if magnus:
        m = lay.nodes(tolerance)
        if uses_chain(m):  # long curved overlap: the Magnus chain, one input at a time
            out = [centerline_chain(lay, model_kind, float(a), 2, tolerance)
                   for a in np.asarray(a_distal, dtype=float)]
            return np.array([o[3][-1] for o in out]), np.array([o[2][-1] for o in out])
        f, al = node_twist_batch(lay, m, a_distal)
        u = f @ lay.curved_map(model_kind)[:, :3]
        q_c, p_c = collocate_batch(lay, m, u)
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
            w = piece.w_of(model_kind)
            if piece.kind == STRAIGHT:
                a0, r = alpha0 + rate0 * (piece.s0 - s_c), rate0
            else:
                a0, r = alpha_end, np.zeros(b)
            f0 = np.stack([np.ones(b), np.cos(a0), np.sin(a0), r], -1)
            uu = f0 @ w.T
            turning = piece.turns and piece.kind == STRAIGHT
            if turning:
                uu[:, 2] += rate0
            ql, pl_ = exact_end(uu, np.full(b, piece.length), -rate0 * piece.length if turning else None)
        p = p + qrot(q, pl_)
        q = qmul(q, ql)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return q * np.where(q[:, 3:4] < 0.0, -1.0, 1.0), p
