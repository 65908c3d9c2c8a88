"""Analyse a recorded twist experiment: bag -> twist.csv, summary.json, plots, calibration.

Outputs (in the output folder, default the bag's parent; existing files are not
overwritten without ``force``): ``twist.csv``, ``summary.json``, ``fig8_twist.png`` (model
line, forward readings averaged over repetitions as dots), ``fig9_hysteresis.png``
(forward and reverse readings, the largest difference annotated in degrees and in % of
full scale), ``centerline_3d.png`` (the core's centerline at several inputs) and
``calibration.png`` (residuals before and after the fits, on one pair of axes: the
``model -/+ h`` fit and the reading model's, each RMS in the legend; summary.json's
``calibration.reading_model``). Angles in the outputs are in degrees (the paper's unit;
the bag is in rad).

A loaded run (a tip wrench in the bag, gravity in the runner's experiment.json) is analysed
under its load: the model error is the reading minus the loaded prediction, the fits and the
core's lines are made under it, Fig. 8 draws the free (unloaded) line beside the loaded one,
and summary.json's ``load`` compares the reading with both.

Two configurations: ``config``, the base (the rig's tubes as configured, which the
least-squares calibration starts from), and ``model_config``, the model side (the tubes
the model node was given: its elastic line on Fig. 8, its predictions where the bag has
none, the centerline); by default the same file.
"""
from __future__ import annotations

import csv
from datetime import datetime
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ctr_msgs_py import contract

from ctr_model.params import default_params_file, load_tube_set

from ..bag import read as bag_read
from ..rig import PAPER_LOOP_PERCENT, PAPER_LOOP_WIDTH_DEG
from .calibration import calibrate_steps
from .reading_calibration import fit_reading, residuals, run_from_steps, run_metadata
from .plots import plot_calibration, plot_centerline, plot_fig8, plot_fig9
from .statistics import recording_total, summarize
from .steps import AnalysisError, Steps, extract_steps, read_experiment_bag

__all__ = ['AnalysisError', 'OUTPUT_FILES', 'write_csv', 'analyze', 'headline', 'recording_line',
           'run_gravity']

OUTPUT_FILES = {
    'csv': 'twist.csv',
    'summary': 'summary.json',
    'fig8': 'fig8_twist.png',
    'fig9': 'fig9_hysteresis.png',
    'centerline': 'centerline_3d.png',
    'calibration': 'calibration.png',
}


def _inside(folder: Path, name: str) -> Path:
    """``folder / name``, refusing anything that would land outside ``folder``."""
    path = (folder / name).resolve()
    if path.parent != folder.resolve():
        raise AnalysisError(f'output {name!r} would leave the folder {folder}')
    return path


def write_csv(steps: Steps, path: Path) -> None:
    """twist.csv; a loaded run's also has the free (unloaded) prediction and the tip force."""
    loaded = steps.loaded and steps.free_model is not None
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['step', 'time_s', 'repetition', 'leg', 'direction', 'input_deg',
                    'reading_deg', 'model_deg', 'error_deg', 'predicted_reading_deg',
                    'reading_error_deg', 'translation_m', 'settled']
                   + (['free_model_deg', 'tip_force_x_n', 'tip_force_y_n', 'tip_force_z_n',
                       'tip_moment_x_nm', 'tip_moment_y_nm', 'tip_moment_z_nm'] if loaded else []))
        for i in range(len(steps)):
            def deg(v):
                return '' if not np.isfinite(v) else f'{math.degrees(v):.6f}'
            w.writerow([i, f'{steps.time[i] - steps.time[0]:.6f}', int(steps.repetition[i]),
                        int(steps.leg[i]), 'forward' if steps.direction[i] > 0 else 'reverse',
                        deg(steps.input[i]), deg(steps.reading[i]), deg(steps.model[i]),
                        deg(steps.error[i]), deg(steps.predicted_reading[i]),
                        deg(steps.reading_error[i]), f'{steps.translation[i]:.6g}',
                        int(bool(steps.settled[i]))]
                       + ([deg(steps.free_model[i])] + [f'{v:.9g}' for v in steps.wrench[i]]
                          if loaded else []))


