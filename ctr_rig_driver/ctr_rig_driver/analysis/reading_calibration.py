"""Calibration of what the disk reads: the elastic scale and a reading model, fitted to one
or more recorded runs, and the parameter file the nodes read it from.

The fit itself is the core's (``ctr_model.reading.fit``): the shear-modulus scale
of both tubes by a 1-D search, the reading model's weights by non-negative least squares
on the play basis along each run's elastic path, every run starting relaxed (the runner
resets the rig at the start of a run). Runs at several translations are laid end to end,
each with its own elastic path. Which form is fitted:

* ``prandtl_ishlinskii``: plays of constant width;
* ``moment_friction``: plays whose widths follow the distal contact (interaction moment,
  compliance, and constant widths offered together; NNLS keeps what the readings need);
  its contact is taken from the calibrated tubes at the run's translation, so its runs
  must share one translation;
* ``auto`` (default): both; moment friction only when its Bayesian information criterion
  n ln(RSS / n) + k ln(n) (k: the weights above 0, plus the scale) is lower than
  Prandtl-Ishlinskii's by more than BIC_MARGIN (very strong evidence), so the richer form
  (whose inverse is a root, not a formula) is chosen only when the readings need it.

:func:`write_parameter_file` writes a complete ROS 2 parameter file: the input
configuration with the calibrated shear moduli and the ``reading.*`` values, and the
uncertainties, sources, seeds and configuration as comments. Angles rad, lengths m.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml

from ctr_model.mechanics import TubeError, TubeSet
from ctr_model.reading import (DEFAULT_ELEMENTS, MomentContact, ReadingFit, fit_with_shear_modulus_scale,
                              readings_along, relaxed_state)
from ctr_msgs_py.param_file import RosYamlLoader, WILDCARDS

from .calibration import model_twist, unloaded

__all__ = ['FIT_KINDS', 'CalibrationRun', 'ReadingCalibration', 'fit_reading', 'residuals',
           'run_from_steps', 'run_metadata', 'parameter_values', 'write_parameter_file']

FIT_KINDS = ('auto', 'prandtl_ishlinskii', 'moment_friction')
SCALE_BOUNDS = (0.5, 2.0)
"""Search range of the shear-modulus scale."""
BIC_MARGIN = 10.0


@dataclass(frozen=True)
class CalibrationRun:
    """One recorded run: every step's input (rad, in protocol order) and its settled disk
    reading (rad, NaN where the step did not settle: the path still passes through it), at
    one translation (m). ``source`` names it (the bag); ``metadata`` is what is known of
    how it was made (protocol, seeds, plant), for the record.
    """

    inputs: np.ndarray
    readings: np.ndarray
    translation: float
    source: str = ''
    metadata: dict = field(default_factory=dict)
    load: Any = None
    """The run's load (``elastic.Load``, one per step, or None), as ``model_twist`` takes it."""


@dataclass(frozen=True)
class ReadingCalibration:
    """The chosen fit and what it was chosen from. ``candidates``: kind -> (RMS rad, BIC)."""

    kind: str
    fit: ReadingFit
    runs: tuple
    candidates: dict
    requested: str

    @property
    def shear_modulus_scale(self) -> float:
        return float(self.fit.shear_modulus_scale)

    def describe(self) -> str:
        """A few lines for a terminal."""
        fit = self.fit
        others = ', '.join(f'{k} RMS {math.degrees(rms):.3f} deg (BIC {bic:.0f})'
                           for k, (rms, bic) in self.candidates.items())
        return (f'reading model: {self.kind} ({fit.active} of {fit.model.size + 1} weights '
                f'active), G scale {fit.shear_modulus_scale:.4f} +/- '
                f'{fit.shear_modulus_scale_uncertainty:.4f}, gain {fit.gain:.4f} +/- '
                f'{fit.gain_uncertainty:.4f}, saturated lag {math.degrees(fit.saturated_lag):.2f} '
                f'+/- {math.degrees(fit.saturated_lag_uncertainty):.2f} deg\n'
                f'RMS error {math.degrees(fit.rms_elastic):.2f} deg (elastic model) -> '
                f'{math.degrees(fit.rms):.3f} deg (largest {math.degrees(fit.max_abs):.2f} deg), '
                f'{fit.samples} readings in {len(self.runs)} run{"s" if len(self.runs) != 1 else ""}'
                + (f'\ncandidates: {others}' if len(self.candidates) > 1 else ''))


