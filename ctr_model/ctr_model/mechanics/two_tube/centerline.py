"""The centerline of one solve at a stated tip tolerance (docs/model.md §8).

R' = R [u]x, p' = R e_z. The robot splits into pieces (pieces.py) on which u = W f(s),
f = (1, cos alpha, sin alpha, alpha'):

* beyond the overlap alpha is constant, so u is constant: one exact SE(3) exponential;
* on the overlap where c = 0 alpha is linear; u is constant or (inner tube curved, outer
  straight) turns about z at the twist rate r, which is constant in the frame turned
  back by Rz(-r s): again one exact exponential, followed by that turn;
* on the curved overlap (c > 0) the frame is collocated on Chebyshev nodes (spectral.py),
  the samples there interpolated; a curved overlap too long for that goes through the
  Magnus chain (magnus.py).

The poses are composed as rows [q, p, 1] times 8 x 8 pose maps, samples on exact pieces
exactly. Written for few numpy calls: for one solve their fixed cost, not the arithmetic,
is what a centerline costs. Sweeps batch the same pieces (tips.py).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .accuracy import uses_chain
from ..chebyshev import cheb_nodes, interp_matrix
from .magnus import centerline_chain
from .pieces import CURVED, DISTAL, STRAIGHT, Layout, exact_piece_u
from ..se3 import ONES4, exact_local, pose_map
from .spectral import collocate, collocation, node_twist

__all__ = ['SamplePlan', 'sample_plan', 'centerline']

def _template(deltas, length):
    """(k + 1, 6) rows [., ., ., ., delta, 1] for the sample distances and the piece's end."""
    f = np.zeros((len(deltas) + 1, 6))
    f[:-1, 4] = deltas
    f[-1, 4] = length
    f[:, 5] = 1.0
    f.flags.writeable = False
    return f


class SamplePlan:
    """Cached arrays for one layout's samples: which piece each sample lies on, and how it
    is reached from the piece's start.

    pieces: per piece (kind, sample indices, extra, info). On the curved piece (m > 0
    nodes, torsion model) extra is the barycentric interpolation from its nodes to its
    samples and, last, its end; on an exact piece extra is the template of the distances
    (_template) and info (s0, W as floats, whether u turns at the twist rate). With m = 0
    every piece is exact (constant twist). profile maps [atan2(k cn, k') at the nodes,
    offset, alpha'(s_c)] to alpha at the samples (alpha_node = 2 atan2(.) + offset, and
    the straight overlap linear before s_c).
    """

    def __init__(self, lay: Layout, samples: int, model_kind: int, m: int):
        s_out = np.linspace(0.0, lay.tip, samples)
        self.s = s_out
        self.m = m
        piece_of = np.zeros(samples, dtype=int)
        for k, p in enumerate(lay.pieces):
            piece_of[s_out >= p.s0] = k
        curved = lay.curved if m else None
        pieces = []
        for k, p in enumerate(lay.pieces):
            sel = np.flatnonzero(piece_of == k)
            if k == curved:
                t, w = cheb_nodes(m)
                t_s = (np.clip((s_out[sel] - p.s0) / p.length, 0.0, 1.0) if p.length > 0.0
                       else np.zeros(len(sel)))
                dense = interp_matrix(t, w, np.append(t_s, 1.0))
                dense.flags.writeable = False
                pieces.append((CURVED, sel, dense, None))
            else:
                wk = p.w_of(model_kind)
                pieces.append((DISTAL if p.kind == CURVED else int(p.kind), sel,
                               _template(s_out[sel] - p.s0, p.length),
                               (float(p.s0), tuple(tuple(float(x) for x in row) for row in wk),
                                bool(m and p.turns and p.kind == STRAIGHT))))
        self.pieces = tuple(pieces)
        self.single = len(pieces) == 1
        self.s.flags.writeable = False
        if not m:
            return
        self.colloc = collocation(lay, m)
        self.w_u = self.colloc.w_u[model_kind]
        prof = np.zeros((samples, m + 2))
        for kind, sel, dense_or_d, _ in pieces:
            if kind == CURVED:
                prof[sel, :m] = 2.0 * dense_or_d[:-1]
                prof[sel, m] = dense_or_d[:-1].sum(axis=1)
            elif kind == STRAIGHT:
                prof[sel, 0] = 2.0
                prof[sel, m] = 1.0
                prof[sel, m + 1] = s_out[sel] - lay.curved_start
            else:
                prof[sel, m - 1] = 2.0
                prof[sel, m] = 1.0
        self.profile = prof
        self.profile.flags.writeable = False


