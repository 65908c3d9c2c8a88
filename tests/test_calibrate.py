"""Calibration (ctr_rig_driver.analysis.calibration): least squares of the G scale and hysteresis
half-width, offline on the plant's own sweeps (precise, no processes) and on a bag."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ctr_model.params import load_tube_set
from ctr_rig_driver.analysis import cli
from ctr_rig_driver.analysis.calibration import fit, model_twist
from ctr_rig_driver.rig import DEGREE
from ctr_rig_driver.sim.parameters import PlantParameters
from ctr_rig_driver.sim.plant import RigPlant, sweep_readings, up_down_sweep

from test_analyze import CONFIG, protocol, write_protocol_bag

SWEEP = up_down_sweep()                      # 0 -> 360 -> 0 deg, 1 deg steps
DIRECTION = np.where(np.arange(SWEEP.size) <= np.argmax(SWEEP), 1, -1)


@pytest.fixture(scope='module')
def tubes():
    return load_tube_set(CONFIG)


def sweep(**params):
    return sweep_readings(RigPlant(PlantParameters(rotation_rate=50.0, **params)), SWEEP)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_recovers_a_perturbed_shear_modulus_with_hysteresis_and_noise(tubes, seed):
    readings = sweep(shear_modulus_scale=0.9, seed=seed)
    result = fit(tubes, SWEEP, DIRECTION, readings)
    assert result.converged
    assert abs(result.shear_modulus_scale - 0.9) <= 2 * result.shear_modulus_scale_uncertainty
    assert 0 < result.shear_modulus_scale_uncertainty < 0.02
    # the plant's loop (13 deg by default) is not saturated near the ends: 2 h a bit below
    width = PlantParameters().hysteresis_width
    assert 0.8 * width <= result.loop_width <= 1.1 * width
    assert result.rms_after < 0.4 * result.rms_before
    assert result.uncertainty_inflation > 1.5  # stick-slip residuals are serially correlated


def test_recovers_the_scale_from_the_disk_scale_alone(tubes):
    readings = sweep(shear_modulus_scale=0.9, hysteresis_width=0.0, friction_noise=0.0)
    result = fit(tubes, SWEEP, DIRECTION, readings)
    assert abs(result.shear_modulus_scale - 0.9) <= 2 * result.shear_modulus_scale_uncertainty
    assert abs(result.hysteresis_half_width) <= 2 * result.hysteresis_half_width_uncertainty
    assert result.rms_after == pytest.approx(DEGREE / math.sqrt(12), rel=0.15)  # the scale
    assert math.degrees(result.rms_before) > 1.5


def test_unperturbed_plant_gives_scale_one_and_the_hysteresis(tubes):
    width = 0.2
    readings = sweep(hysteresis_width=width, friction_noise=0.0)
    result = fit(tubes, SWEEP, DIRECTION, readings)
    assert abs(result.shear_modulus_scale - 1.0) <= max(2 * result.shear_modulus_scale_uncertainty, 2e-3)
    assert result.loop_width == pytest.approx(width, rel=0.12)


def test_the_model_twist_depends_on_the_scale(tubes):
    x = np.radians([90.0])
    assert math.degrees(model_twist(tubes, x)[0]) == pytest.approx(66.4169, abs=1e-3)
    stiffer = model_twist(tubes, x, scale=2.0)[0]
    assert x[0] > stiffer > model_twist(tubes, x)[0]  # stiffer in torsion: closer to input


def test_bad_input_is_one_line(tubes):
    with pytest.raises(ValueError, match='at least 3'):
        fit(tubes, [0.0, 1.0], [1, 1], [0.0, np.nan])
    with pytest.raises(ValueError, match='same length'):
        fit(tubes, [0.0, 1.0], [1], [0.0, 1.0])


def test_calibrate_command_on_a_bag(tmp_path, capsys):
    plant = RigPlant(PlantParameters(rotation_rate=20.0, shear_modulus_scale=0.9))
    bag = write_protocol_bag(tmp_path / 'bag', protocol(3.0), plant)
    assert cli.calibrate_main([str(bag), '--config', str(CONFIG)]) == 0
    out = capsys.readouterr().out
    value, uncertainty = (float(v) for v in out.split('shear modulus scale ')[1].split(',')[0].split(' +/- '))
    assert abs(value - 0.9) <= 2 * uncertainty
    assert 'RMS error' in out
    assert cli.calibrate_main([str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith('calibrate: ')
