"""The general path's derivatives: d tip pose / d joints and the tip compliance
(docs/model.md §14.7).

Both are derivatives of the same discrete map the solve evaluates: the tangent equations of
every parameter run through the same RK4 stages on the solve's steps (kernel.integrate), and
the implicit function theorem on the shooting problem gives the base unknowns' change,
d y / d q = -B^-1 d r / d q (B = d r / d y). Translations move the pieces' ends: the pieces
are integrated in their own t in [0, 1] with their lengths as parameters, so a length's
rate is one more tangent direction. Where a point of tube j meets another (or the plate),
the pieces differ on the two sides and d_j's column is one-sided: it is taken on the
layouts for d_j + 0 and d_j - 0 (pieces of zero length kept).

Rows: the tip position (m per unit joint), the tip frame's spatial angular velocity w
(dR R^T = [w]x, rad per unit joint), in the base frame. Columns: every tube's rotation
(rad), then every tube's translation (m), outermost first; the compliance's: the tip force
(N) and moment (N m) in base components.
"""
from __future__ import annotations

import numpy as np

from .layout import layout

__all__ = ['JointJacobian', 'joint_jacobian', 'ROWS', 'WRENCH_COLUMNS']

ROWS = ('x', 'y', 'z', 'wx', 'wy', 'wz')
WRENCH_COLUMNS = ('fx', 'fy', 'fz', 'mx', 'my', 'mz')


