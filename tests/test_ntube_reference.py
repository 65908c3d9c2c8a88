"""The N-tube reference (tests/ntube_reference.py) held to facts, so it can be trusted as a reference.

Facts: the paper's two-tube rig (published twists, lambda, the arcs at 0 and 180 degrees, the odd
twist map), beam theory (small tip force and own weight), the elastica (elliptic integrals), the
torsionally rigid limit (gap ~ 1/G), symmetries (rotating every tube, Maxwell-Betti), the stability
thresholds of the two-tube theory (lambda = pi/2, and with a transmission), a bistable set, and a
separate discretisation of the energy that must agree with the shooting at second order. Every
assertion has its bound next to the value measured when it was written (this machine, numpy 2.4.6,
scipy 1.17.1).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.optimize import brentq
from scipy.special import ellipe, ellipeinc, ellipk, ellipkinc

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / 'benchmarks'))

import ntube_baseline as nb  # noqa: E402
import ntube_reference as nr  # noqa: E402

DEG = math.pi / 180.0


def _rig_tubes():
    """The paper's two tubes, as config/rig.yaml gives them (outer first)."""
    with open(HERE.parent / 'config' / 'rig.yaml') as f:
        tubes = yaml.safe_load(f)['/**']['ros__parameters']['tubes']
    # PyYAML reads 2.3e10 (no sign in the exponent) as a string: every field as a float
    return [{k: float(v) for k, v in tubes[name].items()} for name in ('outer', 'inner')]


RIG = _rig_tubes()


def tube(od, t, e, g, kappa, phi, curved, straight, transmission, rho=6450.0):
    return dict(outer_diameter=od, wall_thickness=t, youngs_modulus=e, shear_modulus=g, precurvature=kappa,
                precurvature_angle=phi, curved_length=curved, straight_length=straight,
                transmission_length=transmission, density=rho)


# Made-up superelastic NiTi tubes that nest (each OD below the bore of the one outside it: 1.80 < 2.00,
# 1.20 < 1.44, 0.70 < 0.90 mm), mixed curved lengths, one precurvature angle, a negative precurvature
# (turned by pi), transmissions on the inner three. Bending strains OD kappa / 2 stay below 0.8 %.
T1 = tube(2.40e-3, 0.20e-3, 68e9, 25e9, 4.0, 0.0, 0.06, 0.12, 0.0)
T2 = tube(1.80e-3, 0.18e-3, 72e9, 27e9, 8.0, 0.3, 0.09, 0.20, 0.35)
T3 = tube(1.20e-3, 0.15e-3, 65e9, 24e9, -12.0, 0.0, 0.05, 0.25, 0.50)
T4 = tube(0.70e-3, 0.12e-3, 75e9, 28e9, 20.0, -0.5, 0.04, 0.30, 0.60)
# ends e = 0.18 + d: tube 3 ends inside tube 2 (0.20 < 0.23), and the curved sections overlap partly.
THREE = dict(tubes=[T1, T2, T3], rotations=[0.2, 1.3, -0.7], translations=[0.0, 0.05, 0.02],
             wrench=[0.05, -0.08, 0.02, 0.0, 0.0, 0.0], gravity=[0.0, -9.81, 0.0])
FOUR = dict(tubes=[T1, T2, T3, T4], rotations=[0.2, 1.3, -0.7, 2.5], translations=[0.0, 0.05, 0.02, 0.09],
            wrench=[0.03, 0.02, -0.01, 0.0, 0.0, 0.0], gravity=None)


def stiffness(tubes):
    t = [nr.Tube.of(x) for x in tubes]
    return [x.ei for x in t], [x.gj for x in t]


def only(eqs):
    assert len(eqs) == 1, [e.distal_twist for e in eqs]
    return eqs[0]


def arc_tip(kappa, length):
    """Tip of a planar arc of curvature kappa about +x from the origin along z (bends towards -y)."""
    return np.array([0.0, -(1 - math.cos(kappa * length)) / kappa, math.sin(kappa * length) / kappa])


# Searches from a few of the default search's starts (``picks``: indices into nr.twist_starts' list, the
# rigid model's base moment with a grid of relative twists): three distinct starts, enough to show the
# equilibrium does not depend on the start. The whole default search (25 starts
# for three tubes, 33 for four) took about 15 s and 30 s; every start that converged (14 of 25, 7 of 33)
# reached the one equilibrium these starts reach, and its first start is among them, so the equilibrium
# returned is the same to the last bit (checked) and every value measured on it below is unchanged.
THREE_PICKS = [0, 7, 12]     # relative twists of tubes 2, 3: (0, 0), (pi/2, -pi/2), (-pi/2, -pi/2)
FOUR_PICKS = [0, 26, 32]     # of tubes 2, 3, 4: (0, 0, 0), (-pi/2, -pi/2, -pi/2), (0, 0, -pi)


