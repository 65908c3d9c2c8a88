"""The mechanics core against the facts of docs/model.md §10, an independent slow solver and its own
properties.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import eigh_tridiagonal
from scipy.optimize import brentq

from conftest import CONFIG
from ctr_model.mechanics import (Tube, TubeError, TubeSet, in_plane_curvature, rigid_curvature,
                                 solve, sweep)
from ctr_model.mechanics import overlap
from ctr_model.params import load_tube_set
from reference import Reference
from tube_cases import BISTABLE, CASES, DEG, INNER, OUTER, PAPER, TRANSMISSION


def stiffness(tube):
    return tube.bending_stiffness


# --- tubes ------------------------------------------------------------------------------

def test_section_properties_of_tube_2():
    d_o, d_i = 2.591e-3, 2.591e-3 - 2 * 0.292e-3
    second = math.pi / 64 * (d_o ** 4 - d_i ** 4)
    assert OUTER.inner_diameter == pytest.approx(d_i, rel=1e-15)
    assert OUTER.second_moment == pytest.approx(second, rel=1e-14)
    assert OUTER.polar_moment == pytest.approx(2 * second, rel=1e-14)
    assert OUTER.bending_stiffness == pytest.approx(7.0e10 * second, rel=1e-14)
    assert OUTER.torsional_stiffness == pytest.approx(2.3e10 * 2 * second, rel=1e-14)
    assert OUTER.bending_stiffness == pytest.approx(0.099108, rel=1e-5)  # N m^2, I = 1.4158 mm^4


def test_config_holds_the_papers_rig():
    tubes = load_tube_set(CONFIG)
    assert tubes.outer.outer_diameter == 2.591e-3 and tubes.inner.outer_diameter == 1.600e-3
    assert tubes.outer.precurvature == pytest.approx(1 / 0.236, rel=1e-9)
    assert tubes.inner.precurvature == pytest.approx(1 / 0.294, rel=1e-9)
    assert tubes.translation_limits == (-0.1, 0.1)


# --- the facts (docs/model.md §10) -----------------------------------------------------

def test_facts_table():
    assert overlap(PAPER, 0.0).stability_number == pytest.approx(0.9366, abs=5e-5)
    assert math.degrees(solve(PAPER, 90 * DEG).distal_twist) == pytest.approx(66.4169, abs=5e-5)
    assert math.degrees(solve(PAPER, 170 * DEG).distal_twist) == pytest.approx(163.2554, abs=5e-5)
    assert solve(PAPER, math.pi).distal_twist == pytest.approx(math.pi, abs=1e-12)
    assert len(solve(PAPER, 90 * DEG).equilibria) == 1


@pytest.mark.parametrize('rotation, sign', [(0.0, 1.0), (math.pi, -1.0)])
def test_tip_is_a_circular_arc_when_coplanar(rotation, sign):
    k1, k2 = stiffness(OUTER), stiffness(INNER)
    kappa = (k1 * OUTER.precurvature + sign * k2 * INNER.precurvature) / (k1 + k2)
    sol = solve(PAPER, rotation, samples=51)
    length = 0.2
    s = sol.s
    expected = np.stack([np.zeros_like(s), -(1 - np.cos(kappa * s)) / kappa, np.sin(kappa * s) / kappa], 1)
    assert np.max(np.abs(sol.positions - expected)) < 1e-12
    assert sol.tip_position == pytest.approx(expected[-1], abs=1e-12)
    # The tip frame is the base frame turned by kappa L about x.
    half = 0.5 * kappa * length
    assert sol.tip_orientation == pytest.approx([math.sin(half), 0, 0, math.cos(half)], abs=1e-12)


def test_in_plane_formula():
    k1, k2 = stiffness(OUTER), stiffness(INNER)
    assert in_plane_curvature(PAPER) == pytest.approx(
        (k1 * OUTER.precurvature + k2 * INNER.precurvature) / (k1 + k2), rel=1e-14)
    assert in_plane_curvature(PAPER, opposed=True) == pytest.approx(
        (k1 * OUTER.precurvature - k2 * INNER.precurvature) / (k1 + k2), rel=1e-14)
    longer = TubeSet(OUTER, replace(INNER, curved_length=0.3))
    w1, w2 = k1 * 0.2, k2 * 0.3
    assert in_plane_curvature(longer) == pytest.approx(
        (w1 * OUTER.precurvature + w2 * INNER.precurvature) / (w1 + w2), rel=1e-14)


def test_rigid_model_uses_atan2_for_the_plane():
    k1, k2 = stiffness(OUTER), stiffness(INNER)
    for psi in (30 * DEG, 120 * DEG, 200 * DEG, 300 * DEG):
        ux = (k1 * OUTER.precurvature + k2 * INNER.precurvature * math.cos(psi)) / (k1 + k2)
        uy = k2 * INNER.precurvature * math.sin(psi) / (k1 + k2)
        curvature, plane = rigid_curvature(PAPER, psi)
        assert curvature == pytest.approx(math.hypot(ux, uy), rel=1e-14)
        assert plane == pytest.approx(math.atan2(uy, ux), abs=1e-14)
    # Past 90 degrees of plane angle atan would give the wrong quadrant; atan2 does not.
    weak_outer = TubeSet(replace(OUTER, precurvature=0.5), INNER)
    _, plane = rigid_curvature(weak_outer, 170 * DEG)
    assert plane > math.pi / 2


def test_rigid_model_shape_is_a_helix_free_arc():
    """Torsionally rigid: constant curvature vector, so the centerline is a circular arc."""
    sol = solve(PAPER, 100 * DEG, model='rigid', samples=41)
    assert sol.distal_twist == pytest.approx(100 * DEG)
    curvature, plane = rigid_curvature(PAPER, 100 * DEG)
    chord = np.linalg.norm(sol.tip_position)
    assert chord == pytest.approx(2 * math.sin(curvature * 0.1) / curvature, rel=1e-12)
    assert solve(PAPER, 0.0, model='rigid').tip_position == pytest.approx(solve(PAPER, 0.0).tip_position,
                                                                          abs=1e-13)


def test_in_plane_model_is_planar():
    sol = solve(PAPER, 100 * DEG, model='in_plane', samples=21)
    assert np.max(np.abs(sol.positions[:, 0])) < 1e-15
    assert solve(PAPER, math.pi, model='in_plane').tip_position == pytest.approx(
        solve(PAPER, math.pi).tip_position, abs=1e-13)


# --- against the independent solver -----------------------------------------------------

@pytest.mark.parametrize('name', list(CASES))
def test_against_independent_solver(name):
    tubes, translation = CASES[name]
    ref = Reference(tubes, translation)
    worst = {'twist': 0.0, 'tip': 0.0, 'frame': 0.0}   # printed: the README's "measured"
    for degrees in (37.0, 170.0, 251.0):
        psi = degrees * DEG
        sol = solve(tubes, psi, translation, samples=101)
        found = ref.equilibria(psi)
        assert len(found) == len(sol.equilibria), (name, degrees)
        for mine, (_, theirs) in zip(sol.equilibria, sorted(found, key=lambda e: e[1])):
            assert mine.distal_twist == pytest.approx(theirs, abs=1e-9)
        p0, twist = min(found, key=lambda e: abs(e[1] - sol.distal_twist))
        assert sol.distal_twist == pytest.approx(twist, abs=1e-9)
        tip, rot = ref.tip_pose(psi, p0)
        assert np.max(np.abs(sol.tip_position - tip)) < 1e-9, (name, degrees)
        worst['twist'] = max(worst['twist'], abs(sol.distal_twist - twist),
                             *(abs(m.distal_twist - t) for m, (_, t) in
                               zip(sol.equilibria, sorted(found, key=lambda e: e[1]))))
        worst['tip'] = max(worst['tip'], float(np.max(np.abs(sol.tip_position - tip))))
        # Tip frame: compare the rotation matrices through the quaternion.
        x, y, z, w = sol.tip_orientation
        mine = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        assert np.max(np.abs(mine - rot)) < 1e-9
        worst['frame'] = max(worst['frame'], float(np.max(np.abs(mine - rot))))
    print(f'{name}: largest deviation from the slow solver: twist {worst["twist"]:.1e} rad, '
          f'tip {worst["tip"]:.1e} m, frame {worst["frame"]:.1e}')


def test_twist_profile_meets_the_boundary_conditions():
    tubes, d = TRANSMISSION, 0.02
    ov = overlap(tubes, d)
    psi = 1.3
    sol = solve(tubes, psi, d, samples=2201)   # 0.1 mm spacing: s = 0.2 m is a sample
    on = sol.s <= ov.overlap_length + 1e-15
    s, alpha = sol.s[on], sol.twist_profile[on]
    slope = np.gradient(alpha, s)
    assert abs(slope[-1]) < 1e-3                       # torque free at the overlap end
    assert alpha[0] - ov.tau * slope[0] == pytest.approx(psi, abs=1e-5)   # transmission
    assert sol.distal_twist == pytest.approx(alpha[-1], abs=1e-15)


# --- the erratum (docs/model.md §4) ----------------------------------------------------

def test_printed_equation_29_contradicts_coplanarity():
    """The paper prints alpha'' = A sin(alpha) + B cos(alpha) with the dot product in B.

    For precurvatures [kappa, 0, 0], A = 0: alpha'' = B cos(alpha). Its constant solutions
    are +-90 degrees, and at input 180 degrees the printed equation bends the twist away
    from 180, while the paper itself says the tubes are coplanar there. The corrected
    equation alpha'' = c sin(alpha) has alpha = 180 degrees (and 0) as exact solutions.
    """
    ov = overlap(PAPER, 0.0)
    c, length = ov.c, ov.overlap_length

    def distal(rhs, psi):
        def residual(p0):
            sol = solve_ivp(lambda s, y: [y[1], rhs(y[0])], (0, length), [psi, p0],
                            method='DOP853', rtol=1e-12, atol=1e-14)
            return sol.y[1, -1]
        p0 = brentq(residual, -20, 20, xtol=1e-14)
        sol = solve_ivp(lambda s, y: [y[1], rhs(y[0])], (0, length), [psi, p0],
                        method='DOP853', rtol=1e-12, atol=1e-14)
        return sol.y[0, -1]

    printed = lambda a: c * math.cos(a)       # noqa: E731
    corrected = lambda a: c * math.sin(a)     # noqa: E731
    # Constant solutions: printed at +-90 degrees, corrected at 0 and 180.
    assert printed(math.pi / 2) == pytest.approx(0, abs=1e-12) and printed(math.pi) != 0
    assert corrected(math.pi) == pytest.approx(0, abs=1e-12)
    assert abs(math.degrees(distal(printed, math.pi)) - 180.0) > 10.0   # not coplanar: wrong
    assert distal(corrected, math.pi) == pytest.approx(math.pi, abs=1e-10)
    assert distal(corrected, math.pi) == pytest.approx(solve(PAPER, math.pi).distal_twist, abs=1e-10)
    # And the core agrees with the corrected form away from 180 too.
    assert distal(corrected, 1.0) == pytest.approx(solve(PAPER, 1.0).distal_twist, abs=1e-10)


# --- properties -------------------------------------------------------------------------

def test_periodic_and_odd_about_180():
    x = np.radians(np.arange(0.0, 361.0, 7.0))
    out = sweep(PAPER, x).distal_twist
    shifted = sweep(PAPER, x + 2 * math.pi).distal_twist
    assert np.max(np.abs(shifted - (out + 2 * math.pi))) < 1e-12
    mirrored = sweep(PAPER, 2 * math.pi - x).distal_twist
    assert np.max(np.abs(mirrored - (2 * math.pi - out))) < 1e-12
    negative = sweep(PAPER, -x).distal_twist
    assert np.max(np.abs(negative + out)) < 1e-12


def test_coplanar_inputs_give_planar_shapes():
    for psi in (0.0, math.pi, 2 * math.pi):
        sol = solve(PAPER, psi, samples=31)
        assert sol.distal_twist == pytest.approx(psi, abs=1e-12)
        assert np.max(np.abs(sol.twist_profile - psi)) < 1e-12
        assert np.max(np.abs(sol.positions[:, 0])) < 1e-12


def test_sweep_is_continuous_and_matches_solve():
    x = np.radians(np.arange(0.0, 360.05, 0.1))
    sw = sweep(PAPER, x, with_tips=True)
    assert np.max(np.abs(np.diff(sw.distal_twist))) < 0.2 * DEG
    assert np.all(np.diff(sw.distal_twist) > 0)
    for i in (0, 901, 1700, 3600):
        sol = solve(PAPER, x[i])
        assert sw.distal_twist[i] == pytest.approx(sol.distal_twist, abs=1e-13)
        assert np.max(np.abs(sw.tip_position[i] - sol.tip_position)) < 1e-10
    assert np.all(sw.n_equilibria == 1) and np.all(sw.stable)


def test_common_precurvature_direction_turns_the_shape():
    turn = 0.7
    turned = TubeSet(replace(OUTER, precurvature_angle=turn), replace(INNER, precurvature_angle=turn))
    a, b = solve(PAPER, 1.1), solve(turned, 1.1)
    assert b.distal_twist == pytest.approx(a.distal_twist, abs=1e-13)
    rz = np.array([[math.cos(turn), -math.sin(turn), 0], [math.sin(turn), math.cos(turn), 0], [0, 0, 1]])
    assert np.max(np.abs(b.positions - a.positions @ rz.T)) < 1e-12


def test_negative_precurvature_is_the_tube_turned_by_pi():
    flipped = TubeSet(OUTER, replace(INNER, precurvature=-INNER.precurvature))
    turned = TubeSet(OUTER, replace(INNER, precurvature_angle=math.pi))
    a, b = solve(flipped, 0.8), solve(turned, 0.8)
    assert a.distal_twist == pytest.approx(b.distal_twist, abs=1e-13)
    assert np.max(np.abs(a.positions - b.positions)) < 1e-13


def test_extension_and_retraction_lengths():
    for d in (-0.08, -0.02, 0.0, 0.04, 0.1):
        sol = solve(PAPER, 1.0, d, samples=401)
        arc = np.sum(np.linalg.norm(np.diff(sol.positions, axis=0), axis=1))
        assert sol.s[-1] == pytest.approx(max(0.2, 0.2 + d))
        assert arc == pytest.approx(max(0.2, 0.2 + d), rel=1e-5)
        q = sol.quaternions
        assert np.max(np.abs(np.linalg.norm(q, axis=1) - 1)) < 1e-12
        # The frame's z axis is the tangent of the centerline.
        x, y, z, w = q[:-1].T
        tangent = np.stack([2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)], 1)
        chords = np.diff(sol.positions, axis=0)
        chords /= np.linalg.norm(chords, axis=1, keepdims=True)
        assert np.max(np.abs(tangent - chords)) < 0.02


def test_extension_beyond_the_outer_tube_straight_where_inner_is_straight():
    tubes = TubeSet(OUTER, replace(INNER, curved_length=0.05, straight_length=0.3))
    sol = solve(tubes, 0.5, 0.1, samples=301)
    # The inner tube's curved section is its distal 0.05 m: [0.25, 0.3]; c = 0 before,
    # so the twist is constant over the whole overlap (the torque-free end forces alpha' = 0).
    assert np.max(np.abs(sol.twist_profile - 0.5)) < 1e-14
    assert sol.equilibria[0].stable


# --- equilibria and stability (docs/model.md §7) ---------------------------------------

def test_bistable_set_has_three_equilibria_near_180():
    ov = overlap(BISTABLE, 0.0)
    assert ov.stability_number > math.pi / 2
    sol = solve(BISTABLE, math.pi)
    assert [e.stable for e in sol.equilibria] == [True, False, True]
    assert sol.equilibria[1].distal_twist == pytest.approx(math.pi, abs=1e-12)
    assert not sol.unique_for_all_inputs
    assert len(solve(BISTABLE, 20 * DEG).equilibria) == 1


def test_forward_and_reverse_sweeps_snap():
    x = np.radians(np.arange(0.0, 361.0, 1.0))
    up = sweep(BISTABLE, x)
    down = sweep(BISTABLE, x[::-1], start=solve(BISTABLE, x[-1]))
    snap_up = np.degrees(x[up.snapped])
    snap_down = np.degrees(x[::-1][down.snapped])
    assert len(snap_up) == 1 and len(snap_down) == 1
    assert snap_up[0] > 180 and snap_down[0] < 180
    assert snap_up[0] + snap_down[0] == pytest.approx(360, abs=1.01)      # symmetric loop
    assert np.all(up.stable) and np.all(down.stable)                        # always on a stable branch
    jump = np.max(np.abs(np.diff(up.distal_twist)))
    assert jump > 60 * DEG                                                   # the snap itself
    # A single solve follows the branch from 0, so it matches the forward sweep.
    for i in (150, 200, 226, 228):
        assert solve(BISTABLE, x[i]).distal_twist == pytest.approx(up.distal_twist[i], abs=1e-12)


def test_previous_solution_carries_the_branch():
    on_upper = solve(BISTABLE, 200 * DEG)                       # from 0: lower branch
    from_above = solve(BISTABLE, 200 * DEG, previous=solve(BISTABLE, 300 * DEG))
    assert on_upper.distal_twist < math.pi < from_above.distal_twist
    assert on_upper.stable and from_above.stable


def test_transmission_criterion_predicts_multiplicity():
    """cos(lambda) - tau sqrt(c) sin(lambda) > 0 iff one equilibrium at every input."""
    for lt2, expect_unique in ((0.0, True), (0.6, False)):
        tubes = TubeSet(OUTER, replace(INNER, transmission_length=lt2, precurvature=5.0))
        ov = overlap(tubes, 0.0)
        assert ov.stability_number < math.pi / 2
        sw = sweep(tubes, np.radians(np.arange(0.0, 360.0, 0.5)))
        assert (ov.stability_margin > 0) == expect_unique
        assert (sw.n_equilibria.max() == 1) == expect_unique


def test_stability_agrees_with_the_second_variation():
    """Discretise E'' = int g_e w'^2 + K cos(alpha) w^2 and check its smallest eigenvalue."""
    ov = overlap(BISTABLE, 0.0)
    sol = solve(BISTABLE, math.pi, samples=2)
    from ctr_model.mechanics import branches
    from ctr_model.mechanics.two_tube.twist import twist_state
    br = branches(BISTABLE, 0.0)
    roots, _ = br.roots(math.pi)
    n = 400
    h = ov.overlap_length / n
    s = (np.arange(n) + 1) * h                      # w(0) = 0: rigid base
    for root, eq in zip(roots, sol.equilibria):
        a, _ = twist_state(ov, root, s)
        main = 2.0 / h ** 2 + ov.c * np.cos(a)
        main[-1] = 1.0 / h ** 2 + ov.c * np.cos(a[-1])   # natural (free) end, halved cell
        weights = np.ones(n)
        weights[-1] = 0.5
        off = -np.ones(n - 1) / h ** 2
        diagonal = main * weights
        diagonal[-1] = main[-1]
        # symmetric tridiagonal: its smallest eigenvalue without a dense 400 x 400 solve
        smallest = eigh_tridiagonal(diagonal, off, eigvals_only=True, select='i', select_range=(0, 0))[0]
        assert (smallest > 0) == eq.stable