def run_from_steps(steps, source: str = '', metadata: dict | None = None) -> CalibrationRun:
    """A CalibrationRun from an analysis's steps (``steps.Steps``), with their load;
    ValueError with fewer than 3 settled steps or more than one translation.
    """
    settled = np.asarray(steps.settled, dtype=bool)
    if settled.sum() < 3:
        raise ValueError(f'{source or "run"}: only {int(settled.sum())} settled steps')
    translation = np.asarray(steps.translation, dtype=float)[settled]
    d = float(np.median(translation))
    if np.max(np.abs(translation - d)) > 1e-4:
        raise ValueError(f'{source or "run"}: the translation changes during the run '
                         f'({np.min(translation):g} to {np.max(translation):g} m); calibrate '
                         'runs at one translation each')
    return CalibrationRun(np.asarray(steps.input, dtype=float),
                          np.where(settled, np.asarray(steps.reading, dtype=float), np.nan),
                          d, source, dict(metadata or {}), steps.load_of())


def run_metadata(bag: str | Path) -> dict:
    """What the runner recorded about the bag's run (``experiment.json`` beside it):
    protocol, plant overrides (seeds), configuration; {} when there is none (a bag
    recorded with another tool).
    """
    record = Path(bag).resolve().parent / 'experiment.json'
    try:
        data = json.loads(record.read_text())
    except (OSError, ValueError):
        return {}
    options = data.get('options') or {}
    out = {'protocol': data.get('protocol'), 'plant': data.get('plant_overrides'),
           'config': options.get('config'), 'model_config': options.get('model_config'),
           'started_at': data.get('started_at'), 'load': data.get('load')}
    return {k: v for k, v in out.items() if v is not None}


def _bic(fit: ReadingFit) -> float:
    n = fit.samples
    rss = max(fit.rms ** 2 * n, 1e-300)
    return float(n * math.log(rss / n) + (fit.active + 1) * math.log(n))


def fit_reading(tubes, runs: Sequence[CalibrationRun], kind: str = 'auto',
                elements: int = DEFAULT_ELEMENTS) -> ReadingCalibration:
    """Fit the shear-modulus scale and a reading model of ``kind`` (FIT_KINDS) to ``runs``
    on ``tubes`` (the model's TubeSet as configured: scale 1 is the model as it stands).
    Raises TubeError or ValueError with one line.
    """
    if kind not in FIT_KINDS:
        raise ValueError(f'--reading-model: expected one of {", ".join(FIT_KINDS)}, got {kind!r}')
    runs = tuple(runs)
    if not runs:
        raise ValueError('calibration: no runs')
    inputs = [np.asarray(r.inputs, dtype=float) for r in runs]
    readings = np.concatenate([np.asarray(r.readings, dtype=float) for r in runs])
    starts = np.cumsum([0] + [x.size for x in inputs[:-1]]).tolist()

    def elastic_path(scale: float) -> np.ndarray:
        return np.concatenate([model_twist(tubes, x, r.translation, scale, r.load)
                               for x, r in zip(inputs, runs)])

    translations = sorted({round(r.translation, 6) for r in runs})
    kinds = ('prandtl_ishlinskii', 'moment_friction') if kind == 'auto' else (kind,)
    fits: dict[str, ReadingFit] = {}
    problems = {}
    for which in kinds:
        options: dict[str, Any] = {}
        if which == 'moment_friction':
            if not isinstance(tubes, TubeSet):
                problems[which] = ('moment_friction: the distal contact of two tubes; these are '
                                   f'{tubes.count} (fit prandtl_ishlinskii)')
                continue
            if len(translations) > 1:
                problems[which] = (f'moment_friction: runs at several translations '
                                   f'({", ".join(f"{d:g}" for d in translations)} m) cannot be '
                                   'fitted together (the contact differs); fit one translation, '
                                   'or prandtl_ishlinskii')
                continue
            d = runs[0].translation
            try:
                MomentContact.from_tubes(tubes, d).check_compliance()
            except TubeError as exc:
                problems[which] = f'moment_friction: {exc}'
                continue
            options['contact'] = lambda scale: MomentContact.from_tubes(
                tubes.with_shear_modulus_scale(scale), d)
        fits[which] = fit_with_shear_modulus_scale(
            elastic_path, readings, kind=which, scale_bounds=SCALE_BOUNDS, elements=elements,
            relaxed_at=starts, **options)
    if not fits:
        raise ValueError(next(iter(problems.values())))
    candidates = {k: (f.rms, _bic(f)) for k, f in fits.items()}
    chosen = next(iter(fits))
    if len(fits) == 2 and candidates['moment_friction'][1] < \
            candidates['prandtl_ishlinskii'][1] - BIC_MARGIN:
        chosen = 'moment_friction'

    return ReadingCalibration(chosen, fits[chosen], runs, candidates, kind)


