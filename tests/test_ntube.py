"""The general path of solve() (N tubes, a tip wrench, gravity; docs/model.md §14) against the
independent reference (tests/ntube_reference.py), against the exact two-tube core, and against
facts: beams, the elastica, the rigid limit, symmetries, the Jacobians' central differences,
and the energy test of stability.

Margins: at the default tolerance (1e-6) the tip position must be within 1e-6 m of the
reference and the tip tangent and every tube's distal twist within 1e-6 rad; at a tight one
(1e-10), within 1e-9. Each assertion gives the value measured when it was written.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import ntube_reference as nr  # noqa: E402
from test_ntube_reference import FOUR, RIG, THREE  # noqa: E402

from ctr_model.mechanics import TubeError, TubeStack, solve  # noqa: E402
from ctr_model.mechanics.tubes import Tube, TubeSet  # noqa: E402

DEG = math.pi / 180.0
FIELDS = ('outer_diameter', 'wall_thickness', 'youngs_modulus', 'shear_modulus', 'precurvature',
          'curved_length', 'precurvature_angle', 'straight_length', 'transmission_length')


def stack_of(tubes, limits=None, names=None) -> TubeStack:
    built = tuple(Tube(**{k: t[k] for k in FIELDS}) for t in tubes)
    names = names or tuple(f't{i}' for i in range(len(tubes)))
    limits = limits or tuple((-0.1, 0.1) for _ in tubes)
    return TubeStack(built, names, limits, tuple(t.get('density') for t in tubes))


def pair() -> TubeSet:
    return TubeSet(*(Tube(**{k: t[k] for k in FIELDS}) for t in RIG))


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def reference_of(case, sol, **extra):
    """The reference at a case, started from the core's base unknowns (each polished to its
    own rtol 1e-10: where it lands is its own)."""
    eqs = nr.reference_solve(case['tubes'], case['rotations'], case['translations'], case.get('wrench'),
                             case.get('gravity'), starts=[sol.general.point.y], samples=[0.0], **extra)
    assert len(eqs) == 1
    return eqs[0]


def differences(sol, ref):
    """(tip position, tip tangent, tube twists, distal twist, tip frame) max differences."""
    tip = np.max(np.abs(sol.tip_position - ref.tip_position))
    tangent = np.max(np.abs(matrix(sol.tip_orientation)[:, 2] - ref.tip_tangent))
    twists = np.max(np.abs(sol.tube_twists - ref.tube_twists))
    distal = abs(sol.distal_twist - ref.distal_twist)
    frame = np.max(np.abs(matrix(sol.tip_orientation) - ref.tip_orientation))
    return tip, tangent, twists, distal, frame


def case_solve(case, **kw):
    stack = stack_of(case['tubes'])
    return stack, solve(stack, case['rotations'], case['translations'], wrench=case.get('wrench'),
                        gravity=case.get('gravity'), **kw)


TWO_LOADED = [dict(tubes=RIG, rotations=[0.0, 1.1], translations=[0.0, 0.02], wrench=w)
              for w in ([0.3, 0.0, 0.0, 0, 0, 0], [0.0, -0.2, 0.1, 0, 0, 0], [0, 0, 0, 0.004, 0.0, 0.0],
                        [0.1, 0.1, -0.2, 0.0, -0.003, 0.002])]
BISTABLE = [dict(t, precurvature=10.0) for t in RIG]
PARTIAL = [dict(RIG[0], straight_length=0.08, curved_length=0.12, precurvature_angle=0.3),
           dict(RIG[1], curved_length=0.12, precurvature_angle=-0.4, transmission_length=0.3)]
CASES = {f'two tubes, wrench {k}': c for k, c in enumerate(TWO_LOADED)}
CASES.update({
    'three tubes, loaded, gravity': THREE,
    'three tubes, unloaded': dict(THREE, wrench=None, gravity=None),
    'four tubes, loaded': FOUR,
    'partial curved sections, transmissions, ends passing': dict(tubes=PARTIAL, rotations=[0.4, 2.0],
                                                                 translations=[-0.02, 0.03],
                                                                 wrench=[0.05, 0.1, 0.0, 0.0, 0.0, 0.001]),
    'bistable set near 180 deg, loaded': dict(tubes=BISTABLE, rotations=[0.0, 170 * DEG],
                                              translations=[0.0, 0.0], wrench=[0.02, 0.0, 0.0, 0, 0, 0]),
})


@pytest.mark.parametrize('name', list(CASES))
def test_against_the_reference_at_the_default_tolerance(name):
    case = CASES[name]
    _, sol = case_solve(case)
    assert sol.path == 'general'
    tip, tangent, twists, distal, _ = differences(sol, reference_of(case, sol))
    assert tip < 1e-6             # measured <= 1.2e-7 m
    assert tangent < 1e-6         # measured <= 2.6e-7
    assert twists < 1e-6          # measured <= 6.1e-7 rad
    assert distal < 1e-6


@pytest.mark.parametrize('name', list(CASES))
def test_every_sample_meets_the_default_tolerance(name):
    # the samples are interpolated between the steps (cubic Hermite): every one, not only the
    # tip the step-doubling estimate checks, within the tolerance of a tight solve
    case = CASES[name]
    _, sol = case_solve(case)
    _, tight = case_solve(case, tip_tolerance=1e-10)
    assert np.max(np.abs(sol.positions - tight.positions)) < 1e-6      # measured <= 1.0e-7 m
    assert np.max(np.abs(sol.quaternions - tight.quaternions)) < 1e-6  # measured <= 2.8e-7
    assert np.nanmax(np.abs(sol.tube_twist_profiles - tight.tube_twist_profiles)) < 1e-6


@pytest.mark.parametrize('name', ['two tubes, wrench 3', 'three tubes, loaded, gravity',
                                  'four tubes, loaded'])
def test_against_the_reference_at_a_tight_tolerance(name):
    case = CASES[name]
    _, sol = case_solve(case, tip_tolerance=1e-10)
    tip, tangent, twists, distal, frame = differences(sol, reference_of(case, sol))
    assert max(tip, tangent, twists, distal, frame) < 1e-9    # measured <= 4e-11
    ref = reference_of(case, sol)
    assert np.max(np.abs(sol.base_force - ref.base_force)) < 1e-9
    moment_scale = max(1.0, np.max(np.abs(ref.base_moment)))
    assert np.max(np.abs(sol.base_moment - ref.base_moment)) < 1e-9 * moment_scale
    assert np.max(np.abs(matrix(sol.tip_material_orientation) - ref.tip_material_orientation)) < 1e-9


def test_the_reference_finds_nothing_else_from_its_own_starts():
    # the core's equilibrium is one the reference reaches from its own (rigid-model) starts
    case = dict(TWO_LOADED[1])
    _, sol = case_solve(case, tip_tolerance=1e-10)
    eqs = nr.reference_solve(case['tubes'], case['rotations'], case['translations'], case['wrench'])
    assert len(eqs) == 1
    assert np.max(np.abs(eqs[0].tip_position - sol.tip_position)) < 1e-9


@pytest.mark.parametrize('psi_deg, d', [(37, 0.0), (170, 0.05), (251, -0.05), (100, 0.02)])
def test_two_unloaded_tubes_through_the_general_path_agree_with_the_exact_core(psi_deg, d):
    tubes = pair()
    exact = solve(tubes, psi_deg * DEG, d)
    # a load of 1e-13 N m takes the general path; its effect is far below the tolerance
    general = solve(tubes, psi_deg * DEG, d, wrench=(0, 0, 0, 0, 0, 1e-13), tip_tolerance=1e-10)
    assert exact.path == 'exact' and general.path == 'general'
    assert abs(general.distal_twist - exact.distal_twist) < 1e-8          # measured <= 2.6e-11 rad
    assert np.max(np.abs(general.positions - exact.positions)) < 1e-8     # measured <= 7e-12 m
    assert np.max(np.abs(general.quaternions - exact.quaternions)) < 1e-8
    assert np.max(np.abs(general.tube_twists - exact.tube_twists)) < 1e-8
    assert np.max(np.abs(general.twist_profile - exact.twist_profile)) < 1e-8
    assert np.nanmax(np.abs(general.tube_twist_profiles - exact.tube_twist_profiles)) < 1e-8
    assert np.max(np.abs(general.tip_material_orientation - exact.tip_material_orientation)) < 1e-8
    assert general.stable == exact.stable
    assert general.stability_number == exact.stability_number


def test_an_unloaded_two_tube_stack_takes_the_exact_path_with_an_outer_turn():
    tubes = pair()
    stack = TubeStack.from_tube_set(tubes)
    exact = solve(tubes, 1.3, 0.02)
    same = solve(stack, (0.0, 1.3), (0.0, 0.02))
    assert same.path == 'exact'
    assert np.array_equal(same.positions, exact.positions) and same.distal_twist == exact.distal_twist
    turned = solve(stack, (0.5, 1.8), (0.0, 0.02))          # the same relative input, the robot turned
    assert turned.path == 'exact' and turned.distal_twist == exact.distal_twist
    assert np.max(np.abs(turned.positions - exact.positions @ rz(0.5).T)) < 1e-15
    assert np.array_equal(turned.tube_twists, exact.tube_twists)
    general = solve(stack, (0.5, 1.8), (0.0, 0.02), wrench=(0, 0, 0, 0, 0, 1e-13), tip_tolerance=1e-10)
    assert np.max(np.abs(general.positions - turned.positions)) < 1e-9
    assert np.max(np.abs(general.quaternions - turned.quaternions)) < 1e-9


def test_straight_tubes_under_a_small_tip_force_are_a_cantilever():
    straight = [dict(t, precurvature=0.0) for t in RIG]
    stack = stack_of(straight)
    ei = sum(t.bending_stiffness for t in stack.tubes)
    force = 1e-4
    sol = solve(stack, (0.0, 0.0), (0.0, 0.0), wrench=(force, 0, 0, 0, 0, 0), tip_tolerance=1e-10)
    expected = force * 0.2 ** 3 / (3 * ei)
    assert abs(sol.tip_position[0] / expected - 1.0) < 1e-3   # measured 2.4e-5 (geometric nonlinearity)


def test_a_large_tip_force_follows_the_elastica():
    # the elastica of a cantilever under a dead end load, from its elliptic integrals
    from test_ntube_reference import elastica_tip
    straight = [dict(t, precurvature=0.0) for t in RIG]
    stack = stack_of(straight)
    ei = sum(t.bending_stiffness for t in stack.tubes)
    force = 8.0 * ei / 0.2 ** 2                  # P L^2 / EI = 8: the tip tangent turns past 60 deg
    sol = solve(stack, (0.0, 0.0), (0.0, 0.0), wrench=(force, 0, 0, 0, 0, 0), tip_tolerance=1e-10)
    along, axial = elastica_tip(force, ei, 0.2)
    assert np.max(np.abs(sol.tip_position - [along, 0.0, axial])) < 1e-9    # measured 1.3e-11 m
    assert along > 0.12


def test_torsion_approaches_the_rigid_model_like_one_over_g():
    case = TWO_LOADED[3]
    gaps = []
    for scale in (10.0, 100.0, 1000.0):
        tubes = [dict(t, shear_modulus=t['shear_modulus'] * scale) for t in case['tubes']]
        stack = stack_of(tubes)
        tor = solve(stack, case['rotations'], case['translations'], wrench=case['wrench'],
                    tip_tolerance=1e-10)
        rig = solve(stack, case['rotations'], case['translations'], wrench=case['wrench'], model='rigid',
                    tip_tolerance=1e-10)
        gaps.append(np.linalg.norm(tor.tip_position - rig.tip_position))
    assert 9.0 < gaps[0] / gaps[1] < 11.0          # measured 9.9
    assert 9.5 < gaps[1] / gaps[2] < 10.5          # measured 10.0


def test_turning_every_tube_turns_the_shape():
    case = dict(THREE, wrench=None, gravity=None)
    stack = stack_of(case['tubes'])
    a = solve(stack, case['rotations'], case['translations'], tip_tolerance=1e-10)
    b = solve(stack, [r + 0.7 for r in case['rotations']], case['translations'], tip_tolerance=1e-10)
    assert np.max(np.abs(b.positions - a.positions @ rz(0.7).T)) < 1e-9
    assert np.max(np.abs(b.tube_twists - a.tube_twists)) < 1e-9


def _fd_columns(stack, sol, k, h, tol):
    """Central differences of the tip pose in joint (or wrench) coordinate k, following the branch."""
    n = stack.count
    base = list(sol.rotations) + list(sol.translations) + list(sol.wrench)

    def at(values):
        s = solve(stack, values[:n], values[n:2 * n], wrench=values[2 * n:], gravity=sol.gravity,
                  previous=sol, tip_tolerance=tol)
        frame = s.tip_orientation if k < 2 * n else s.tip_material_orientation   # the compliance's rows
        return s.tip_position, matrix(frame), s.distal_twist

    plus, minus = list(base), list(base)
    plus[k] += h
    minus[k] -= h
    (pa, ra, ta), (pb, rb, tb) = at(plus), at(minus)
    w = ra @ rb.T
    omega = 0.5 * np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]]) / (2 * h)
    return np.concatenate([(pa - pb) / (2 * h), omega]), (ta - tb) / (2 * h)


@pytest.mark.parametrize('name', ['three tubes, loaded, gravity', 'two tubes, wrench 3'])
def test_joint_jacobian_and_compliance_against_central_differences(name):
    case = CASES[name]
    stack, sol = case_solve(case, tip_tolerance=1e-10, jacobian=True)
    jac = sol.jacobian
    n = stack.count
    assert jac.tip.shape == (6, 2 * n) and jac.compliance.shape == (6, 6)
    for k in range(2 * n + 6):
        if n <= k < 2 * n and jac.one_sided[k - n]:
            continue          # a translation at a meeting point: test_one_sided_translation_columns
        h = 1e-6 if k < n else (1e-6 if k < 2 * n else (1e-5 if k < 2 * n + 3 else 1e-7))
        column, twist = _fd_columns(stack, sol, k, h, 1e-10)
        exact = jac.tip[:, k] if k < 2 * n else jac.compliance[:, k - 2 * n]
        assert np.max(np.abs(column - exact)) < 1e-6 * max(1.0, np.max(np.abs(exact))), k  # measured <= 2e-8
        if k < 2 * n:
            assert abs(twist - jac.distal_twist[k]) < 1e-6 * max(1.0, abs(jac.distal_twist[k]))


def test_one_sided_translation_columns_where_ends_meet():
    # the inner tube's end meets the outer's at d = 0: two one-sided columns, each against a
    # one-sided difference (second order)
    stack = stack_of(RIG)
    sol = solve(stack, (0.0, 1.0), (0.0, 0.0), wrench=(0.1, 0.0, 0.0, 0.0, 0.0, 0.0), tip_tolerance=1e-10,
                jacobian=True)
    jac = sol.jacobian
    assert jac.one_sided == (True, True)
    h = 1e-6
    tips = {}
    for step in (h, 2 * h, -h, -2 * h):
        s = solve(stack, (0.0, 1.0), (0.0, step), wrench=(0.1, 0, 0, 0, 0, 0), previous=sol,
                  tip_tolerance=1e-10)
        tips[step] = s.tip_position
    ext = (-3 * sol.tip_position + 4 * tips[h] - tips[2 * h]) / (2 * h)
    ret = (3 * sol.tip_position - 4 * tips[-h] + tips[-2 * h]) / (2 * h)
    assert np.max(np.abs(ext - jac.tip[:3, 3])) < 1e-5 * np.max(np.abs(ext))
    assert np.max(np.abs(ret - jac.tip_retracting[:3, 3])) < 1e-5 * np.max(np.abs(ret))
    assert np.max(np.abs(jac.tip[:3, 3] - jac.tip_retracting[:3, 3])) > 1e-3   # the sides differ


def test_compliance_symmetries():
    stack = stack_of(THREE['tubes'])
    # a dead force only: the force-position block is symmetric (Maxwell-Betti)
    loaded = solve(stack, THREE['rotations'], THREE['translations'], wrench=(0.05, -0.08, 0.02, 0, 0, 0),
                   tip_tolerance=1e-10, jacobian=True)
    block = loaded.jacobian.compliance[:3, :3]
    assert np.max(np.abs(block - block.T)) < 1e-7 * np.max(np.abs(block))       # measured 3e-10
    # at zero wrench the whole 6 x 6 is symmetric; with a moment it is not
    free = solve(stack, THREE['rotations'], THREE['translations'], wrench=(0, 0, 0, 0, 0, 0),
                 tip_tolerance=1e-10, jacobian=True)
    c = free.jacobian.compliance
    assert np.max(np.abs(c - c.T)) < 1e-7 * np.max(np.abs(c))
    twisted = solve(stack, THREE['rotations'], THREE['translations'], wrench=(0, 0, 0, 0.002, 0.0, 0.003),
                    tip_tolerance=1e-10, jacobian=True)
    c = twisted.jacobian.compliance
    assert np.max(np.abs(c - c.T)) > 1e-3 * np.max(np.abs(c))


def test_stability_agrees_with_the_energy_test_on_a_bistable_set():
    # three equilibria at 180 deg under a small dead force: the reference's discretised second
    # variation decides each, the core's conjugate-point test must agree
    case = dict(tubes=BISTABLE, rotations=[0.0, 180 * DEG], translations=[0.0, 0.0],
                wrench=[0.0, 0.01, 0.0, 0, 0, 0])
    refs = nr.reference_solve(case['tubes'], case['rotations'], case['translations'], case['wrench'])
    assert len(refs) == 3
    stack = stack_of(case['tubes'])
    from ctr_model.mechanics.cosserat.solver import Inputs, find_point
    verdicts = []
    for ref in refs:
        # 40 elements: the eigenvalues agree with 200 to 1e-4 relative (+0.2857, -2.282, +0.2857)
        stable, _ = nr.energy_stability(case['tubes'], case['rotations'], case['translations'], ref,
                                        wrench=case['wrench'], elements=40)
        zero = (0.0, 0.0, 0.0)
        point = find_point(stack, 0, Inputs(tuple(case['rotations']), tuple(case['translations']),
                                            tuple(case['wrench'][:3]), zero, zero), ref.unknowns, None, 1e-9)
        assert point is not None
        assert point.stable == stable, ref.distal_twist
        verdicts.append(stable)
    assert verdicts == [True, False, True]


def test_a_bistable_sweep_snaps_where_the_exact_core_does():
    tubes = TubeSet(*(Tube(**{k: t[k] for k in FIELDS}) for t in BISTABLE))
    previous_e = previous_g = None
    snaps = []
    for deg in list(range(200, 240)) + list(range(160, 120, -1)):
        psi = deg * DEG
        e = solve(tubes, psi, samples=0, previous=previous_e)
        g = solve(tubes, psi, samples=0, previous=previous_g, wrench=(0, 0, 0, 0, 0, 1e-13))
        assert abs(e.distal_twist - g.distal_twist) < 1e-5, deg
        if g.snapped:
            snaps.append(deg)
        assert g.snapped == e.snapped, deg
        previous_e, previous_g = e, g
    assert snaps == [227, 133]


def test_cold_and_warm_solves_agree():
    stack = stack_of(THREE['tubes'])
    load = dict(wrench=THREE['wrench'], gravity=THREE['gravity'])
    cold = solve(stack, THREE['rotations'], THREE['translations'], **load)
    near = solve(stack, [r + 0.05 for r in THREE['rotations']], THREE['translations'], **load)
    back = solve(stack, THREE['rotations'], THREE['translations'], previous=near, **load)
    assert np.max(np.abs(back.positions - cold.positions)) < 1e-10
    assert abs(back.distal_twist - cold.distal_twist) < 1e-10


@pytest.mark.parametrize('call, message', [
    (lambda s: solve(s, (0, 0), (0, 0), model='in_plane', wrench=(1, 0, 0, 0, 0, 0)),
     "model: 'in_plane' holds the curvature planes of two unloaded tubes together"),
    (lambda s: solve(s, (0, 0), (0, 0), wrench=(1, 0, 0)), 'wrench: expected 6 numbers'),
    (lambda s: solve(s, (0, 0), (0, 0), wrench=(math.nan, 0, 0, 0, 0, 0)), 'wrench: must be finite'),
    (lambda s: solve(s, (0, 0), (0, 0), gravity=(0, 0)), 'gravity: expected 3 numbers'),
    (lambda s: solve(s, (0, 0, 0), (0, 0)),
     'rotation: expected 2 values (one per tube, outermost first), got 3'),
    (lambda s: solve(s, (0, 0), (0, 0.5)), 't1_translation: 0.5 m is outside the limits [-0.1, 0.1] m'),
])
def test_bad_input_is_one_line(call, message):
    stack = stack_of(RIG)
    with pytest.raises(TubeError) as err:
        call(stack)
    assert str(err.value).startswith(message)
    assert '\n' not in str(err.value)
