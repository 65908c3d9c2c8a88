"""The reading model (ctr_model.reading: model, fit): what the disk reads, from the
elastic twist and its history. Properties of the operators, the exact inverses, fitting, and
predictions of the simulated rig on protocols the fit did not see."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import errors_deg
from ctr_model.mechanics import TubeError, overlap, sweep
from ctr_model.mechanics.two_tube.twist import twist_state
from ctr_model.reading import (SCALINGS, MomentContact, ReadingModel, ReadingState, advance,
                               elastic_for_reading, fit_moment_friction, fit_prandtl_ishlinskii,
                               fit_with_shear_modulus_scale, reading_slope, readings_along,
                               relaxed_state)
from ctr_rig_driver.sim.actuators import Disk
from ctr_rig_driver.sim.hysteresis import PrandtlIshlinskii, StickSlip
from ctr_rig_driver.sim.parameters import PlantParameters
from ctr_rig_driver.sim.plant import RigPlant, sweep_readings, up_down_sweep

DEG = math.pi / 180.0
MINOR_TURNS = (0, 180, 90, 270, 150, 210, 170, 190, 176, 184, 180, 360, 0)


def legs(turning_points_deg) -> np.ndarray:
    """Inputs (rad) through the turning points (deg) in 1 degree steps, each point once."""
    out = [turning_points_deg[0]]
    for a, b in zip(turning_points_deg[:-1], turning_points_deg[1:]):
        step = 1 if b > a else -1
        out += list(range(a + step, b + step, step))
    return np.radians(np.asarray(out, dtype=float))


def random_walk(seed: int, reversals: int = 20) -> list[int]:
    """Turning points (deg) of a seeded walk in [0, 360]: reversal amplitudes 2..90 deg."""
    rng = np.random.default_rng(seed)
    points, direction = [0], 1
    for _ in range(reversals):
        amplitude = int(rng.integers(2, 91))
        target = points[-1] + direction * amplitude
        if not 0 <= target <= 360:
            direction = -direction
            target = points[-1] + direction * amplitude
        points.append(min(max(target, 0), 360))
        direction = -direction
    return points


PAPER = np.tile(up_down_sweep(), 3)     # 0 -> 360 -> 0 deg, 1 deg steps, 3 repetitions
MINOR = legs(MINOR_TURNS)
RANDOM = legs(random_walk(7))


def plant_readings(inputs, seed, translation=None, **params):
    # The plant is rate-independent: fast actuators give the same readings in fewer steps.
    plant = RigPlant(PlantParameters(seed=seed, rotation_rate=1000.0, translation_rate=1.0, **params))
    return sweep_readings(plant, inputs, translation=translation)


def test_the_fast_indexer_reads_what_the_default_one_does():
    inputs = MINOR[170:260]  # a reversal at 180 and at 90 deg
    assert np.array_equal(plant_readings(inputs, 1),
                          sweep_readings(RigPlant(PlantParameters(seed=1)), inputs))


def predict(model, path):
    return readings_along(model, relaxed_state(model, path[0]), path)[0]


def plant_like_pi(width=13.0 * DEG, n=8) -> ReadingModel:
    """The plant's operator as a ReadingModel: thresholds r_max i / n, equal weights."""
    r_max = width * n / (n + 1)
    return ReadingModel('prandtl_ishlinskii', tuple(r_max * np.arange(1, n + 1) / n), (1.0 / n,) * n)


@pytest.fixture(scope='module')
def contact(tubes):
    return MomentContact.from_tubes(tubes)


@pytest.fixture(scope='module')
def elastic(tubes):
    return {name: sweep(tubes, inputs).distal_twist
            for name, inputs in (('paper', PAPER), ('minor', MINOR), ('random', RANDOM))}


@pytest.fixture(scope='module')
def rig(elastic):
    """Disk readings of the default simulated rig: the paper run on seed 0, the others on seed 1."""
    return {'paper': plant_readings(PAPER, 0), 'minor': plant_readings(MINOR, 1),
            'random': plant_readings(RANDOM, 1)}


