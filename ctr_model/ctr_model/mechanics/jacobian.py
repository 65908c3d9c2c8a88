"""Derivatives of the distal twist and the tip pose with respect to the inputs (see
docs/model_jacobian_and_steps.md).

Columns: rotation psi (per rad) and translation d (per m). Tip rows: x, y, z of the tip
position in the base frame (m per input unit), then wx, wy, wz, the tip frame's spatial
angular velocity in the base frame (rad per input unit): d R_tip R_tip^T = [w]x.

The translation moves the ends of the pieces. Where two of those ends meet (at d = 0 the
inner tube's end passes the outer tube's; elsewhere a curved section's start passes
another's or the base plate) the pieces on either side differ, and the derivative with
respect to d is one-sided: *extending* is the derivative for increasing d (from d + 0),
*retracting* the one for decreasing d (from d - 0), both per m of d. Away from such
points they are equal.

How: the twist's tangents come from the Jacobi field w'' = c cos(a) w (d input / d a_L =
w(s_c) - tau_eff w'(s_c) with w(L) = 1, w'(L) = 0), collocated on the curved overlap's
Chebyshev nodes; the curved piece's end-frame tangent is the variational integral
int Ad_T(s) du ds along the frame (plus the terms of its moving ends), by the same nodes'
quadrature; each exact piece's from its closed form (evaluated at a complex perturbation
of 1e-30, which is its exact derivative); and the pieces add up as spatial twists
(the tangent of a product of poses).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgesv

from .chebyshev import cheb_nodes as _cheb_nodes, diff_matrix as _diff_matrix
from .pieces import CURVED, STRAIGHT, layout
from .se3 import exact_end as _exact_end
from .spectral import collocation as _colloc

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


_SKEWP = np.zeros((3, 9))   # skew(p).ravel() = p @ _SKEWP
for _i, _j, _k, _sign in ((2, 1, 0, 1.0), (1, 2, 0, -1.0), (0, 2, 1, 1.0), (2, 0, 1, -1.0),
                          (1, 0, 2, 1.0), (0, 1, 2, -1.0)):
    _SKEWP[_k, 3 * _i + _j] = _sign


class _Plan:
    """Per translation: the contributions to the tip's tangent on both sides.

    Directions: 0 rotation, 1 translation extending (side d + 0), 2 translation
    retracting (side d - 0). Each contribution is a piece (or the base) at the start of
    the solve's piece k0: 'curved', 'exact' (positive length, shared by both sides, its
    end moving at the side's rates) or 'zero' (zero length, one side only).
    """

    def __init__(self, lay0, plus, minus):
        self.contrib = []
        self.lenq = np.zeros(3)
        self.scq = np.zeros(3)
        self.taueff_d = np.zeros(3)
        self.curved_in = [None, None, None]
        for side, lay_s in ((1, plus), (2, minus)):
            cps = lay_s.curved_piece
            if cps is not None:
                self.lenq[side] = cps.slope1 - cps.slope0
                self.scq[side] = cps.slope0
                self.taueff_d[side] = lay_s.tau_slope + cps.slope0
                self.curved_in[side] = (lay_s.c, lay_s.tau + cps.s0, lay_s.phase)
        shared = {}
        for side, lay_s in ((1, plus), (2, minus)):
            k0 = 0
            for piece in lay_s.pieces:
                if piece.s1 == piece.s0:
                    d_len = np.zeros(3)
                    d_len[side] = piece.slope1 - piece.slope0
                    self.contrib.append(('zero', k0, piece, d_len, None))
                else:
                    entry = shared.setdefault(k0, [piece, np.zeros(3), np.zeros(3)])
                    entry[1][side] = piece.slope1 - piece.slope0
                    entry[2][side] = piece.slope0
                    k0 += 1
        for k0 in sorted(shared):
            piece, d_len, d_s0 = shared[k0]
            kind = 'curved' if piece.kind == CURVED else 'exact'
            self.contrib.append((kind, k0, piece, d_len, d_s0))
        self.lenq_list, self.scq_list = self.lenq.tolist(), self.scq.tolist()
        self.moves_length = bool(np.any(self.lenq != 0.0))
        self.lenq_over_len = self.lenq / lay0.curved_piece.length if lay0.curved_piece is not None else self.lenq
        self.tau_eff = lay0.tau + (lay0.curved_piece.s0 if lay0.curved_piece is not None else 0.0)
        # zero-length contributions last, so that their rows are one slice
        self.contrib.sort(key=lambda c: c[0] == 'zero')
        self.rows = list(range(len(self.contrib)))
        n_zero = sum(1 for c in self.contrib if c[0] == 'zero')
        self.zero_rows = slice(len(self.contrib) - n_zero, len(self.contrib))
        self.w_rows = [(tuple(tuple(float(v) for v in row) for row in c[2].w[0]),
                        tuple(tuple(float(v) for v in row) for row in c[2].w[1])) for c in self.contrib]
        self.d_len_lists = [c[3].tolist() for c in self.contrib]
        self.row_curved = next((n for n, c in enumerate(self.contrib) if c[0] == 'curved'), None)
        self.order = np.array([c[1] for c in self.contrib], dtype=int)
        self.taueff_d = self.taueff_d.tolist()
        self.curved_k0 = next((k0 for kind, k0, *_ in self.contrib if kind == 'curved'), None)
        self.nodes = {}
        self.one_sided = bool(len(plus.pieces) != len(minus.pieces) or any(
            (a.slope0, a.slope1, a.kind) != (b.slope0, b.slope1, b.kind) for a, b in zip(plus.pieces, minus.pieces)))



class _Nodes:
    """Per layout and node count: the Jacobi field's collocation and the maps that turn
    the tangents of u at the nodes into the curved piece's end-frame tangent."""

    def __init__(self, lay, m: int, model_kind: int):
        t, wts = _cheb_nodes(m)
        d = _diff_matrix(t, wts)
        tmpl = d @ d
        tmpl[m - 1] = 0.0
        tmpl[m - 1, m - 1] = 1.0
        tmpl[0] = d[m - 1]
        lam = lay.stability_number
        mask = np.full(m, lam * lam)
        mask[0] = mask[m - 1] = 0.0
        self.tmpl, self.lam2, self.d = tmpl, mask, d
        self.unit = np.zeros(m)
        self.unit[m - 1] = 1.0
        self.one_t = 1.0 - t
        co = _colloc(lay, m)
        w_u = co.w_u[model_kind]
        self.w_cs = np.stack([w_u[2], -w_u[1]])            # [cos b, sin b] -> d u / d alpha
        self.w3 = w_u[3]
        qw = co.integ[-1]                                   # quadrature weights times length
        self.qw = qw
        self.one_t_qw = self.one_t * qw
        self.c_one_t_qw = lay.c * self.one_t_qw
        self.dqw = qw[:, None] * d
        for arr in (self.tmpl, self.lam2, self.d, self.unit, self.one_t, self.w_cs, self.qw, self.one_t_qw,
                    self.c_one_t_qw, self.dqw):
            arr.flags.writeable = False