class JointJacobian:
    """d (tip pose, twists) / d (every joint) and d tip pose / d tip wrench at one solution.

    tip (6, 2N): columns each tube's rotation then each tube's translation, outermost first,
    the translations' for increasing translation (extending); tip_retracting (6, 2N): the same
    with the translations' for decreasing translation (equal where one_sided[j] is False).
    distal_twist, distal_twist_retracting (2N,); tube_twists (N, 2N) (extending side);
    compliance (6, 6): d (tip position, tip tube's material rotation) / d (fx, fy, fz, mx, my,
    mz): the angular rows are the spatial angular velocity of the tip tube's material frame
    (tip_material_orientation), the frame the moment acts on. joints: the column names.
    Read-only arrays; no attribute can be set.
    """

    __slots__ = ('joints', 'tip', 'tip_retracting', 'distal_twist', 'distal_twist_retracting',
                 'tube_twists', 'compliance', 'one_sided')

    def __init__(self, joints, tip, tip_retracting, distal_twist, distal_twist_retracting, tube_twists,
                 compliance, one_sided):
        values = {'joints': tuple(joints), 'one_sided': tuple(bool(v) for v in one_sided)}
        arrays = (('tip', tip), ('tip_retracting', tip_retracting), ('distal_twist', distal_twist),
                  ('distal_twist_retracting', distal_twist_retracting), ('tube_twists', tube_twists),
                  ('compliance', compliance))
        for name, array in arrays:
            a = np.array(array, dtype=float)
            a.setflags(write=False)
            values[name] = a
        for name, value in values.items():
            object.__setattr__(self, name, value)

    def __setattr__(self, name, value):
        raise AttributeError(f'JointJacobian is immutable: cannot set {name}')

    @property
    def tip_extending(self) -> np.ndarray:
        return self.tip

    def as_dict(self) -> dict:
        return {
            'rows': list(ROWS), 'columns': list(self.joints),
            'tip': self.tip.tolist(), 'tip_extending': self.tip.tolist(),
            'tip_retracting': self.tip_retracting.tolist(),
            'distal_twist': self.distal_twist.tolist(),
            'distal_twist_retracting': self.distal_twist_retracting.tolist(),
            'tube_twists': self.tube_twists.tolist(),
            'one_sided': dict(zip(self.joints[len(self.joints) // 2:], self.one_sided)),
            'compliance': self.compliance.tolist(), 'compliance_rows': list(ROWS),
            'compliance_columns': list(WRENCH_COLUMNS),
            'translation_column': 'tip and distal_twist: for increasing translation (extending); '
                                  '*_retracting: for decreasing translation',
        }


def _directions(stack, lay, model, y, nt, translation_dirs):
    from . import kernel       # numba: loaded by the first general solve, not by the public API
    """Tangent directions: the unknowns, each rotation, the given translations (with the
    layout's length rates), each force component, each moment component.
    """
    nx = 15 + 2 * nt
    ny = 3 if model == kernel.RIGID else nt + 2
    count = ny + nt + len(translation_dirs) + 6
    pieces = len(lay.length)
    dinit = np.zeros((count, nx))
    dlen = np.zeros((count, pieces))
    dforce = np.zeros((count, 3))
    dmoment = np.zeros((count, 3))
    kernel.unknown_directions(model, nt, lay.transmission,
                              stack.torsional_stiffnesses, dinit)
    row = ny
    for i in range(nt):
        dinit[row, 15 + i] = 1.0
        row += 1
    for j in translation_dirs:
        if stack.tubes[j].transmission_length > 0.0 and model != kernel.RIGID:
            dinit[row, 15 + j] = -y[2 + j]     # theta_j(0) = alpha_j + (T_j - d_j) theta_j'(0)
        dlen[row] = lay.rates[j]
        row += 1
    for a in range(3):
        dforce[row, a] = 1.0
        row += 1
    for a in range(3):
        dmoment[row, a] = 1.0
        row += 1
    return dinit, dlen, dforce, dmoment, np.zeros((count, 3))


def _pass(stack, lay, steps, model, point, translation_dirs):
    from . import kernel
    """One fine pass with every direction: (d end state, d captures) per parameter after the
    implicit function theorem, parameters in the order of _directions after the unknowns.
    """
    nt = stack.count
    nx = 15 + 2 * nt
    ny = 3 if model == kernel.RIGID else nt + 2
    inputs = point.inputs
    gj, phi = stack.torsional_stiffnesses, stack.precurvature_angles
    dinit, dlen, dforce, dmoment, dgravity = _directions(stack, lay, model, point.y, nt, translation_dirs)
    count = dinit.shape[0]
    residual = np.zeros(ny)
    dres = np.zeros((count, ny))
    xend = np.empty(nx)
    dxend = np.empty((count, nx))
    capture = np.zeros(2)
    dcapture = np.zeros((count, 2))
    stab = np.zeros(4)
    kernel.integrate(model, nt, lay.length, steps, lay.bending, lay.weight, lay.curvature_moment, lay.present,
                     lay.ends, lay.star, lay.tip, gj, np.asarray(phi, dtype=float), lay.transmission,
                     np.array(inputs.rotations, dtype=float), np.array(inputs.force, dtype=float),
                     np.array(inputs.moment, dtype=float), np.array(inputs.gravity, dtype=float),
                     np.array(point.y, dtype=float), dinit, dlen, dforce, dmoment, dgravity, 0,
                     np.zeros((0, 14 + 2 * nt)), np.zeros(0), residual, dres, xend, dxend, capture, dcapture,
                     stab)
    b = dres[:ny].T
    dy = -np.linalg.solve(b, dres[ny:].T)              # (ny, parameters)
    dx = dxend[ny:].T + dxend[:ny].T @ dy               # (nx, parameters)
    dc = dcapture[ny:].T + dcapture[:ny].T @ dy         # (2, parameters)
    return xend, dx, dc


def _tip_rows(xend, dx, tube: int = 0):
    """(6, k): the tip position's rates and a tip frame's spatial angular velocity
    w = vee(dR R^T) + (R e_z) d theta_i, for the frame R Rz(theta_i): tube 0's (the
    centerline frame, tip_orientation) or the tip tube's (its material frame).
    """
    r = xend[:9].reshape(3, 3)
    out = np.empty((6, dx.shape[1]))
    out[:3] = dx[9:12]
    tangent = r[:, 2]
    for k in range(dx.shape[1]):
        w = dx[:9, k].reshape(3, 3) @ r.T
        out[3:, k] = (0.5 * np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])
                      + tangent * dx[15 + tube, k])
    return out


def joint_jacobian(stack, point) -> JointJacobian:
    """The JointJacobian of a solved Point (general path)."""
    nt = stack.count
    model = point.model
    lay = point.lay
    steps = point.steps
    xend, dx, dc = _pass(stack, lay, steps, model, point, list(range(nt)))
    tip = _tip_rows(xend, dx)                            # columns: rotations, translations, force, moment
    # the compliance's angular rows are the tip tube's material frame's (the frame the moment
    # turns: so that at zero wrench the 6 x 6 is symmetric, docs/model.md §14.7)
    material = _tip_rows(xend, dx[:, 2 * nt:], lay.tip)
    twist = dc[1] - dc[0]
    tubes = dx[15:15 + nt].copy()
    tubes[:, :nt] -= np.eye(nt)                          # a tube's twist is theta_i(e_i) - alpha_i
    joints = 2 * nt
    tip_ext = tip[:, :joints].copy()
    tip_ret = tip[:, :joints].copy()
    tw_ext = twist[:joints].copy()
    tw_ret = twist[:joints].copy()
    one_sided = [lay.one_sided(j) for j in range(nt)]
    for j in range(nt):
        if not one_sided[j]:
            continue
        for side, tip_out, tw_out in ((1, tip_ext, tw_ext), (-1, tip_ret, tw_ret)):
            side_lay = layout(stack, lay.d, side, j)
            side_steps = side_lay.steps(*point.step_key)
            xs, dxs, dcs = _pass(stack, side_lay, side_steps, model, point, [j])
            rows = _tip_rows(xs, dxs)
            tip_out[:, nt + j] = rows[:, nt]
            tw_out[nt + j] = dcs[1, nt] - dcs[0, nt]
            if side > 0:
                tubes[:, nt + j] = dxs[15:15 + nt, nt]
    compliance = material
    return JointJacobian(stack.joint_names, tip_ext, tip_ret, tw_ext, tw_ret, tubes[:, :joints], compliance,
                         one_sided)
