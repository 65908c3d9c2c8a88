"""Calibration (ctr_rig_driver.analysis.calibration): least squares of the G scale and hysteresis
half-width, offline on the plant's own sweeps (precise, no processes) and on a bag."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ctr_rig_driver.analysis import cli
from ctr_rig_driver.analysis.calibration import fit, model_twist
from ctr_rig_driver.rig import DEGREE
from ctr_rig_driver.sim.parameters import PlantParameters
from ctr_rig_driver.sim.plant import RigPlant, sweep_readings, up_down_sweep

from test_analyze import CONFIG, protocol, write_protocol_bag

SWEEP = up_down_sweep()                      # 0 -> 360 -> 0 deg, 1 deg steps
DIRECTION = np.where(np.arange(SWEEP.size) <= np.argmax(SWEEP), 1, -1)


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


# --------------------------------------------------------------------------- the reading model

import json  # noqa: E402

import reading_runs as runs  # noqa: E402
from ctr_model.reading import ReadingModel  # noqa: E402
from ctr_msgs_py.param_file import load_parameters  # noqa: E402
from ctr_rig_driver.analysis.calibration import fit as fit_half_width  # noqa: E402
from ctr_rig_driver.analysis.reading_calibration import CalibrationRun, fit_reading  # noqa: E402
from ctr_rig_driver.analysis.steps import _directions  # noqa: E402


def half_width_prediction(kind):
    """model -/+ h calibrated on the same paper run: the comparison the README tabulates."""
    paper = runs.inputs('paper')
    h = fit_half_width(runs.tubes(), paper, _directions(paper)[0],
                       runs.readings('paper', runs.CALIBRATION_SEED))
    x = runs.inputs(kind)
    return model_twist(runs.tubes(), x, 0.0, h.shear_modulus_scale) - \
        _directions(x)[0] * h.hysteresis_half_width


def test_default_plant_calibrated_on_paper_predicts_minor_loops_on_another_seed():
    cal = runs.calibration()
    assert cal.kind == 'prandtl_ishlinskii'          # the richer form is not needed here
    measured = runs.readings('minor-loops')
    rms, worst = runs.errors_deg(runs.predicted(cal, 'minor-loops'), measured)
    assert rms <= 0.5 and worst <= 2.0
    assert runs.errors_deg(model_twist(runs.tubes(), runs.inputs('minor-loops')), measured)[0] > 5.0
    assert runs.errors_deg(half_width_prediction('minor-loops'), measured)[0] > 1.5
    assert abs(cal.shear_modulus_scale - 1.0) <= 3 * cal.fit.shear_modulus_scale_uncertainty + 1e-3


def test_default_plant_calibration_predicts_a_random_walk():
    rms, worst = runs.errors_deg(runs.predicted(runs.calibration(), 'random'), runs.readings('random'))
    assert rms <= 0.5 and worst <= 2.0


def test_moment_friction_plant_calibrated_and_predicted():
    cal = runs.calibration('moment_friction')
    assert cal.kind == 'moment_friction'             # chosen by the readings, not told
    measured = runs.readings('minor-loops', hysteresis_model='moment_friction')
    rms, worst = runs.errors_deg(runs.predicted(cal, 'minor-loops'), measured)
    assert rms <= 0.8 and worst <= 2.0
    pi = runs.calibration('moment_friction', 'prandtl_ishlinskii')
    assert runs.errors_deg(runs.predicted(pi, 'minor-loops'), measured)[0] > 1.5
    random = runs.readings('random', hysteresis_model='moment_friction')
    assert runs.errors_deg(runs.predicted(cal, 'random'), random)[0] <= 0.8


def _experiment_record(folder, seed):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / 'experiment.json').write_text(json.dumps({
        'protocol': {'kind': 'paper', 'step_deg': 3.0}, 'plant_overrides': {'seed': seed},
        'options': {'config': str(CONFIG)}, 'started_at': '2026-01-01T00:00:00'}))


def test_write_config_is_a_complete_parameter_file_for_both_nodes(tmp_path, capsys):
    from ctr_model.node import model_node
    from ctr_rig_driver.nodes import twist_controller

    _experiment_record(tmp_path / 'run', 5)
    plant = RigPlant(PlantParameters(rotation_rate=20.0, shear_modulus_scale=0.9, seed=5))
    bag = write_protocol_bag(tmp_path / 'run' / 'bag', protocol(3.0), plant)
    out = tmp_path / 'calibrated.yaml'
    assert cli.calibrate_main([str(bag), '--config', str(CONFIG), '--write-config', str(out)]) == 0
    printed = capsys.readouterr().out
    assert 'reading model: prandtl_ishlinskii' in printed and f'wrote {out}' in printed
    text = out.read_text()
    values = load_parameters(out)
    base = load_parameters(CONFIG)
    scale = values['tubes.outer.shear_modulus'] / base['tubes.outer.shear_modulus']
    assert values['tubes.inner.shear_modulus'] == pytest.approx(scale * base['tubes.inner.shear_modulus'])
    assert abs(scale - 0.9) <= 5e-3
    assert {k: v for k, v in values.items() if not k.startswith(('tubes.', 'reading.'))} == \
        {k: v for k, v in base.items() if not k.startswith(('tubes.', 'reading.'))}
    model = ReadingModel.from_parameters(values)
    assert model.kind == 'prandtl_ishlinskii' and model.size == 14
    assert 2 * model.saturated_lag == pytest.approx(math.radians(13.0), abs=math.radians(1.0))
    # the record, as comments: uncertainties, the source, its seeds and configuration
    comments = [line for line in text.splitlines() if line.startswith('#')]
    assert any(line.startswith('# Shear modulus scale (both tubes): ') and '+/-' in line
               for line in comments)
    assert any('saturated lag' in line and '+/-' in line for line in comments)
    assert f'# Input configuration: {CONFIG}' in comments
    assert any(str(bag) in line for line in comments)
    assert any('plant seed 5' in line for line in comments)
    # both nodes take it at start (the same check their main() runs)
    model_node.startup_check(values)
    twist_controller.startup_check(values)
    # an existing file is not replaced without --force
    before = out.read_bytes()
    assert cli.calibrate_main([str(bag), '--write-config', str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f'calibrate: --write-config: {out} already exists (use --force to replace it)'
    assert out.read_bytes() == before
    assert cli.calibrate_main([str(bag), '--write-config', str(out), '--force',
                               '--reading-model', 'prandtl_ishlinskii', '--elements', '6']) == 0
    assert ReadingModel.from_parameters(load_parameters(out)).size == 6


def test_runs_at_two_translations_are_calibrated_together(tmp_path, capsys):
    bags = []
    for i, d in enumerate((0.0, 0.02)):
        plant = RigPlant(PlantParameters(rotation_rate=20.0, seed=i))
        bags.append(write_protocol_bag(tmp_path / f'run{i}' / 'bag', protocol(3.0), plant,
                                       translation=d))
    out = tmp_path / 'both.yaml'
    assert cli.calibrate_main([str(b) for b in bags] + ['--write-config', str(out)]) == 0
    printed = capsys.readouterr().out
    assert 'in 2 runs' in printed and f'{bags[0]}: shear modulus scale' in printed
    assert 'at translation 0.02 m' in out.read_text()
    # one relaxed start per run: the model fits both to the floor
    rms = float(printed.split('deg (elastic model) -> ')[1].split(' deg')[0])
    assert rms <= 0.45
    assert cli.calibrate_main([str(b) for b in bags] + ['--reading-model', 'moment_friction']) == 2
    err = capsys.readouterr().err.strip()
    assert err == ('calibrate: moment_friction: runs at several translations (0, 0.02 m) cannot '
                   'be fitted together (the contact differs); fit one translation, or '
                   'prandtl_ishlinskii')


def test_bad_calibration_requests_are_one_line(tmp_path, capsys):
    bag = write_protocol_bag(tmp_path / 'bag', protocol(30.0),
                             RigPlant(PlantParameters(rotation_rate=20.0)))
    assert cli.calibrate_main([str(bag), '--elements', '0']) == 2
    assert capsys.readouterr().err.strip() == \
        'calibrate: elements: expected an integer >= 1, got 0'
    with pytest.raises(ValueError, match='^calibration: no runs$'):
        fit_reading(runs.tubes(), [])
    with pytest.raises(ValueError, match='^--reading-model: expected one of auto, prandtl_ishlinskii'):
        fit_reading(runs.tubes(), [CalibrationRun(np.zeros(3), np.zeros(3), 0.0)], 'bouc_wen')


def test_the_calibration_figure_draws_the_reading_models_residuals_beside_the_old_fit(
        tubes, tmp_path, monkeypatch):
    """calibration.png: the elastic model, the model -/+ h fit and the reading model's fit
    (what calibrate and the demo write) on one pair of axes, each RMS in the legend; the
    reading model's RMS is that of its residuals drawn, and summary.json carries it."""
    from ctr_rig_driver.analysis import plots, report
    from ctr_rig_driver.analysis import steps as analysis_steps
    from ctr_rig_driver.analysis.reading_calibration import fit_reading, residuals, run_from_steps

    drawn = {}
    plot = plots.plot_calibration

    def spy(*args, **kwargs):
        drawn['labels'] = plot(*args, **kwargs)
        drawn['residuals'] = args[5] if len(args) > 5 else kwargs.get('reading_residuals')
        return drawn['labels']
    monkeypatch.setattr(report, 'plot_calibration', spy)
    bag = write_protocol_bag(tmp_path / 'run' / 'bag', protocol(5.0),
                             RigPlant(PlantParameters(rotation_rate=50.0, seed=1)))
    summary = report.analyze(bag, config=CONFIG)
    assert (tmp_path / 'run' / 'calibration.png').read_bytes().startswith(b'\x89PNG')
    cal = summary['calibration']
    steps = analysis_steps.extract_steps(analysis_steps.read_experiment_bag(bag))
    expected = fit_reading(tubes, [run_from_steps(steps, str(bag))])
    reading = cal['reading_model']
    assert reading['kind'] == expected.kind == 'prandtl_ishlinskii'
    assert reading['rms_deg'] == pytest.approx(math.degrees(expected.fit.rms), abs=1e-9)
    resid = np.asarray(drawn['residuals'])[steps.settled]
    assert math.degrees(float(np.sqrt(np.mean(resid ** 2)))) == pytest.approx(
        reading['rms_deg'], abs=1e-9)
    assert np.allclose(residuals(expected, tubes), drawn['residuals'], equal_nan=True)
    assert drawn['labels'] == [
        f'elastic model, before (RMS {cal["rms_before_deg"]:.2f} deg)',
        f'model -/+ h (RMS {cal["rms_after_deg"]:.2f} deg)',
        f'reading model, prandtl_ishlinskii (RMS {reading["rms_deg"]:.2f} deg)']
    assert reading['rms_deg'] < 0.5 < cal['rms_after_deg']    # the reading model's the better
    assert (f'calibration: reading model prandtl_ishlinskii: RMS {reading["rms_elastic_deg"]:.2f}'
            f' -> {reading["rms_deg"]:.2f} deg') in report.headline(summary)