def test_a_long_stiff_curved_overlap_stays_finite_and_bounded():
    """lambda = 49: near the separatrix m rounds to 1 beyond x = K(m), where dn must stay >= k'
    (docs/model.md §6.1), or input_for runs away and the root search's window with it."""
    def tube(diameter, wall):
        return Tube(outer_diameter=diameter, wall_thickness=wall, youngs_modulus=2.6e11, shear_modulus=1e9,
                    precurvature=18.0, curved_length=0.25)
    tubes = TubeSet(tube(3.2e-3, 0.64e-3), tube(0.5e-3, 0.05e-3), (-0.05, 0.05))
    ov = overlap(tubes, 0.009)
    assert ov.stability_number > 45
    from ctr_model.mechanics import branches
    assert branches(tubes, 0.009).amplitude <= 2 * math.pi + 2 * ov.sqrt_c * ov.tau_effective
    sol = solve(tubes, 0.0, 0.009, samples=21)
    assert np.all(np.isfinite(sol.positions)) and len(sol.equilibria) > 10
    sw = sweep(tubes, np.linspace(0.0, 2 * math.pi, 13), 0.009)
    assert np.all(np.isfinite(sw.distal_twist)) and np.all(sw.n_equilibria >= 1)


# --- bad input --------------------------------------------------------------------------