def analyze(bag_path: str | Path, output: str | Path | None = None,
            config: str | Path | None = None, calibrate: bool = True,
            force: bool = False, model_config: str | Path | None = None) -> dict[str, Any]:
    """Analyse the bag; write the outputs into ``output``; return the summary dict.

    The summary gets an ``outputs`` entry: file kind -> file name (relative to output).
    """
    bag_path = Path(bag_path)
    out = Path(output) if output is not None else bag_path.resolve().parent
    paths = {kind: _inside(out, name) for kind, name in OUTPUT_FILES.items()}
    if not force:
        existing = [p.name for p in paths.values() if p.exists()]
        if existing:
            raise AnalysisError(f'{out} already holds {", ".join(existing)}; '
                                f'use --output or --force')
    config = Path(config) if config else default_params_file()
    tubes = load_tube_set(config)
    model_tubes = load_tube_set(model_config) if model_config else tubes
    bag = read_experiment_bag(bag_path)
    steps = extract_steps(bag, model_tubes, gravity=run_gravity(bag_path))
    counts = bag_read.topic_counts(bag_path)
    result = calibrate_steps(steps, tubes) if calibrate and steps.settled.sum() >= 3 else None
    reading, reading_note = _reading_fit(steps, tubes, bag_path) if result is not None else (None, None)
    summary = summarize(steps, counts, result)
    if summary.get('calibration') is not None:
        summary['calibration']['reading_model'] = (
            {'kind': reading.kind, 'rms_deg': math.degrees(reading.fit.rms),
             'max_abs_deg': math.degrees(reading.fit.max_abs),
             'rms_elastic_deg': math.degrees(reading.fit.rms_elastic),
             'shear_modulus_scale': reading.shear_modulus_scale,
             'shear_modulus_scale_uncertainty': reading.fit.shear_modulus_scale_uncertainty}
            if reading is not None else {'kind': None, 'why': reading_note})
    summary['recording'] = bag_read.recording(bag_path)
    summary['recording_total'] = recording_total(summary['recording'])
    summary['bag'] = str(bag_path)
    summary['config'] = str(config)
    summary['model_config'] = str(model_config or config)
    summary['analysed_at'] = datetime.now().isoformat(timespec='seconds')
    out.mkdir(parents=True, exist_ok=True)
    write_csv(steps, paths['csv'])
    plot_fig8(steps, paths['fig8'], model_tubes)
    plot_fig9(steps, summary, paths['fig9'])
    plot_centerline(steps, model_tubes, paths['centerline'])
    written = ['csv', 'fig8', 'fig9', 'centerline']
    if result is not None:
        plot_calibration(steps, tubes, result, paths['calibration'], reading,
                         residuals(reading, tubes) if reading is not None else None)
        written.append('calibration')
    written.append('summary')
    summary['outputs'] = {kind: OUTPUT_FILES[kind] for kind in written}
    paths['summary'].write_text(json.dumps(summary, indent=2) + '\n')
    return summary


def run_gravity(bag: str | Path):
    """The gravity (m/s^2) the run's nodes had on the tubes' weight, from the runner's
    experiment.json beside the bag (``--gravity``); None when it had none or there is no
    record (a bag another tool recorded: the analysis takes no weight of the tubes).
    """
    load = run_metadata(bag).get('load') or {}
    gravity = load.get('gravity')
    return tuple(float(g) for g in gravity) if gravity else None


def _reading_fit(steps: Steps, tubes, bag_path: Path):
    """(the reading model fitted to this run as ``calibrate`` fits it, None) or (None, why
    it could not be).
    """
    try:
        return fit_reading(tubes, [run_from_steps(steps, str(bag_path))]), None
    except ValueError as exc:   # TubeError is one: one line either way
        return None, str(exc)


def recording_line(total: dict | None) -> str:
    """What the recording holds and missed, one line (an incomplete bag says so)."""
    total = total or {}
    received = total.get('received', 0)
    if total.get('complete') is False:
        where = ', '.join(f'{t} {n}' for t, n in total.get('lost_on', {}).items())
        more = '' if total.get('lost') is not None else ' (and an unknown number elsewhere)'
        return (f'recording: INCOMPLETE: {sum(total.get("lost_on", {}).values())} messages '
                f'lost{more} ({where}); {received} recorded')
    if total.get('complete') is None:
        reasons = {t: r for t, r in total.get('unknown_on', {}).items() if r}
        if reasons:
            return (f'recording: {received} messages, lost unknown on '
                    + '; '.join(f'{t} ({r})' for t, r in reasons.items()))
        return (f'recording: {received} messages, lost unknown (a bag this project\'s '
                'recorder did not write, or a topic with several publishers whose history filled)')
    return f'recording: {received} messages, 0 lost'