@pytest.fixture(scope='module')
def paper_fit(elastic, rig):
    return fit_prandtl_ishlinskii(elastic['paper'], rig['paper'])


def moment_models(contact):
    r = tuple(np.radians([2.0, 5.0, 9.0, 12.0]))
    w = (0.3, 0.3, 0.2, 0.2)
    return [ReadingModel('moment_friction', r, w, 0.0, ('moment',) * 4, contact),
            ReadingModel('moment_friction', r, w, 0.05, ('moment_compliance', 'moment',
                                                         'constant', 'moment_compliance'), contact)]


def random_path(rng, n=400, start=0.0):
    """A random elastic path (rad) with reversals of all sizes, 0.01 to 40 deg per step."""
    steps = rng.choice([-1.0, 1.0], n) * np.exp(rng.uniform(np.log(0.01), np.log(40.0), n)) * DEG
    return start + np.cumsum(steps)


# --------------------------------------------------------------------------- the operators

def test_none_is_the_identity_exactly():
    model = ReadingModel()
    path = random_path(np.random.default_rng(0))
    readings, final = readings_along(model, relaxed_state(model, 0.0), path)
    assert np.array_equal(readings, path)
    assert final == ReadingState(path[-1], path[-1], ())
    state = advance(model, final, 1.234)
    assert state.reading == 1.234
    assert elastic_for_reading(model, state, 0.5) == 0.5
    assert reading_slope(model, state, -1) == 1.0


@pytest.mark.parametrize('model', [
    ReadingModel('prandtl_ishlinskii', (), (), 1.0),                       # only the linear term
    plant_like_pi(width=0.0),                                              # width 0: thresholds 0
    ReadingModel('prandtl_ishlinskii', (0.0, 0.0), (0.25, 0.75), 0.0),
], ids=['linear', 'plant width 0', 'zero thresholds'])
def test_width_zero_is_the_identity_exactly(model):
    path = random_path(np.random.default_rng(1))
    readings, final = readings_along(model, relaxed_state(model, path[0]), path)
    assert np.array_equal(readings, path)
    assert final.reading == path[-1]
    assert advance(model, final, 0.3).reading == 0.3


def test_reproduces_the_plants_prandtl_ishlinskii_operator():
    rng = np.random.default_rng(2)
    model = plant_like_pi()
    plant = PrandtlIshlinskii(13.0 * DEG, 8, initial=0.1)
    path = random_path(rng, 2000, start=0.1)
    expected = np.array([plant.update(x) for x in path])
    readings, final = readings_along(model, relaxed_state(model, 0.1), path)
    assert np.max(np.abs(readings - expected)) <= 1e-12
    assert np.max(np.abs(np.asarray(final.plays) - plant._plays)) == 0.0
    # and step by step
    state = relaxed_state(model, 0.1)
    for x, y in zip(path[:200], expected[:200]):
        state = advance(model, state, x)
        assert abs(state.reading - y) <= 1e-12


@pytest.mark.parametrize('which', ['pi', 'moment', 'mixed'])
def test_rate_independent_any_subdivision_of_a_monotone_move(contact, which):
    model = {'pi': plant_like_pi(), 'moment': moment_models(contact)[0],
             'mixed': moment_models(contact)[1]}[which]
    rng = np.random.default_rng(3)
    state = readings_along(model, relaxed_state(model, 0.0), random_path(rng, 50, 3.0))[1]
    for end in (state.elastic_twist + 0.7, state.elastic_twist - 1.3, state.elastic_twist + 0.01):
        once = advance(model, state, end)
        for pieces in (2, 7, 100):
            fine = np.linspace(state.elastic_twist, end, pieces + 1)[1:]
            stepped = state
            for x in fine:
                stepped = advance(model, stepped, x)
            assert stepped.reading == pytest.approx(once.reading, abs=1e-15)
            assert np.max(np.abs(np.subtract(stepped.plays, once.plays))) <= 1e-15
            _, along = readings_along(model, state, fine)
            assert along == stepped  # readings_along is advance, sample by sample