@pytest.fixture(scope='module')
def three():
    return nr.reference_solve(**THREE, picks=THREE_PICKS)


@pytest.fixture(scope='module')
def four():
    return nr.reference_solve(**FOUR, picks=FOUR_PICKS)


# Where a test needs one equilibrium and not a search, it solves from the default search's first start
# only (picks=[0]: the rigid model's base moment, no relative twist). Every such solve here was checked
# against the whole default search (7 starts for two tubes, about 7x the time): the same single
# equilibrium, identical to the last bit (the search keeps the first start's root), so every value
# measured below is unchanged. Uniqueness at lambda < pi/2 is held by a search from three starts in
# test_paper_rig_is_stable, and the bistable set's three equilibria by the whole default search.

# --------------------------------------------------------------------- the paper's two-tube rig

def test_rig_lambda():
    (k1, k2), (g1, g2) = stiffness(RIG)
    big_k = k1 * k2 * RIG[0]['precurvature'] * RIG[1]['precurvature'] / (k1 + k2)
    lam = math.sqrt(big_k * (g1 + g2) / (g1 * g2)) * 0.2
    assert abs(lam - 0.9366) < 5e-5            # measured 0.936635: 3.5e-5 off; bound 5e-5


@pytest.mark.parametrize('inner_deg, twist_deg', [(90.0, 66.4169), (170.0, 163.2554), (180.0, 180.0)])
def test_rig_distal_twist(inner_deg, twist_deg):
    eq = only(nr.reference_solve(RIG, [0.0, inner_deg * DEG], [0.0, 0.0], picks=[0]))
    assert eq.tip_tube == 1                    # tie at d = 0: the innermost
    assert abs(eq.distal_twist / DEG - twist_deg) < 1e-4   # measured 2.1e-5, 6.8e-6, 0 deg; bound 1e-4
    assert eq.max_residual < 1e-10             # measured <= 2.8e-15 1/m; bound 1e-10


def test_rig_twist_map_is_odd_about_180():
    at90 = only(nr.reference_solve(RIG, [0.0, 90 * DEG], [0.0, 0.0], picks=[0]))
    at270 = only(nr.reference_solve(RIG, [0.0, 270 * DEG], [0.0, 0.0], picks=[0]))
    odd = (at90.distal_twist + at270.distal_twist) / DEG - 360.0
    assert abs(odd) < 1e-8                     # measured 1.1e-13 deg; bound 1e-8 deg


@pytest.mark.parametrize('inner_deg, sign', [(0.0, 1.0), (180.0, -1.0)])
def test_rig_circular_arcs(inner_deg, sign):
    (k1, k2), _ = stiffness(RIG)
    kappa = (k1 * RIG[0]['precurvature'] + sign * k2 * RIG[1]['precurvature']) / (k1 + k2)
    eq = only(nr.reference_solve(RIG, [0.0, inner_deg * DEG], [0.0, 0.0], picks=[0]))
    assert np.max(np.abs(eq.tip_position - arc_tip(kappa, 0.2))) < 1e-10    # measured 3.5e-14 m; bound 1e-10
    c, s = math.cos(kappa * 0.2), math.sin(kappa * 0.2)
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    assert np.max(np.abs(eq.tip_orientation - rx)) < 1e-10                  # measured 1.4e-13; bound 1e-10
    assert np.max(np.abs(eq.tube_twists)) < 1e-12                           # measured 7.6e-18 rad


def test_one_tube_bends_by_its_precurvature_angle_and_rotation():
    # u* = kappa (cos phi, sin phi, 0) turned by alpha: about +y (phi + alpha = pi/2) the arc bends to +x
    one = [dict(RIG[0], precurvature_angle=0.4)]
    eq = only(nr.reference_solve(one, [math.pi / 2 - 0.4], [0.0]))
    kappa, length = RIG[0]['precurvature'], 0.2
    want = [(1 - math.cos(kappa * length)) / kappa, 0.0, math.sin(kappa * length) / kappa]
    assert np.max(np.abs(eq.tip_position - want)) < 1e-10   # measured 3.4e-14 m; bound 1e-10
    assert eq.distal_twist == 0.0 and abs(eq.tube_twists[0]) < 1e-12   # one tube: no twist (measured 0)


# ------------------------------------------------------------------- beams and the elastica

STRAIGHT = [dict(RIG[0], precurvature=0.0), dict(RIG[1], precurvature=0.0)]


