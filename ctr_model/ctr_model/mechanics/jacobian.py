"""Derivatives of the distal twist and the tip pose with respect to the inputs (docs/model.md §13).

Columns: rotation psi (per rad) and translation d (per m). Tip rows: x, y, z of the tip
position in the base frame (m per input unit), then wx, wy, wz, the tip frame's spatial
angular velocity in the base frame (rad per input unit): d R_tip R_tip^T = [w]x.

The translation moves the ends of the pieces. Where two of those ends meet (at d = 0 the
inner tube's end passes the outer tube's; elsewhere a curved section's start passes
another's or the base plate) the pieces on either side differ, and the derivative with
respect to d is one-sided: *extending* is the derivative for increasing d (from d + 0),
*retracting* the one for decreasing d (from d - 0), both per m of d. Away from such
points they are equal.

How: three directions (rotation, extending, retracting). The tip's tangent is a sum of
rows, each a body twist (w, v) in the frame at the start of one of the solve's pieces
times a coefficient per direction:

* the twist's tangents come from the Jacobi field w'' = c cos(a) w (d input / d a_L =
  w(s_c) - tau_eff w'(s_c) with w(L) = 1, w'(L) = 0), collocated on the curved overlap's
  Chebyshev nodes;
* the curved piece's end-frame tangent is the variational integral int Ad_T(s) du ds
  along the frame (plus the terms of its moving ends), by the same nodes' quadrature, on
  the frames the solve collocated: two rows, per d a_L and per d length;
* each exact piece's from its closed form at a complex perturbation of 1e-30 (its exact
  derivative), all pieces and directions in one batch: a row per direction;
* a piece of zero length at a meeting point grows along its body twist (u, e_z);
* the base turns by theta0 = -Lt1 g2/(g1 + g2) alpha'(0) about z;

and each row goes to the tip's rows through the pose at its piece's start (from the
solve's cumulative poses). The solve-independent parts (which rows, in which frame, and
the constant matrices that do the node sums and the frame changes in one product each)
are built once per layout and cached with it: the work per call is a few dozen numpy
operations, whose fixed cost, not the arithmetic, is what a Jacobian costs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgesv

from .chebyshev import cheb_nodes, diff_matrix
from .pieces import CURVED, STRAIGHT, Layout, layout
from .se3 import QUAT_MONOMIALS, ROTATION_OF_MONOMIALS_T, SKEW
from .spectral import collocation

__all__ = ['Jacobian', 'jacobian']

_EPS = 1e-30      # complex perturbation: exact first derivatives, no subtraction
ROWS = ('x', 'y', 'z', 'wx', 'wy', 'wz')
COLUMNS = ('rotation', 'translation')


@dataclass(frozen=True, eq=False)
class Jacobian:
    """d (tip pose, distal twist) / d (rotation, translation); see the module docstring.

    tip_extending, tip_retracting: (6, 2), rows x y z (m per rad, m per m) and wx wy wz
    (rad per rad, rad per m), columns rotation, translation; the rotation columns are
    equal, the translation ones are the one-sided derivatives for increasing (extending)
    and decreasing (retracting) translation. distal_twist_extending, _retracting: (2,),
    d alpha_L / d rotation (rad/rad) and / d translation (rad/m). one_sided: whether the
    two sides differ here (the translation sits where two piece ends meet, e.g. d = 0).
    """

    tip_extending: np.ndarray
    tip_retracting: np.ndarray
    distal_twist_extending: np.ndarray
    distal_twist_retracting: np.ndarray
    one_sided: bool

    @property
    def tip(self) -> np.ndarray:
        """The convention: the derivative for increasing translation (extending)."""
        return self.tip_extending

    @property
    def distal_twist(self) -> np.ndarray:
        return self.distal_twist_extending

    def as_dict(self) -> dict:
        return {
            'rows': list(ROWS), 'columns': list(COLUMNS),
            'tip': self.tip_extending.tolist(),
            'tip_extending': self.tip_extending.tolist(),
            'tip_retracting': self.tip_retracting.tolist(),
            'distal_twist': self.distal_twist_extending.tolist(),
            'distal_twist_extending': self.distal_twist_extending.tolist(),
            'distal_twist_retracting': self.distal_twist_retracting.tolist(),
            'one_sided': self.one_sided,
            'translation_column': 'tip and distal_twist: for increasing translation (extending); '
                                  '*_retracting: for decreasing translation',
        }


# --- constant maps -------------------------------------------------------------------------

_LEVI = [(0, 1, 2, 1.0), (0, 2, 1, -1.0), (1, 2, 0, 1.0), (1, 0, 2, -1.0), (2, 0, 1, 1.0), (2, 1, 0, -1.0)]


def _bilinear(terms, n: int, k: int, out: int) -> np.ndarray:
    """(n k, out): (a[:, :, None] * b[:, None, :]).reshape(N, n k) @ it is the bilinear form
    sum coef a_i b_j into output o, for terms (o, i, j, coef).
    """
    mat = np.zeros((n * k, out))
    for o, i, j, coef in terms:
        mat[i * k + j, o] += coef
    mat.flags.writeable = False
    return mat


# omega = 2 vec(dq (x) conj(q)) = 2 (q_w dq_v - dq_w q_v - dq_v x q_v), from dq_i q_j
_OMEGA = _bilinear([(o, o, 3, 2.0) for o in range(3)] + [(o, 3, o, -2.0) for o in range(3)]
                   + [(o, i, j, -2.0 * s) for o, i, j, s in _LEVI], 4, 4, 3)
_CROSS = _bilinear(_LEVI, 3, 3, 3)     # a x b from a_i b_j


def _frame_map() -> np.ndarray:
    """(6 * 40, 6): a body twist row (w, v) at a frame (q, p) goes to the tip's rows
    (tip velocity, spatial angular velocity) = (w, v) [[R^T [d]x, R^T], [R^T, 0]],
    d = p_tip - p, as (row (x) phi) @ this, phi = monomials(q) (x) [d, 1] (10 x 4).
    """
    rt = ROTATION_OF_MONOMIALS_T.reshape(10, 3, 3)
    skew = SKEW.reshape(3, 3, 3)                      # skew[c] = [e_c]x
    big = np.zeros((6, 10, 4, 6))
    for n in range(10):
        big[3:, n, 3, :3] += rt[n]                    # v -> tip velocity: R^T
        big[:3, n, 3, 3:] += rt[n]                    # w -> angular velocity: R^T
        for c in range(3):
            big[:3, n, c, :3] += rt[n] @ skew[c]      # w -> tip velocity: R^T [d]x
    big = big.reshape(240, 6)
    big.flags.writeable = False
    return big


_FRAME_MAP = _frame_map()
_E3 = np.array([0.0, 0.0, 0.0, 1.0])
_TURN_SIGNS = np.array([1.0, -1.0, 1.0, -1.0])   # q (x) (0, 0, s, c) = c q + s (y, -x, w, -z)
_BASE = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])   # the identity pose as a row [q, p, 1]


# --- per layout: what the directions do to the pieces -------------------------------------

class _Plan:
    """Per layout (solve side) and model: the rows of the tip's tangent and their coefficients.

    Directions: 0 rotation, 1 translation extending (side d + 0), 2 translation
    retracting (side d - 0). Pieces of positive length are the solve's, shared by both
    sides (their ends moving at the side's rates); pieces of zero length belong to one side
    and sit at the start of the solve's piece k0. On a curved overlap its two rows (per
    d a_L, per d length) and those of the zero-length pieces at its ends are sums over its
    nodes in its start frame (_Nodes); the other rows (zero-length pieces elsewhere, the
    exact pieces' three each, one per direction) go through their frame one by one.
    """

    def __init__(self, lay0: Layout, plus: Layout, minus: Layout, model_kind: int):
        self.magnus = model_kind == 0 and lay0.curved is not None and lay0.c > 0.0
        self.model_kind = model_kind
        wi = 1 if model_kind == 2 else 0
        lenq, scq, taueff_d = np.zeros(3), np.zeros(3), np.zeros(3)
        self.curved_in = [None, None, None]
        for side, lay_s in ((1, plus), (2, minus)):
            cps = lay_s.curved_piece
            if cps is not None:
                lenq[side] = cps.slope1 - cps.slope0
                scq[side] = cps.slope0
                taueff_d[side] = lay_s.tau_slope + cps.slope0
                self.curved_in[side] = (lay_s.c, lay_s.tau + cps.s0, lay_s.phase)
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
        self.taueff_d = taueff_d.tolist()
        cp = lay0.curved_piece
        self.s_c = cp.s0 if self.magnus else 0.0
        self.tau_eff = lay0.tau + (cp.s0 if cp is not None else 0.0)
        self.base_turn = -lay0.outer_transmission * lay0.share   # d theta0 / d alpha'(0)
        self.node_zero = []                 # (node 0 or 1 (= m - 1), piece, d_len)
        rest = zero
        if self.magnus:
            self.kc = next(k0 for k0, (piece, _, _) in shared.items() if piece.kind == CURVED)
            self.curved_last = self.kc == len(lay0.pieces) - 1
            self.kc_identity = self.kc == 0 and lay0.outer_transmission == 0.0
            rest = []
            for k0, piece, d_len in zero:
                if piece.kind == STRAIGHT and k0 == self.kc and abs(piece.s0 - cp.s0) <= 1e-12:
                    self.node_zero.append((0, piece.w[wi], d_len))
                elif piece.kind != STRAIGHT and k0 == self.kc + 1 and abs(piece.s0 - cp.s1) <= 1e-12:
                    self.node_zero.append((1, piece.w[wi], d_len))
                else:
                    rest.append((k0, piece, d_len))
        frames, coef = [], []
        # zero-length pieces elsewhere: d_len (u, e_z), u = W [1, cos a, sin a, alpha'] at the piece
        self.zero_rows = slice(0, len(rest))
        self.zero = [(piece.kind == STRAIGHT, piece.s0) for _, piece, _ in rest]
        self.zero_map = np.zeros((len(rest), 6, 4))
        for z, (k0, piece, d_len) in enumerate(rest):
            self.zero_map[z, :3] = piece.w[wi]
            self.zero_map[z, 5, 0] = 1.0
            frames.append(k0)
            coef.append(d_len)
        # exact pieces: three rows each (one per direction), from the complex step
        exact = [(k0, piece, d_len, d_s0) for k0, (piece, d_len, d_s0) in sorted(shared.items())
                 if not (piece.kind == CURVED and self.magnus)]
        self.exact_rows = slice(len(frames), len(frames) + 3 * len(exact))
        self.exact = len(exact) > 0
        if exact:
            st = np.array([float(piece.kind == STRAIGHT) for _, piece, _, _ in exact])
            off = np.array([piece.s0 - self.s_c for _, piece, _, _ in exact])
            d_s0 = np.array([e[3] for e in exact])
            # a = P @ [alpha0, rate0, alpha_end] and its tangent, per piece
            self.ex_p = np.stack([st, st * off, 1.0 - st], 1)
            self.ex_dsm = st[:, None] * (d_s0 - scq)      # times rate0: the start moving along alpha
            self.ex_st = st[:, None]
            self.ex_wt = np.array([piece.w[wi].T for _, piece, _, _ in exact])       # (E, 4, 3)
            turning = [bool(piece.turns and piece.kind == STRAIGHT) for _, piece, _, _ in exact]
            self.ex_turning = np.array(turning)[:, None] if any(turning) else None
            length = np.array([piece.length for _, piece, _, _ in exact])[:, None] + 1j * _EPS * np.array(
                [e[2] for e in exact])
            self.ex_length = length.ravel()
            self.ex_half_length = 0.5 * self.ex_length
            for k0, *_ in exact:
                frames += [k0] * 3
                coef += list(np.eye(3))
        self.general = len(frames) > 0
        self.frames = np.array(frames, dtype=int)
        self.coef = np.array(coef).reshape(-1, 3)
        self.phase = lay0.phase
        self.c = lay0.c
        self.nodes = {}
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False


class _Nodes:
    """Per plan and node count: the Jacobi field's collocation and the constant maps of the
    sums over the curved piece's nodes, in its start frame and relative to the tip.

    The curved piece's end-frame tangent is the sum over the nodes of qw_j Ad_T_j (xi_j, tau_j)
    with (xi, tau) per d a_L (w du/d alpha + w' w3, 0) and per d length (-alpha' (1 - t)
    du/d alpha + c sin b (1 - t) w3 + u / length, e_z / length: the moving end). A zero-length
    piece at an end of the curved piece (node 0 or m - 1) adds its twist (u, e_z) d_len
    there. Every xi_j and tau_j is a constant map (xi_map, with the coefficients per
    direction: d a_L, d length, d_len) of the products g_j = a_j (x) f_j,
    a = [qw w, qw w', qw (1 - t) alpha', qw (1 - t), qw, delta_0, delta_m-1] (7, the deltas
    pick the end nodes), f = [1, cos b, sin b, alpha'] (4). With P_j = [p_j - rho, 1] (rho:
    the tip in the piece's start frame) Ad_T_j (xi, tau) gives the tip's rows in that frame
    as sum_j P_ja (R_j xi_j)_b (rotations) and P_ja (R_j tau_j)_b (translations), turned
    into (velocity, angular velocity) by the constant rows_map.
    """

    def __init__(self, lay: Layout, m: int, pl: _Plan):
        t, wts = cheb_nodes(m)
        d = diff_matrix(t, wts)
        # w_tt = -lambda^2 cos(b) w at the inner nodes, w_t(1) = 0 (row 0) and w(1) = 1 (row m-1)
        tmpl = d @ d
        tmpl[m - 1] = 0.0
        tmpl[m - 1, m - 1] = 1.0
        tmpl[0] = d[m - 1]
        self.tmpl_t = np.ascontiguousarray(tmpl.T)      # solved as tmpl_t.T (Fortran order)
        self.diag = slice(m + 1, (m + 1) * (m - 2) + 1, m + 1)   # the inner rows' diagonal, flat
        self.lam2 = lay.stability_number ** 2
        co = collocation(lay, m)
        length = lay.curved_piece.length
        self.d_len = d / length                           # w' = d_len @ w (per m)
        self.one_t = 1.0 - t
        qw = co.integ[-1]                                 # quadrature weights (times the length)
        self.qw = qw
        self.a_tmpl = np.zeros((7, m))
        self.a_tmpl[3] = qw * (1.0 - t)
        self.a_tmpl[4] = qw
        self.a_tmpl[0, m - 1] = 1.0                       # w(1) = 1: the Jacobi system's right-hand side
        self.a_tmpl[5, 0] = self.a_tmpl[6, m - 1] = 1.0
        w_u = co.w_u[pl.model_kind]                       # u = f @ w_u
        # xi (rotations) and tau (translations) per product a_k f_k' (7 x 4), component c,
        # kind (0 rotation, 1 translation), direction q: per d a_L (times d a_L, per solve)
        # and the rest with its constant coefficients.
        per_dal = np.zeros((7, 4, 3, 2))
        per_dal[0, 1, :, 0], per_dal[0, 2, :, 0] = w_u[2], -w_u[1]   # w d u/d alpha (cos b w_u2 - sin b w_u1)
        per_dal[1, 0, :, 0] = w_u[3]                                  # w' w3
        y = np.zeros((7, 4, 3, 2))                                    # per d length
        y[2, 1, :, 0], y[2, 2, :, 0] = -w_u[2], w_u[1]                # -(1 - t) alpha' d u/d alpha
        y[3, 2, :, 0] = lay.c * w_u[3]                                # c (1 - t) sin b w3
        y[4, :, :, 0] = w_u / length                                  # u / length
        y[4, 0, 2, 1] = 1.0 / length                                  # the moving end: e_z / length
        rest = y[..., None] * np.asarray(pl.lenq)                   # (7, 4, 3, 2, 3)
        if pl.node_zero:
            psi = math.pi - pl.phase    # at a node [1, cos a, sin a, alpha'] = turn @ f
            turn = np.eye(4)
            turn[1:3, 1:3] = [[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]]
            for node, w, d_len in pl.node_zero:
                rest[5 + node, :, :, 0] += (w @ turn).T[:, :, None] * d_len          # u
                rest[5 + node, 0, 2, 1] += d_len                                     # e_z
        # columns: per d a_L (rotation), the rest's rotations (3 directions), translations (3)
        cols = np.concatenate([per_dal[..., 0:1], rest[:, :, :, 0, :], rest[:, :, :, 1, :]], 3)   # 7, 4, 3, 7
        self.xi_t = np.ascontiguousarray(cols.reshape(28, 3, 7).transpose(2, 1, 0).reshape(21, 28))
        # (a, b) of sum_j P_ja (R_j x)_b to the tip's rows [velocity, angular velocity]: for
        # rotations w_b = (3, b) and v_o = eps_oab (a, b) (a < 3) (rows 0-5); for translations
        # v_b = (3, b) (rows 6-11)
        rows = np.zeros((2, 6, 4, 3))
        for b in range(3):
            rows[0, 3 + b, 3, b] = 1.0
            rows[1, b, 3, b] = 1.0
            for o, a, bb, sgn in _LEVI:
                if bb == b:
                    rows[0, o, a, b] = sgn
        self.rows_map = rows.reshape(12, 12)
        for arr in vars(self).values():
            if isinstance(arr, np.ndarray):
                arr.flags.writeable = False


def _plan(lay0: Layout, tubes, d: float, model_kind: int) -> _Plan:
    plans = lay0.jacobian_plan
    if plans is None:
        plans = lay0.jacobian_plan = {}
    pl = plans.get(model_kind)
    if pl is None:
        pl = plans[model_kind] = _Plan(lay0, layout(tubes, d, 1), layout(tubes, d, -1), model_kind)
    return pl


def _rotation(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def jacobian(tubes, translation: float, model_kind: int, keep: dict, lay0: Layout) -> Jacobian:
    """The Jacobian at a solved input; keep: what centerline() kept of the solve on the
    layout lay0 of these tubes at this translation.
    """
    plans = lay0.jacobian_plan
    pl = plans.get(model_kind) if plans is not None else None
    if pl is None:
        pl = _plan(lay0, tubes, float(translation), model_kind)
    rate0, alpha0, alpha_end = keep['rate0'], keep['alpha0'], keep['alpha_end']
    lenq = pl.lenq
    starts = keep['starts']
    if starts is None:   # the curved piece is the whole robot: the base and its end
        starts = np.stack([_BASE, keep['frames'][-1]]) if (pl.general or pl.base_turn) else None
    if pl.magnus:
        m, f, frames = keep['m'], keep['f'], keep['frames']
        nd = pl.nodes.get(m)
        if nd is None:
            nd = pl.nodes[m] = _Nodes(lay0, m, pl)
        # the Jacobi field w (d a / d a_L) at the nodes, w(t=1) = 1, w_t(t=1) = 0
        at = nd.tmpl_t.copy()
        at.ravel()[nd.diag] += nd.lam2 * f[1:-1, 1]
        a = nd.a_tmpl.copy()                           # a[0] = the right-hand side, solved in place
        dgesv(at.T, a[0], overwrite_a=1, overwrite_b=1)
        np.matmul(nd.d_len, a[0], out=a[1])
        np.multiply(f[:, 3], nd.one_t, out=a[2])
        jw0, jt0 = a[:2, 0].tolist()
        a[:3] *= nd.qw
        sin_b0 = float(f[0, 2])
        # d input / d a_L = w(s_c) - tau_eff w'(s_c); input = a(s_c) - tau_eff a'(s_c) with
        # a(s_c) = b(lambda) + pi, a'(s_c) = sqrt(c) slope(lambda): at fixed a_L it moves with
        # lambda and tau_eff.
        d_input = jw0 - pl.tau_eff * jt0
        k_in = pl.c * pl.tau_eff * sin_b0
        dal = [1.0 / d_input, (rate0 * (lenq[1] + pl.taueff_d[1]) + k_in * lenq[1]) / d_input,
               (rate0 * (lenq[2] + pl.taueff_d[2]) + k_in * lenq[2]) / d_input]
        c_sin = pl.c * sin_b0
        dalpha0 = [dal[0] * jw0, dal[1] * jw0 - lenq[1] * rate0, dal[2] * jw0 - lenq[2] * rate0]
        drate0 = [dal[0] * jt0, dal[1] * jt0 + lenq[1] * c_sin, dal[2] * jt0 + lenq[2] * c_sin]
        dal_arr = np.array(dal)
        # The sums over the curved piece's nodes (see _Nodes), in its start frame relative to the tip
        if pl.kc_identity:
            rot = None
            rho = (frames[-1, 4:8] if pl.curved_last else starts[-1, 4:8]) - _E3
        else:
            rot = _rotation(starts[pl.kc, :4].tolist())
            rho = np.append((starts[-1, 4:7] - starts[pl.kc, 4:7]) @ rot, 0.0)
        g = (a[:, None, :] * f.T[None, :, :]).reshape(28, m)                 # a (x) f per node
        per_node = (nd.xi_t @ g).reshape(7, 3 * m)                            # xi, tau at node j, (c, j)
        pr = ((frames[:, 4:8] - rho).T[:, None, None, :] * keep['rot_t'][None]).reshape(12, 3 * m)
        sums = nd.rows_map @ (pr @ per_node.T)                                # sum_j P_ja (R_j x)_b -> rows
        tip = sums[:6, :1] * dal_arr
        tip += sums[:6, 1:4]
        tip += sums[6:, 4:7]
        if rot is not None:
            tip = (rot @ tip.reshape(2, 3, 3)).reshape(6, 3)
        if pl.base_turn:   # the base turns by theta0 about z: velocity e_z x p_tip, w e_z
            px, py = starts[-1, 4:6].tolist()
            tip += np.outer((-py, px, 0.0, 0.0, 0.0, 1.0), drate0) * pl.base_turn
    else:
        dal = [1.0, 0.0, 0.0]
        if model_kind == 0:
            for side in (1, 2):
                if pl.curved_in[side] is not None and pl.curved_in[side][0] > 0.0:
                    # A curved overlap of zero length starts here: with w = 1 the input moves
                    # by -tau_eff sqrt(c) sin(b_L) d lambda (the slope is 0 at the turning point).
                    c_s, tau_eff_s, phase_s = pl.curved_in[side]
                    dal[side] = tau_eff_s * c_s * math.sin(alpha_end + phase_s - math.pi) * lenq[side]
        dalpha0, drate0 = list(dal), [0.0, 0.0, 0.0]   # alpha is constant along the robot
        tip = None
    if pl.general:
        rows = np.empty((len(pl.frames), 6))
        if pl.zero:
            feats = []
            for straight, s0 in pl.zero:
                # beyond the overlap, or a curved piece of zero length at its end: alpha_end
                a_z, r = (alpha0 + rate0 * (s0 - pl.s_c), rate0) if straight else (alpha_end, 0.0)
                feats.append((1.0, math.cos(a_z), math.sin(a_z), r))
            rows[pl.zero_rows] = (pl.zero_map @ np.array(feats)[:, :, None])[:, :, 0]
        if pl.exact:
            rows[pl.exact_rows] = _exact_rows(pl, rate0, alpha0, alpha_end, dal, dalpha0, drate0)
        # each row to the tip's rows through the pose at its frame (_FRAME_MAP)
        n = starts.shape[0]
        mono = starts[:, :4] @ QUAT_MONOMIALS
        delta = (starts[-1, 4:8] + _E3) - starts[:, 4:8]                     # [p_tip - p, 1]
        phi = (mono[:, :10] * mono[:, 10:])[:, :, None] * delta[:, None, :]
        general = ((rows[:, :, None] * phi.reshape(n, 40)[pl.frames][:, None, :]).reshape(-1, 240)
                   @ _FRAME_MAP).T @ pl.coef
        tip = general if tip is None else tip + general
    tip.flags.writeable = False                           # rows x y z wx wy wz, columns per direction
    dal = dal_arr if pl.magnus else np.array(dal)
    dal.flags.writeable = False
    return Jacobian(tip[:, :2], tip[:, ::2], dal[:2], dal[::2], pl.one_sided)


def _exact_rows(pl: _Plan, rate0, alpha0, alpha_end, dal, dalpha0, drate0) -> np.ndarray:
    """(3 E, 6): the body twists (w, v) of every exact piece's end-pose tangent along the three
    directions, right-trivialised in the piece's start frame, from its closed form at a complex
    perturbation of the inputs (twist a, rate r, length).
    """
    both = pl.ex_p @ np.array([[alpha0, *dalpha0], [rate0, *drate0], [alpha_end, *dal]])   # (E, 4)
    a = both[:, :1] + 1j * _EPS * (both[:, 1:] + rate0 * pl.ex_dsm)                      # (E, 3)
    r = pl.ex_st * (rate0 + 1j * _EPS * np.array(drate0))
    feats = np.empty(a.shape + (4,), dtype=complex)
    feats[:, :, 0] = 1.0
    np.cos(a, out=feats[:, :, 1])
    np.sin(a, out=feats[:, :, 2])
    feats[:, :, 3] = r
    u = feats @ pl.ex_wt                                                                   # (E, 3, 3)
    if pl.ex_turning is not None:
        u[:, :, 2] += r * pl.ex_turning
    u = u.reshape(-1, 3)
    # The closed form of a piece of constant u (turned frame): q = (sin(th/2) n, cos(th/2)),
    # p = c2 n x e_z + c3 n x (n x e_z) + length e_z, c2 = (1 - cos th)/|u|,
    # c3 = length - sin(th)/|u|, th = length |u| (u = 0 through |u| = 1e-150).
    norm = np.sqrt((u * u).sum(axis=1) + 1e-300)
    half = pl.ex_half_length * norm
    sh, ch = np.sin(half), np.cos(half)
    sn = sh / norm
    n = u / norm[:, None]
    q = np.empty((u.shape[0], 4), dtype=complex)
    np.multiply(u, sn[:, None], out=q[:, :3])
    q[:, 3] = ch
    c2 = 2.0 * sh * sn
    c3 = pl.ex_length - 2.0 * sn * ch
    p = n * (c3 * n[:, 2])[:, None]
    p[:, 0] += c2 * n[:, 1]
    p[:, 1] -= c2 * n[:, 0]
    p[:, 2] += pl.ex_length - c3
    if pl.ex_turning is not None:     # followed by Rz(-r length): q (x) (0, 0, sin g, cos g)
        g = -0.5 * r.reshape(-1) * pl.ex_length
        q = q * np.cos(g)[:, None] + q[:, [1, 0, 3, 2]] * (np.sin(g)[:, None] * _TURN_SIGNS)
    q0, p0 = q.real, p.real
    out = np.empty((u.shape[0], 6))
    omega = out[:, :3]
    np.matmul((q.imag[:, :, None] * q0[:, None, :]).reshape(-1, 16), _OMEGA, out=omega)
    omega *= 1.0 / _EPS
    # v = dp - w x p = dp + p x w
    np.matmul((p0[:, :, None] * omega[:, None, :]).reshape(-1, 9), _CROSS, out=out[:, 3:])
    out[:, 3:] += p.imag * (1.0 / _EPS)
    return out
