"""The Jacobian (solve(..., jacobian=True), docs/model.md §13): every column against central
differences, one-sided where the translation is, the plain reference sums of the curved
overlap's variational integral, and the Jacobian as a value.
"""
from __future__ import annotations

import math

from dataclasses import replace

import numpy as np
import pytest

from ctr_model.mechanics import Jacobian, TubeError, TubeSet, overlap, solve
from tube_cases import CASES, DEG, INNER, OUTER, PAPER, PARTIAL


NEAR_FOLD = TubeSet(replace(OUTER, precurvature=1.61 / 0.236), replace(INNER, precurvature=1.61 / 0.294))


JACOBIAN_CASES = {name: CASES[name] for name in
                  ('paper', 'extension', 'retraction', 'transmission', 'partial curved sections')}
JACOBIAN_CASES['near a fold'] = (NEAR_FOLD, 0.0)


def _spatial_rates(before, after, step):
    """Tip position and spatial angular velocity rates between two solutions (per step)."""
    q0, q1 = np.asarray(before.tip_orientation), np.asarray(after.tip_orientation)
    if np.dot(q0, q1) < 0.0:
        q1 = -q1
    dq = (q1 - q0) / step
    q = (q0 + q1) / np.linalg.norm(q0 + q1)
    # w = 2 vec(dq (x) conj(q))
    w = 2.0 * (q[3] * dq[:3] - dq[3] * q[:3] - np.cross(dq[:3], q[:3]))
    return np.concatenate([(after.tip_position - before.tip_position) / step, w,
                           [(after.distal_twist - before.distal_twist) / step]])


def _differences(tubes, rotation, translation, side, model='torsion', step=1e-5):
    """(7, 2) central differences (rows x y z wx wy wz, distal twist; columns rotation,
    translation), the translation one-sided (second order) for side +1 / -1."""
    def at(dr, dd):
        return solve(tubes, rotation + dr, translation + dd, samples=2, model=model, tip_tolerance=1e-13)
    rot = _spatial_rates(at(-step, 0.0), at(step, 0.0), 2 * step)
    if side == 0:
        trans = _spatial_rates(at(0.0, -step), at(0.0, step), 2 * step)
    else:
        # f'(0) = (4 (f(h) - f(0)) - (f(2h) - f(0))) / (2h), along the side's direction
        h = side * step
        near = _spatial_rates(at(0.0, 0.0), at(0.0, h), h)
        far = _spatial_rates(at(0.0, 0.0), at(0.0, 2 * h), 2 * h)
        trans = 2.0 * near - far
    return np.stack([rot, trans], 1)


def _jacobian_error(sol, tubes, rotation, translation, model='torsion'):
    """Largest column-wise relative difference over both translation sides."""
    jac = sol.jacobian
    worst = 0.0
    for side, tip, twist in ((1, jac.tip_extending, jac.distal_twist_extending),
                             (-1, jac.tip_retracting, jac.distal_twist_retracting)):
        mine = np.vstack([tip, twist[None, :]])
        theirs = _differences(tubes, rotation, translation, side if jac.one_sided else 0, model)
        scale = np.max(np.abs(theirs), axis=0)
        worst = max(worst, float(np.max(np.max(np.abs(mine - theirs), axis=0) / scale)))
    return worst


@pytest.mark.parametrize('name', list(JACOBIAN_CASES))
def test_jacobian_matches_differences(name):
    tubes, translation = JACOBIAN_CASES[name]
    assert overlap(tubes, translation).stability_margin > 0.05 or name == 'transmission'
    for degrees in (37.0, 170.0, 251.0):
        psi = degrees * DEG
        sol = solve(tubes, psi, translation, samples=11, jacobian=True)
        if len(sol.equilibria) > 1:
            continue
        assert _jacobian_error(sol, tubes, psi, translation) < 1e-6, (name, degrees)