# quaternion monomials q_i q_j (i <= j) -> R (row major)
_QI = np.array([0, 0, 0, 0, 1, 1, 1, 2, 2, 3])
_QJ = np.array([0, 1, 2, 3, 1, 2, 3, 2, 3, 3])
_QSEL = np.zeros((4, 20))
_QSEL[_QI, np.arange(10)] = 1.0
_QSEL[_QJ, 10 + np.arange(10)] = 1.0
_Q2R = np.zeros((10, 9))
for _n, (_i, _j) in enumerate(zip(_QI, _QJ)):
    _pair = (int(_i), int(_j))
    _terms = {(0, 0): [(0, 1), (4, -1), (8, -1)], (1, 1): [(0, -1), (4, 1), (8, -1)], (2, 2): [(0, -1), (4, -1), (8, 1)],
              (3, 3): [(0, 1), (4, 1), (8, 1)], (0, 1): [(1, 2), (3, 2)], (0, 2): [(2, 2), (6, 2)],
              (1, 2): [(5, 2), (7, 2)], (2, 3): [(1, -2), (3, 2)], (1, 3): [(2, 2), (6, -2)],
              (0, 3): [(5, -2), (7, 2)]}[_pair]
    for _e, _c in _terms:
        _Q2R[_n, _e] = _c
_Q2RT = _Q2R.reshape(10, 3, 3).transpose(0, 2, 1).reshape(10, 9).copy()


