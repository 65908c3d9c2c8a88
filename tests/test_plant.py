"""The simulated rig (ctr_rig_driver.sim): actuators, scales, hysteresis, friction noise.

A smooth stand-in twist model (monotone, odd about 180 degrees) is injected so these tests
do not depend on the mechanics core; the tests of the default (core) model and of moment
friction use the core.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ctr_model.params import default_params_file
from ctr_rig_driver.rig import DEGREE, REST_SPEED, at_rest, quantize
from ctr_rig_driver.sim.actuators import BallScrew, Indexer
from ctr_rig_driver.sim.hysteresis import MomentFriction, PrandtlIshlinskii, StickSlip
from ctr_rig_driver.sim.parameters import PlantParameters
from ctr_rig_driver.sim.plant import RigPlant, loop_width, rig_tube_set, sweep_readings, up_down_sweep


def stand_in(rotation: float, translation: float) -> float:
    """Twist, rad: psi - 0.41 sin(psi) (the rig's map is close to it), plus a translation term."""
    return rotation - 0.41 * math.sin(rotation) * (1.0 + 2.0 * translation)


def plant(**changes) -> RigPlant:
    return RigPlant(PlantParameters(**changes), twist_model=stand_in)


SWEEP = up_down_sweep()  # 0 -> 360 -> 0 degrees in 1 degree steps


# --------------------------------------------------------------------------- actuators and scales

@settings(max_examples=40, deadline=None)
@given(target=st.floats(-20.0, 20.0), dt=st.floats(1e-4, 0.2))
def test_indexer_is_rate_limited_and_reads_whole_degrees(target, dt):
    rig = plant()
    rig.command(rotation=target)
    for _ in range(5):
        before = rig.reading().rotation
        reading = rig.step(dt)
        assert abs(reading.rotation - before) <= 2.0 * dt + 1e-12
        assert abs(reading.rotation_velocity) <= 2.0 + 1e-9
        steps = reading.rotation_reading / DEGREE
        assert steps == pytest.approx(round(steps), abs=1e-9)
        assert reading.rotation_reading == round(reading.rotation / DEGREE) * DEGREE


def test_one_degree_step_settles_well_under_50_ms():
    rig = plant()
    rig.command(rotation=DEGREE)
    t = 0.0
    while not rig.settled:
        rig.step(1e-3)
        t += 1e-3
        assert rig.reading().rotation_moving or rig.settled
    assert t < 0.015
    arrived = rig.reading()
    assert arrived.rotation == DEGREE and not arrived.moving
    # the step that arrived reports its mean speed (the rate at most), not yet rest ...
    assert 0.0 < arrived.rotation_velocity <= 2.0 and not at_rest(arrived.rotation_velocity)
    # ... the next one is at rest as the settle rule means it: at most REST_SPEED, exactly 0
    rest = rig.step(1e-3)
    assert rest.rotation_velocity == 0.0 <= REST_SPEED and at_rest(rest.rotation_velocity)
    assert rest.rotation == DEGREE and rig.settled


def test_velocity_is_the_mean_speed_of_the_step():
    rig = plant()
    rig.command(rotation=1.0, translation=0.01)
    reading = rig.step(0.1)
    assert reading.rotation_velocity == pytest.approx(2.0)
    assert reading.translation_velocity == pytest.approx(0.005)
    assert reading.rotation == pytest.approx(0.2) and reading.translation == pytest.approx(5e-4)
    assert reading.moving and not rig.settled


def test_ball_screw_stops_at_the_end_stops_and_reports_the_clamp():
    rig = plant()
    result = rig.command(translation=0.25)
    assert result.clamped == ('translation',) and result.translation_clamped
    assert result.translation_target == 0.1 and result.translation_requested == 0.25
    reading = rig.step(100.0)
    assert reading.translation == 0.1 and reading.at_upper_stop and reading.at_stop
    assert not reading.at_lower_stop and rig.settled
    result = rig.command(translation=-1.0)
    assert result.clamped == ('translation',) and result.translation_target == -0.1
    reading = rig.step(100.0)
    assert reading.translation == -0.1 and reading.at_lower_stop and reading.at_stop
    result = rig.command(translation=0.05)
    assert result.clamped == () and not result.translation_clamped
    reading = rig.step(100.0)
    assert reading.translation == 0.05 and not reading.at_stop
    assert rig.command(rotation=1.0).clamped == ()


def test_ball_screw_scale_resolution():
    screw = BallScrew(rate=0.005, resolution=1e-5, limits=(-0.1, 0.1))
    screw.command(0.0123456)
    for _ in range(9):
        screw.step(0.3)
        assert screw.reading == round(screw.position / 1e-5) * 1e-5
        assert abs(screw.reading - screw.position) <= 0.5e-5 + 1e-15
    assert screw.position == 0.0123456 and screw.settled


def test_rotation_is_unlimited_and_turns_are_counted():
    indexer = Indexer(rate=2.0, resolution=DEGREE)
    indexer.command(4.0 * math.pi)
    indexer.step(10.0)
    assert indexer.position == 4.0 * math.pi and indexer.reading == pytest.approx(4.0 * math.pi)


def test_translation_moves_the_twist():
    rig = plant(hysteresis_width=0.0, friction_noise=0.0, disk_resolution=0.0)
    rig.command(rotation=math.pi / 2)
    rig.step(10.0)
    before = rig.reading().disk_reading
    rig.command(translation=0.05)
    rig.step(100.0)
    assert rig.reading().disk_reading == stand_in(math.pi / 2, 0.05) != before


def test_bad_commands_are_refused():
    rig = plant()
    with pytest.raises(ValueError, match=r'^rotation: must be finite, got nan$'):
        rig.command(rotation=float('nan'))
    with pytest.raises(ValueError, match=r'^translation: expected a number'):
        rig.command(translation='0.1')
    with pytest.raises(ValueError, match=r'^dt: must not be negative'):
        rig.step(-0.1)


# --------------------------------------------------------------------------- hysteresis

def test_default_loop_width_is_the_papers_14_degrees():
    # hysteresis_width defaults to 13 degrees; the friction noise and the disk widen the
    # measured loop by 1 degree, to the paper's 14 (the issue allows 14 +- 2).
    assert PlantParameters().hysteresis_width == pytest.approx(math.radians(13.0))
    readings = sweep_readings(plant(), SWEEP, dt=0.05)
    width = math.degrees(loop_width(SWEEP, readings))
    assert width == pytest.approx(14.0, abs=1.0)
    forward, reverse = readings[:361], readings[361:][::-1]
    difference = np.degrees(reverse - forward[:360])
    # The loop is widest mid-range: near the ends the lag is still unwinding.
    assert abs(difference[0]) < 9.0 and abs(difference[180]) >= 12.0
    assert readings[0] == 0.0 and readings[-1] > 0.0  # the return leg ends above 0: remanence


def test_loop_width_without_noise_is_exactly_the_parameter():
    width = math.radians(9.0)
    for elements in (1, 3, 8):
        readings = sweep_readings(plant(hysteresis_width=width, hysteresis_elements=elements,
                                        friction_noise=0.0, disk_resolution=0.0), SWEEP, dt=0.05)
        assert loop_width(SWEEP, readings) == pytest.approx(width, abs=1e-9)


def test_zero_width_and_no_noise_reads_the_model_exactly():
    rig = plant(hysteresis_width=0.0, friction_noise=0.0)
    readings = sweep_readings(rig, SWEEP, dt=3e-3)
    expected = [round(stand_in(x, 0.0) / DEGREE) * DEGREE for x in SWEEP]
    assert readings.tolist() == expected
    assert rig.reading().true_twist == stand_in(0.0, 0.0)


def test_play_operator_lags_by_half_the_width_and_sticks_on_reversal():
    backlash = PrandtlIshlinskii(width=0.2, elements=1)
    assert backlash.update(0.05) == 0.0          # inside the play: stuck
    assert backlash.update(1.0) == pytest.approx(0.9)
    assert backlash.update(0.85) == pytest.approx(0.9)  # reversed: stuck again
    assert backlash.update(0.5) == pytest.approx(0.6)
    with pytest.raises(ValueError, match=r'^hysteresis_width: must not be negative, got -0.1$'):
        PrandtlIshlinskii(width=-0.1, elements=8)


def test_stick_slip_error_stays_within_the_amplitude():
    friction = StickSlip(amplitude=0.01, seed=3)
    errors = [friction.update(z) - z for z in np.linspace(0.0, 2.0, 2001)]
    assert -0.01 - 1e-12 <= min(errors) and max(errors) <= 0.45 * 0.01 + 1e-12
    assert friction.slips > 100
    assert -0.003 < float(np.mean(errors)) < -0.001  # a small mean lag (0.2 amplitude)
    back = [friction.update(z) - z for z in np.linspace(2.0, 0.0, 2001)]
    assert -0.45 * 0.01 - 1e-12 <= min(back) and max(back) <= 0.01 + 1e-12


# --------------------------------------------------------------------------- rate independence and seeds

def test_readings_do_not_depend_on_step_size_or_speed():
    reference = sweep_readings(plant(), SWEEP, dt=1e-3)
    assert sweep_readings(plant(), SWEEP, dt=3.7e-3).tolist() == reference.tolist()
    assert sweep_readings(plant(), SWEEP, dt=0.05).tolist() == reference.tolist()
    slow = plant(rotation_rate=0.3)
    assert sweep_readings(slow, SWEEP, dt=0.02, dwell_s=0.5).tolist() == reference.tolist()


def test_a_seed_repeats_and_different_seeds_differ():
    first = sweep_readings(plant(seed=7), SWEEP, dt=0.05)
    again = sweep_readings(plant(seed=7), SWEEP, dt=0.05)
    other = sweep_readings(plant(seed=8), SWEEP, dt=0.05)
    assert first.tolist() == again.tolist()
    assert first.tolist() != other.tolist()
    rig = plant(seed=7)
    sweep_readings(rig, SWEEP[:100], dt=0.05)
    rig.reset()
    assert sweep_readings(rig, SWEEP, dt=0.05).tolist() == first.tolist()


def test_without_noise_the_seed_does_not_matter():
    a = sweep_readings(plant(seed=1, friction_noise=0.0), SWEEP, dt=0.05)
    b = sweep_readings(plant(seed=2, friction_noise=0.0), SWEEP, dt=0.05)
    assert a.tolist() == b.tolist()


def test_dwell_passes_time_without_changing_the_reading():
    rig = plant()
    readings = sweep_readings(rig, [0.1, 0.2], dwell_s=0.25, dt=1e-3)
    assert rig.reading().time == pytest.approx(0.5 + 0.2 / 2.0, abs=3e-3)
    assert readings[-1] == rig.step(1.0).disk_reading


# --------------------------------------------------------------------------- parameters

@pytest.mark.parametrize('name, value, message', [
    ('hysteresis_width', -0.1, 'hysteresis_width: -0.1 rad is outside the range [0, 1.5708] rad'),
    ('rotation_rate', 0.0, 'rotation_rate: 0.0 rad/s is outside the range [0.001, 1000] rad/s'),
    ('translation_rate', -1.0, 'translation_rate: -1.0 m/s is outside the range [1e-06, 1] m/s'),
    ('disk_resolution', -1e-3, 'disk_resolution: -0.001 rad is outside the range [0, 1.5708] rad'),
    ('indexer_resolution', float('inf'), 'indexer_resolution: must be finite, got inf'),
    ('friction_noise', -0.01, 'friction_noise: -0.01 rad is outside the range [0, 0.5] rad'),
    ('friction_noise', 1e-9, 'friction_noise: must be 0 or at least 0.0001 rad, got 1e-09'),
    ('hysteresis_elements', 0, 'hysteresis_elements: 0 is outside the range [1, 1000]'),
    ('hysteresis_elements', 2.5, 'hysteresis_elements: expected an integer, got 2.5'),
    ('seed', -1, 'seed: -1 is outside the range [0, 2147483647]'),
    ('shear_modulus_scale', 0.0, 'shear_modulus_scale: 0.0 is outside the range [0.1, 10]'),
    ('translation_limits', (0.1, -0.1), 'translation_limits: lower 0.1 m is above upper -0.1 m'),
    ('translation_limits', (0.1,), 'translation_limits: expected [lower, upper], got (0.1,)'),
    ('translation_rate', True, 'translation_rate: expected a number, got True'),
    ('hysteresis_model', 'bouc_wen',
     "hysteresis_model: 'bouc_wen' is not one of prandtl_ishlinskii, moment_friction"),
])
def test_parameter_validation_names_the_parameter(name, value, message):
    with pytest.raises(ValueError) as err:
        PlantParameters(**{name: value})
    assert str(err.value) == message
    assert '\n' not in str(err.value)


def test_parameters_from_ros_values():
    params = PlantParameters.from_mapping({'rotation_rate': 3, 'translation_limits': [-0.05, 0.05],
                                           'seed': 4, 'hysteresis_elements': 2.0})
    assert params.rotation_rate == 3.0 and isinstance(params.rotation_rate, float)
    assert params.translation_limits == (-0.05, 0.05) and params.seed == 4
    assert params.hysteresis_elements == 2 and params.hysteresis_width == math.radians(13.0)
    assert PlantParameters.from_mapping(params.as_dict()) == params
    with pytest.raises(ValueError, match=r'^use_sim_time: unknown plant parameter$'):
        PlantParameters.from_mapping({'use_sim_time': False})
    assert PlantParameters.from_mapping({'use_sim_time': False}, strict=False) == PlantParameters()


def test_start_position_is_inside_narrow_limits():
    rig = RigPlant(PlantParameters(translation_limits=(0.01, 0.02)), twist_model=stand_in)
    assert rig.reading().translation == 0.01 and rig.reading().at_lower_stop


def test_quantize():
    assert quantize(0.6 * DEGREE, DEGREE) == DEGREE
    assert quantize(0.123, 0.0) == 0.123


# --------------------------------------------------------------------------- the default (core) model

def test_default_model_is_the_mechanics_core():
    rig = RigPlant(PlantParameters(hysteresis_width=0.0, friction_noise=0.0, disk_resolution=0.0))
    readings = sweep_readings(rig, np.radians([45.0, 90.0, 170.0, 180.0]), dt=0.05)
    assert math.degrees(readings[1]) == pytest.approx(66.4169, abs=1e-3)
    assert math.degrees(readings[2]) == pytest.approx(163.2554, abs=1e-3)
    assert math.degrees(readings[3]) == pytest.approx(180.0, abs=1e-6)
    softer = RigPlant(PlantParameters(hysteresis_width=0.0, friction_noise=0.0,
                                      disk_resolution=0.0, shear_modulus_scale=0.8))
    assert sweep_readings(softer, [math.radians(90.0)], dt=0.05)[0] < readings[1]


def test_default_loop_width_with_the_mechanics_core():
    readings = sweep_readings(RigPlant(), SWEEP, dt=0.05)
    # README: 13 deg of hysteresis measure 14 deg with the default noise and disk (asserted
    # 14 +/- 0.5 deg: the noise is seeded, this is 14.0 on every run)
    assert math.degrees(loop_width(SWEEP, readings)) == pytest.approx(14.0, abs=0.5)
    exact = sweep_readings(RigPlant(PlantParameters(friction_noise=0.0, disk_resolution=0.0)),
                           SWEEP, dt=0.05)
    assert loop_width(SWEEP, exact) == pytest.approx(math.radians(13.0), abs=1e-9)
    # hysteresis off: no loop at all, every reading is the model's on the scale
    off = sweep_readings(RigPlant(PlantParameters(hysteresis_width=0.0, friction_noise=0.0)),
                         SWEEP, dt=0.05)
    assert loop_width(SWEEP, off) == 0.0


def test_default_tubes_come_from_the_parameter_file():
    from ctr_model.params import load_tube_set

    assert default_params_file().name == 'rig.yaml' and default_params_file().is_file()
    file_tubes = load_tube_set(default_params_file())
    assert rig_tube_set() == file_tubes
    soft = rig_tube_set(shear_modulus_scale=0.8, translation_limits=(-0.05, 0.05))
    assert soft.outer.shear_modulus == pytest.approx(0.8 * file_tubes.outer.shear_modulus)
    assert soft.inner.shear_modulus == pytest.approx(0.8 * file_tubes.inner.shear_modulus)
    assert soft.translation_limits == (-0.05, 0.05)
    assert soft.outer.precurvature == file_tubes.outer.precurvature
    rig = RigPlant(PlantParameters(shear_modulus_scale=0.8, translation_limits=(-0.05, 0.05)))
    assert rig.twist_model.tubes == soft


# --------------------------------------------------------------------------- moment friction

def moment_rig(**changes) -> RigPlant:
    return RigPlant(PlantParameters(hysteresis_model='moment_friction', rotation_rate=1000.0,
                                    **changes))


def test_moment_friction_gives_the_papers_loop_widest_where_the_tubes_fight():
    readings = sweep_readings(moment_rig(), SWEEP)
    assert math.degrees(loop_width(SWEEP, readings)) == pytest.approx(14.0, abs=0.5)
    exact = sweep_readings(moment_rig(friction_noise=0.0, disk_resolution=0.0), SWEEP)
    assert loop_width(SWEEP, exact) == pytest.approx(math.radians(13.0), abs=1e-9)
    difference = np.degrees(exact[361:][::-1] - exact[:360])
    # 13 deg where the precurvature planes are opposed (input 180: the tubes fight most),
    # a few tenths of that where they align, whereas Prandtl-Ishlinskii is 13 deg everywhere
    assert int(np.argmax(difference)) == 180 and difference[180] == pytest.approx(13.0, abs=1e-9)
    # README: under 1 deg near 0 and 360 deg (0.87 deg at 10 and 350)
    assert difference[10] < 1.0 and difference[350] < 1.0 and 3.0 < difference[90] < 6.0
    pi = sweep_readings(RigPlant(PlantParameters(friction_noise=0.0, disk_resolution=0.0,
                                                 rotation_rate=1000.0)), SWEEP)
    assert np.degrees(pi[361:][::-1] - pi[:360])[90] == pytest.approx(13.0, abs=1e-9)


def test_moment_friction_is_rate_independent():
    reference = sweep_readings(RigPlant(PlantParameters(hysteresis_model='moment_friction')),
                               SWEEP, dt=1e-3)
    assert sweep_readings(moment_rig(), SWEEP).tolist() == reference.tolist()
    slow = RigPlant(PlantParameters(hysteresis_model='moment_friction', rotation_rate=0.3))
    assert sweep_readings(slow, SWEEP, dt=0.037).tolist() == reference.tolist()


def test_friction_shape_agrees_with_the_reading_models_contact_written_apart():
    """The plant's shape (moment times compliance, integrated here by Runge-Kutta) and the
    core reading model's moment_compliance scaling (transfer matrices on the closed form)
    are two implementations of the same physics."""
    from ctr_model.reading import MomentContact

    tubes = rig_tube_set()
    rig = moment_rig()
    for d in (0.0, 0.02, -0.05):
        grid, shape, phase = rig.contact.table(d)
        core = MomentContact.from_tubes(tubes, d).scaling('moment_compliance', grid - phase)
        assert np.max(np.abs(core - shape)) < 1e-4, d
        assert shape.max() == 1.0 and 0.0 < shape.min() < 0.1
    # softer rig tubes: the contact is the rig's own
    soft = moment_rig(shear_modulus_scale=0.8)
    grid, shape, phase = soft.contact.table(0.0)
    core = MomentContact.from_tubes(tubes.with_shear_modulus_scale(0.8)).scaling(
        'moment_compliance', grid - phase)
    assert np.max(np.abs(core - shape)) < 1e-4


def test_moment_friction_refuses_a_width_that_would_depend_on_the_step():
    shape = lambda x, d: 0.5 + 0.5 * math.cos(x)  # noqa: E731
    friction = MomentFriction(0.9, 8, shape)
    friction.check_slope(1.0)
    with pytest.raises(ValueError) as err:
        friction.check_slope(1.5)
    assert str(err.value) == ('hysteresis_width: 0.9 rad is too wide for moment friction on '
                              'these tubes (its largest play 0.8 rad times the steepest slope '
                              'of the friction shape, 1.5, is not below 1)')
    assert friction.update(0.5) == pytest.approx(0.5 + np.mean(np.clip(
        0.0, 0.5 - friction.thresholds * shape(0.5, 0.0), 0.5 + friction.thresholds * shape(0.5, 0.0)) - 0.5))


# ------------------------------------------------------------------- a tip load and the joints it drives

def ideal(**changes) -> PlantParameters:
    """Hysteresis and noise off, an exact disk, a fast indexer: the disk reads the twist."""
    return PlantParameters(**{'hysteresis_width': 0.0, 'friction_noise': 0.0, 'disk_resolution': 0.0,
                              'rotation_rate': 1000.0, **changes})


MASS_WRENCH = (-0.05 * 9.81, 0.0, 0.0, 0.0, 0.0, 0.0)   # 50 g hung on the tip, gravity along -x


def test_the_disk_reads_the_rigs_own_tubes_under_the_tip_load():
    from ctr_model.mechanics import solve

    from ctr_rig_driver.elastic import Load, twist_path

    inputs = np.radians(np.arange(0.0, 361.0, 30.0))
    free = sweep_readings(RigPlant(ideal()), inputs)
    rig = RigPlant(ideal())
    assert rig.apply_wrench(MASS_WRENCH) and not rig.apply_wrench(MASS_WRENCH)
    assert rig.wrench == MASS_WRENCH
    loaded = sweep_readings(rig, inputs)
    tubes = rig_tube_set()
    core = twist_path(tubes, inputs, 0.0, Load(MASS_WRENCH))
    np.testing.assert_allclose(loaded, core, atol=1e-7)   # the general path's tolerance: 1e-6
    # the load moves the twist by what the core says (0.28 deg at 0, 5.98 deg at 180 deg here)
    difference = np.degrees(loaded - free)
    assert difference[6] == pytest.approx(5.98, abs=0.01) and difference[0] == pytest.approx(0.28, abs=0.01)
    at_180 = (solve(tubes, math.pi, wrench=MASS_WRENCH, samples=0).distal_twist
              - solve(tubes, math.pi, samples=0).distal_twist)
    assert np.degrees(at_180) == pytest.approx(difference[6], abs=1e-4)
    # a load hung at rest moves the twist, and the reading follows it through the hysteresis
    # as it follows a move of the joints: at 90 deg, reached going forward, the load raises the
    # twist by 1.44 deg, forward again, so the engaged plays pass all of it on; a rig relaxed
    # under the load there reads the twist itself, 6.5 deg (half the loop) above
    width = math.radians(13.0)
    late = RigPlant(ideal(hysteresis_width=width))
    early = RigPlant(ideal(hysteresis_width=width))
    for rig_ in (late, early):
        rig_.command(rotation=math.pi / 2)
        rig_.step(1.0)
    early.apply_wrench(MASS_WRENCH)
    early.reset(rotation=math.pi / 2)      # relaxed under the load
    before = late.reading().disk_reading
    late.apply_wrench(MASS_WRENCH)
    assert not late.settled
    after = late.step(1e-3)
    assert late.settled and after.true_twist == pytest.approx(early.reading().true_twist, abs=1e-9)
    rise = after.true_twist - late.twist_model(math.pi / 2, 0.0)
    assert rise == pytest.approx(math.radians(1.44), abs=2e-4)
    assert after.disk_reading - before == pytest.approx(rise, abs=1e-12)
    assert early.reading().disk_reading - after.disk_reading == pytest.approx(width / 2, abs=1e-9)
    # the reset keeps the load; a stand-in twist model takes none
    assert early.wrench == MASS_WRENCH
    with pytest.raises(ValueError, match=r'^tip wrench: this twist model takes no load$'):
        plant().apply_wrench(MASS_WRENCH)


def test_the_rig_drives_the_joints_it_is_given_and_holds_the_others():
    from ctr_model.params import load_tube_set
    from ctr_msgs_py.parameters import ConfigError

    from conftest import ROOT

    three = load_tube_set(ROOT / 'config' / 'three_tubes.yaml')
    rig = RigPlant(ideal(), tubes=three)
    assert rig.driven == ('inner_rotation', 'inner_translation')   # the innermost tube's, by default
    assert rig.joint_names == ('outer_rotation', 'middle_rotation', 'inner_rotation',
                               'outer_translation', 'middle_translation', 'inner_translation')
    rig = RigPlant(ideal(joints=('inner_rotation', 'middle_rotation')), tubes=three,
                   initial={'middle_translation': 0.01})
    assert rig.driven == ('middle_rotation', 'inner_rotation')    # in the tubes' joint order
    result = rig.command_joints({'inner_rotation': 1.0, 'middle_translation': 0.02,
                                 'middle_rotation': 0.5})
    assert result.undriven == ('middle_translation',) and result.clamps == ()
    reading = rig.step(10.0)
    assert reading.joints == ('middle_rotation', 'inner_rotation')
    assert reading.joint_readings == (quantize(0.5, DEGREE), quantize(1.0, DEGREE))
    assert rig.positions()['middle_translation'] == 0.01        # held at its start
    assert rig.positions()['outer_rotation'] == 0.0
    from ctr_rig_driver.elastic import solve_at
    assert reading.true_twist == pytest.approx(solve_at(three, rig.positions()).distal_twist, abs=1e-9)
    # the reset puts the driven rotations back at 0; what it does not drive stays
    rig.reset(rotation=0.0, positions={'middle_rotation': 0.0})
    assert rig.positions() == {**dict.fromkeys(rig.joint_names, 0.0), 'middle_translation': 0.01}
    with pytest.raises(ConfigError, match=r"^joints: 'inner_twist' is not a joint of these tubes \(they "
                                          r'have outer_rotation, middle_rotation, inner_rotation, '):
        RigPlant(ideal(joints=('inner_twist',)), tubes=three)
    with pytest.raises(ConfigError, match=r"^joints: 'inner_rotation' is named twice$"):
        PlantParameters(joints=('inner_rotation', 'inner_rotation'))
    with pytest.raises(ConfigError, match=r'^hysteresis_model: moment_friction acts at the distal '
                                          r'contact of two tubes; these are 3'):
        RigPlant(PlantParameters(hysteresis_model='moment_friction'), tubes=three)
    # the two-tube rig: its two joints, the paper's 2-DOF rig
    assert RigPlant(ideal()).driven == ('inner_rotation', 'inner_translation')


def test_list_valued_plant_overrides():
    from ctr_rig_driver.sim.parameters import plant_overrides

    assert plant_overrides(['joints=inner_rotation, inner_translation']) == {
        'joints': ['inner_rotation', 'inner_translation']}
    with pytest.raises(ValueError, match=r"^--plant-param joints: 'inner_rotation' is named twice$"):
        plant_overrides(['joints=inner_rotation,inner_rotation'])