def test_small_tip_force_is_the_cantilever_formula():
    f = 1e-3                                    # N: deflection / L ~ 1e-4, nonlinear error ~ 1e-8
    ei = sum(stiffness(STRAIGHT)[0])
    eq = only(nr.reference_solve(STRAIGHT, [0.0, 0.3], [0.0, 0.0], wrench=[f, 0, 0, 0, 0, 0], picks=[0]))
    linear = f * 0.2 ** 3 / (3 * ei)
    assert abs(eq.tip_position[0] / linear - 1) < 1e-3   # measured 1.4e-8; bound 1e-3 relative
    assert abs(eq.tip_position[1]) < 1e-15               # measured 0; bound 1e-15 m


def test_own_weight_is_the_uniform_load_formula():
    # weight per length q = g sum rho_i A_i; deflection q L^4 / (8 EI) ~ 3e-4 m, nonlinear error ~ 1e-6
    tubes = [dict(t, density=6450.0) for t in STRAIGHT]
    q = 9.81 * sum(6450.0 * nr.Tube.of(t).area for t in tubes)
    ei = sum(stiffness(tubes)[0])
    eq = only(nr.reference_solve(tubes, [0.0, 0.0], [0.0, 0.0], gravity=[0.0, -9.81, 0.0], picks=[0]))
    linear = q * 0.2 ** 4 / (8 * ei)
    assert abs(-eq.tip_position[1] / linear - 1) < 1e-3  # measured 2.2e-6; bound 1e-3 relative
    # n(0) is the whole weight: measured exactly, bound 1e-13 relative
    assert np.allclose(eq.base_force, [0.0, -q * 0.2, 0.0], rtol=1e-13, atol=0)


def elastica_tip(load, ei, length):
    """Cantilever, dead end load perpendicular to the base tangent, by elliptic integrals.

    gamma = pi/2 + psi (psi the tangent's angle from the base axis towards the load) obeys the pendulum
    gamma'' = -lam^2 sin gamma, lam^2 = P/EI, with a turning point at the tip: sin(gamma/2) = k sin phi,
    k = sin(gamma_L/2), phi from phi0 = asin(1/(sqrt(2) k)) at the base to pi/2 at the tip, and
    lam L = K(k) - F(phi0, k). Along the load y_L = L - 2 (E(k) - E(phi0, k)) / lam, along the base
    axis z_L = 2 k cos(phi0) / lam.
    """
    lam = math.sqrt(load / ei)

    def gap(k):
        m = k * k
        return ellipk(m) - ellipkinc(math.asin(1 / (math.sqrt(2) * k)), m) - lam * length

    k = brentq(gap, 1 / math.sqrt(2) + 1e-15, 1 - 1e-15, xtol=1e-16, rtol=1e-15)
    m, phi0 = k * k, math.asin(1 / (math.sqrt(2) * k))
    return length - 2 * (ellipe(m) - ellipeinc(phi0, m)) / lam, 2 * k * math.cos(phi0) / lam


def test_large_tip_force_is_the_elastica():
    p = 5.0                                      # N: P L^2 / EI = 1.68
    ei = sum(stiffness(STRAIGHT)[0])
    y, z = elastica_tip(p, ei, 0.2)
    eq = only(nr.reference_solve(STRAIGHT, [0.0, 0.3], [0.0, 0.0], wrench=[p, 0, 0, 0, 0, 0], picks=[0]))
    assert np.max(np.abs(eq.tip_position - [y, 0.0, z])) < 1e-9   # measured 3.3e-14 m; bound 1e-9 m
    assert y > 0.09                              # large: 0.0909 m sideways, the tip tangent turned 41 deg


def test_pure_tip_moments():
    ei, gj = stiffness(STRAIGHT)
    mx = 0.05                                    # N m about x: a uniform arc of curvature mx / sum EI
    eq = only(nr.reference_solve(STRAIGHT, [0.0, 0.0], [0.0, 0.0], wrench=[0, 0, 0, mx, 0, 0], picks=[0]))
    assert np.max(np.abs(eq.tip_position - arc_tip(mx / sum(ei), 0.2))) < 1e-10   # measured 1.2e-16 m
    # a torque about the tangent twists the tip tube only (straight tubes do not couple in torsion),
    # along its length and its transmission: GJ_k u_kz = M_z, theta_k(L) - alpha_k = M_z (L + T_eff) / GJ_k
    tubes = [STRAIGHT[0], dict(STRAIGHT[1], transmission_length=0.3)]
    mz, d = 0.01, 0.02
    eq = only(nr.reference_solve(tubes, [0.0, 0.0], [0.0, d], wrench=[0, 0, 0, 0, 0, mz], picks=[0]))
    want = mz * (0.2 + d + (0.3 - d)) / gj[1]
    assert abs(eq.tube_twists[1] - want) < 1e-10 * want   # measured 0 relative; bound 1e-10 relative
    assert abs(eq.tube_twists[0]) < 1e-12                 # measured 1.3e-30 rad; bound 1e-12
    # flush ends (a tie at L): the innermost is the tip tube and takes the torque, the other stays free
    eq = only(nr.reference_solve(STRAIGHT, [0.0, 0.0], [0.0, 0.0], wrench=[0, 0, 0, 0, 0, mz], picks=[0]))
    assert eq.tip_tube == 1
    assert abs(eq.tube_twists[1] - mz * 0.2 / gj[1]) < 1e-10 * mz * 0.2 / gj[1]   # measured 4e-16 rel.
    assert abs(eq.tube_twists[0]) < 1e-12                                          # measured 1e-30 rad