def jacobian(tubes, translation: float, model_kind: int, keep: dict, lay0=None) -> Jacobian:
    """The Jacobian at a solved input; keep: what centerline() kept of the solve (on the
    layout lay0 of these tubes at this translation)."""
    d = float(translation)
    if lay0 is None:
        lay0 = layout(tubes, d)
    pl = lay0.jacobian_plan
    if pl is None:
        pl = lay0.jacobian_plan = _Plan(lay0, layout(tubes, d, 1), layout(tubes, d, -1))
    rate0, alpha0, alpha_end = keep['rate0'], keep['alpha0'], keep['alpha_end']
    lenq = pl.lenq_list
    gam = np.zeros((len(pl.rows), 3, 6))     # body tangents (w, v) of each contribution
    if keep['magnus']:
        m = keep['m']
        f = keep['f']
        nd = pl.nodes.get((m, model_kind))
        if nd is None:
            nd = pl.nodes[(m, model_kind)] = _Nodes(lay0, m, model_kind)
        length = lay0.curved_piece.length
        # the Jacobi field w (d a / d a_L) at the nodes, w(t=1) = 1, w_t(t=1) = 0
        a = nd.tmpl.copy()
        a.flat[::m + 1] += nd.lam2 * f[:, 1]
        jw = dgesv(a, nd.unit)[2]
        # rows w, alpha' (1 - t), w_t, c sin b (1 - t), each times the quadrature weight and
        # the length (what the variational integral below needs)
        scal = np.empty((4, m))
        np.multiply(jw, nd.qw, out=scal[0])
        np.multiply(f[:, 3], nd.one_t_qw, out=scal[1])
        np.matmul(nd.dqw, jw, out=scal[2])
        np.multiply(f[:, 2], nd.c_one_t_qw, out=scal[3])
        jw0, jt0 = float(jw[0]), float(nd.d[0] @ jw)
        tau_eff = pl.tau_eff
        d_input = jw0 - tau_eff * jt0 / length     # d input / d a_L = w(s_c) - tau_eff w'(s_c)
        # input = a(s_c) - tau_eff a'(s_c), a(s_c) = b(lambda) + pi, a'(s_c) = sqrt(c) slope(lambda):
        # at fixed a_L it moves with lambda and tau_eff.
        k_in = lay0.c * float(f[0, 2]) * tau_eff
        dal = [1.0 / d_input] + [(rate0 * (lenq[n] + pl.taueff_d[n]) + k_in * lenq[n]) / d_input for n in (1, 2)]
        # Tangents of u at the nodes (at fixed t, as the nodes ride with s_c and L):
        # d alpha = w d a_L - alpha' (1 - t) d length, d alpha' = w' d a_L / length + c sin b (1 - t) d length,
        # d u = d alpha d u/d alpha + d alpha' w3 + (d length / length) u (A holds length G(u)).
        coef = np.array([dal[0], 0.0, dal[0] / length, 0.0, dal[1], -lenq[1], dal[1] / length, lenq[1],
                         dal[2], -lenq[2], dal[2] / length, lenq[2]]).reshape(3, 4)
        dalpha = coef[:, :2] @ scal[:2]
        drate = coef[:, 2:] @ scal[2:]
        du = dalpha[..., None] * (f[:, 1:3] @ nd.w_cs)
        du += drate[..., None] * nd.w3
        if pl.moves_length:
            du += pl.lenq_over_len[:, None, None] * (keep['u'] * nd.qw[:, None])
        # The end frame's tangent, right-trivialised in the piece's start frame, is the
        # variational integral  int_0^1 Ad_T(t) (length du + d length u, d length e_z) dt
        # (T(t) the frame relative to the start), by the quadrature of the same nodes.
        frames = keep['frames']
        mono = frames[:, :4] @ _QSEL
        rot_t = ((mono[:, :10] * mono[:, 10:]) @ _Q2RT).reshape(m, 3, 3)          # R^T at the nodes
        kern = np.empty((m, 3, 6))                                                 # (R | skew(p) R)^T
        kern[:, :, :3] = rot_t
        np.matmul(rot_t, np.swapaxes((frames[:, 4:7] @ _SKEWP).reshape(m, 3, 3), 1, 2), out=kern[:, :, 3:])
        np.matmul(du.reshape(3, 3 * m), kern.reshape(3 * m, 6), out=gam[pl.row_curved])
        if pl.moves_length:
            gam[pl.row_curved, :, 3:] += pl.lenq_over_len[:, None] * frames[-1, 4:7]
        sin_b0 = float(f[0, 2])
        dalpha0 = [dal[q] * jw0 - lenq[q] * rate0 for q in range(3)]
        drate0 = [dal[q] * jt0 / length + lenq[q] * lay0.c * sin_b0 for q in range(3)]
        s_c = lay0.curved_piece.s0
        curved_done = True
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
        s_c = 0.0
        curved_done = False
    zero = []
    for row, (kind, k0, piece, d_len, d_s0) in zip(pl.rows, pl.contrib):
        if kind == 'zero':
            # Zero length here: the identity, growing at d_len along its body twist (u, e_z).
            if piece.kind == STRAIGHT:
                a, r = alpha0 + rate0 * (piece.s0 - s_c), rate0
            else:
                a, r = alpha_end, 0.0    # beyond the overlap, or a curved piece of zero length at its end
            ca, sa = math.cos(a), math.sin(a)
            u = [w0 + w1 * ca + w2 * sa + w3 * r for w0, w1, w2, w3 in pl.w_rows[row][model_kind == 2]]
            zero.extend([dl * u[0], dl * u[1], dl * u[2], 0.0, 0.0, dl] for dl in pl.d_len_lists[row])
        elif not (kind == 'curved' and curved_done):
            end = keep['ends'][k0]
            end = end[:7].tolist()
            np.matmul(_exact_tangent(piece, model_kind, rate0, alpha0, alpha_end, s_c, np.array(dal),
                                     np.array(dalpha0), np.array(drate0), pl.scq, d_len, d_s0),
                      _trivialise(end[:4], end[4:]), out=gam[row])
    if zero:
        gam[pl.zero_rows] = np.array(zero).reshape(-1, 3, 6)
    # Spatial twists: (w, v) at the pose of the piece's start is (w, v) @ Ad^T, the solve
    # having kept Ad^T of every piece's start pose; then the tip's velocity v + w x p_tip.
    spatial = (gam @ keep['adt'][pl.order]).sum(axis=0)      # (3, 6)
    if lay0.outer_transmission:
        spatial[:, 2] += (-lay0.outer_transmission * lay0.share) * np.array(drate0)   # the base's Rz(theta0)
    tip = (spatial @ keep['tip_map']).T                   # rows x y z wx wy wz
    tip.flags.writeable = False
    dal = np.array(dal)
    dal.flags.writeable = False
    return Jacobian(tip[:, :2], tip[:, ::2], dal[:2], dal[::2], pl.one_sided)


