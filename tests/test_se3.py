"""The SE(3) and quaternion primitives (ctr_model.mechanics.se3), each against the obvious
formula: one quaternion rule, exponentials, compositions, the closed form of a piece.
"""
from __future__ import annotations

import numpy as np


def test_the_closed_form_for_one_piece_is_the_batch_one():
    """se3.exact_end_of (Python numbers, the Jacobian's complex step) against se3.exact_end."""
    from ctr_model.mechanics.se3 import exact_end, exact_end_of
    rng = np.random.default_rng(3)
    u = rng.normal(0.0, 8.0, (40, 3)) + 1j * 1e-30 * rng.normal(size=(40, 3))
    u[:5] = 1j * 1e-30 * rng.normal(size=(5, 3))          # straight: |u| only in the perturbation
    u[5] = 0.0
    length = rng.uniform(0.0, 0.2, 40) + 1j * 1e-30 * rng.normal(size=40)
    turn = rng.normal(0.0, 2.0, 40) + 1j * 1e-30 * rng.normal(size=40)
    for with_turn in (False, True):
        q, p = exact_end(u, length, turn if with_turn else None)
        for n in range(40):
            q1, p1 = exact_end_of(list(u[n]), complex(length[n]), complex(turn[n]) if with_turn else None)
            for mine, theirs in ((q1, q[n]), (p1, p[n])):
                mine = np.array(mine)
                assert np.allclose(mine.real, theirs.real, rtol=0, atol=1e-15)
                assert np.allclose(mine.imag / 1e-30, theirs.imag / 1e-30, rtol=1e-12, atol=1e-13)


def unit_quaternions(n: int, seed: int = 1) -> np.ndarray:
    """Random unit quaternions (x, y, z, w), w >= 0, among them rotations beyond 150 degrees."""
    q = np.random.default_rng(seed).normal(size=(n, 4))
    q[:4] = [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.7, 0.7, 0.01], [0.0, 0.0, 0.0, 1.0]]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q * np.where(q[:, 3:] < 0.0, -1.0, 1.0)


def test_the_quaternion_rule_in_every_form_is_scipys():
    from scipy.spatial.transform import Rotation

    from ctr_model.mechanics.se3 import QUAT_MONOMIALS, ROTATION_OF_MONOMIALS, _Q2M, rotation_of
    q = unit_quaternions(50)
    expected = Rotation.from_quat(q).as_matrix()
    by_numbers = np.array([rotation_of(*map(float, row)) for row in q]).reshape(-1, 3, 3)
    mono = q @ QUAT_MONOMIALS
    by_monomials = ((mono[:, :10] * mono[:, 10:]) @ ROTATION_OF_MONOMIALS).reshape(-1, 3, 3)
    homogeneous = ((q[:, :, None] * q[:, None, :]).reshape(-1, 16) @ _Q2M).reshape(-1, 4, 4)
    for r in (by_numbers, by_monomials, homogeneous[:, :3, :3]):
        np.testing.assert_allclose(r, expected, rtol=0, atol=2e-15)
    assert np.allclose(homogeneous[:, 3], [0.0, 0.0, 0.0, 1.0]) and np.allclose(homogeneous[:, :3, 3], 0.0)


def test_quaternions_from_matrices_invert_the_rule():
    from scipy.spatial.transform import Rotation

    from ctr_model.mechanics.se3 import quaternions_from_flat, quaternions_from_matrices
    q = unit_quaternions(50)
    r = Rotation.from_quat(q).as_matrix()
    np.testing.assert_allclose(quaternions_from_matrices(r), q, rtol=0, atol=1e-14)
    flat = np.zeros((50, 4, 4))
    flat[:, :3, :3] = r
    flat[:, 3, 3] = 1.0
    np.testing.assert_allclose(quaternions_from_flat(flat.reshape(50, 16)), q, rtol=0, atol=1e-14)


def test_exp_se3_is_the_matrix_exponential():
    from scipy.linalg import expm

    from ctr_model.mechanics.se3 import exp_se3
    rng = np.random.default_rng(2)
    omega, v = rng.normal(0.0, 2.0, (20, 3)), rng.normal(size=(20, 3))
    omega[0] = 0.0                               # theta = 0: the translation alone
    out = exp_se3(omega, v)
    for k in range(20):
        x = np.zeros((4, 4))
        x[:3, :3] = [[0.0, -omega[k, 2], omega[k, 1]], [omega[k, 2], 0.0, -omega[k, 0]],
                     [-omega[k, 1], omega[k, 0], 0.0]]
        x[:3, 3] = v[k]
        np.testing.assert_allclose(out[k], expm(x), rtol=0, atol=1e-13)


def test_quaternion_products_and_rotations_compose():
    from scipy.spatial.transform import Rotation

    from ctr_model.mechanics.se3 import qmul, qrot
    q1, q2 = unit_quaternions(30, 3), unit_quaternions(30, 4)
    r1, r2 = Rotation.from_quat(q1).as_matrix(), Rotation.from_quat(q2).as_matrix()
    np.testing.assert_allclose(Rotation.from_quat(qmul(q1, q2)).as_matrix(), r1 @ r2, rtol=0, atol=1e-14)
    v = np.random.default_rng(5).normal(size=(30, 3))
    np.testing.assert_allclose(qrot(q1, v), np.einsum('nij,nj->ni', r1, v), rtol=0, atol=1e-14)


def test_a_pieces_closed_form_is_its_exponential_and_its_rows():
    """exact_end (poses after a piece of constant u) is exp((u, e_z) length); exact_local's rows
    [q, p, 1] at the same lengths are the same poses; pose_map composes a row with a pose."""
    from ctr_model.mechanics.se3 import (exact_end, exact_local, exp_se3, pose_map, qmul, qrot,
                                         quaternions_from_matrices)
    rng = np.random.default_rng(6)
    u = rng.normal(0.0, 5.0, (10, 3))
    u[0] = 0.0
    length = rng.uniform(0.01, 0.3, 10)
    q, p = exact_end(u, length)
    ez = np.zeros((10, 3))
    ez[:, 2] = length
    m = exp_se3(u * length[:, None], ez)
    np.testing.assert_allclose(p, m[:, :3, 3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(q * np.sign(q[:, 3:]), quaternions_from_matrices(m[:, :3, :3]),
                               rtol=0, atol=1e-14)
    template = np.zeros((10, 6))
    template[:, 4], template[:, 5] = length, 1.0
    for k in (0, 3, 7):
        rows = exact_local(tuple(u[k]), 0.0, template[k:k + 1])
        np.testing.assert_allclose(rows[0, :4], q[k], rtol=0, atol=1e-15)
        np.testing.assert_allclose(rows[0, 4:7], p[k], rtol=0, atol=1e-15)
    base_q, base_p = unit_quaternions(9, 7)[8], np.array([0.1, -0.2, 0.3])
    row = np.concatenate([q[3], p[3], [1.0]]) @ pose_map(base_q, base_p)
    np.testing.assert_allclose(row[:4], qmul(base_q, q[3]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(row[4:7], base_p + qrot(base_q, p[3]), rtol=0, atol=1e-15)
    assert row[7] == 1.0


def test_prefix_products_are_the_running_products():
    from ctr_model.mechanics.se3 import prefix_products_inplace
    mats = np.random.default_rng(8).normal(size=(13, 4, 4))
    expected = [mats[0]]
    for m in mats[1:]:
        expected.append(expected[-1] @ m)
    np.testing.assert_allclose(prefix_products_inplace(mats.copy()), expected, rtol=1e-12, atol=1e-12)