@pytest.mark.parametrize('which', ['pi', 'moment'])
def test_minor_loops_close_with_return_point_memory_and_wiping_out(contact, which):
    model = plant_like_pi() if which == 'pi' else moment_models(contact)[1]
    state = relaxed_state(model, 0.0)

    def go(state, *points_deg):
        for p in points_deg:
            state = advance(model, state, math.radians(p))
        return state

    top = go(state, 200)                            # a reversal point
    low = go(top, 150)                              # and the next one
    loop = go(low, 153)                             # a 3 degree minor loop ...
    back = go(loop, 150)
    assert back == low                              # ... closes on the state at its reversal point
    assert loop.reading - low.reading < math.radians(3.0)  # unsaturated: the reading lagged
    assert go(low, 153, 150, 200) == top            # back at the outer reversal point: its state
    # wiping out: the minor loop leaves no trace once the path passes its extremes
    assert go(low, 153, 150, 140) == go(top, 140)
    assert go(top, 197, 200, 210) == go(top, 210)
    # a loop around a reversal of 3 degrees inside the range, path through the loop twice
    inner = go(top, 120, 180)
    assert go(inner, 177, 180) == inner
    assert go(inner, 177, 180, 177, 180) == inner


# --------------------------------------------------------------------------- inverse and slope

def random_states(model, rng, count=40):
    states = []
    for _ in range(count):
        path = random_path(rng, int(rng.integers(1, 60)), start=rng.uniform(-1.0, 7.0))
        states.append(readings_along(model, relaxed_state(model, path[0]), path)[1])
    return states


@pytest.mark.parametrize('model', [
    plant_like_pi(),
    ReadingModel('prandtl_ishlinskii', tuple(np.radians([0.5, 1.0, 3.0, 3.0, 8.0])),
                 (0.1, 0.0, 0.3, 0.2, 0.25), 0.15),
], ids=['plant-like', 'with linear weight'])
def test_prandtl_ishlinskii_inverse_is_exact(model):
    rng = np.random.default_rng(4)
    checked = 0
    for state in random_states(model, rng):
        for move in rng.uniform(-0.6, 0.6, 6):
            x = state.elastic_twist + move
            moved = advance(model, state, x)
            if moved.reading != state.reading:  # the reading moved: x is the one twist
                assert abs(elastic_for_reading(model, state, moved.reading) - x) <= 1e-12
                checked += 1
            target = state.reading + rng.uniform(-0.4, 0.4)
            found = elastic_for_reading(model, state, target)
            assert abs(advance(model, state, found).reading - target) <= 1e-12
            assert (found - state.elastic_twist) * (target - state.reading) >= 0.0
    assert checked > 150
    state = relaxed_state(model, 1.0)
    assert elastic_for_reading(model, state, state.reading) == 1.0


def test_inverse_where_the_reading_sticks_is_the_nearest_twist():
    model = plant_like_pi()  # no linear weight: a reversal sticks for 2 r_1 of travel
    top = advance(model, relaxed_state(model, 0.0), 1.0)
    r1 = model.thresholds[0]
    assert advance(model, top, 1.0 - 1.9 * r1).reading == top.reading
    assert elastic_for_reading(model, top, top.reading) == 1.0
    just_below = elastic_for_reading(model, top, top.reading - 1e-9)
    assert just_below == pytest.approx(1.0 - 2.0 * r1 - 8e-9, abs=1e-12)  # slope 1/8 after it


def test_moment_friction_width_is_largest_near_180_degrees(contact):
    x = np.radians(np.arange(0.0, 361.0))
    for model in moment_models(contact):
        # saturated: each leg starts from a relaxed state 1 rad past its end
        forward = readings_along(model, relaxed_state(model, x[0] - 1.0), x)[0]
        reverse = readings_along(model, relaxed_state(model, x[-1] + 1.0), x[::-1])[0][::-1]
        width = reverse - forward
        assert abs(np.degrees(x[np.argmax(width)]) - 180.0) <= 5.0
        assert width[180] > 2.5 * width[10]
    pi_width = 2 * plant_like_pi().saturated_lag
    assert pi_width == pytest.approx(13.0 * DEG)  # constant width, for comparison