# ------------------------------------------------------------------------ the rigid limit

def test_torsion_tends_to_rigid_like_one_over_g():
    wrench = [0.3, -0.2, 0.1, 0.0, 0.0, 0.0]    # out of plane: the torque about the tangent matters
    rot, tr = [0.0, 90 * DEG], [0.0, 0.0]
    rigid = only(nr.reference_solve(RIG, rot, tr, wrench=wrench, model='rigid'))
    gaps, start = [], None                      # the first G from the default search's first start
    for factor in (10.0, 100.0, 1000.0):
        tubes = [dict(t, shear_modulus=t['shear_modulus'] * factor) for t in RIG]
        eq = only(nr.reference_solve(tubes, rot, tr, wrench=wrench, starts=start, picks=[0]))
        start = [eq.unknowns * [1, 1, 0.1, 0.1]]            # next G: twist rates ~ 1/G
        gaps.append(float(np.linalg.norm(eq.tip_position - rigid.tip_position)))
    assert 9.0 < gaps[0] / gaps[1] < 11.0        # measured 9.92; bound 10 +- 1
    assert 9.5 < gaps[1] / gaps[2] < 10.5        # measured 9.99; bound 10 +- 0.5
    assert gaps[2] < 1e-5                        # measured 3.3e-6 m; bound 1e-5


def test_rigid_model_agrees_with_its_energy():
    # the rigid model's three base unknowns (its torque a reaction) against a discretisation that has no
    # torque unknown at all: the gap must shrink at second order
    wrench = [0.3, -0.2, 0.1, 0.0, 0.0, 0.0]
    rot, tr = [0.0, 90 * DEG], [0.0, 0.0]
    rigid = only(nr.reference_solve(RIG, rot, tr, wrench=wrench, model='rigid'))
    # 50 and 100 elements (100 and 200 when written: ratio 4.00, 1.2e-7 m at 200)
    errs = [np.linalg.norm(nr.discrete_equilibrium(RIG, rot, tr, rigid, wrench=wrench, elements=m)
                           .tip_position - rigid.tip_position) for m in (50, 100)]
    assert 3.6 < errs[0] / errs[1] < 4.4         # measured 4.00004; bound 4 +- 0.4 (second order)
    assert errs[1] < 1e-6                        # measured 4.8e-7 m at 100 elements; bound 1e-6


# ------------------------------------------------------------------------------- symmetries

def test_rotating_every_tube_turns_the_shape():
    gamma = 0.7
    cfg = dict(THREE, wrench=None, gravity=None)
    # a from the default search's first start only (the whole search, 25 starts and 18 s: 10 reached
    # this one equilibrium and none another; the same a to the last bit)
    a = only(nr.reference_solve(**cfg, picks=[0]))
    cfg_b = dict(cfg, rotations=np.array(cfg['rotations']) + gamma)
    b = only(nr.reference_solve(**cfg_b, starts=[np.zeros(5)]))    # a start of its own, not a's
    rz = nr.rot_z(gamma)
    assert np.max(np.abs(b.positions - a.positions @ rz.T)) < 1e-10            # measured 7e-15 m
    assert np.max(np.abs(b.rotations - rz @ a.rotations)) < 1e-10              # measured 6e-14; bound 1e-10
    assert np.max(np.abs(b.tip_material_orientation - rz @ a.tip_material_orientation)) < 1e-10   # 7e-16
    assert np.max(np.abs(b.tube_twists - a.tube_twists)) < 1e-10               # measured 3e-15 rad


