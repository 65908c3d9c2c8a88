"""The Magnus chain: the frame along a long curved overlap, step by step (docs/model.md §8.4).

When the spectral frame would need more than accuracy.SPECTRAL_MAX_NODES Chebyshev nodes
(a curved overlap of several pi in lambda, where one dense solve gets expensive), the
frame on the curved piece is integrated by fourth-order Magnus steps with two Gauss points
each, u at the Gauss points interpolated from the nodes, each step one exact SE(3)
exponential; the step count follows accuracy.curved_steps. The exact pieces are one
exponential each, and all steps are multiplied by a parallel prefix scan.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .accuracy import curved_steps
from ..chebyshev import cheb_nodes, interp_matrix
from .pieces import DISTAL, STRAIGHT, Layout, exact_piece_u
from ..se3 import exp_se3, prefix_products_inplace, quaternions_from_flat, rz_matrix
from .spectral import node_twist

__all__ = ['Plan', 'plan', 'centerline_chain']

_SQ3 = math.sqrt(3.0)
_G1 = 0.5 - _SQ3 / 6.0     # Gauss points of a step, as fractions of it
_G2 = 0.5 + _SQ3 / 6.0
_C12 = _SQ3 / 12.0         # the commutator's weight in the fourth-order Magnus step
_POS = np.array([3, 7, 11])   # translation in a row-major 4 x 4 matrix


class Plan:
    """Cached arrays for one layout with a curved piece, sample count, step count n and
    node count m (torsion model).

    Rows of the step table: the curved piece's steps (its Chebyshev intervals, each cut
    into equal steps no longer than length / n), then one row per exact piece, then one
    local row per sample on an exact piece. The chain runs over the pieces in order.
    Samples on the curved piece are interpolated (barycentric, spectral) from the poses
    at its Chebyshev nodes, which are chain nodes; the others are a chain node times
    their local row.
    """

    def __init__(self, lay: Layout, samples: int, n: int, m: int, model_kind: int):
        pieces = lay.pieces
        s_out = np.linspace(0.0, lay.tip, samples)
        self.s = s_out
        piece_of = np.zeros(len(s_out), dtype=int)
        for k, p in enumerate(pieces):
            piece_of[s_out >= p.s0] = k
        cp = lay.curved_piece
        on_curved = piece_of == lay.curved
        self.curved_samples = np.flatnonzero(on_curved)
        self.exact_samples = np.flatnonzero(~on_curved)
        t_nodes, w_nodes = cheb_nodes(m)
        length = cp.length
        per = np.maximum(1, np.ceil(np.diff(t_nodes) * n - 1e-9).astype(int))
        t0 = np.repeat(t_nodes[:-1], per) + (np.arange(per.sum()) - np.repeat(np.cumsum(per) - per, per)) \
            * np.repeat(np.diff(t_nodes) / per, per)
        dt = np.repeat(np.diff(t_nodes) / per, per)
        g1, g2 = t0 + _G1 * dt, t0 + _G2 * dt
        i1 = interp_matrix(t_nodes, w_nodes, g1)
        i2 = interp_matrix(t_nodes, w_nodes, g2)
        h = dt * length
        kk = len(h)
        # P = h (u1 + u2) / 2, Q = C12 h (u2 - u1) and h Q: with the column map of
        # Layout.curved_map one product gives omega = P + P x Q and v = h e_z - h Q x e_z.
        pq = np.concatenate([0.5 * h[:, None] * (i1 + i2), _C12 * h[:, None] * (i2 - i1)])
        self.pq3 = np.concatenate([pq, h[:, None] * pq[kk:]])
        self.hz = np.zeros((kk, 3))
        self.hz[:, 2] = h
        self.curved_rows = kk
        self.m12 = lay.curved_map(model_kind)
        t_s = np.clip((s_out[self.curved_samples] - cp.s0) / length, 0.0, 1.0) if length > 0.0 \
            else np.zeros(len(self.curved_samples))
        self.dense = interp_matrix(t_nodes, w_nodes, t_s)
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
        exact = [k for k in range(len(pieces)) if k != lay.curved]
        ex_piece = list(exact) + [int(piece_of[i]) for i in self.exact_samples]
        ex_len = [pieces[k].length for k in exact] + [float(s_out[i] - pieces[piece_of[i]].s0)
                                                     for i in self.exact_samples]
        self.exact_piece_of_row = np.array([exact.index(k) for k in ex_piece], dtype=int)
        self.exact_len = np.array(ex_len)
        self.exact_rows = len(ex_len)
        w_exact = np.array([pieces[k].w_of(model_kind) for k in exact]).reshape(-1, 3, 4)
        turns_exact = np.array([pieces[k].turns and pieces[k].kind == STRAIGHT for k in exact], dtype=bool)
        self.v_exact = np.zeros((len(ex_len), 3))
        self.v_exact[:, 2] = ex_len
        # The same as floats, for a single solve's few exact pieces.
        self.exact_scalar = tuple((int(pieces[k].kind), float(pieces[k].s0),
                                   tuple(tuple(float(x) for x in row) for row in w_exact[j]),
                                   bool(turns_exact[j])) for j, k in enumerate(exact))
        # ---- chain order and nodes (node 0 is the base)
        chain, start_node = [], []
        for k in range(len(pieces)):
            start_node.append(len(chain))
            if k == lay.curved:
                chain.extend(range(self.curved_rows))
            else:
                chain.append(self.curved_rows + exact.index(k))
        self.chain = np.array(chain, dtype=int)
        self.cheb_nodes = start_node[lay.curved] + cheb_steps
        self.exact_node = np.array([start_node[piece_of[i]] for i in self.exact_samples], dtype=int)
        self.exact_row = self.curved_rows + len(exact) + np.arange(len(self.exact_samples))
        # Rows whose frame turns at the twist rate (straight overlap with the inner tube
        # curved): their rotation is followed by Rz(-r * length).
        turning = turns_exact[self.exact_piece_of_row] if self.exact_rows else np.zeros(0, bool)
        self.turn_rows = self.curved_rows + np.flatnonzero(turning)
        self.identity = np.eye(4)
        for arr in vars(self).values():
            if isinstance(arr, np.ndarray):
                arr.flags.writeable = False


@lru_cache(maxsize=256)
def plan(lay: Layout, samples: int, n: int, m: int, model_kind: int) -> Plan:
    return Plan(lay, samples, n, m, model_kind)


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
    """u (turned frame) at the start of each exact piece, (E, 3)."""
    return np.array([exact_piece_u(kind, s0, w, turning, alpha0, rate0, alpha_end, s_c)
                     for kind, s0, w, turning in pl.exact_scalar])


def centerline_chain(lay: Layout, model_kind: int, a_distal: float, samples: int, tolerance: float):
    """(s, alpha at s, positions (N, 3), quaternions (N, 4)) for one torsion solve with a
    curved overlap; a_distal: the shifted distal value a_L.

    Written for few numpy calls: for one solve their fixed cost, not the arithmetic, is
    what a centerline costs.
    """
    m = lay.nodes(tolerance)
    f, half, offset = node_twist(lay, m, a_distal)
    rate, sin_b = f[:, 3], f[:, 2]
    n = curved_steps(lay, max(rate.max(), -rate.min()), max(sin_b.max(), -sin_b.min()), tolerance)
    pl = plan(lay, samples, n, m, model_kind)
    alpha_nodes = half
    alpha_nodes *= 2.0
    alpha_nodes += offset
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
    steps = exp_se3(omega, v)
    if len(pl.turn_rows) and rate0 != 0.0:
        _turn_rows(steps, pl, rate0)
    nodes = np.empty((len(pl.chain) + 1, 4, 4))
    np.take(steps, pl.chain, axis=0, out=nodes[1:])
    theta0 = -lay.outer_transmission * lay.share * rate0
    if theta0 != 0.0:
        nodes[0] = rz_matrix(theta0)
        nodes[1] = nodes[0] @ nodes[1]
    else:
        nodes[0] = pl.identity
    prefix_products_inplace(nodes[1:])
    if not len(pl.exact_samples):
        poses = pl.dense @ nodes[pl.cheb_nodes].reshape(-1, 16)
    else:
        poses = np.empty((samples, 16))
        poses[pl.exact_samples] = (nodes[pl.exact_node] @ steps[pl.exact_row]).reshape(-1, 16)
        if len(pl.curved_samples):
            poses[pl.curved_samples] = pl.dense @ nodes[pl.cheb_nodes].reshape(-1, 16)
    return pl.s, profile, poses[:, _POS], quaternions_from_flat(poses)