@pytest.mark.parametrize('model', ['rigid', 'in_plane'])
def test_jacobian_of_the_simpler_models(model):
    for tubes, translation in (CASES['paper'], CASES['partial curved sections']):
        sol = solve(tubes, 1.2, translation, model=model, jacobian=True)
        assert _jacobian_error(sol, tubes, 1.2, translation, model) < 1e-6
        assert sol.jacobian.distal_twist[0] == 1.0 and sol.jacobian.distal_twist[1] == 0.0


def test_jacobian_near_a_fold_is_large_but_right():
    """Near the fold d input / d a_L is small: the distal twist moves fast with the input."""
    assert 0.05 < overlap(NEAR_FOLD, 0.0).stability_margin < 0.07
    steep = solve(NEAR_FOLD, 180 * DEG, jacobian=True)
    assert steep.jacobian.distal_twist[0] > 10.0
    assert _jacobian_error(steep, NEAR_FOLD, 180 * DEG, 0.0) < 1e-6


def test_jacobian_is_one_sided_where_the_tube_ends_pass():
    at_zero = solve(PAPER, 1.0, 0.0, jacobian=True).jacobian
    assert at_zero.one_sided
    assert np.array_equal(at_zero.tip_extending[:, 0], at_zero.tip_retracting[:, 0])
    assert np.max(np.abs(at_zero.tip_extending[:, 1] - at_zero.tip_retracting[:, 1])) > 0.1
    # Extending from 0 the tip moves on, mostly along its tangent; retracting, it is the
    # inner tube's end that withdraws inside the outer one, which stays.
    x, y, z, w = solve(PAPER, 1.0, 0.0).quaternions[-1]
    ez = np.array([2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)])
    assert np.dot(at_zero.tip_extending[:3, 1], ez) > 0.9
    assert abs(np.dot(at_zero.tip_retracting[:3, 1], ez)) < 0.5
    away = solve(PAPER, 1.0, 0.05, jacobian=True).jacobian
    assert not away.one_sided
    assert np.array_equal(away.tip_extending, away.tip_retracting)
    assert np.array_equal(away.tip, away.tip_extending)
    assert np.array_equal(away.distal_twist, away.distal_twist_extending)


def test_jacobian_is_immutable():
    jac = solve(PAPER, 1.0, 0.05, jacobian=True).jacobian
    before = jac.tip_extending.copy()
    with pytest.raises(AttributeError, match='Jacobian is immutable: cannot set one_sided'):
        jac.one_sided = True
    for side in (jac.tip_extending, jac.tip_retracting, jac.distal_twist_extending,
                 jac.distal_twist_retracting):
        with pytest.raises(ValueError, match='read-only'):
            side[0] = 0.0
    assert np.array_equal(jac.tip_extending, before) and jac.one_sided is False


def test_a_jacobian_made_by_hand_holds_read_only_copies():
    tip, twist = np.arange(18.0).reshape(6, 3), np.array([1.0, 2.0, 3.0])
    jac = Jacobian(tip, twist, True)
    tip[0, 0] = twist[0] = -1.0               # the caller's arrays stay theirs
    assert jac.tip_extending[0, 0] == 0.0 and jac.distal_twist_extending[0] == 1.0
    assert np.array_equal(jac.tip_retracting, np.arange(18.0).reshape(6, 3)[:, ::2])
    assert np.array_equal(jac.distal_twist_retracting, [1.0, 3.0]) and jac.one_sided is True
    with pytest.raises(ValueError, match='read-only'):
        jac.tip[0, 0] = 5.0
    assert jac == jac and jac != Jacobian(np.arange(18.0).reshape(6, 3), [1.0, 2.0, 3.0], True)


def test_jacobian_is_off_by_default_and_checked():
    assert solve(PAPER, 1.0).jacobian is None
    assert 'jacobian' not in solve(PAPER, 1.0).as_dict()
    sol = solve(PAPER, 1.0, samples=0, jacobian=True)
    assert sol.jacobian.tip.shape == (6, 2) and len(sol.positions) == 0
    assert np.allclose(sol.jacobian.tip, solve(PAPER, 1.0, jacobian=True).jacobian.tip, rtol=0, atol=1e-12)
    d = sol.as_dict()['jacobian']
    assert d['rows'] == ['x', 'y', 'z', 'wx', 'wy', 'wz'] and d['columns'] == ['rotation', 'translation']
    with pytest.raises(TubeError, match=r'^jacobian: expected True or False'):
        solve(PAPER, 1.0, jacobian=1)


