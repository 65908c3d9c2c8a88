"""The centerline's discretisation (docs/model.md §8.2-§8.4): the spectral frame on the curved
overlap and the Magnus chain meet the tip tolerance; the closed form's faces agree.
"""
from __future__ import annotations

import numpy as np
import pytest

from ctr_model.mechanics import TubeError, solve, sweep
from tube_cases import BISTABLE, CASES, DEG, PAPER


@pytest.mark.parametrize('name', list(CASES))
def test_tip_tolerance_is_met(name):
    tubes, translation = CASES[name]
    for degrees in (37.0, 170.0, 251.0):
        fine = solve(tubes, degrees * DEG, translation, samples=31, tip_tolerance=1e-13)
        for tolerance in (1e-6, 1e-9):
            sol = solve(tubes, degrees * DEG, translation, samples=31, tip_tolerance=tolerance)
            assert np.max(np.abs(sol.positions - fine.positions)) < tolerance
            assert np.max(np.abs(np.linalg.norm(sol.quaternions, axis=1) - 1.0)) < 1e-14


def test_tip_tolerance_errors():
    with pytest.raises(TubeError, match=r'^tip_tolerance: expected a length >= 1e-13 m'):
        solve(PAPER, 0.0, tip_tolerance=0.0)
    with pytest.raises(TubeError, match=r'^tip_tolerance: expected a number'):
        solve(PAPER, 0.0, tip_tolerance='x')
    with pytest.raises(TubeError, match=r'^tip_tolerance'):
        sweep(PAPER, [0.0], with_tips=True, tip_tolerance=float('nan'))


def test_long_curved_overlaps_take_the_magnus_chain_and_agree():
    """Past SPECTRAL_MAX_NODES nodes the frame is integrated by the Magnus chain instead."""
    from ctr_model.mechanics.two_tube import accuracy
    spectral = solve(BISTABLE, 0.7, samples=21)
    saved = accuracy.SPECTRAL_MAX_NODES
    accuracy.SPECTRAL_MAX_NODES = 0
    try:
        chain = solve(BISTABLE, 0.7, samples=21)
        tips = sweep(BISTABLE, [0.7], with_tips=True).tip_position
    finally:
        accuracy.SPECTRAL_MAX_NODES = saved
    assert np.max(np.abs(chain.positions - spectral.positions)) < 1e-9
    assert np.max(np.abs(chain.quaternions - spectral.quaternions)) < 1e-9
    assert np.max(np.abs(tips[0] - spectral.tip_position)) < 1e-9


def test_the_closed_forms_faces_agree():
    """The one closed form's faces (twist.py) on the same distal values: the array face
    (elliptic), the scalar one (input_for_scalar against input_for), the node face and the
    batch face (spectral.node_twist, node_twist_batch), here on the bistable set."""
    import math

    from ctr_model.mechanics import overlap
    from ctr_model.mechanics.two_tube.pieces import layout
    from ctr_model.mechanics.two_tube.spectral import node_twist, node_twist_batch
    from ctr_model.mechanics.two_tube.twist import elliptic, input_for, input_for_scalar
    ov = overlap(BISTABLE, 0.0)
    lay = layout(BISTABLE, 0.0)
    m = 24
    a_l = np.concatenate([np.linspace(-7.0, 7.0, 57), [0.0, math.pi, 2 * math.pi, -2 * math.pi]])
    np.testing.assert_allclose([input_for_scalar(ov, float(a)) for a in a_l], input_for(ov, a_l),
                               rtol=0, atol=1e-13)
    f_batch, alpha_batch = node_twist_batch(lay, m, a_l)
    b, slope, cos_b = elliptic((a_l - math.pi)[:, None], lay.nodes_x(m)[None, :])
    for n, a in enumerate(a_l):
        f, half, offset = node_twist(lay, m, float(a))
        np.testing.assert_allclose(f, f_batch[n], rtol=0, atol=1e-13)
        np.testing.assert_allclose(2.0 * half + offset, alpha_batch[n], rtol=0, atol=1e-13)
        np.testing.assert_allclose(f[:, 1], cos_b[n], rtol=0, atol=1e-13)
        np.testing.assert_allclose(f[:, 3], lay.sqrt_c * slope[n], rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.cos(2.0 * half + offset + lay.phase - math.pi), np.cos(b[n]),
                                   rtol=0, atol=1e-13)