@pytest.mark.parametrize('index', [0, 1])
def test_moment_friction_inverse_is_exact(contact, index):
    model = moment_models(contact)[index]
    rng = np.random.default_rng(5)
    checked = 0
    for state in random_states(model, rng, 25):
        for move in rng.uniform(-0.6, 0.6, 4):
            x = state.elastic_twist + move
            moved = advance(model, state, x)
            if moved.reading != state.reading:
                assert abs(elastic_for_reading(model, state, moved.reading) - x) <= 1e-9
                checked += 1
            target = state.reading + rng.uniform(-0.4, 0.4)
            found = elastic_for_reading(model, state, target)
            assert abs(advance(model, state, found).reading - target) <= 1e-9
    assert checked > 60


@pytest.mark.parametrize('which', ['pi', 'moment', 'mixed'])
def test_reading_slope_is_the_one_sided_derivative(contact, which):
    model = {'pi': ReadingModel('prandtl_ishlinskii', plant_like_pi().thresholds,
                                plant_like_pi().weights, 0.2),
             'moment': moment_models(contact)[0], 'mixed': moment_models(contact)[1]}[which]
    rng = np.random.default_rng(6)
    h = 1e-7
    for state in random_states(model, rng, 30):
        for s in (1.0, -1.0):
            numeric = (advance(model, state, state.elastic_twist + s * h).reading - state.reading) / (s * h)
            assert reading_slope(model, state, s) == pytest.approx(numeric, abs=2e-6)


def test_reading_slope_after_a_reversal_and_after_a_long_move():
    model = plant_like_pi()
    top = advance(model, relaxed_state(model, 0.0), 2.0)
    assert reading_slope(model, top, +1) == pytest.approx(1.0)   # every play moves on
    assert reading_slope(model, top, -1) == 0.0                  # every play sticks
    part = advance(model, top, 2.0 - 5.0 * model.thresholds[0])  # plays 1 and 2 move, 3 not yet
    assert reading_slope(model, part, -1) == pytest.approx(2.0 / 8.0)


# --------------------------------------------------------------------------- fitting

def test_fit_recovers_known_weights_from_noiseless_readings(elastic):
    path = elastic['paper']
    thresholds = tuple(np.radians(np.arange(1, 15) * 1.25))
    weights = np.zeros(14)
    weights[[1, 4, 5, 9, 12]] = (0.1, 0.3, 0.2, 0.25, 0.1)
    truth = ReadingModel('prandtl_ishlinskii', thresholds, tuple(weights), 0.05)
    fit = fit_prandtl_ishlinskii(path, predict(truth, path), thresholds=thresholds)
    assert np.max(np.abs(np.subtract(fit.model.weights, weights))) <= 1e-9
    assert fit.model.linear_weight == pytest.approx(0.05, abs=1e-9)
    assert fit.rms <= 1e-10
    assert fit.gain == pytest.approx(1.0, abs=1e-9)
    assert all(math.isnan(u) for u, w in zip(fit.weight_uncertainties, fit.model.weights) if w == 0)


def test_moment_friction_fit_recovers_known_weights(elastic, contact):
    # reversals near 180 deg, where the loops are wide: the paper run reverses only at 0 and
    # 360 deg, where moment friction is weakest, and cannot tell small thresholds apart
    path = elastic['minor']
    thresholds = tuple(np.radians([3.0, 7.0, 11.0]))
    truth = ReadingModel('moment_friction', thresholds * 3, (0.3, 0, 0.2, 0, 0.25, 0, 0, 0.15, 0),
                         0.1, tuple(s for s in SCALINGS for _ in thresholds), contact)
    fit = fit_moment_friction(path, predict(truth, path), contact, thresholds=thresholds)
    assert fit.model.scalings == truth.scalings
    assert np.max(np.abs(np.subtract(fit.model.weights, truth.weights))) <= 1e-9
    assert fit.rms <= 1e-10


