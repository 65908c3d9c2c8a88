"""What the inputs do to the pieces, per layout: the rows of the Jacobian and the constant maps
that evaluate them (docs/model.md §13).

The Jacobian (jacobian.py) sums rows, body twists in the frame at the start of one of the
solve's pieces, times a coefficient per direction (rotation, extending, retracting). Which
rows there are, in which frame, with which coefficients, and the constant matrices that do
the node sums on the curved piece and the frame changes in one product each depend on the
layout only: Plan and Nodes build them once and the layout caches them.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..chebyshev import cheb_nodes, diff_matrix
from .pieces import CURVED, SNAP, STRAIGHT, Layout, layout
from ..se3 import LEVI_CIVITA
from .spectral import collocation

__all__ = ['ROTATION', 'EXTENDING', 'RETRACTING', 'CurvedStart', 'JacobiScalars', 'NodeZero', 'ZeroPiece',
           'Row', 'StraightEvaluation', 'DistalEvaluation', 'Plan', 'Nodes', 'plan']

EPS = 1e-30      # complex perturbation: exact first derivatives, no subtraction

BASE = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])   # the identity pose as a row [q, p, 1]

# The three directions, the columns of every per-direction list and array: rotation psi,
# translation from d + 0 (extending), translation from d - 0 (retracting).
ROTATION, EXTENDING, RETRACTING = 0, 1, 2

# The NamedTuples below name the fields of what a Plan holds. Those that every Jacobian
# unpacks (CurvedStart, JacobiScalars, ZeroPiece, Row) the Plan stores as plain tuples of
# those fields, made by plain(): CPython 3.11 unpacks a tuple subclass in three times the
# time of a tuple (48 ns more a NamedTuple, counted at 5000 instructions a Jacobian on the
# extended rig), so the hot loop unpacks plain tuples, in the fields' order.
plain = tuple


class CurvedStart(NamedTuple):
    """A side's curved overlap (docs/model.md §13.2): c (1/m^2), tau_eff = tau + s_c (m) and
    the phase phi2 - phi1 (rad), for a curved overlap of zero length starting at d.
    """

    c: float
    tau_eff: float
    phase: float


class JacobiScalars(NamedTuple):
    """What d a_L per direction needs on a curved overlap (§13.2), on Python floats: tau_eff (m),
    c (1/m^2), len_d per translating direction (its length's rate, extending and retracting)
    and len_d + tau_eff_d per translating direction.
    """

    tau_eff: float
    c: float
    len_extending: float
    len_retracting: float
    input_rate_extending: float
    input_rate_retracting: float


class NodeZero(NamedTuple):
    """A zero-length piece at an end of the curved piece: its node (0: the first, 1: the last),
    its W (3, 4) and its length's rate per direction (3,).
    """

    node: int
    w: np.ndarray
    d_len: np.ndarray


class ZeroPiece(NamedTuple):
    """A zero-length piece away from the curved piece: whether it is on the straight overlap
    (its twist alpha0 + rate0 (s0 - s_c), rate rate0; else alpha_end, rate 0) and s0 (m).
    """

    straight: bool
    s0: float


class Row(NamedTuple):
    """One row of the tip's tangent: the index of its frame in the solve's starts (the pose at
    its piece's start) and its coefficient per direction (3 floats).
    """

    frame: int
    coefficients: tuple


class StraightEvaluation(NamedTuple):
    """An exact piece on the straight overlap along one direction: W (4 x 3 floats; u =
    [1, cos a, sin a, r] W), the complex length len + i EPS len_d, the complex turn
    Rz(-r length) per unit r (None where the frame does not turn), the start's offset
    s0 - s_c (m) and its rate, and the direction. One row.
    """

    w: tuple
    length: complex
    turn: complex | None
    offset: float
    offset_rate: float
    direction: int


class DistalEvaluation(NamedTuple):
    """An exact piece with the distal twist and no rate: W, its length (m), its length's rate
    per direction in ``directions``. One complex step along alpha_end serves every direction:
    a row per direction.
    """

    w: tuple
    length: float
    length_rates: tuple
    directions: tuple


def _row_coefficients(direction: int, one_sided: bool) -> tuple:
    """A row's coefficient per direction: 1 for its own direction; where the two sides agree
    (not one_sided) the extending row serves the retracting direction too.
    """
    shared = not one_sided and direction == EXTENDING
    return tuple(float(k == direction or (shared and k == RETRACTING)) for k in range(3))


# --- per layout: what the directions do to the pieces -------------------------------------

class Plan:
    """Per layout (solve side) and model: the rows of the tip's tangent and their coefficients.

    Directions: 0 rotation, 1 translation extending (side d + 0), 2 translation
    retracting (side d - 0). Pieces of positive length are the solve's, shared by both
    sides (their ends moving at the side's rates); pieces of zero length belong to one side
    and sit at the start of the solve's piece k0. On a curved overlap its two rows (per
    d a_L, per d length) and those of the zero-length pieces at its ends are sums over its
    nodes in its start frame (Nodes); the other rows (zero-length pieces elsewhere, the
    exact pieces' three each, one per direction) go through their frame one by one.
    """

    def __init__(self, lay0: Layout, plus: Layout, minus: Layout, model_kind: int):
        self.magnus = lay0.twist_varies(model_kind)
        self.model_kind = model_kind
        lenq, scq, taueff_d = np.zeros(3), np.zeros(3), np.zeros(3)
        self.curved_in = [None, None, None]
        for side, lay_s in ((1, plus), (2, minus)):
            cps = lay_s.curved_piece
            if cps is not None:
                lenq[side] = cps.slope1 - cps.slope0
                scq[side] = cps.slope0
                taueff_d[side] = lay_s.tau_slope + cps.slope0
                self.curved_in[side] = plain(CurvedStart(lay_s.c, lay_s.tau + cps.s0, lay_s.phase))
        zero, shared = [], {}
        for side, lay_s in ((1, plus), (2, minus)):
            k0 = 0
            for piece in lay_s.pieces:
                if piece.s1 == piece.s0:
                    d_len = np.zeros(3)
                    d_len[side] = piece.slope1 - piece.slope0
                    zero.append((k0, piece, d_len))
                else:
                    entry = shared.setdefault(k0, [piece, np.zeros(3), np.zeros(3)])
                    entry[1][side] = piece.slope1 - piece.slope0
                    entry[2][side] = piece.slope0
                    k0 += 1
        self.one_sided = bool(len(plus.pieces) != len(minus.pieces) or any(
            (a.slope0, a.slope1, a.kind) != (b.slope0, b.slope1, b.kind)
            for a, b in zip(plus.pieces, minus.pieces)))
        self.lenq = lenq.tolist()
        cp = lay0.curved_piece
        self.s_c = cp.s0 if self.magnus else 0.0
        tau_eff = lay0.tau + (cp.s0 if cp is not None else 0.0)
        # what d a_L per direction needs, unpacked once per call
        taueff_d = taueff_d.tolist()        # Python floats: numpy scalars are slow in the per-call arithmetic
        self.magnus_scalars = plain(JacobiScalars(tau_eff, lay0.c, self.lenq[1], self.lenq[2],
                                                  self.lenq[1] + taueff_d[1], self.lenq[2] + taueff_d[2]))
        self.base_turn = -lay0.outer_transmission * lay0.share   # d theta0 / d alpha'(0)
        self.node_zero = []                 # NodeZero: at the curved piece's first or last node
        rest = zero
        if self.magnus:
            self.kc = next(k0 for k0, (piece, _, _) in shared.items() if piece.kind == CURVED)
            self.curved_last = self.kc == len(lay0.pieces) - 1
            self.kc_identity = self.kc == 0 and lay0.outer_transmission == 0.0
            rest = []
            for k0, piece, d_len in zero:
                if piece.kind == STRAIGHT and k0 == self.kc and abs(piece.s0 - cp.s0) <= SNAP:
                    self.node_zero.append(NodeZero(0, piece.w_of(model_kind), d_len))
                elif piece.kind != STRAIGHT and k0 == self.kc + 1 and abs(piece.s0 - cp.s1) <= SNAP:
                    self.node_zero.append(NodeZero(1, piece.w_of(model_kind), d_len))
                else:
                    rest.append((k0, piece, d_len))
        # The rows outside the curved piece are few (one per zero-length piece, three per exact
        # piece): the Jacobian evaluates them on Python numbers, faster there than numpy on
        # arrays of a few numbers. rows_at: per row its frame (a piece's start, into the solve's
        # starts) and its coefficient per direction.
        self.rows_at = []
        # zero-length pieces elsewhere: d_len (u, e_z), u = W [1, cos a, sin a, alpha'] at the
        # piece: the (6 x 4) map of [1, cos a, sin a, alpha'] to (u, e_z)
        self.zero = [plain(ZeroPiece(piece.kind == STRAIGHT, piece.s0)) for _, piece, _ in rest]
        self.zero_rows_map = []
        for k0, piece, d_len in rest:
            zmap = np.zeros((6, 4))
            zmap[:3] = piece.w_of(model_kind)
            zmap[5, 0] = 1.0
            self.zero_rows_map.append(tuple(map(tuple, zmap.tolist())))
            self.rows_at.append(plain(Row(k0, tuple(d_len.tolist()))))
        # exact pieces: a row per direction, from the complex step
        exact = [(k0, piece, d_len, d_s0) for k0, (piece, d_len, d_s0) in sorted(shared.items())
                 if not (piece.kind == CURVED and self.magnus)]
        self.exact = len(exact) > 0
        # per evaluation a StraightEvaluation or a DistalEvaluation; W gains r on z where the
        # frame turns at the twist rate
        self.exact_evaluations = []
        if exact:
            # Where the sides agree, the retracting direction is the extending one: two
            # evaluations per piece, the second's row for both
            dirs = (0, 1, 2) if self.one_sided else (0, 1)
            for k0, piece, d_len, d_s0 in exact:
                w = piece.w_of(model_kind).T.copy()             # (4, 3)
                straight = piece.kind == STRAIGHT
                turning = bool(piece.turns and straight)
                if turning:
                    w[3, 2] += 1.0
                w = tuple(map(tuple, w.tolist()))
                if straight:
                    # the twist alpha0 + rate0 (s0 - s_c) (the start moving at d s0 - d s_c), the
                    # rate rate0: an evaluation per direction
                    for q in dirs:
                        length = complex(piece.length, EPS * float(d_len[q]))
                        self.exact_evaluations.append(StraightEvaluation(
                            w, length, -length if turning else None, piece.s0 - self.s_c,
                            float(d_s0[q] - scq[q]), q))
                else:
                    # alpha_end and no rate: one evaluation along alpha_end serves every direction,
                    # the length's part is the piece's twist (u, e_z) itself
                    self.exact_evaluations.append(DistalEvaluation(
                        w, piece.length, tuple(float(d_len[q]) for q in dirs), dirs))
                for q in dirs:
                    self.rows_at.append(plain(Row(k0, _row_coefficients(q, self.one_sided))))
        self.general = len(self.rows_at) > 0
        self.phase = lay0.phase
        self.nodes = {}
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False


# Nodes' index names (docs/model.md §13.3). The per-node factors a (7 rows of m):
A_RATE, A_LEVER, A_WEIGHT, A_FIRST, A_LAST, A_W, A_DW = range(7)
#   qw (1 - t) alpha', qw (1 - t), qw, [node 0], [node m - 1], qw w, qw w'
# the per-node features f = [1, cos b, sin b, alpha'] (4 rows of m):
F_ONE, F_COS, F_SIN, F_RATE = range(4)
# and the seven groups the sums fall into: per unit d a_L (rotations), then per direction q
# the rotations (G_ROT + q) and the translations (G_TRANS + q) without it:
G_DAL, G_ROT, G_TRANS = 0, 1, 4


class Nodes:
    """Per plan and node count: the Jacobi field's collocation and the constant maps of the
    sums over the curved piece's nodes, in its start frame and relative to its last node.

    The curved piece's end-frame tangent is the sum over the nodes of qw_j Ad_T_j (xi_j, tau_j)
    with (xi, tau) per d a_L (w du/d alpha + w' w3, 0) and per d length (-alpha' (1 - t)
    du/d alpha + c sin b (1 - t) w3 + u / length, e_z / length: the moving end). A zero-length
    piece at an end of the curved piece (node 0 or m - 1) adds its twist (u, e_z) d_len
    there. Every xi_j and tau_j is a constant map (xi_map) of the products g_j = a_j (x) f_j,
    f = [1, cos b, sin b, alpha'] and a (7) = [qw (1 - t) alpha', qw (1 - t), qw, the indicators
    of node 0 and m - 1 (unweighted: the zero-length pieces' twists), qw w, qw w'], into seven
    groups: per unit d a_L (the rotation's part that every direction takes times its d a_L),
    then the rotations and the translations of the three directions without it. The Jacobi
    field is solved for the weighted qw w (the matrix's columns divided by qw; by 1 at node 0,
    where qw is 0), so that a needs no weighting per call. With P_j = [p_j - p_last, 1] (p_j
    the node's position in the piece's start frame, p_last the last node's) Ad_T_j (xi, tau)
    gives the rows of the last node's frame origin in the start frame's axes as
    sum_j P_ja (R_j xi_j)_b (rotations) and P_ja (R_j tau_j)_b (translations), turned into
    (velocity, angular velocity) per group by a constant map (tip_map) and into the three
    directions by [[d a_L per direction], I3] (per_direction, its first row per call). Where the
    tip is not the last node, or the start frame not the base frame, jacobian._to_base moves
    them (o = p_last - rho adds o x w to the velocities).

    Shapes, flat in C order for one product each: g (28, m) = a (x) f, rows (A, F); xi_map
    (21, 28): g to per_node (7 groups, 3 components, m nodes); to_last (4m, 8m): the frames'
    rows [q, p, 1] to P (4, m); tip_map (24, 84): the sums X (12 = (a, b), 7 groups) to the
    tip's rows (6) per unit d a_L and per direction without it (4).
    """

    def __init__(self, lay: Layout, m: int, pl: Plan):
        t, wts = cheb_nodes(m)
        d = diff_matrix(t, wts)
        co = collocation(lay, m)
        length = lay.curved_piece.length
        qw = co.integ[-1]                                 # quadrature weights (times the length)
        # w_tt = -lambda^2 cos(b) w at the inner nodes, w_t(1) = 0 (row 0) and w(1) = 1 (row m-1),
        # for the unknown v = scale w (scale = qw but at node 0, where qw is 0): the columns
        # divided by scale
        scale = qw.copy()
        scale[0] = 1.0
        tmpl = d @ d
        tmpl[m - 1] = 0.0
        tmpl[m - 1, m - 1] = 1.0
        tmpl[0] = d[m - 1]
        self.jacobi_t = np.ascontiguousarray((tmpl / scale).T)   # solved as jacobi_t.T (Fortran order)
        inner = np.zeros(m)
        inner[1:-1] = lay.stability_number ** 2
        # + lambda^2 cos(b_j) / scale_j on the inner diagonal: jacobi_diag * f[1]
        self.jacobi_diag = np.diag(inner / scale)
        self.jacobi_rhs = np.zeros(m)
        self.jacobi_rhs[m - 1] = 1.0
        # [qw w, qw w' (per m), w(t=0), w'(t=0)] = weighted_d @ v
        d_v = (d / length) / scale[None, :]
        self.weighted_d = np.vstack([np.diag(qw / scale), qw[:, None] * d_v, np.eye(m)[:1], d_v[:1]])
        self.one_t_qw = (1.0 - t) * qw
        # a, flat: 7 rows of m, then w(t=0), w'(t=0); rows 0 and 5, 6 (and the two) per call, so
        # that weighted_d @ v lands in one contiguous stretch
        a = np.zeros(7 * m + 2)
        rows_a = a[:7 * m].reshape(7, m)
        rows_a[A_LEVER] = (1.0 - t) * qw
        rows_a[A_WEIGHT] = qw
        rows_a[A_FIRST, 0] = 1.0
        rows_a[A_LAST, m - 1] = 1.0
        self.a_tmpl = a
        # P (4, m) = [p_j - p_last, 1] (positions relative to the last node's) = to_last @ the
        # frames' rows [q, p, 1], flat
        to_last = np.zeros((4, m, m, 8))
        for j in range(m):
            for k in range(3):
                to_last[k, j, j, 4 + k] += 1.0
                to_last[k, j, m - 1, 4 + k] -= 1.0
            to_last[3, j, j, 7] = 1.0
        self.to_last = to_last.reshape(4 * m, 8 * m)
        w_u = co.w_u[pl.model_kind]                       # u = f @ w_u
        # xi (rotations) and tau (translations) per product a_k f_k' (7 x 4), component c, and
        # group: 0 per unit d a_L (rotations), 1-3 rotations and 4-6 translations per direction
        # (xi_map[A, F, c, G]: the coefficient of a_A f_F in component c of group G)
        # With u = f @ w_u and alpha = b + pi - phase, d u / d alpha = cos b w_u[F_SIN] - sin b w_u[F_COS].
        xi_map = np.zeros((7, 4, 3, 7))
        xi_map[A_W, F_COS, :, G_DAL], xi_map[A_W, F_SIN, :, G_DAL] = w_u[F_SIN], -w_u[F_COS]  # w du/d alpha
        xi_map[A_DW, F_ONE, :, G_DAL] = w_u[F_RATE]                                        # w' W[:, 3]
        # per d length (its rate per direction multiplies below): rows A_RATE .. A_LAST, and
        # y[..., 0] the rotations (xi), y[..., 1] the translations (tau)
        y = np.zeros((5, 4, 3, 2))
        y[A_RATE, F_COS, :, 0], y[A_RATE, F_SIN, :, 0] = -w_u[F_SIN], w_u[F_COS]   # -(1-t) alpha' du/d alpha
        y[A_LEVER, F_SIN, :, 0] = lay.c * w_u[F_RATE]                          # c (1 - t) sin b W[:, 3]
        y[A_WEIGHT, :, :, 0] = w_u / length                                    # u / length
        y[A_WEIGHT, F_ONE, 2, 1] = 1.0 / length                                # the moving end: e_z / length
        rest = y[..., None] * np.asarray(pl.lenq)                     # (5, 4, 3, kind, direction)
        if pl.node_zero:
            psi = math.pi - pl.phase    # at a node [1, cos a, sin a, alpha'] = turn @ f
            turn = np.eye(4)
            turn[1:3, 1:3] = [[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]]
            for node, w, d_len in pl.node_zero:
                rest[A_FIRST + node, :, :, 0] += (w @ turn).T[:, :, None] * d_len      # u
                rest[A_FIRST + node, F_ONE, 2, 1] += d_len                              # e_z
        xi_map[:5, :, :, G_ROT:] = rest.reshape(5, 4, 3, 6)   # (kind, direction) -> G_ROT + q, G_TRANS + q
        # per_node (group, component c, node) = xi_map^T g
        self.xi_map = np.ascontiguousarray(xi_map.reshape(28, 3, 7).transpose(2, 1, 0).reshape(21, 28))
        # X[a, b] = sum_j P_ja (R_j x)_b, a in (x, y, z, 1) of P, b a component of R x: for a
        # rotation group w_b = X[3, b] and v_o = eps_oab X[a, b] (o x w, with o = p_j - p_last);
        # for a translation group v_b = X[3, b]. rows[kind, tip row, a, b], kind 0 rotations,
        # 1 translations; tip rows [v (3), w (3)]
        rot, trans = 0, 1
        rows = np.zeros((2, 6, 4, 3))
        for b in range(3):
            rows[rot, 3 + b, 3, b] = 1.0
            rows[trans, b, 3, b] = 1.0
            for o, a, bb, sgn in LEVI_CIVITA:
                if bb == b:
                    rows[rot, o, a, b] = sgn
        rows_map = rows.reshape(12, 12)
        # the tip's rows per unit d a_L and per direction without it (6 x 4, flat) from the node
        # sums X (12 (a, b) x 7 groups) in one product; times [[d a_L per direction], I3] they
        # are the tip's (6 x 3)
        # (tip_map[tip row, 0 per d a_L | 1 + q per direction, (a, b), group])
        tip_map = np.zeros((6, 4, 12, 7))
        tip_map[:, 0, :, G_DAL] = rows_map[:6]
        for q in range(3):
            tip_map[:, 1 + q, :, G_ROT + q] = rows_map[:6]
            tip_map[:, 1 + q, :, G_TRANS + q] = rows_map[6:]
        self.tip_map = tip_map.reshape(24, 84)
        self.per_direction = np.vstack([np.zeros(3), np.eye(3)])    # row 0: d a_L, per call
        for arr in vars(self).values():
            if isinstance(arr, np.ndarray):
                arr.flags.writeable = False


def plan(lay0: Layout, tubes, d: float, model_kind: int) -> Plan:
    """The Plan of layout lay0 (tubes at translation d, m) for one model, cached on the layout."""
    plans = lay0.jacobian_plan
    if plans is None:
        plans = lay0.jacobian_plan = {}
    pl = plans.get(model_kind)
    if pl is None:
        pl = plans[model_kind] = Plan(lay0, layout(tubes, d, 1), layout(tubes, d, -1), model_kind)
    return pl