def headline(summary: dict) -> str:
    """The few numbers a researcher looks at first, one per line."""
    big = summary['largest_forward_reverse_difference']
    err = summary['model_error']
    p = summary['protocol']
    lines = [f'steps: {p["steps"]} ({p["settled_steps"]} settled), {p["repetitions"]} '
             f'repetition(s), input {p["input_min_deg"]:.0f} -> {p["input_max_deg"]:.0f} deg']
    if big['value_deg'] is not None:
        lines.append(f'largest forward/reverse difference: {big["value_deg"]:.1f} deg '
                     f'({big["percent_of_full_scale"]:.1f} % of full scale) at input '
                     f'{big["at_input_deg"]:.0f} deg   [paper: {PAPER_LOOP_WIDTH_DEG:g} deg, '
                     f'{PAPER_LOOP_PERCENT:g} %]')
    avg = err['averaged_over_repetitions']
    if avg['rms_deg'] is not None:
        lines.append(f'model error (reading - model): RMS {avg["rms_deg"]:.2f} deg, largest '
                     f'{avg["max_abs_deg"]:.2f} deg (mean over repetitions); forward average: '
                     f'RMS {err["forward_average"]["rms_deg"]:.2f} deg')
    load = summary.get('load')
    if load:
        wrench = load['tip_wrench']
        what = ('tip wrench F = (' + ', '.join(f'{v:.4g}' for v in wrench[:3]) + ') N, M = ('
                + ', '.join(f'{v:.4g}' for v in wrench[3:]) + ') N m') if wrench else \
            f'{len(load["tip_wrenches"])} tip wrenches during the run'
        if load.get('gravity'):
            what += ', gravity (' + ', '.join(f'{g:g}' for g in load['gravity']) + ') m/s^2'
        loaded, free = load['reading_minus_loaded_model'], load['reading_minus_free_model']
        if loaded['rms_deg'] is not None and free['rms_deg'] is not None:
            lines.append(f'load: {what}; reading - loaded model RMS {loaded["rms_deg"]:.2f} deg, '
                         f'reading - free model RMS {free["rms_deg"]:.2f} deg (loaded - free: largest '
                         f'{load["loaded_minus_free_model"]["max_abs_deg"]:.2f} deg)')
        else:
            lines.append(f'load: {what}')
    pred = summary.get('reading_prediction') or {}
    if pred.get('rms_deg') is not None:
        lines.append(f'reading prediction (reading - predicted reading): RMS {pred["rms_deg"]:.2f} '
                     f'deg, largest {pred["max_abs_deg"]:.2f} deg over {pred["samples"]} steps')
        if pred.get('steps_without_a_prediction'):
            lines.append(f'reading prediction: {pred["steps_without_a_prediction"]} steps with no '
                         f'predicted reading (NaN on {contract.MODEL_DISK_READING} where the '
                         "model node's reading history failed, see its log, or no prediction "
                         'paired with the step)')
    else:
        lines.append(f'reading prediction: none (no {contract.MODEL_DISK_READING} in the bag)')
    cal = summary.get('calibration')
    if cal:
        lines.append(f'calibration: G scale {cal["shear_modulus_scale"]:.4f} +/- '
                     f'{cal["shear_modulus_scale_uncertainty"]:.4f}, hysteresis half-width '
                     f'{cal["hysteresis_half_width_deg"]:.2f} +/- '
                     f'{cal["hysteresis_half_width_uncertainty_deg"]:.2f} deg; RMS '
                     f'{cal["rms_before_deg"]:.2f} -> {cal["rms_after_deg"]:.2f} deg')
        reading = cal.get('reading_model') or {}
        if reading.get('kind'):
            lines.append(f'calibration: reading model {reading["kind"]}: RMS '
                         f'{reading["rms_elastic_deg"]:.2f} -> {reading["rms_deg"]:.2f} deg '
                         '(calibration.png draws both fits)')
    if 'recording_total' in summary:
        lines.append(recording_line(summary['recording_total']))
    return '\n'.join(lines)