def compliance(tubes, rot, tr, force, gravity=None, eq0=None, step=1e-3):
    """dp(L)/dF by central differences (m/N), each solve started from the equilibrium at ``force``."""
    if eq0 is None:
        eq0 = only(nr.reference_solve(tubes, rot, tr, wrench=[*force, 0, 0, 0], gravity=gravity, picks=[0]))
    c = np.zeros((3, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = step
        tips = [only(nr.reference_solve(tubes, rot, tr, wrench=[*(force + sign * d), 0, 0, 0],
                                        gravity=gravity, starts=[eq0.unknowns])).tip_position
                for sign in (1.0, -1.0)]
        c[:, j] = (tips[0] - tips[1]) / (2 * step)
    return c


def test_maxwell_betti_small_load():
    c = compliance(RIG, [0.0, 90 * DEG], [0.0, 0.0], np.array([0.01, -0.02, 0.005]))
    assert np.max(np.abs(c - c.T)) < 1e-5 * np.max(np.abs(c))   # measured 1.1e-8 relative; bound 1e-5
    assert np.max(np.abs(c - np.diag(np.diag(c)))) > 1e-2 * np.max(np.abs(c))   # coupled: measured 0.38


def test_maxwell_betti_three_tubes_with_gravity(three):
    c = compliance(THREE['tubes'], THREE['rotations'], THREE['translations'], np.array(THREE['wrench'][:3]),
                   gravity=THREE['gravity'], eq0=three[0])
    assert np.max(np.abs(c - c.T)) < 1e-5 * np.max(np.abs(c))   # measured 3.7e-8 relative; bound 1e-5


# ----------------------------------------------------------------------------- stability
# The energy test's eigenvalue converges as the elements shrink; where only its sign and a margin matter
# it is taken on 50 elements (200 when written), each measured value here given at both: they differ by
# under 1 % and the margins are unchanged.

BISTABLE = [dict(RIG[0], precurvature=10.0), dict(RIG[1], precurvature=10.0)]


def test_bistable_set_has_three_equilibria_and_the_middle_is_unstable():
    rot, tr = [0.0, math.pi], [0.0, 0.0]
    eqs = nr.reference_solve(BISTABLE, rot, tr)
    assert len(eqs) == 3
    twists = [e.distal_twist / DEG for e in eqs]
    assert abs(twists[1] - 180.0) < 1e-9                    # measured 0; bound 1e-9 deg
    assert abs(twists[0] + twists[2] - 360.0) < 1e-8        # the snapped pair is symmetric; measured 6e-14
    assert abs(twists[0] - 41.7093) < 1e-3                  # 41.70929 deg when written; bound 1e-3
    assert max(e.max_residual for e in eqs) < 1e-10         # measured 2.8e-14 1/m
    stab = [nr.energy_stability(BISTABLE, rot, tr, e, elements=50) for e in eqs]
    assert [s[0] for s in stab] == [True, False, True]
    # measured +0.28605, -2.2837, +0.28605 (50 elements); +0.28602, -2.2846, +0.28602 (200)
    assert stab[1][1] < -1.0 and stab[0][1] > 0.1 and stab[2][1] > 0.1


def kappa_for_lambda(lam, length=0.2):
    """Equal precurvatures giving lambda = sqrt(c) L, c = K (g1 + g2) / (g1 g2), for the rig's sections."""
    (k1, k2), (g1, g2) = stiffness(RIG)
    return math.sqrt(lam ** 2 / length ** 2 * (k1 + k2) * g1 * g2 / (k1 * k2 * (g1 + g2)))


@pytest.mark.parametrize('factor, stable', [(0.95, True), (1.05, False)])
def test_energy_test_finds_lambda_pi_over_2(factor, stable):
    kappa = kappa_for_lambda(factor * math.pi / 2)
    tubes = [dict(t, precurvature=kappa) for t in RIG]
    rot, tr = [0.0, math.pi], [0.0, 0.0]
    eq = only(nr.reference_solve(tubes, rot, tr, starts=[np.zeros(4)]))   # the coplanar one
    assert abs(eq.distal_twist - math.pi) < 1e-12            # measured ~3e-16 rad
    ok, smallest = nr.energy_stability(tubes, rot, tr, eq, elements=50)
    # measured +0.1077 (0.95), -0.1224 (1.05) on 50 elements; +0.1076, -0.1226 on 200
    assert ok is stable and abs(smallest) > 0.05


@pytest.mark.parametrize('factor, stable', [(0.9, True), (1.1, False)])
def test_energy_test_finds_the_transmission_threshold(factor, stable):
    # with the inner tube's transmission Lt2 (outer rigid), tau = Lt2 g1 / (g1 + g2); the coplanar
    # equilibrium is stable iff cos(lambda) - tau sqrt(c) sin(lambda) > 0 (the two-tube linear criterion)
    lam = 1.2
    kappa = kappa_for_lambda(lam)
    _, (g1, g2) = stiffness(RIG)
    sqrt_c = lam / 0.2
    lt_star = math.cos(lam) / (sqrt_c * math.sin(lam)) * (g1 + g2) / g1
    tubes = [dict(RIG[0], precurvature=kappa),
             dict(RIG[1], precurvature=kappa, transmission_length=factor * lt_star)]
    rot, tr = [0.0, math.pi], [0.0, 0.0]
    eq = only(nr.reference_solve(tubes, rot, tr, starts=[np.zeros(4)]))
    ok, smallest = nr.energy_stability(tubes, rot, tr, eq, elements=50)
    # measured +0.04368 (0.9), -0.04184 (1.1) on 50 elements; +0.04361, -0.04191 on 200
    assert ok is stable and abs(smallest) > 0.02


def test_paper_rig_is_stable():
    rot, tr = [0.0, 170 * DEG], [0.0, 0.0]
    # unique: the default search's starts with relative twists 0, +pi and -pi (picks 0, 5, 6; the
    # extremes of its grid) all reach the one equilibrium (the whole search: 7 of 7 starts, 1.8 s)
    eq = only(nr.reference_solve(RIG, rot, tr, picks=[0, 5, 6]))
    assert eq.found_from == 3 and eq.start_spread < 1e-10   # measured 3 of 3, 8.4e-17 m
    ok, smallest = nr.energy_stability(RIG, rot, tr, eq, elements=50)
    # lambda = 0.94 < pi/2: unique and stable; measured 0.5811 on 50 elements and on 200 (the 0.73 noted
    # when written is not what the energy test gives now: 0.58106 on 200 elements)
    assert ok and smallest > 0.1


def test_energy_refuses_a_dead_moment():
    eq = only(nr.reference_solve(STRAIGHT, [0.0, 0.0], [0.0, 0.0], wrench=[0, 0, 0, 0.01, 0, 0], picks=[0]))
    with pytest.raises(ValueError, match='M = 0'):
        nr.energy_stability(STRAIGHT, [0.0, 0.0], [0.0, 0.0], eq, wrench=[0, 0, 0, 0.01, 0, 0])


# ------------------------------------------------------ the energy's own discretisation, checked

def test_energy_gradient_and_hessian_are_consistent(three):
    problem = nr.Problem(**THREE)
    rod = nr.DiscreteRod(problem, 'torsion', elements=30)
    q = rod.initial(three[0]) + 0.01 * np.random.default_rng(1).standard_normal(rod.size)
    g = rod.gradient(q)[0]
    fd = np.empty_like(g)
    for k in range(q.size):
        e = np.zeros_like(q)
        e[k] = 1e-6
        fd[k] = (rod.energy(q + e)[0] - rod.energy(q - e)[0]) / 2e-6
    assert np.max(np.abs(fd - g)) < 1e-7 * np.max(np.abs(g))    # measured 5.7e-11 relative; bound 1e-7
    scale = 1 / np.sqrt(rod.metric())
    h = scale[:, None] * rod.hessian(q) * scale[None, :]
    assert np.max(np.abs(h - h.T)) < 1e-12 * np.max(np.abs(h))  # measured 1.1e-16; bound 1e-12
    # the right Jacobian of exp: d exp(phi) = exp(phi) [Jr(phi) d phi]x
    phi, dphi = np.array([[0.3, -0.2, 0.0]]), np.array([0.0, 1.0, 0.0])
    e0, jr = nr._exp_and_jr(phi)
    ep, _ = nr._exp_and_jr(phi + 1e-7 * dphi)
    em, _ = nr._exp_and_jr(phi - 1e-7 * dphi)
    # measured 3.1e-10; bound 1e-8
    assert np.max(np.abs((ep - em)[0] / 2e-7 - e0[0] @ nr._hat(jr[0] @ dphi))) < 1e-8


def test_energy_discretisation_converges_to_the_shooting(three):
    # gravity, a tip force, transmissions, ends passing each other: the shooting equations against the
    # stationarity of a separately discretised energy, at second order in the element length
    # 30, 60 and 120 elements asked for (32, 63 and 123 made: the nodes include every tube end and
    # curved-section start); 50, 100, 200 when written (54, 104, 204 made): ratios 3.65, 3.80 (tip) and
    # 3.69, 3.79 (twists), 2.3e-7 m and 2.8e-6 rad at 200
    eq = three[0]
    errs, twists = [], []
    for m in (30, 60, 120):
        disc = nr.discrete_equilibrium(THREE['tubes'], THREE['rotations'], THREE['translations'], eq,
                                       THREE['wrench'], THREE['gravity'], elements=m)
        assert disc.gradient_norm < 1e-12       # measured <= 2.0e-15; bound 1e-12
        errs.append(np.linalg.norm(disc.tip_position - eq.tip_position))
        twists.append(np.max(np.abs(disc.tube_twists - eq.tube_twists)))
    assert 3.4 < errs[0] / errs[1] < 4.6 and 3.4 < errs[1] / errs[2] < 4.6   # measured 3.94, 3.77; 4 +- 0.6
    assert 3.4 < twists[0] / twists[1] < 4.6 and 3.4 < twists[1] / twists[2] < 4.6   # measured 3.93, 3.79
    assert errs[2] < 1e-6 and twists[2] < 1e-5    # measured 6.3e-7 m, 7.7e-6 rad (123 elements); same bounds
    assert disc.smallest_eigenvalue > 0.1         # stable; measured 0.254; bound 0.1


# -------------------------------------------------------------------------- three and four tubes

def _check_many(eqs, cfg):
    assert len(eqs) >= 1
    problem = nr.Problem(**cfg)
    for eq in eqs:
        assert eq.max_residual < 1e-10                       # measured 6.0e-14 (3 tubes), 4.1e-15 (4 tubes)
        # the full tip moment balance, z included (a consequence of the torsion equations)
        r = eq.bishop[-1]
        y_tip = eq.state_at(eq.length)
        assert np.max(np.abs(r.T @ (y_tip[12:15] - problem.moment))) < 1e-10 * problem.ei.sum()   # 5.7e-15
        assert eq.tip_tube == int(np.argmax(problem.ends))
    return problem


def _independent_of_start(eq, cfg, rng):
    # the search from the picked default starts: every start, polished on its own, reached the same tip
    assert eq.found_from >= 3                  # measured 3 of the 3 picked starts (3 tubes and 4 tubes)
    assert eq.start_spread < 1e-10             # measured 4.1e-16 m (3), 3.3e-16 m (4); bound 1e-10
    # and two starts of the test's own: zero moment and twist, and the solution's unknowns +-30 %
    n = len(cfg['tubes'])
    for start in (np.zeros(n + 2), eq.unknowns * (1 + 0.3 * rng.standard_normal(n + 2))):
        again = nr.reference_solve(**cfg, starts=[start])
        near = min(again, key=lambda e: np.linalg.norm(e.tip_position - eq.tip_position))
        assert np.max(np.abs(near.tip_position - eq.tip_position)) < 1e-10   # measured <= 3.4e-16 m
        assert np.max(np.abs(near.tube_twists - eq.tube_twists)) < 1e-9    # measured <= 2.1e-14 rad


def test_three_tubes(three):
    _check_many(three, THREE)
    eq = three[0]
    _independent_of_start(eq, THREE, np.random.default_rng(3))
    tight = min(nr.reference_solve(**THREE, rtol=1e-12, atol=1e-14, starts=[eq.unknowns]),
                key=lambda e: np.linalg.norm(e.tip_position - eq.tip_position))
    # rtol 1e-12 against 1e-11: measured 5.3e-16 m; bound 1e-9
    assert np.max(np.abs(tight.tip_position - eq.tip_position)) < 1e-9


def test_four_tubes(four):
    _check_many(four, FOUR)
    _independent_of_start(four[0], FOUR, np.random.default_rng(4))


# ------------------------------------------------------------------------------ outputs

def test_outputs_follow_the_conventions(three):
    cfg = THREE
    problem = nr.Problem(**cfg)
    eq = three[0]
    ends = problem.ends
    s = np.sort(np.concatenate([np.linspace(0, problem.length, 2001), problem.cuts]))   # every kink
    eq_s = nr.reference_solve(**cfg, starts=[eq.unknowns], samples=s)[0]
    pos, rot = eq_s.positions, eq_s.rotations
    assert np.allclose(pos[-1], eq.tip_position, rtol=0, atol=1e-12)                       # measured 0
    # frames are rotations; the centerline frame's z is the tangent dp/ds
    assert np.max(np.abs(np.einsum('nji,njk->nik', rot, rot) - np.eye(3))) < 1e-9          # 1.2e-13
    mid = 0.5 * (s[1:] + s[:-1])
    keep = np.diff(s) > 5e-5                                # steps of 1.15e-4 m, not the near-duplicates
    tangent_fd = np.diff(pos, axis=0)[keep] / np.diff(s)[keep, None]
    tangent_mid = np.array([eq.state_at(x)[3:12].reshape(3, 3)[:, 2] for x in mid[keep]])
    assert np.max(np.abs(tangent_fd - tangent_mid)) < 1e-6    # measured 4.0e-8 (midpoint rule); bound 1e-6
    # centerline frame: R Rz(theta_1) up to e_1, then R Rz(theta_1(e_1)) carried on without twist
    j1 = int(np.searchsorted(s, ends[0]))
    theta1_end = eq_s.angles[j1, 0]
    beyond = s > ends[0] + 1e-9
    assert np.all(np.isnan(eq_s.angles[beyond, 0]))
    assert np.max(np.abs(rot[beyond] - eq_s.bishop[beyond] @ nr.rot_z(theta1_end))) < 1e-12   # measured 0
    assert np.max(np.abs(eq.tip_orientation - eq.bishop[-1] @ nr.rot_z(theta1_end))) < 1e-10   # measured 0
    k = eq.tip_tube
    assert np.max(np.abs(eq.tip_material_orientation - eq.bishop[-1] @ nr.rot_z(eq_s.angles[-1, k]))) < 1e-10
    assert np.allclose(eq.tip_tangent, eq.tip_orientation[:, 2], atol=1e-14)   # measured 0
    # twists: theta_i(e_i) - alpha_i; transmission: theta_i(0) = alpha_i + T_eff u_iz(0)
    for i in range(problem.n):
        ji = int(np.searchsorted(s, ends[i]))
        assert abs(eq_s.angles[ji, i] - problem.alpha[i] - eq.tube_twists[i]) < 1e-12                # 0
        transmitted = problem.alpha[i] + problem.t_eff[i] * eq.unknowns[2 + i]
        assert abs(eq_s.angles[0, i] - transmitted) < 1e-14                      # measured 1.1e-16
    # the innermost tube ends at 0.20 m, beyond e_1 = 0.18 m: theta_3(e_1) - theta_1(e_1)
    assert abs(eq.distal_twist - (eq_s.angles[j1, 2] - theta1_end)) < 1e-12   # measured 0
    # base loads: n(0) = F + total weight, m(0) = M + p(L) x F + int p x f ds (trapezoid on 2000+ steps)
    weight = np.array(cfg['gravity']) * float(problem.line_mass @ ends)
    assert np.allclose(eq.base_force, problem.force + weight, rtol=1e-14, atol=1e-15)   # measured 7e-18 N
    f_mid = np.array([np.array(cfg['gravity']) * float(problem.line_mass @ (x < ends)) for x in mid])
    chord_mid = 0.5 * (pos[1:] + pos[:-1])
    moment = problem.moment + np.cross(eq.tip_position, problem.force)
    moment += np.sum(np.cross(chord_mid, f_mid) * np.diff(s)[:, None], axis=0)
    # midpoint rule on 2000 steps: measured 2.7e-9 relative; bound 1e-6
    assert np.max(np.abs(eq.base_moment - moment)) < 1e-6 * np.max(np.abs(eq.base_moment))


def test_innermost_ending_first_gives_its_own_end():
    # inner tube retracted 50 mm: the distal twist is theta_2(e_2) - theta_1(e_1); without load the outer
    # tube does not twist beyond e_2 (alone, its torsion equation has no source), so it is the overlap's
    eq = only(nr.reference_solve(RIG, [0.0, 90 * DEG], [0.0, -0.05], samples=[0.15, 0.2], picks=[0]))
    assert eq.tip_tube == 0
    assert abs(eq.distal_twist - (eq.angles[0, 1] - eq.angles[0, 0])) < 1e-12   # measured 0
    assert abs(eq.distal_twist - (eq.angles[0, 1] - eq.angles[1, 0])) < 1e-12   # measured 0 (76.16 deg)


def test_bad_configurations_are_refused():
    with pytest.raises(ValueError, match='base plate'):
        nr.reference_solve(RIG, [0.0, 0.0], [0.0, -0.25])
    with pytest.raises(ValueError, match='density'):
        nr.reference_solve(RIG, [0.0, 0.0], [0.0, 0.0], gravity=[0, 0, -9.81])
    with pytest.raises(ValueError, match='rotations'):
        nr.reference_solve(RIG, [0.0], [0.0, 0.0])


# ------------------------------------------------------------------------------ the baseline

def test_baseline_agrees_with_the_reference(three):
    eq = three[0]
    cold = nb.baseline_solve(**THREE)
    assert cold.success
    assert np.max(np.abs(cold.tip_position - eq.tip_position)) < 1e-7    # measured 8.8e-14 m at rtol 1e-8
    assert np.max(np.abs(cold.tube_twists - eq.tube_twists)) < 1e-6      # measured 9.7e-12 rad; bound 1e-6
    assert cold.centerline.shape == (101, 3)
    assert np.allclose(cold.centerline[-1], cold.tip_position, atol=1e-12)
    rot = np.array(THREE['rotations'])
    rot[-1] += 0.5 * DEG
    warm = nb.baseline_solve(**dict(THREE, rotations=rot), start=cold)
    ref = only(nr.reference_solve(**dict(THREE, rotations=rot), starts=[eq.unknowns]))
    assert warm.success and np.max(np.abs(warm.tip_position - ref.tip_position)) < 1e-7   # measured 7e-15 m