@lru_cache(maxsize=256)
def sample_plan(lay: Layout, samples: int, model_kind: int, m: int) -> SamplePlan:
    return SamplePlan(lay, samples, model_kind, m)


def centerline(lay: Layout, model_kind: int, alpha: float, a_distal: float, samples: int,
               tolerance: float, keep: dict | None = None):
    """(s, alpha at s, positions (N, 3), quaternions (N, 4)) for one solve.

    model_kind: a ModelKind. alpha: the relative twist where it is
    constant (everywhere for rigid and in_plane, and for torsion when c = 0); a_distal:
    the shifted distal value a_L of the torsion model. keep: a dict to fill with what
    the Jacobian reuses: the twist at the start and end, the cumulative poses at the
    pieces' starts and the tip (starts, rows [q, p, 1]; None when the curved piece is the
    whole robot) and, on a curved overlap, the twist, frames and rotations at its nodes
    (rotations: (9, m), R_j[b, c] at [3 b + c, j]).
    """
    magnus = lay.twist_varies(model_kind)
    rate0 = 0.0
    alpha0 = alpha_end = alpha
    s_c = 0.0
    if magnus:
        m = lay.nodes(tolerance)
        if keep is None and uses_chain(m):
            return centerline_chain(lay, model_kind, a_distal, samples, tolerance)
        sp = sample_plan(lay, samples, model_kind, m)
        f, half, offset = node_twist(lay, m, a_distal)
        u_nodes = f @ sp.w_u
        frames, rot = collocate(sp.colloc, u_nodes, keep is not None)
        prof_in = np.empty(m + 2)
        prof_in[:m] = half
        prof_in[m] = offset
        rate0 = prof_in[m + 1] = float(f[0, 3])
        alpha0, alpha_end = 2.0 * float(half[0]) + offset, a_distal - lay.phase
        s_c = lay.curved_start
        profile = sp.profile @ prof_in
        if keep is not None:
            keep['m'], keep['f'], keep['frames'], keep['rotations'] = m, f, frames, rot
    else:
        sp = sample_plan(lay, samples, model_kind, 0)
        profile = np.full(samples, alpha)
    theta0 = -lay.outer_transmission * lay.share * rate0
    if keep is not None:
        keep['rate0'], keep['alpha0'], keep['alpha_end'] = rate0, alpha0, alpha_end
    if magnus and sp.single and theta0 == 0.0:   # the curved piece is the whole robot
        out = sp.pieces[0][2] @ frames
        if keep is not None:
            keep['starts'] = None     # the base (identity) and the tip, frames[-1]
        out = out[:-1]
        quat = out[:, :4]
        norm = np.sqrt((quat * quat) @ ONES4)
        norm = np.copysign(norm, quat[:, 3])   # w >= 0
        quat /= norm[:, None]
        return sp.s, profile, out[:, 4:7], quat
    if keep is not None:
        starts = keep['starts'] = np.empty((len(sp.pieces) + 1, 8))
        starts[0] = (0.0, 0.0, math.sin(0.5 * theta0), math.cos(0.5 * theta0), 0.0, 0.0, 0.0, 1.0)
    out = np.empty((samples, 8))
    pose = None if theta0 == 0.0 else pose_map((0.0, 0.0, math.sin(0.5 * theta0), math.cos(0.5 * theta0)),
                                                (0.0, 0.0, 0.0))
    last = len(sp.pieces) - 1
    for n_piece, (kind, sel, extra, info) in enumerate(sp.pieces):
        if kind == CURVED:
            both = extra @ frames    # the samples and, last, the piece's end
        else:
            s0, w, turning = info
            uu = exact_piece_u(kind, s0, w, turning, alpha0, rate0, alpha_end, s_c)
            both = exact_local(uu, rate0 if turning else 0.0, extra)
        if pose is not None:
            both = both @ pose
        if len(sel):
            out[sel] = both[:-1]
        if keep is not None:
            starts[n_piece + 1] = both[-1]
        if n_piece < last:
            end = both[-1].tolist()
            pose = pose_map(end[:4], end[4:7])
    quat = out[:, :4]
    norm = np.sqrt((quat * quat) @ ONES4)
    norm = np.copysign(norm, quat[:, 3])   # w >= 0
    quat /= norm[:, None]
    return sp.s, profile, out[:, 4:7], quat
