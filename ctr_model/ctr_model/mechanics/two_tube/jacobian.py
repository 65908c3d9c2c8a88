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
  derivative), on Python numbers (a few pieces: cheaper than numpy's fixed cost per
  operation): a row per direction, one for both translation sides where they agree;
* a piece of zero length at a meeting point grows along its body twist (u, e_z);
* the base turns by theta0 = -Lt1 g2/(g1 + g2) alpha'(0) about z;

and each row goes to the tip's rows through the pose at its piece's start (from the
solve's cumulative poses); the curved piece's rows and those of the zero-length pieces at
its ends are summed in its start frame relative to its last node, which on a single curved
piece (the tip is its last node and its start the base frame) leaves no frame change. The
solve-independent parts (which rows, in which frame, and the constant matrices that do the
node sums and the frame changes in one product each) are built once per layout and cached
with it (jacobian_plan.py: Plan, Nodes, and the named rows and evaluations): the work per
call is about twenty numpy operations, whose fixed cost (5-25 thousand instructions each, on
arrays of a few hundred numbers), not the arithmetic, is what a Jacobian costs; the constant
maps are chosen so that most of them are matrix products, and what is left (a few rows, the
d a_L per direction) runs on Python numbers, which counted cheaper than numpy there
(benchmarks/count_instructions.py).
"""
from __future__ import annotations

import cmath
import math

import numpy as np
from scipy.linalg.lapack import dgesv

from ..tubes import TubeError
from .jacobian_plan import (A_RATE, A_W, BASE, EPS, EXTENDING, F_COS, F_RATE, F_SIN, RETRACTING, Nodes, Plan,
                            StraightEvaluation, plan)
from .pieces import TORSION, Layout
from ..se3 import exact_end_of, rotation_of

__all__ = ['Jacobian', 'jacobian']

ROWS = ('x', 'y', 'z', 'wx', 'wy', 'wz')
COLUMNS = ('rotation', 'translation')


class Jacobian:
    """d (tip pose, distal twist) / d (rotation, translation) at one solve (docs/model.md §13).

    Read-only: the arrays cannot be written and no attribute can be set. Compared and hashed
    by identity. The translation column is one-sided where two piece ends meet (e.g. d = 0):
    ``tip`` and ``distal_twist`` are the derivatives for increasing translation (extending),
    the ``*_retracting`` ones for decreasing translation; elsewhere they are equal.

    Parameters
    ----------
    tip : array_like
        (6, 3): the tip's rows x, y, z (m per input unit), wx, wy, wz (rad per input unit: the
        tip frame's spatial angular velocity, dR R^T = [w]x), columns rotation, extending,
        retracting.
    distal_twist : array_like
        (3,): d alpha_L (rad per input unit), the same columns.
    one_sided : bool
        Whether the two translation columns differ here.

    Attributes
    ----------
    tip_extending, tip_retracting : numpy.ndarray
        (6, 2), columns rotation (per rad) and translation (per m).
    distal_twist_extending, distal_twist_retracting : numpy.ndarray
        (2,): d alpha_L / d rotation (rad/rad) and / d translation (rad/m).
    tip, distal_twist : numpy.ndarray
        The extending ones (the convention).
    one_sided : bool

    Examples
    --------
    >>> jac = solve(tubes, 1.5708, 0.0, jacobian=True).jacobian
    >>> jac.tip[:3, 0]            # d tip position / d rotation, m/rad
    >>> jac.tip_retracting[:, 1]  # d tip pose / d translation for decreasing d, at d = 0
    """

    __slots__ = ('_tip', '_distal_twist', '_one_sided')

    def __init__(self, tip, distal_twist, one_sided: bool):
        tip = np.array(tip, dtype=float)
        distal_twist = np.array(distal_twist, dtype=float)
        if tip.shape != (6, 3) or distal_twist.shape != (3,):
            raise ValueError(f'Jacobian: expected tip (6, 3) and distal_twist (3,), got {tip.shape} '
                             f'and {distal_twist.shape}')
        _fill(self, tip, distal_twist, bool(one_sided))

    def __setattr__(self, name, value):
        raise AttributeError(f'Jacobian is immutable: cannot set {name}')

    def __repr__(self) -> str:
        return (f'Jacobian(tip_extending={self.tip_extending!r}, tip_retracting={self.tip_retracting!r}, '
                f'distal_twist_extending={self.distal_twist_extending!r}, '
                f'distal_twist_retracting={self.distal_twist_retracting!r}, one_sided={self.one_sided})')

    @property
    def one_sided(self) -> bool:
        return self._one_sided

    @property
    def tip_extending(self) -> np.ndarray:
        return self._tip[:, :2]

    @property
    def tip_retracting(self) -> np.ndarray:
        return self._tip[:, ::2]

    @property
    def distal_twist_extending(self) -> np.ndarray:
        return self._distal_twist[:2]

    @property
    def distal_twist_retracting(self) -> np.ndarray:
        return self._distal_twist[::2]

    @property
    def tip(self) -> np.ndarray:
        """The convention: the derivative for increasing translation (extending)."""
        return self._tip[:, :2]

    @property
    def distal_twist(self) -> np.ndarray:
        return self._distal_twist[:2]

    def as_dict(self) -> dict:
        """Plain JSON-ready values (the CLI's ``jacobian`` key)."""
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


_SET_TIP = Jacobian._tip.__set__
_SET_DISTAL = Jacobian._distal_twist.__set__
_SET_SIDED = Jacobian._one_sided.__set__
_NEW = object.__new__


def _fill(jac: Jacobian, tip: np.ndarray, distal_twist: np.ndarray, one_sided: bool) -> None:
    """Set a Jacobian's slots (the arrays made read-only), past its __setattr__."""
    tip.setflags(write=False)
    distal_twist.setflags(write=False)
    _SET_TIP(jac, tip)
    _SET_DISTAL(jac, distal_twist)
    _SET_SIDED(jac, one_sided)


def _new_jacobian(tip: np.ndarray, distal_twist: np.ndarray, one_sided: bool) -> Jacobian:
    """The Jacobian of these fresh arrays without its checking constructor: _fill inlined (the
    hot path: a frame less is 1/4 of what this costs).
    """
    tip.setflags(write=False)
    distal_twist.setflags(write=False)
    jac = _NEW(Jacobian)
    _SET_TIP(jac, tip)
    _SET_DISTAL(jac, distal_twist)
    _SET_SIDED(jac, one_sided)
    return jac


def _to_base(starts, pl: Plan, p_last) -> np.ndarray:
    """(6, 6): the curved piece's tip rows (in its start frame, taken relative to its last node
    p_last) to the base frame's: [[R, R [o]x], [0, R]], o = p_last - rho, rho = R^T (p_tip - p)
    the tip seen from the piece's start (R, p).
    """
    tx, ty, tz = starts[-1, 4:7].tolist()
    if pl.kc_identity:
        r = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        rx, ry, rz = tx, ty, tz
    else:
        x, y, z, w, px, py, pz, _ = starts[pl.kc].tolist()
        r = rotation_of(x, y, z, w)
        dx, dy, dz = tx - px, ty - py, tz - pz
        rx = r[0] * dx + r[3] * dy + r[6] * dz
        ry = r[1] * dx + r[4] * dy + r[7] * dz
        rz = r[2] * dx + r[5] * dy + r[8] * dz
    ox, oy, oz = p_last[0] - rx, p_last[1] - ry, p_last[2] - rz
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    # R [o]x, [o]x = [[0, -oz, oy], [oz, 0, -ox], [-oy, ox, 0]]
    return np.array([
        (r00, r01, r02, r01 * oz - r02 * oy, r02 * ox - r00 * oz, r00 * oy - r01 * ox),
        (r10, r11, r12, r11 * oz - r12 * oy, r12 * ox - r10 * oz, r10 * oy - r11 * ox),
        (r20, r21, r22, r21 * oz - r22 * oy, r22 * ox - r20 * oz, r20 * oy - r21 * ox),
        (0.0, 0.0, 0.0, r00, r01, r02),
        (0.0, 0.0, 0.0, r10, r11, r12),
        (0.0, 0.0, 0.0, r20, r21, r22)])


def jacobian(tubes, translation: float, model_kind: int, keep: dict, lay0: Layout) -> Jacobian:
    """The Jacobian at a solved input; keep: what centerline() kept of the solve on the
    layout lay0 of these tubes at this translation.
    """
    plans = lay0.jacobian_plan
    pl = plans.get(model_kind) if plans is not None else None
    if pl is None:
        pl = plan(lay0, tubes, float(translation), model_kind)
    rate0, alpha0, alpha_end = keep['rate0'], keep['alpha0'], keep['alpha_end']
    lenq = pl.lenq
    starts = keep['starts']
    if starts is None:   # the curved piece is the whole robot: the base and its end
        starts = np.stack([BASE, keep['frames'][-1]]) if (pl.general or pl.base_turn) else None
    if pl.magnus:
        m, frames = keep['m'], keep['frames']
        f = keep['f'].T                                # (4, m), C-ordered: [1, cos b, sin b, alpha'] by rows
        nd = pl.nodes.get(m)
        if nd is None:
            nd = pl.nodes[m] = Nodes(lay0, m, pl)
        # §13.2: the Jacobi field w = d a / d a_L at the nodes, w_tt = -lambda^2 cos(b) w,
        # w(t=1) = 1, w_t(t=1) = 0, solved for v = qw w (Nodes: the columns divided by qw)
        at = np.multiply(nd.jacobi_diag, f[F_COS])
        at += nd.jacobi_t
        _, _, v, info = dgesv(at.T, nd.jacobi_rhs, 1, 0)   # (positional: keywords cost a fifth more)
        if info:
            raise TubeError('jacobian', "the Jacobi field's collocation is singular "
                            f'(LAPACK dgesv info {info})')
        a = nd.a_tmpl.copy()                          # a: rows A_RATE .. A_DW of m, then w(0), w'(0)
        np.dot(nd.weighted_d, v, out=a[A_W * m:])     # [qw w, qw w', w(t=0), w'(t=0) (per m)]
        jw0, jt0 = a[7 * m:].tolist()                 # w(s_c), w'(s_c)
        sin_b0 = float(f[F_SIN, 0])                   # sin b(lambda), at s_c
        # d input / d a_L = w(s_c) - tau_eff w'(s_c); input = a(s_c) - tau_eff a'(s_c) with
        # a(s_c) = b(lambda) + pi, a'(s_c) = sqrt(c) slope(lambda): at fixed a_L it moves with
        # lambda and tau_eff.
        # (JacobiScalars: len_d and len_d + tau_eff_d of the extending and retracting sides)
        tau_eff, c, len1, len2, k1, k2 = pl.magnus_scalars
        # d input / d a_L = w(s_c) - tau_eff w'(s_c); at fixed a_L,
        # d input / d d = -a'(s_c) (len_d + tau_eff_d) - tau_eff c sin b(lambda) len_d, and
        # d a_L = (d input - (d input / d d) d d) / (d input / d a_L) per direction:
        d_input = jw0 - tau_eff * jt0
        k_in = c * tau_eff * sin_b0
        dal = [1.0 / d_input, (rate0 * k1 + k_in * len1) / d_input, (rate0 * k2 + k_in * len2) / d_input]
        # at s_c (t = 0): d alpha = w d a_L - alpha' len_d, d alpha' = w' d a_L + c sin b len_d
        c_sin = c * sin_b0
        dalpha0 = [dal[0] * jw0, dal[1] * jw0 - len1 * rate0, dal[2] * jw0 - len2 * rate0]
        drate0 = [dal[0] * jt0, dal[1] * jt0 + len1 * c_sin, dal[2] * jt0 + len2 * c_sin]
        a = a[:7 * m].reshape(7, m)
        np.multiply(f[F_RATE], nd.one_t_qw, out=a[A_RATE])   # qw (1 - t) alpha'
        # §13.3: Gamma = sum_j qw_j Ad_T_j (xi_j, tau_j), (xi_j, tau_j) linear in a_j (x) f_j; in
        # the curved piece's start frame, positions relative to its last node (Nodes)
        g = (a[:, None, :] * f[None, :, :]).reshape(28, m)                   # g[(A, F), j] = a_Aj f_Fj
        per_node = nd.xi_map.dot(g).reshape(7, 3 * m)                         # [group, (c, j)]: xi_j, tau_j
        p_rel = nd.to_last.dot(frames.ravel()).reshape(4, m)                  # P_j = [p_j - p_last, 1]
        pr = (p_rel[:, None, :] * keep['rotations']).reshape(12, 3 * m)     # [(a, b), (c, j)]: P_ja R_j[b, c]
        x = pr.dot(per_node.T)                              # X[(a, b), group] = sum_j P_ja (R_j x_j)_b
        per_direction = nd.per_direction.copy()                               # [[d a_L per direction], I3]
        per_direction[0] = dal
        tip = nd.tip_map.dot(x.reshape(84)).reshape(6, 4).dot(per_direction)  # (6 rows, 3 directions)
        distal_twist = per_direction[0]
        if not pl.curved_last or not pl.kc_identity:
            # the tip is not the last node (o = p_last - rho: the sums took p_j - p_last for
            # p_j - rho, which adds o x w to the velocities), nor the piece's start the base frame
            tip = _to_base(starts, pl, frames[-1, 4:7].tolist()).dot(tip)
        if pl.base_turn:   # the base turns by theta0 about z: velocity e_z x p_tip, w e_z
            px, py = starts[-1, 4:6].tolist()
            tip += np.outer((-py, px, 0.0, 0.0, 0.0, 1.0), drate0) * pl.base_turn
    else:
        dal = [1.0, 0.0, 0.0]
        if model_kind == TORSION:
            for side in (EXTENDING, RETRACTING):
                if pl.curved_in[side] is not None and pl.curved_in[side][0] > 0.0:   # CurvedStart.c
                    # A curved overlap of zero length starts here: with w = 1 the input moves
                    # by -tau_eff sqrt(c) sin(b_L) d lambda (the slope is 0 at the turning point).
                    c_s, tau_eff_s, phase_s = pl.curved_in[side]
                    dal[side] = tau_eff_s * c_s * math.sin(alpha_end + phase_s - math.pi) * lenq[side]
        dalpha0, drate0 = list(dal), [0.0, 0.0, 0.0]   # alpha is constant along the robot
        distal_twist = np.array(dal)
    if pl.general:
        rows = []
        for (straight, s0), zmap in zip(pl.zero, pl.zero_rows_map):   # ZeroPiece, its (6 x 4) map
            # a zero-length piece grows along (u, e_z), u = W [1, cos a, sin a, r]: on the
            # straight overlap its twist there; beyond the overlap (or a curved piece of zero
            # length at its end) alpha_end
            a_z, r = (alpha0 + rate0 * (s0 - pl.s_c), rate0) if straight else (alpha_end, 0.0)
            feats = (1.0, math.cos(a_z), math.sin(a_z), r)
            rows.append([sum(weight * feat for weight, feat in zip(line, feats)) for line in zmap])
        if pl.exact:
            rows += _exact_rows(pl, [alpha0, rate0, alpha_end, *dalpha0, *drate0, *dal])
        general = _to_tip(pl.rows_at, rows, starts.tolist())
        tip = general if not pl.magnus else tip + general
    return _new_jacobian(tip, distal_twist, pl.one_sided)


def _exact_rows(pl: Plan, inputs: list) -> list:
    """A row per exact evaluation (Plan.exact_evaluations: a piece along a direction): the body
    twist (w, v) of the piece's end-pose tangent, right-trivialised in the piece's start frame,
    from its closed form at a complex perturbation of the inputs (twist a, rate r, length).
    inputs: [alpha0, rate0, alpha_end, d alpha0 (3), d rate0 (3), d a_L (3)].
    """
    alpha0, rate0, alpha_end = inputs[:3]
    dalpha0, drate0, dal = inputs[3:6], inputs[6:9], inputs[9:12]
    out = []
    for evaluation in pl.exact_evaluations:
        if type(evaluation) is StraightEvaluation:      # one direction q: one row
            w, length, turn, off, d_off, q = evaluation
            a = complex(alpha0 + rate0 * off, EPS * (dalpha0[q] + drate0[q] * off + rate0 * d_off))
            r = complex(rate0, EPS * drate0[q])
            out.append(_exact_tangent(w, a, r, length, None if turn is None else r * turn)[0])
        else:                  # DistalEvaluation: per unit d alpha_end, and the length's (u, e_z)
            w, length, d_lengths, dirs = evaluation
            tangent, (ux, uy, uz) = _exact_tangent(w, complex(alpha_end, EPS), 0j, length, None)
            ox, oy, oz, vx, vy, vz = tangent
            for q, dl in zip(dirs, d_lengths):
                k = dal[q]
                out.append((k * ox + dl * ux, k * oy + dl * uy, k * oz + dl * uz,
                            k * vx, k * vy, k * vz + dl))
    return out


def _exact_tangent(w, a, r, length, turn):
    """The body twist (w, v) of an exact piece's end-pose tangent at the complex inputs a, r,
    length and turn (perturbed by i EPS along a direction), and its real u.
    """
    ca, sa = cmath.cos(a), cmath.sin(a)
    u = [w[0][k] + w[1][k] * ca + w[2][k] * sa + w[3][k] * r for k in range(3)]
    # the closed form (se3.exact_end), followed by Rz(-r length) where the frame turns
    (x, y, z, qw), p = exact_end_of(u, length, turn)
    dx, dy, dz, dw = x.imag / EPS, y.imag / EPS, z.imag / EPS, qw.imag / EPS
    x, y, z, qw = x.real, y.real, z.real, qw.real
    # omega = 2 vec(dq (x) conj(q)) = 2 (q_w dq_v - dq_w q_v - dq_v x q_v); v = dp + p x omega
    ox = 2.0 * (qw * dx - dw * x - (dy * z - dz * y))
    oy = 2.0 * (qw * dy - dw * y - (dz * x - dx * z))
    oz = 2.0 * (qw * dz - dw * z - (dx * y - dy * x))
    px, py, pz = p[0].real, p[1].real, p[2].real
    return ((ox, oy, oz, p[0].imag / EPS + py * oz - pz * oy, p[1].imag / EPS + pz * ox - px * oz,
             p[2].imag / EPS + px * oy - py * ox), (u[0].real, u[1].real, u[2].real))


def _to_tip(rows_at, rows, starts) -> np.ndarray:
    """(6, 3): the rows (w, v), each at the pose of its frame (a row [q, p, 1] of starts) times
    its coefficient per direction, as the tip's rows (R v + (R w) x (p_tip - p), R w).
    """
    tx, ty, tz = starts[-1][4:7]
    tip = [[0.0] * 6 for _ in range(3)]      # per direction
    frames = {}
    for (k, coef), (wx, wy, wz, vx, vy, vz) in zip(rows_at, rows):
        frame = frames.get(k)
        if frame is None:
            x, y, z, w, px, py, pz, _ = starts[k]
            frame = frames[k] = (None if x == y == z == 0.0 else rotation_of(x, y, z, w),
                                 tx - px, ty - py, tz - pz)
        r, dx, dy, dz = frame
        if r is None:    # the base, not turned
            ax, ay, az = wx, wy, wz
        else:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
            ax = r00 * wx + r01 * wy + r02 * wz
            ay = r10 * wx + r11 * wy + r12 * wz
            az = r20 * wx + r21 * wy + r22 * wz
            vx, vy, vz = (r00 * vx + r01 * vy + r02 * vz, r10 * vx + r11 * vy + r12 * vz,
                          r20 * vx + r21 * vy + r22 * vz)
        bx = vx + ay * dz - az * dy
        by = vy + az * dx - ax * dz
        bz = vz + ax * dy - ay * dx
        for c, out in zip(coef, tip):
            if c:
                out[0] += c * bx
                out[1] += c * by
                out[2] += c * bz
                out[3] += c * ax
                out[4] += c * ay
                out[5] += c * az
    return np.array(tip).T