def residuals(calibration: ReadingCalibration, tubes) -> np.ndarray:
    """Reading - the fitted reading model along each run (rad, in the runs' order; NaN where
    a step did not settle): each run relaxed at its start on the calibrated elastic path, as
    the fit has it, so their RMS is the fit's.
    """
    model = calibration.fit.model
    out = []
    for run in calibration.runs:
        path = model_twist(tubes, np.asarray(run.inputs, dtype=float), run.translation,
                           calibration.shear_modulus_scale, run.load)
        predicted, _ = readings_along(model, relaxed_state(model, path[0]), path)
        out.append(np.asarray(run.readings, dtype=float) - predicted)
    return np.concatenate(out)


# --------------------------------------------------------------------------- the parameter file

class _Dumper(yaml.SafeDumper):
    """Nested mappings as blocks, lists on one line: as config/rig.yaml is written."""


_Dumper.add_representer(list, lambda dumper, data: dumper.represent_sequence(
    'tag:yaml.org,2002:seq', data, flow_style=True))


def _wildcard_section(raw: dict) -> dict:
    for key in WILDCARDS:
        if isinstance(raw.get(key), dict) and isinstance(raw[key].get('ros__parameters'), dict):
            return raw[key]['ros__parameters']
    raise ValueError('the configuration has no /** section with ros__parameters (the tubes '
                     'every node reads)')


def parameter_values(calibration: ReadingCalibration, tubes) -> dict[str, Any]:
    """The calibrated values as flat parameter names: both shear moduli (Pa) and
    ``reading.*`` (the contact of a moment-friction model left out: the nodes take it from
    their calibrated tubes at the translation they are at).
    """
    scale = calibration.shear_modulus_scale
    values = {name: g * scale for name, g in _shear_moduli(tubes)}
    values.update({k: v for k, v in calibration.fit.model.as_parameters().items()
                   if not k.startswith('reading.contact.')})
    return values


def _shear_moduli(tubes) -> list[tuple[str, float]]:
    """(parameter name, G in Pa) of every tube: tubes.outer/inner for two, tubes.<name> for N."""
    if isinstance(tubes, TubeSet):
        pairs = (('outer', tubes.outer), ('inner', tubes.inner))
    else:
        pairs = tuple(zip(tubes.names, tubes.tubes))
    return [(f'tubes.{name}.shear_modulus', float(tube.shear_modulus)) for name, tube in pairs]


def _set(section: dict, name: str, value) -> None:
    *path, last = name.split('.')
    for key in path:
        section = section.setdefault(key, {})
    section[last] = value


def _deg(value: float) -> str:
    return f'{math.degrees(value):.3f} deg'