def test_paper_fit_statistics(paper_fit, elastic, rig):
    fit = paper_fit
    assert fit.model.size == 14
    assert fit.samples == PAPER.size == 2163
    assert math.degrees(fit.rms_elastic) > 6.0                     # the elastic model alone
    assert math.degrees(fit.rms) <= 0.4                            # the floor: disk and stick-slip
    # the plant's saturated lag is its mean threshold, half its 13 deg width, plus the
    # stick-slip's mean lag (about 0.2 of its 0.5 deg amplitude)
    assert math.degrees(fit.saturated_lag) == pytest.approx(6.6, abs=0.15)
    assert 0.0 < math.degrees(fit.saturated_lag_uncertainty) < 0.05
    assert fit.gain == pytest.approx(1.0, abs=3 * fit.gain_uncertainty + 1e-4)
    assert 0.0 < fit.gain_uncertainty < 1e-3
    assert fit.uncertainty_inflation >= 1.0
    assert fit.shear_modulus_scale is None


def test_paper_fit_predicts_minor_loops_on_another_seed(paper_fit, elastic, rig):
    rms, worst = errors_deg(predict(paper_fit.model, elastic['minor']), rig['minor'])
    assert rms <= 0.5 and worst <= 2.0
    rms_elastic, _ = errors_deg(elastic['minor'], rig['minor'])
    assert rms_elastic > 5.0


def test_paper_fit_predicts_a_random_walk(paper_fit, elastic, rig):
    rms, worst = errors_deg(predict(paper_fit.model, elastic['random']), rig['random'])
    assert rms <= 0.5 and worst <= 2.0


def test_moment_friction_form_keeps_to_the_floor_on_the_default_plant(elastic, rig, contact):
    # offered a constant scaling too, NNLS falls back to it on a constant-width plant
    fit = fit_moment_friction(elastic['paper'], rig['paper'], contact)
    rms, worst = errors_deg(predict(fit.model, elastic['minor']), rig['minor'])
    assert rms <= 0.5 and worst <= 2.0
    pure = fit_moment_friction(elastic['paper'], rig['paper'], contact, scalings=('moment',))
    assert errors_deg(predict(pure.model, elastic['minor']), rig['minor'])[0] > 2.0


def test_joint_fit_recovers_the_shear_modulus_scale(tubes):
    readings = plant_readings(PAPER, 0, shear_modulus_scale=0.9)
    fit = fit_with_shear_modulus_scale(
        lambda scale: sweep(tubes.with_shear_modulus_scale(scale), PAPER).distal_twist, readings)
    assert fit.shear_modulus_scale == pytest.approx(0.9, abs=2e-3)
    assert 0.0 < fit.shear_modulus_scale_uncertainty < 2e-3
    assert math.degrees(fit.rms) <= 0.4
    minor = plant_readings(MINOR, 1, shear_modulus_scale=0.9)
    path = sweep(tubes.with_shear_modulus_scale(fit.shear_modulus_scale), MINOR).distal_twist
    assert errors_deg(predict(fit.model, path), minor)[0] <= 0.5


def test_runs_at_two_translations_fit_together(tubes, elastic, rig):
    d = 0.02
    moved = plant_readings(PAPER, 2, translation=d)
    path = np.concatenate([elastic['paper'], sweep(tubes, PAPER, d).distal_twist])
    fit = fit_prandtl_ishlinskii(path, np.concatenate([rig['paper'], moved]),
                                 relaxed_at=[0, PAPER.size])
    assert math.degrees(fit.rms) <= 0.4
    minor = plant_readings(MINOR, 1, translation=d)
    assert errors_deg(predict(fit.model, sweep(tubes, MINOR, d).distal_twist), minor)[0] <= 0.5
    with pytest.raises(TubeError) as err:
        fit_prandtl_ishlinskii(path, np.concatenate([rig['paper'], moved]), relaxed_at=[5, 10])
    assert str(err.value) == 'relaxed_at: expected increasing sample indices from 0, below 4326, got [5, 10]'