@pytest.mark.parametrize('change, message', [
    ({'youngs_modulus': -1.0}, 'youngs_modulus: must be positive, got -1.0'),
    ({'shear_modulus': 0.0}, 'shear_modulus: must be positive, got 0.0'),
    ({'wall_thickness': 2e-3}, 'wall_thickness: 0.002 m is thicker than the radius 0.0012955 m'),
    ({'outer_diameter': float('nan')}, 'outer_diameter: must be finite, got nan'),
    ({'curved_length': -0.1}, 'curved_length: must not be negative, got -0.1'),
    ({'precurvature': 'x'}, "precurvature: expected a number, got 'x'"),
])
def test_tube_errors_name_the_parameter(change, message):
    with pytest.raises(TubeError) as err:
        replace(OUTER, **change)
    assert str(err.value) == message


def test_tube_set_errors():
    with pytest.raises(TubeError, match=r'^tubes.inner.outer_diameter: 0.003 m does not fit'):
        TubeSet(OUTER, replace(INNER, outer_diameter=3e-3, wall_thickness=1e-4))
    with pytest.raises(TubeError, match=r'^translation_limits: lower 0.1 m is above upper -0.1 m$'):
        TubeSet(OUTER, INNER, (0.1, -0.1))
    with pytest.raises(TubeError, match='behind the base plate'):
        TubeSet(OUTER, INNER, (-0.3, 0.1))


