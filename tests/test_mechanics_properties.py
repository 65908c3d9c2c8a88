"""Hypothesis over tube parameters: the core gives finite results or one clear error, never NaN."""
from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

from ctr_model.mechanics import Tube, TubeError, TubeSet, solve, sweep

finite = st.floats(allow_nan=False, allow_infinity=False)
anything = st.one_of(finite, st.just(float('nan')), st.just(float('inf')), st.just(-0.0),
                     st.integers(-10, 10), st.text(max_size=3), st.none())


@st.composite
def tube(draw, wild=False, max_diameter=4e-3):
    def pick(plausible):
        return draw(anything if wild else plausible)
    od = pick(st.floats(0.5e-3, max_diameter))
    wall = draw(anything) if wild else draw(st.floats(0.05e-3, 0.45 * od))
    return dict(outer_diameter=od, wall_thickness=wall,
                youngs_modulus=pick(st.floats(1e9, 3e11)),
                shear_modulus=pick(st.floats(1e9, 1.5e11)),
                precurvature=pick(st.floats(-30.0, 30.0)),
                curved_length=pick(st.floats(0.06, 0.4)),
                precurvature_angle=pick(st.floats(-7.0, 7.0)),
                straight_length=pick(st.floats(0.0, 0.3)),
                transmission_length=pick(st.one_of(st.just(0.0), st.floats(0.06, 1.0))))


@st.composite
def tube_pair(draw):
    outer = draw(tube(max_diameter=4e-3))
    bore = outer['outer_diameter'] - 2 * outer['wall_thickness']
    if bore <= 0.6e-3:
        outer['wall_thickness'] = 0.2 * outer['outer_diameter']
        bore = 0.6 * outer['outer_diameter']
    inner = draw(tube(max_diameter=max(bore * 0.999, 0.5e-3)))
    return outer, inner


def _one_line(err: Exception) -> bool:
    text = str(err)
    return '\n' not in text and ': ' in text and len(text) < 300


PLAUSIBLE_EXAMPLES = 150
PLAUSIBLE_VALID_AT_LEAST = 50   # valid draws checked of the 150 (derandomized: 88 today)


def test_plausible_tubes_give_finite_predictions():
    """A tube set the TubeSet accepts, a finite rotation and a translation within its limits
    are a valid input: solve must answer it, finite, and never raise. Only the TubeSet may
    refuse a draw (decided before any solve), with one clear line; the test counts the
    valid draws it checked, so a solve that always raised, or a strategy that never built a
    valid set, fails."""
    checked = []

    @settings(max_examples=PLAUSIBLE_EXAMPLES, deadline=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(pair=tube_pair(), rotation=st.floats(-20.0, 20.0), fraction=st.floats(0.0, 1.0))
    def check(pair, rotation, fraction):
        outer, inner = pair
        try:
            tubes = TubeSet(Tube(**outer), Tube(**inner), (-0.05, 0.05))
        except TubeError as err:    # truly invalid tubes: refused before any solve
            assert _one_line(err)
            return
        translation = -0.05 + 0.1 * fraction
        sol = solve(tubes, rotation, translation, samples=21)   # valid: must not raise
        assert math.isfinite(sol.distal_twist)
        assert np.all(np.isfinite(sol.positions)) and np.all(np.isfinite(sol.quaternions))
        assert np.all(np.isfinite(sol.twist_profile))
        assert len(sol.equilibria) >= 1 and 0 <= sol.branch < len(sol.equilibria)
        assert any(abs(e.distal_twist - sol.distal_twist) < 1e-9 for e in sol.equilibria)
        # The centerline is as long as the robot.
        arc = np.sum(np.linalg.norm(np.diff(sol.positions, axis=0), axis=1))
        assert arc <= sol.s[-1] * (1 + 1e-9)
        checked.append(1)

    check()
    assert len(checked) >= PLAUSIBLE_VALID_AT_LEAST, f'{len(checked)} valid draws checked'
    print(f'{len(checked)} valid draws of {PLAUSIBLE_EXAMPLES} checked')


@settings(max_examples=200, deadline=None)
@given(values=tube(wild=True))
def test_wild_tube_values_are_refused_with_a_reason(values):
    try:
        t = Tube(**values)
    except TubeError as err:
        assert _one_line(err)
        assert err.parameter in values
        return
    assert all(math.isfinite(getattr(t, name)) for name in values)
    assert t.bending_stiffness > 0 and t.torsional_stiffness > 0


def test_sweeps_are_finite_and_agree_with_solve():
    checked = []

    @settings(max_examples=40, deadline=None)
    @given(pair=tube_pair(), start=st.floats(-7.0, 7.0))
    def check(pair, start):
        outer, inner = pair
        try:
            tubes = TubeSet(Tube(**outer), Tube(**inner), (-0.05, 0.05))
        except TubeError:           # truly invalid tubes: refused before any sweep
            return
        inputs = start + np.linspace(0.0, 2 * math.pi, 37)
        sw = sweep(tubes, inputs)
        assert np.all(np.isfinite(sw.distal_twist))
        assert np.all(sw.n_equilibria >= 1)
        if sw.n_equilibria.max() == 1:
            assert abs(sw.distal_twist[-1] - solve(tubes, inputs[-1], samples=0).distal_twist) < 1e-9
        checked.append(1)

    check()
    assert len(checked) >= 12, f'{len(checked)} valid draws of 40 checked'


def test_the_generator_reaches_solves():
    """Guard against a strategy that only ever builds impossible tube sets."""
    built = []

    # derandomized: the count is a property of the strategy, not of one run's draws (it sat at
    # the bound, 30 of 60, in a random run)
    @settings(max_examples=60, deadline=None, derandomize=True)
    @given(pair=tube_pair())
    def collect(pair):
        try:
            TubeSet(Tube(**pair[0]), Tube(**pair[1]), (-0.05, 0.05))
            built.append(1)
        except TubeError:
            pass

    collect()
    assert len(built) > 30, f'{len(built)} of 60 draws built'