# --------------------------------------------------------------------------- a moment-friction rig

def moment_friction_readings(tubes, path, seed, width_deg=12.0, n=8):
    """A rig whose hysteresis is Coulomb friction at the distal contact, built here apart
    from the core: thresholds follow the interaction moment (vectors) times the distal
    compliance (Jacobi field by solve_ivp), then the plant's stick-slip and disk."""
    ov = overlap(tubes, 0.0)

    def compliance(a_l):
        def f(s, y):
            a, _ = twist_state(ov, a_l, s)
            return [y[1], ov.c * math.cos(float(a)) * y[0]]
        w, dw = solve_ivp(f, [0.0, ov.overlap_length], [0.0, 1.0], rtol=1e-8, atol=1e-12).y[:, -1]
        return w / dw

    grid = np.linspace(-math.pi, math.pi, 37)
    table = np.array([compliance(a) for a in grid])
    a = np.mod(path + ov.phase + math.pi, 2 * math.pi) - math.pi
    moment = np.hypot(ov.kappa1 - ov.kappa2 * np.cos(a), ov.kappa2 * np.sin(a))
    shape = moment * np.interp(a, grid, table)
    shape /= (ov.kappa1 + ov.kappa2) * table.max()
    r = math.radians(width_deg) * np.arange(1, n + 1) / n
    plays = np.full(n, path[0])
    stick, disk, out = StickSlip(0.5 * DEG, seed, path[0]), Disk(DEG), []
    for x, s in zip(path, shape):
        plays = np.clip(plays, x - r * s, x + r * s)
        out.append(disk.read(stick.update(x + np.mean(plays - x))))
    return np.array(out)


def test_on_a_moment_friction_rig_the_moment_form_predicts_and_pi_does_not(tubes, elastic, contact):
    paper = moment_friction_readings(tubes, elastic['paper'], 0)
    minor = moment_friction_readings(tubes, elastic['minor'], 1)
    fit = fit_moment_friction(elastic['paper'], paper, contact)
    rms, _ = errors_deg(predict(fit.model, elastic['minor']), minor)
    assert rms <= 0.8
    pi = fit_prandtl_ishlinskii(elastic['paper'], paper)
    assert errors_deg(predict(pi.model, elastic['minor']), minor)[0] > 1.5


# --------------------------------------------------------------------------- parameters

def test_parameters_round_trip(paper_fit, contact, tubes):
    for model in (paper_fit.model, *moment_models(contact)):
        params = model.as_parameters()
        assert all(isinstance(v, (str, float, list)) for v in params.values())
        assert ReadingModel.from_parameters(params) == model
    assert ReadingModel().as_parameters() == {'reading.model': 'none'}
    assert ReadingModel.from_parameters({}) == ReadingModel()
    # switched off by its name alone, the calibrated values still in the file
    off = {**moment_models(contact)[1].as_parameters(), 'reading.model': 'none',
           'tubes.outer.precurvature': 1.0}
    assert ReadingModel.from_parameters(off).kind == 'none'
    assert predict(ReadingModel.from_parameters(off), np.array([0.0, 1.0, 0.5])).tolist() == [0.0, 1.0, 0.5]


def test_moment_friction_parameters_take_the_contact_from_the_tubes(tubes, contact):
    params = {'reading.model': 'moment_friction', 'reading.thresholds': [0.1, 0.2],
              'reading.weights': [0.5, 0.5], 'reading.scalings': ['moment_compliance', 'constant'],
              'reading.contact.curvatures': []}
    model = ReadingModel.from_parameters(params, tubes=tubes)
    assert model.contact == contact
    assert model.contact.curvatures == pytest.approx((1 / 0.236, 1 / 0.294), rel=1e-9)
    assert model.contact.stability_number == pytest.approx(0.9366, abs=1e-4)
    assert model.linear_weight == 0.0
    assert ReadingModel.from_parameters({**params, 'reading.contact.phase': 0.5},
                                        tubes=tubes).contact.phase == 0.5
    ints = ReadingModel.from_parameters({'reading.model': 'prandtl_ishlinskii',
                                         'reading.thresholds': [0, 1], 'reading.weights': [1, 0]})
    assert ints.thresholds == (0.0, 1.0)