def test_jacobian_is_one_sided_where_curved_sections_start_together():
    """Other meeting points: the inner curved start passes the outer's (partial sections at
    d = -0.03, within rounding) or the base plate; each side matches its one-sided difference."""
    shorter = TubeSet(OUTER, replace(INNER, curved_length=0.15, straight_length=0.05))
    for tubes, translation in ((PARTIAL, -0.03), (shorter, -0.05)):
        sol = solve(tubes, 1.0, translation, jacobian=True)
        assert sol.jacobian.one_sided
        assert _jacobian_error(sol, tubes, 1.0, translation) < 1e-6


# --- the plain reference sums -------------------------------------------------------------

@pytest.mark.parametrize('rotation', [0.4, 1.0, 2.9])
def test_the_curved_overlaps_sums_against_the_plain_integral(rotation):
    """The rotation column on the paper's rig (the curved overlap is the whole robot) by the
    slow, obvious formula of docs/model.md §13.2-§13.3: the Jacobi field w'' = c cos(a) w,
    w(L) = 1, w'(L) = 0 integrated with a'' = c sin(a) from the distal end (solve_ivp), d a_L /
    d psi = 1 / w(0), du = d alpha (d u / d alpha) + d alpha' W[:, 3], and the spatial tangent
    int_0^L Ad_T(s) (du, 0) ds by Simpson's rule on a dense centerline: angular rows
    int R du ds, velocity rows int (p - p_tip) x (R du) ds.
    """
    from scipy.integrate import simpson, solve_ivp
    from scipy.spatial.transform import Rotation

    from ctr_model.mechanics.two_tube.pieces import TORSION, layout

    sol = solve(PAPER, rotation, 0.0, samples=4001, tip_tolerance=1e-13, jacobian=True)
    ov = overlap(PAPER, 0.0)
    length = ov.overlap_length
    assert ov.curved_start == 0.0 and ov.tau == 0.0 and ov.phase == 0.0
    a_l = sol.distal_twist
    # a and the Jacobi field, from the distal end back to the base, on the samples
    s = sol.s

    def rhs(_, y):
        a, da, w, dw = y
        return [da, ov.c * math.sin(a), dw, ov.c * math.cos(a) * w]

    back = solve_ivp(rhs, (length, 0.0), [a_l, 0.0, 1.0, 0.0], t_eval=s[::-1], rtol=1e-12, atol=1e-14,
                     method='DOP853')
    a, da, w, dw = (row[::-1] for row in back.y)
    assert np.allclose(a, sol.twist_profile, rtol=0, atol=1e-9)    # the same twist as the solve's
    dal = 1.0 / w[0]                                                 # d a_L / d psi (tau_eff = 0)
    wmat = layout(PAPER, 0.0).pieces[0].w_of(TORSION)               # u = W [1, cos a, sin a, a']
    du = (np.outer(-np.sin(a), wmat[:, 1]) + np.outer(np.cos(a), wmat[:, 2])) * (dal * w)[:, None] \
        + np.outer(dal * dw, wmat[:, 3])
    r = Rotation.from_quat(sol.quaternions).as_matrix()
    spatial = np.einsum('nij,nj->ni', r, du)                        # R du at each sample
    lever = np.cross(sol.positions - sol.positions[-1], spatial)
    reference = np.concatenate([simpson(lever, x=s, axis=0), simpson(spatial, x=s, axis=0)])
    assert sol.jacobian.distal_twist[0] == pytest.approx(dal, rel=1e-9)
    np.testing.assert_allclose(sol.jacobian.tip[:, 0], reference, rtol=0,
                               atol=1e-8 * np.max(np.abs(reference)))