def test_solve_errors():
    with pytest.raises(TubeError, match=r'^translation: 0.2 m is outside the limits \[-0.1, 0.1\] m$'):
        solve(PAPER, 0.0, 0.2)
    with pytest.raises(TubeError, match=r'^rotation: must be finite, got nan$'):
        solve(PAPER, float('nan'))
    with pytest.raises(TubeError, match=r'^translation: must be finite, got inf$'):
        solve(PAPER, 0.0, float('inf'))
    with pytest.raises(TubeError, match=r"^model: unknown model 'x'"):
        solve(PAPER, 0.0, model='x')
    with pytest.raises(TubeError, match=r'^samples: expected 0 or an integer >= 2, got 1$'):
        solve(PAPER, 0.0, samples=1)
    with pytest.raises(TubeError, match=r'^rotations: must be finite$'):
        sweep(PAPER, [0.0, float('nan')])


def test_rotations_beyond_what_a_float_resolves_are_refused():
    big = 2 * math.pi * 150000 + 90 * DEG
    assert solve(PAPER, big, samples=0).distal_twist - 2 * math.pi * 150000 == pytest.approx(
        solve(PAPER, 90 * DEG).distal_twist, abs=1e-8)
    with pytest.raises(TubeError, match=r'^rotation: 1.7e\+308 rad is beyond \+-1e\+09 rad'):
        solve(PAPER, 1.7e308)
    with pytest.raises(TubeError, match=r'^rotations: beyond'):
        sweep(PAPER, [0.0, 1e10])