def _comments(calibration: ReadingCalibration, tubes, config: Path) -> list[str]:
    fit = calibration.fit
    model = fit.model
    lines = [
        f'Calibrated by ctr_rig_driver calibrate on {datetime.now().isoformat(timespec="seconds")}.',
        f'Input configuration: {config}',
        f'Shear modulus scale ({"both tubes" if isinstance(tubes, TubeSet) else "every tube"}): '
        f'{fit.shear_modulus_scale:.6f} +/- '
        f'{fit.shear_modulus_scale_uncertainty:.6f} (1 sigma); '
        + ', '.join(f'{name.split(".")[1]} G {g:.6g} -> {g * fit.shear_modulus_scale:.6g} Pa'
                    for name, g in _shear_moduli(tubes)),
        f'Reading model: {calibration.kind} (asked: {calibration.requested}), {model.size} plays, '
        f'{fit.active} weights above 0',
        f'  gain (linear weight + weights): {fit.gain:.5f} +/- {fit.gain_uncertainty:.5f}',
        f'  saturated lag (sum of weight x threshold): {_deg(fit.saturated_lag)} +/- '
        f'{_deg(fit.saturated_lag_uncertainty)}',
        f'  linear weight: {model.linear_weight:.5f} +/- {fit.linear_weight_uncertainty:.5f}',
    ]
    for i, (r, w, u) in enumerate(zip(model.thresholds, model.weights, fit.weight_uncertainties)):
        if w > 0.0:
            how = f' ({model.scalings[i]})' if model.kind == 'moment_friction' else ''
            lines.append(f'  play {i}{how}: threshold {_deg(r)}, weight {w:.5f} +/- {u:.5f}')
    lines.append(f'  (weights at 0 have no uncertainty; single weights are strongly correlated, '
                 f'the gain and the lag are the meaningful combinations; uncertainties widened '
                 f'x{fit.uncertainty_inflation:.2f} for serial correlation)')
    lines.append(f'Fit: RMS {_deg(fit.rms)} (largest {_deg(fit.max_abs)}) over {fit.samples} '
                 f'readings; the elastic model alone: RMS {_deg(fit.rms_elastic)}')
    for name, (rms, bic) in calibration.candidates.items():
        lines.append(f'  candidate {name}: RMS {_deg(rms)}, BIC {bic:.1f}')
    lines.append('Runs:')
    for run in calibration.runs:
        settled = int(np.isfinite(run.readings).sum())
        lines.append(f'  {run.source or "(unnamed)"}: {run.inputs.size} steps ({settled} settled) '
                     f'at translation {run.translation:g} m' + _load_words(run.load))
        meta = run.metadata
        if meta:
            plant = meta.get('plant') or {}
            protocol = meta.get('protocol') or {}
            seeds = f'plant seed {plant.get("seed", 0)}'
            if protocol.get('kind') == 'random':
                seeds += f', protocol seed {protocol.get("seed")}'
            lines.append(f'    protocol {protocol.get("kind", "paper")}, {seeds}, plant '
                         f'{json.dumps(plant, sort_keys=True)}, config {meta.get("config")}')
        else:
            lines.append('    no experiment.json beside the bag: protocol and seeds unknown')
    return lines


def _load_words(load) -> str:
    """', under a tip wrench [...] N, N m' for a loaded run ('' unloaded)."""
    if unloaded(load):
        return ''
    if isinstance(load, (list, tuple)):
        return ', under a tip load that changed during the run'
    text = f', under the tip wrench {[round(v, 9) for v in load.wrench]} (N, N m)'
    return text + (f' and gravity {list(load.gravity)} m/s^2' if any(load.gravity) else '')


def write_parameter_file(path: str | Path, config: str | Path, calibration: ReadingCalibration,
                         tubes, force: bool = False) -> Path:
    """Write ``config`` (a ROS 2 parameter file: its ``/**`` section holds the tubes) with
    the calibrated values into ``path``; refuses an existing file unless ``force``.
    ValueError with one line.
    """
    path, config = Path(path), Path(config)
    if path.exists() and not force:
        raise ValueError(f'--write-config: {path} already exists (use --force to replace it)')
    try:
        raw = yaml.load(config.read_text(), Loader=RosYamlLoader)
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f'--config: cannot read {config}: {str(exc).splitlines()[0]}') from None
    if not isinstance(raw, dict):
        raise ValueError(f'--config: {config} is not a ROS 2 parameter file')
    section = _wildcard_section(raw)
    reading = section.pop('reading', None)  # an earlier calibration's values go
    del reading
    for name, value in parameter_values(calibration, tubes).items():
        _set(section, name, value)
    text = '\n'.join('# ' + line for line in _comments(calibration, tubes, config))
    text += '\n' + yaml.dump(raw, Dumper=_Dumper, default_flow_style=False, sort_keys=False,
                             width=100)
    try:
        path.write_text(text)
    except OSError as exc:
        raise ValueError(f'--write-config: cannot write {path}: {exc.strerror or exc}') from None
    return path