def _trivialise(q, p):
    """(7, 6) T: [dq, dp] @ T = (w, v) = (d T) T^-1 at the pose (q, p):
    w = 2 vec(dq (x) conj q), v = dp - w x p."""
    x, y, z, w = q
    px, py, pz = p
    m = (2 * w, 2 * z, -2 * y, -2 * z, 2 * w, 2 * x, 2 * y, -2 * x, 2 * w, -2 * x, -2 * y, -2 * z)
    out = _TRIV.copy()
    # rows of w @ skew(p)^T = p x w: (py w2 - pz w1, pz w0 - px w2, px w1 - py w0)
    out.flat[_TRIV_IDX] = m + tuple(v for i in range(4) for v in (
        py * m[3 * i + 2] - pz * m[3 * i + 1], pz * m[3 * i] - px * m[3 * i + 2], px * m[3 * i + 1] - py * m[3 * i]))
    return out


_TRIV = np.zeros((7, 6))
_TRIV[4:, 3:] = np.eye(3)
_TRIV_IDX = np.array([6 * r + c for r in range(4) for c in range(3)] + [6 * r + 3 + c for r in range(4) for c in range(3)])


def _exact_tangent(piece, model_kind, rate0, alpha0, alpha_end, s_c, dal, da0, dr0, dsc, d_len, d_s0):
    """[dq, dp] (3, 7) of an exact piece's end pose along the three directions, from its
    closed form at a complex perturbation of the inputs."""
    w = piece.w[0 if model_kind != 2 else 1]
    turning = piece.turns and piece.kind == STRAIGHT
    if piece.kind == STRAIGHT:
        a = alpha0 + rate0 * (piece.s0 - s_c) + 1j * _EPS * (da0 + dr0 * (piece.s0 - s_c) + rate0 * (d_s0 - dsc))
        r = rate0 + 1j * _EPS * dr0
    else:
        a = alpha_end + 1j * _EPS * dal
        r = np.zeros(3, dtype=complex)
    f = np.stack([np.ones(3, dtype=complex), np.cos(a), np.sin(a), r], -1)
    u = f @ w.T
    if turning:
        u[:, 2] += r
    length = piece.length + 1j * _EPS * d_len
    q, p = _exact_end(u, r if turning else np.zeros(3), length)
    return np.concatenate([q.imag, p.imag], 1) / _EPS