@pytest.mark.parametrize('params, message', [
    ({'reading.model': 'friction'}, "reading.model: unknown model 'friction' (expected one of "
                                    "none, prandtl_ishlinskii, moment_friction)"),
    ({'reading.model': 3}, 'reading.model: expected a string, got 3'),
    ({'reading.modle': 'none'}, 'reading.modle: unknown reading parameter (expected one of '
                                'reading.model, reading.thresholds, reading.weights, '
                                'reading.linear_weight, reading.scalings, reading.contact.curvatures, '
                                'reading.contact.phase, reading.contact.stability_number, '
                                'reading.contact.transmission_number)'),
    ({'reading.model': 'prandtl_ishlinskii'}, 'reading.thresholds: missing (reading.model is '
                                              'prandtl_ishlinskii)'),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': [0.1, -0.1],
      'reading.weights': [1.0, 1.0]}, 'reading.thresholds: must not be negative, got -0.1'),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': [0.1, float('nan')],
      'reading.weights': [1.0, 1.0]}, 'reading.thresholds: must be finite, got nan'),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': 0.1,
      'reading.weights': [1.0]}, 'reading.thresholds: expected a list of numbers, got 0.1'),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': ['a'],
      'reading.weights': [1.0]}, "reading.thresholds: expected a list of numbers, got ['a']"),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': [0.1],
      'reading.weights': [-1.0]}, 'reading.weights: must not be negative, got -1.0'),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': [0.1, 0.2],
      'reading.weights': [1.0]}, 'reading.weights: 1 weights for 2 thresholds (one weight per threshold)'),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': [0.1],
      'reading.weights': [0.0]}, 'reading.weights: the linear weight and the weights are all 0: '
                                 'the reading would never move'),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.linear_weight': True}, 'reading.linear_weight: expected a number, got True'),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.linear_weight': -0.5}, 'reading.linear_weight: must not be negative, got -0.5'),
    ({'reading.model': 'prandtl_ishlinskii', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.scalings': ['moment']}, 'reading.scalings: only moment_friction scales its thresholds'),
    ({'reading.model': 'moment_friction', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.scalings': ['moment', 'moment']},
     'reading.contact.curvatures: missing (give it, or the tube set to take the contact from)'),
    ({'reading.model': 'moment_friction', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.scalings': ['momentum']}, "reading.scalings: unknown scaling 'momentum' (expected "
                                         "one of moment_compliance, moment, constant)"),
    ({'reading.model': 'moment_friction', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.scalings': ['moment', 'constant'], 'reading.contact.curvatures': [4.0, 3.0],
      'reading.contact.phase': 0.0, 'reading.contact.stability_number': 0.9,
      'reading.contact.transmission_number': 0.0},
     'reading.scalings: 2 scalings for 1 thresholds (one per threshold)'),
    ({'reading.model': 'moment_friction', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.contact.curvatures': [0.0, 0.0], 'reading.contact.phase': 0.0,
      'reading.contact.stability_number': 0.0, 'reading.contact.transmission_number': 0.0},
     'reading.contact.curvatures: both 0: no bending moment at the contact, so no moment '
     'friction (use prandtl_ishlinskii)'),
    ({'reading.model': 'moment_friction', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.contact.curvatures': [4.0], 'reading.contact.phase': 0.0,
      'reading.contact.stability_number': 0.0, 'reading.contact.transmission_number': 0.0},
     'reading.contact.curvatures: expected [outer, inner] (1/m), got [4.0]'),
    ({'reading.model': 'moment_friction', 'reading.thresholds': [3.0], 'reading.weights': [1.0],
      'reading.contact.curvatures': [4.0, 4.0], 'reading.contact.phase': 0.0,
      'reading.contact.stability_number': 0.9, 'reading.contact.transmission_number': 0.0},
     'reading.thresholds: 3 rad times the steepest slope of its moment scaling, 0.5, is not '
     'below 1: the play would depend on the step size'),
    ({'reading.model': 'moment_friction', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.scalings': ['moment_compliance'], 'reading.contact.curvatures': [10.0, 10.0],
      'reading.contact.phase': 0.0, 'reading.contact.stability_number': 2.0,
      'reading.contact.transmission_number': 0.0},
     'reading.contact.stability_number: 2 (transmission number 0) gives several equilibria '
     'near pi, where the compliance is unbounded (use the moment scaling)'),
    ({'reading.model': 'moment_friction', 'reading.thresholds': [0.1], 'reading.weights': [1.0],
      'reading.contact.curvatures': [4.0, 3.0], 'reading.contact.phase': 0.0,
      'reading.contact.stability_number': -1.0, 'reading.contact.transmission_number': 0.0},
     'reading.contact.stability_number: must not be negative, got -1.0'),
], ids=lambda v: v if isinstance(v, str) and len(v) < 40 else None)
def test_bad_parameters_are_refused_with_one_line(params, message):
    with pytest.raises(TubeError) as err:
        ReadingModel.from_parameters(params)
    assert str(err.value) == message
    assert '\n' not in str(err.value)


def test_bad_calls_are_refused_with_one_line(contact):
    model = plant_like_pi()
    state = relaxed_state(model, 0.0)
    cases = [
        (lambda: advance(model, relaxed_state(ReadingModel(), 0.0), 0.1), 'state: has 0 plays, the model 8'),
        (lambda: advance(model, state, float('nan')), 'elastic_twist: must be finite, got nan'),
        (lambda: advance(model, state, 'x'), "elastic_twist: expected a number, got 'x'"),
        (lambda: readings_along(model, state, [0.1, float('inf')]), 'elastic_path: must be finite'),
        (lambda: reading_slope(model, state, 0), 'direction: must be positive or negative, got 0'),
        (lambda: elastic_for_reading(model, state, None), 'target_reading: expected a number, got None'),
        (lambda: advance(model, (0.0, 0.0), 0.1), 'state: expected a ReadingState, got tuple'),
        (lambda: ReadingState(0.0, float('nan')), 'state.reading: must be finite, got nan'),
        (lambda: ReadingState(0.0, 0.0, (0.1, None)),
         'state.plays: expected a list of numbers, got [0.1, None]'),
        (lambda: MomentContact((1.0, -2.0)), 'reading.contact.curvatures: must not be negative, got -2.0'),
        (lambda: fit_prandtl_ishlinskii([0.0, 0.1], [0.0]), 'readings: 1 readings for 2 elastic twists'),
        (lambda: fit_prandtl_ishlinskii([0.0, 0.1, 0.2], [0.0, 0.1, 0.2]),
         'readings: equal to the elastic twist everywhere: no hysteresis to fit (use reading.model none)'),
        (lambda: fit_prandtl_ishlinskii([0.0, 0.1], [0.0, 0.05], thresholds=[0.01]),
         'readings: 2 finite readings for 2 weights'),
        (lambda: fit_with_shear_modulus_scale(lambda s: np.zeros(3), np.zeros(3), kind='none'),
         "reading.model: cannot fit 'none' (expected prandtl_ishlinskii or moment_friction)"),
        (lambda: fit_with_shear_modulus_scale(lambda s: np.zeros(3), np.zeros(3), scale_bounds=(2, 1)),
         'scale_bounds: expected 0 < lower < upper, got [2, 1]'),
    ]
    for call, message in cases:
        with pytest.raises(TubeError) as err:
            call()
        assert str(err.value) == message
