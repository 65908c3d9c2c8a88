"""Analyse a recorded twist experiment: bag -> twist.csv, summary.json, plots, calibration.

Usage::

    python -m ctr_rig_driver.analyze runs/20250101-120000/bag
    analyze BAG [--output DIR] [--config rig.yaml] [--no-calibrate] [--force]

Works on any rosbag2 bag holding the contract's topics, whoever recorded it (this
project's recorder or ``ros2 bag record`` on a real rig). Everything is paired from the
bag itself, never from the runner's state:

* steps: each rotation command (``ROTATION_COMMAND`` Float64, or ``JOINT_COMMANDS``
  naming ``inner_rotation``) opens a step that lasts until the next command (the last one
  until the end of the bag). A bag without commands (a rig turned by hand) is split into
  the plateaus of the rig's measured rotation instead.
* reading: the disk reading (``RIG_DISK_READING_STAMPED`` paired by stamp, else
  ``RIG_DISK_READING``) of the last rig sample (``RIG_JOINT_STATES``) that shows the
  indexer at the commanded input (within half its resolution) and at rest, in the run of
  such samples after the command (see ``extract_steps``). A step where the rig never got
  there is *unsettled*: kept in twist.csv, left out of the statistics.
* model prediction: the ``MODEL_DISTAL_TWIST`` the model made for the step's input (paired
  in order with ``MODEL_JOINT_STATES``, the joint values of each prediction), else the
  last twist of the step; where the bag has none (the model node skips superseded
  commands), the mechanics core's twist for the configured tubes.
* direction: +1 (forward, counter-clockwise) where the input rises, -1 where it falls; a
  repeated input takes the direction of the next change (so 0 -> 360 is forward including
  both ends, 359 -> 0 reverse). A repetition starts at each reverse -> forward turn.

Outputs (in ``--output``, default the bag's parent folder; existing files are not
overwritten without ``--force``): ``twist.csv``, ``summary.json``, ``fig8_twist.png``
(model line, forward readings averaged over repetitions as dots), ``fig9_hysteresis.png``
(forward and reverse readings, the largest difference annotated in degrees and in % of
full scale), ``centerline_3d.png`` (the core's centerline at several inputs) and
``calibration.png`` (residuals before and after the fit). Angles in the outputs are in
degrees (the paper's unit; the bag is in rad), lengths in mm in the plots.
"""
from __future__ import annotations

import argparse
import csv
from dataclasses import dataclass
from datetime import datetime
import json
import math
from pathlib import Path
import sys
from typing import Any

import numpy as np

from ctr_msgs_py import contract

from . import bagio
from .calibrate import CalibrationResult, fit, model_twist

__all__ = ['AnalysisError', 'Steps', 'read_experiment_bag', 'extract_steps', 'summarize',
           'analyze', 'load_tubes', 'default_config', 'calibrate_steps', 'OUTPUT_FILES', 'main']

DEGREE = math.pi / 180.0
EXIT_USAGE = 2

OUTPUT_FILES = {
    'csv': 'twist.csv',
    'summary': 'summary.json',
    'fig8': 'fig8_twist.png',
    'fig9': 'fig9_hysteresis.png',
    'centerline': 'centerline_3d.png',
    'calibration': 'calibration.png',
}

TOPICS = (contract.ROTATION_COMMAND, contract.JOINT_COMMANDS, contract.TRANSLATION_COMMAND,
          contract.RIG_JOINT_STATES, contract.RIG_DISK_READING,
          contract.RIG_DISK_READING_STAMPED, contract.MODEL_DISTAL_TWIST,
          contract.MODEL_JOINT_STATES)


class AnalysisError(Exception):
    """A bag that cannot be analysed; ``str()`` is one line."""


# --------------------------------------------------------------------------- configuration

def default_config() -> Path:
    """The rig's parameter file: the source tree's ``config/rig.yaml`` when running from
    source, else the installed ``share/ctr_model/config/rig.yaml``."""
    source = Path(__file__).resolve().parents[2] / 'config' / 'rig.yaml'
    if source.is_file():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('ctr_model')) / 'config' / 'rig.yaml'
    except Exception:  # no ament index: report the source path, which does not exist
        return source


def load_tubes(config: str | Path | None = None):
    """The model's TubeSet from a parameter file (default: ``default_config()``)."""
    from ctr_model.params import load_tube_set
    return load_tube_set(Path(config) if config else default_config())


# --------------------------------------------------------------------------- pairing

@dataclass
class Steps:
    """One entry per protocol step. Angles rad, translation m, times s since the epoch."""

    time: np.ndarray
    input: np.ndarray
    translation: np.ndarray
    direction: np.ndarray
    repetition: np.ndarray
    reading: np.ndarray
    model: np.ndarray
    settled: np.ndarray
    model_source: str = 'bag'
    """'bag': predictions from MODEL_DISTAL_TWIST; 'core': computed here; 'mixed'."""
    segmentation: str = 'commands'
    """'commands' or 'plateaus' (no commands in the bag)."""
    model_in_bag: np.ndarray | None = None
    """Per step: whether the prediction came from the bag (else from the core)."""

    def __len__(self) -> int:
        return int(self.input.size)

    @property
    def error(self) -> np.ndarray:
        """reading - model, rad (NaN where either is missing or the step is unsettled)."""
        return np.where(self.settled, self.reading - self.model, np.nan)

    @property
    def repetitions(self) -> int:
        return int(self.repetition.max()) if len(self) else 0


def read_experiment_bag(path: str | Path) -> dict[str, list]:
    """The contract's experiment topics of the bag at ``path``; AnalysisError if unreadable."""
    path = Path(path)
    if not (path / 'metadata.yaml').is_file():
        raise AnalysisError(f'{path}: not a rosbag2 bag folder (no metadata.yaml)')
    try:
        return bagio.read_bag(path, TOPICS)
    except Exception as exc:  # rosbags raises several types for damaged bags
        raise AnalysisError(f'{path}: cannot read the bag ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})') from None


def _joint_commands(bag, joint: str) -> tuple[np.ndarray, np.ndarray]:
    t, values = bagio.joint_state_series(bag, contract.JOINT_COMMANDS, [joint])
    keep = np.isfinite(values[:, 0])
    return t[keep], values[keep, 0]


def _commands(bag, float_topic: str, joint: str) -> tuple[np.ndarray, np.ndarray]:
    t1, v1 = bagio.float64_series(bag, float_topic)
    t2, v2 = _joint_commands(bag, joint)
    t = np.concatenate([t1, t2])
    v = np.concatenate([v1, v2])
    order = np.argsort(t, kind='stable')
    return t[order], v[order]


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


def _rig_ticks(bag) -> dict[str, np.ndarray]:
    """The rig's samples, one per joint state, in the order the rig published them.

    ``t``: bag log time, s; ``rotation``, ``rotation_velocity`` (NaN if not published),
    ``translation``; ``disk``: the disk reading of the same sample, rad: from
    RIG_DISK_READING_STAMPED by header stamp when the bag has it, else the RIG_DISK_READING
    received next after the joint state (the driver publishes the joint states first), else
    the latest before it; NaN where there is none."""
    items = bag.get(contract.RIG_JOINT_STATES, [])
    t, pos = bagio.joint_state_series(bag, contract.RIG_JOINT_STATES,
                                      [contract.INNER_ROTATION, contract.INNER_TRANSLATION])
    vel = np.full(len(items), np.nan)
    stamps = np.zeros(len(items), dtype=np.int64)
    for row, (_, msg) in enumerate(items):
        stamps[row] = _stamp_ns(msg)
        names = list(msg.name)
        if contract.INNER_ROTATION in names:
            i = names.index(contract.INNER_ROTATION)
            if i < len(msg.velocity):
                vel[row] = msg.velocity[i]
    disk = np.full(len(items), np.nan)
    stamped = bag.get(contract.RIG_DISK_READING_STAMPED, [])
    by_stamp = {}
    for _, msg in stamped:
        names = list(msg.name)
        if contract.DISK_READING_JOINT in names:
            i = names.index(contract.DISK_READING_JOINT)
            if i < len(msg.position) and _stamp_ns(msg) != 0:
                by_stamp[_stamp_ns(msg)] = float(msg.position[i])
    if by_stamp and stamps.any():
        disk = np.array([by_stamp.get(int(s), np.nan) for s in stamps])
    t_disk, v_disk = bagio.float64_series(bag, contract.RIG_DISK_READING)
    missing = np.isnan(disk)
    if missing.any() and t_disk.size:
        nxt = np.searchsorted(t_disk, t, side='left')  # first reading at or after the state
        bound = np.append(t[1:], np.inf)               # ... and before the next state
        pick = np.where((nxt < t_disk.size) & (t_disk[np.minimum(nxt, t_disk.size - 1)] < bound),
                        nxt, nxt - 1)
        ok = missing & (pick >= 0)
        disk[ok] = v_disk[pick[ok]]
    return {'t': t, 'rotation': pos[:, 0], 'translation': pos[:, 1],
            'rotation_velocity': vel, 'disk': disk}


def _disk(bag) -> tuple[np.ndarray, np.ndarray]:
    t, v = bagio.float64_series(bag, contract.RIG_DISK_READING)
    if t.size == 0:
        t, pos = bagio.joint_state_series(bag, contract.RIG_DISK_READING_STAMPED,
                                          [contract.DISK_READING_JOINT])
        v = pos[:, 0]
    return t, v


def _plateaus(t: np.ndarray, rotation: np.ndarray, velocity: np.ndarray, tol: float):
    """Steps from the rig's own motion: runs of samples at rest at one position.

    Returns (start times, end times, positions): a step ends at the first sample after its
    run (the rig moving again), so the disk reading published with its last still sample
    belongs to it."""
    still = np.isfinite(rotation) & ~(np.abs(np.nan_to_num(velocity)) > 1e-6)
    starts, ends, values = [], [], []
    i = 0
    while i < t.size:
        if not still[i]:
            i += 1
            continue
        j = i
        while j + 1 < t.size and still[j + 1] and abs(rotation[j + 1] - rotation[i]) <= tol:
            j += 1
        end = t[j + 1] if j + 1 < t.size else np.inf
        if j > i:  # at least two samples at rest: a plateau
            starts.append(t[i])
            ends.append(end)
            values.append(rotation[i])
        i = j + 1
    return np.asarray(starts), np.asarray(ends), np.asarray(values)


def _directions(inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(direction, repetition) per step: +1 where the input rose to this step, -1 where it
    fell; a repeated input (and the first step) takes the direction of the next change,
    forward if none follows. A repetition starts at each reverse -> forward turn."""
    n = inputs.size
    change = np.sign(np.diff(inputs)).astype(int)  # change[i]: from step i to step i + 1
    upcoming = np.zeros(n, dtype=int)  # upcoming[i]: first nonzero change[k], k >= i
    nxt = 0
    for i in range(n - 1, -1, -1):
        if i < n - 1 and change[i] != 0:
            nxt = change[i]
        upcoming[i] = nxt
    direction = np.zeros(n, dtype=int)
    for i in range(n):
        came = change[i - 1] if i > 0 else 0
        direction[i] = came or upcoming[i] or (direction[i - 1] if i > 0 else 1)
    repetition = np.ones(n, dtype=int)
    for i in range(1, n):
        repetition[i] = repetition[i - 1] + (1 if direction[i - 1] < 0 < direction[i] else 0)
    return direction, repetition


def extract_steps(bag, tubes=None, resolution: float = DEGREE,
                  rest_velocity: float = 1e-6) -> Steps:
    """Pair each protocol step's input with its settled reading and model prediction.

    A step's reading is the disk reading of the last rig sample at rest at the commanded
    input (within half the indexer's resolution) in the run of such samples that starts
    after its command. The run may reach past the next command as long as the rig has not
    moved yet (bag log times are receive times, and the sample the runner settled on can
    reach the recorder just after the next command does), but not past the command after.

    Args:
        bag: ``read_experiment_bag`` result (topic -> [(t_ns, msg)]).
        tubes: TubeSet for the core's predictions where the bag has none (loaded from the
            default config if needed).
        resolution: the indexer's resolution, rad.
        rest_velocity: |velocity| at or below this (rad/s) is at rest.
    """
    t_cmd, cmd = _commands(bag, contract.ROTATION_COMMAND, contract.INNER_ROTATION)
    ticks = _rig_ticks(bag)
    t_js, rot, vel = ticks['t'], ticks['rotation'], ticks['rotation_velocity']
    t_model, model = bagio.float64_series(bag, contract.MODEL_DISTAL_TWIST)
    tol = 0.5 * resolution + 1e-9
    segmentation = 'commands'
    ends = np.append(t_cmd[1:], np.inf)
    if t_cmd.size == 0:
        t_cmd, ends, cmd = _plateaus(t_js, rot, vel, tol)
        segmentation = 'plateaus'
    if t_cmd.size == 0:
        raise AnalysisError('no steps: the bag has no rotation commands '
                            f'({contract.ROTATION_COMMAND}, {contract.JOINT_COMMANDS}) and '
                            f'no rig joint states ({contract.RIG_JOINT_STATES}) to segment')
    t_disk, disk = _disk(bag)
    if t_disk.size == 0:
        raise AnalysisError(f'no disk readings ({contract.RIG_DISK_READING} or '
                            f'{contract.RIG_DISK_READING_STAMPED}) in the bag')
    n = t_cmd.size
    hard_ends = np.append(ends[1:], np.inf) if segmentation == 'commands' else ends
    reading = np.full(n, np.nan)
    prediction = np.full(n, np.nan)
    translation = np.full(n, np.nan)
    settled = np.zeros(n, dtype=bool)
    rest = ~(np.abs(np.nan_to_num(vel)) > rest_velocity)
    if np.all(np.isnan(vel)) and t_js.size > 1:  # no velocities: at rest = position repeats
        rest = np.append(False, rot[1:] == rot[:-1])
    usable = rest & np.isfinite(ticks['disk'])
    # The model publishes its twist and the joint values it solved for together, once per
    # solve: pair them in order, so a late prediction still finds its input.
    t_mj, model_joints = bagio.joint_state_series(bag, contract.MODEL_JOINT_STATES,
                                                  [contract.INNER_ROTATION])
    model_for = None
    if t_mj.size and t_model.size:
        if t_mj.size == t_model.size:
            model_for = model_joints[:, 0]
        else:  # some missing (recording started late): the next one before the next twist
            k = np.searchsorted(t_mj, t_model, side='left')
            bound = np.append(t_model[1:], np.inf)
            ok = (k < t_mj.size) & (t_mj[np.minimum(k, t_mj.size - 1)] < bound)
            model_for = np.where(ok, model_joints[np.minimum(k, t_mj.size - 1), 0], np.nan)
    for i in range(n):
        if t_js.size:
            j = int(np.searchsorted(t_js, t_cmd[i], side='left'))
            first = last = None
            while j < t_js.size and t_js[j] < hard_ends[i]:
                at = usable[j] and abs(rot[j] - cmd[i]) <= tol
                if at:
                    first = j if first is None else first
                    last = j
                elif first is not None or t_js[j] >= ends[i]:
                    break  # moved on after settling, or the next step has begun
                j += 1
            if last is not None:
                reading[i] = ticks['disk'][last]
                translation[i] = ticks['translation'][last]
                settled[i] = True
            else:
                k = int(np.searchsorted(t_js, ends[i], side='left')) - 1
                if k >= 0 and np.isfinite(ticks['disk'][k]) and t_js[k] >= t_cmd[i]:
                    reading[i] = ticks['disk'][k]  # kept for the record, not for statistics
                    translation[i] = ticks['translation'][k]
        else:  # no joint states: the last disk reading of the step, taken as settled
            a, b = np.searchsorted(t_disk, [t_cmd[i], ends[i]], side='left')
            if b > a:
                reading[i] = disk[b - 1]
                settled[i] = True
        if model_for is not None:  # the prediction made for this input, after the command
            a, b = np.searchsorted(t_model, [t_cmd[i], hard_ends[i]], side='left')
            hit = np.flatnonzero(np.abs(model_for[a:b] - cmd[i]) <= 1e-9)
            if hit.size:
                prediction[i] = model[a + hit[0]]
        else:
            a, b = np.searchsorted(t_model, [t_cmd[i], ends[i]], side='left')
            if b > a:
                prediction[i] = model[b - 1]
    if np.all(np.isnan(translation)):
        _, tr = _commands(bag, contract.TRANSLATION_COMMAND, contract.INNER_TRANSLATION)
        translation[:] = tr[-1] if tr.size else 0.0
    translation = np.where(np.isnan(translation), np.nanmedian(translation), translation)
    model_source = 'bag'
    missing = np.isnan(prediction)
    if missing.any():
        tubes = tubes if tubes is not None else load_tubes()
        d = float(np.median(translation))
        prediction[missing] = model_twist(tubes, cmd, d)[missing]
        model_source = 'core' if missing.all() else 'mixed'
    direction, repetition = _directions(cmd)
    return Steps(time=t_cmd, input=cmd, translation=translation, direction=direction,
                 repetition=repetition, reading=reading, model=prediction, settled=settled,
                 model_source=model_source, segmentation=segmentation,
                 model_in_bag=~missing)


# --------------------------------------------------------------------------- statistics

def _key(values: np.ndarray) -> np.ndarray:
    """Inputs as integer keys in micro-radians, so equal commands group together."""
    return np.round(values * 1e6).astype(np.int64)


def leg_means(steps: Steps, direction: int, repetition: int | None = None):
    """(inputs, mean reading, mean model) per distinct input of one direction (settled
    steps only; one repetition or all), sorted by input."""
    sel = (steps.direction == direction) & steps.settled
    if repetition is not None:
        sel &= steps.repetition == repetition
    keys = _key(steps.input[sel])
    if keys.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    uniq, inverse = np.unique(keys, return_inverse=True)
    count = np.bincount(inverse)
    mean = lambda v: np.bincount(inverse, weights=v) / count  # noqa: E731
    return (mean(steps.input[sel]), mean(steps.reading[sel]), mean(steps.model[sel]))


def largest_difference(steps: Steps, repetition: int | None = None) -> dict[str, Any]:
    """Largest |forward - reverse| reading over the inputs both directions share."""
    xf, yf, _ = leg_means(steps, +1, repetition)
    xr, yr, _ = leg_means(steps, -1, repetition)
    common, i_f, i_r = np.intersect1d(_key(xf), _key(xr), return_indices=True)
    if common.size == 0:
        return {'value_deg': None, 'at_input_deg': None, 'forward_deg': None,
                'reverse_deg': None, 'shared_inputs': 0}
    diff = np.abs(yf[i_f] - yr[i_r])
    k = int(np.argmax(diff))
    return {'value_deg': math.degrees(diff[k]), 'at_input_deg': math.degrees(xf[i_f[k]]),
            'forward_deg': math.degrees(yf[i_f[k]]), 'reverse_deg': math.degrees(yr[i_r[k]]),
            'shared_inputs': int(common.size)}


def _errors(err: np.ndarray) -> dict[str, Any]:
    err = err[np.isfinite(err)]
    if err.size == 0:
        return {'rms_deg': None, 'max_abs_deg': None, 'mean_deg': None, 'samples': 0}
    return {'rms_deg': math.degrees(float(np.sqrt(np.mean(err ** 2)))),
            'max_abs_deg': math.degrees(float(np.max(np.abs(err)))),
            'mean_deg': math.degrees(float(np.mean(err))), 'samples': int(err.size)}


def _mean_of(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.mean(values)) if values else None


def calibrate_steps(steps: Steps, tubes) -> CalibrationResult:
    """Fit the shear-modulus scale and hysteresis half-width to the settled steps."""
    sel = steps.settled
    if sel.sum() < 3:
        raise AnalysisError(f'calibration: only {int(sel.sum())} settled steps')
    return fit(tubes, steps.input[sel], steps.direction[sel], steps.reading[sel],
               float(np.median(steps.translation[sel])))


def summarize(steps: Steps, counts: dict[str, int],
              calibration: CalibrationResult | None = None) -> dict[str, Any]:
    """The summary.json content (angles in degrees)."""
    span = float(np.max(steps.input) - np.min(steps.input)) if len(steps) else 0.0
    full_scale = math.degrees(span) if span > 0 else 360.0
    per_rep = []
    for rep in range(1, steps.repetitions + 1):
        sel = steps.repetition == rep
        width = largest_difference(steps, rep)
        per_rep.append({
            'repetition': rep,
            'steps': int(sel.sum()),
            'settled_steps': int((sel & steps.settled).sum()),
            'largest_forward_reverse_difference_deg': width['value_deg'],
            'at_input_deg': width['at_input_deg'],
            'model_error': _errors(steps.error[sel]),
            'forward_model_error': _errors(steps.error[sel & (steps.direction > 0)]),
        })
    overall = largest_difference(steps)
    xf, yf, mf = leg_means(steps, +1)
    value = overall['value_deg']
    summary: dict[str, Any] = {
        'largest_forward_reverse_difference': {
            **overall,
            'percent_of_full_scale': (100.0 * value / full_scale) if value is not None else None,
            'full_scale_deg': full_scale,
            'from': 'readings averaged over repetitions, per direction',
        },
        'model_error': {
            'definition': 'reading - model prediction; settled steps, both directions',
            'per_repetition': [{'repetition': r['repetition'], **r['model_error']}
                               for r in per_rep],
            'averaged_over_repetitions': {
                'rms_deg': _mean_of([r['model_error']['rms_deg'] for r in per_rep]),
                'max_abs_deg': _mean_of([r['model_error']['max_abs_deg'] for r in per_rep]),
            },
            'all_steps': _errors(steps.error),
            'forward_average': {
                'definition': 'forward readings averaged over repetitions - model (Fig. 8)',
                **_errors(yf - mf),
            },
        },
        'repetitions': per_rep,
        'protocol': {
            'steps': len(steps),
            'settled_steps': int(steps.settled.sum()),
            'unsettled_steps': int((~steps.settled).sum()),
            'repetitions': steps.repetitions,
            'input_min_deg': math.degrees(float(np.min(steps.input))),
            'input_max_deg': math.degrees(float(np.max(steps.input))),
            'step_deg': (round(math.degrees(float(np.median(np.abs(
                np.diff(steps.input)[np.diff(steps.input) != 0])))), 9)
                if np.any(np.diff(steps.input) != 0) else None),
            'translation_m': float(np.median(steps.translation)),
            'duration_s': float(steps.time[-1] - steps.time[0]) if len(steps) > 1 else 0.0,
            'segmentation': steps.segmentation,
            'model_source': steps.model_source,
            'model_predictions_from_bag': (int(steps.model_in_bag.sum())
                                           if steps.model_in_bag is not None else None),
        },
        'message_counts': dict(sorted(counts.items())),
        'calibration': calibration.as_dict() if calibration is not None else None,
    }
    return _clean(summary)


def _clean(value):
    """NaN/inf -> None, numpy scalars -> Python, for strict JSON."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


# --------------------------------------------------------------------------- outputs

def _inside(folder: Path, name: str) -> Path:
    """``folder / name``, refusing anything that would land outside ``folder``."""
    path = (folder / name).resolve()
    if path.parent != folder.resolve():
        raise AnalysisError(f'output {name!r} would leave the folder {folder}')
    return path


def write_csv(steps: Steps, path: Path) -> None:
    with open(path, 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['step', 'time_s', 'repetition', 'direction', 'input_deg', 'reading_deg',
                    'model_deg', 'error_deg', 'translation_m', 'settled'])
        for i in range(len(steps)):
            def deg(v):
                return '' if not np.isfinite(v) else f'{math.degrees(v):.6f}'
            w.writerow([i, f'{steps.time[i] - steps.time[0]:.6f}', int(steps.repetition[i]),
                        'forward' if steps.direction[i] > 0 else 'reverse',
                        deg(steps.input[i]), deg(steps.reading[i]), deg(steps.model[i]),
                        deg(steps.error[i]), f'{steps.translation[i]:.6g}',
                        int(bool(steps.settled[i]))])


def _pyplot():
    import matplotlib
    matplotlib.use('Agg', force=True)
    import matplotlib.pyplot as plt
    return plt


def plot_fig8(steps: Steps, path: Path, tubes=None) -> None:
    """Model line against the input, forward readings averaged over repetitions as dots."""
    plt = _pyplot()
    xf, yf, mf = leg_means(steps, +1)
    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=120)
    lo, hi = math.degrees(np.min(steps.input)), math.degrees(np.max(steps.input))
    ax.plot([lo, hi], [lo, hi], color='0.8', lw=1, ls=':', label='output = input')
    order = np.argsort(steps.input[steps.direction > 0], kind='stable')
    xm = steps.input[steps.direction > 0][order]
    ym = steps.model[steps.direction > 0][order]
    if tubes is not None:  # the model on a fine grid, so the line is smooth at any step
        dense = np.linspace(np.min(steps.input), np.max(steps.input), 721)
        try:
            ym_d = model_twist(tubes, dense, float(np.median(steps.translation)))
            xm, ym = dense, ym_d
        except Exception:
            pass
    ax.plot(np.degrees(xm), np.degrees(ym), color='C0', lw=1.6, label='model (torsion)')
    reps = steps.repetitions
    ax.plot(np.degrees(xf), np.degrees(yf), 'o', ms=3.2, color='C3', mfc='none',
            label=f'measured, forward, mean of {reps} repetition{"s" if reps != 1 else ""}')
    ax.set_xlabel('input rotation of the inner tube [deg]')
    ax.set_ylabel('distal twist (disk reading) [deg]')
    ax.set_title('Distal twist against input (cf. Fig. 8)')
    ax.grid(alpha=0.3)
    ax.legend(loc='upper left', fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_fig9(steps: Steps, summary: dict, path: Path) -> None:
    """Forward and reverse readings, the largest difference annotated."""
    plt = _pyplot()
    xf, yf, _ = leg_means(steps, +1)
    xr, yr, _ = leg_means(steps, -1)
    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=120)
    ax.plot(np.degrees(xf), np.degrees(yf), '-', color='C0', lw=1.2, label='forward (CCW)')
    ax.plot(np.degrees(xr), np.degrees(yr), '-', color='C1', lw=1.2, label='reverse (CW)')
    big = summary['largest_forward_reverse_difference']
    if big['value_deg'] is not None:
        x, f, r = big['at_input_deg'], big['forward_deg'], big['reverse_deg']
        ax.annotate('', xy=(x, f), xytext=(x, r),
                    arrowprops=dict(arrowstyle='<->', color='k', lw=1.2))
        ax.plot([x, x], [f, r], 'k.', ms=4)
        text = (f'largest difference {big["value_deg"]:.1f} deg\n'
                f'({big["percent_of_full_scale"]:.1f} % of full scale) at input {x:.0f} deg')
        ax.annotate(text, xy=(x, 0.5 * (f + r)), xytext=(0.03, 0.80), textcoords='axes fraction',
                    fontsize=9, arrowprops=dict(arrowstyle='->', color='0.4', lw=0.8),
                    bbox=dict(boxstyle='round', fc='white', ec='0.7'))
    reps = steps.repetitions
    ax.set_xlabel('input rotation of the inner tube [deg]')
    ax.set_ylabel('disk reading [deg]')
    ax.set_title(f'Forward against reverse readings (cf. Fig. 9), mean of {reps} '
                 f'repetition{"s" if reps != 1 else ""}')
    ax.grid(alpha=0.3)
    ax.legend(loc='lower right', fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def centerline_inputs(steps: Steps) -> np.ndarray:
    """Several inputs across the range (rad): quarter points, without a repeated full turn."""
    lo, hi = float(np.min(steps.input)), float(np.max(steps.input))
    points = np.linspace(lo, hi, 5)
    if hi - lo >= 2 * math.pi - 1e-9:
        points = points[:-1]  # 360 degrees looks like 0
    return points


def plot_centerline(steps: Steps, tubes, path: Path) -> None:
    """The core's predicted centerline at several inputs (3-D, mm)."""
    from ctr_model.mechanics import solve
    plt = _pyplot()
    fig = plt.figure(figsize=(6.4, 5.6), dpi=120)
    ax = fig.add_subplot(projection='3d')
    d = float(np.median(steps.translation))
    previous = None
    for i, psi in enumerate(centerline_inputs(steps)):
        sol = solve(tubes, rotation=float(psi), translation=d, samples=101, previous=previous)
        previous = sol
        p = np.asarray(sol.positions) * 1e3
        ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=1.8, color=f'C{i}',
                label=f'input {math.degrees(psi):.0f} deg, twist '
                      f'{math.degrees(sol.distal_twist):.1f} deg')
        ax.scatter(*p[-1], color=f'C{i}', s=12)
    # The inner tube is ~6x less stiff in bending than the outer one, so the out-of-plane
    # spread is small next to the length: the axes are scaled separately to show it.
    ax.set_box_aspect((1.0, 1.0, 1.3))
    ax.view_init(elev=18, azim=-55)
    ax.text2D(0.99, 0.01, 'axes not to scale', transform=ax.transAxes, ha='right',
              fontsize=7, color='0.4')
    ax.set_xlabel('x [mm]')
    ax.set_ylabel('y [mm]')
    ax.set_zlabel('z [mm]')
    ax.set_title(f'Predicted centerline (model, translation {d * 1e3:.1f} mm)')
    ax.legend(loc='upper left', fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_calibration(steps: Steps, tubes, result: CalibrationResult, path: Path) -> None:
    """Residuals against the input, before and after the fit."""
    plt = _pyplot()
    sel = steps.settled
    x, d, y = steps.input[sel], steps.direction[sel], steps.reading[sel]
    tr = float(np.median(steps.translation[sel]))
    before = y - model_twist(tubes, x, tr)
    after = y - (model_twist(tubes, x, tr, result.shear_modulus_scale)
                 - d * result.hysteresis_half_width)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    ax.plot(np.degrees(x), np.degrees(before), '.', ms=2, color='0.6',
            label=f'before (RMS {math.degrees(result.rms_before):.2f} deg)')
    ax.plot(np.degrees(x), np.degrees(after), '.', ms=2, color='C2',
            label=f'after (RMS {math.degrees(result.rms_after):.2f} deg)')
    ax.axhline(0, color='k', lw=0.6)
    ax.set_xlabel('input rotation [deg]')
    ax.set_ylabel('reading - model [deg]')
    ax.set_title(f'Calibration: G scale {result.shear_modulus_scale:.4f} '
                 f'± {result.shear_modulus_scale_uncertainty:.4f}, h '
                 f'{math.degrees(result.hysteresis_half_width):.2f} '
                 f'± {math.degrees(result.hysteresis_half_width_uncertainty):.2f} deg',
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def analyze(bag_path: str | Path, output: str | Path | None = None,
            config: str | Path | None = None, calibrate: bool = True,
            force: bool = False) -> dict[str, Any]:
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
    tubes = load_tubes(config)
    bag = read_experiment_bag(bag_path)
    steps = extract_steps(bag, tubes)
    counts = bagio.topic_counts(bag_path)
    result = calibrate_steps(steps, tubes) if calibrate and steps.settled.sum() >= 3 else None
    summary = summarize(steps, counts, result)
    summary['bag'] = str(bag_path)
    summary['config'] = str(Path(config) if config else default_config())
    summary['analysed_at'] = datetime.now().isoformat(timespec='seconds')
    out.mkdir(parents=True, exist_ok=True)
    write_csv(steps, paths['csv'])
    plot_fig8(steps, paths['fig8'], tubes)
    plot_fig9(steps, summary, paths['fig9'])
    plot_centerline(steps, tubes, paths['centerline'])
    written = ['csv', 'fig8', 'fig9', 'centerline']
    if result is not None:
        plot_calibration(steps, tubes, result, paths['calibration'])
        written.append('calibration')
    written.append('summary')
    summary['outputs'] = {kind: OUTPUT_FILES[kind] for kind in written}
    paths['summary'].write_text(json.dumps(summary, indent=2) + '\n')
    return summary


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
                     f'{big["at_input_deg"]:.0f} deg   [paper: 14 deg, 3.9 %]')
    avg = err['averaged_over_repetitions']
    if avg['rms_deg'] is not None:
        lines.append(f'model error (reading - model): RMS {avg["rms_deg"]:.2f} deg, largest '
                     f'{avg["max_abs_deg"]:.2f} deg (mean over repetitions); forward average: '
                     f'RMS {err["forward_average"]["rms_deg"]:.2f} deg')
    cal = summary.get('calibration')
    if cal:
        lines.append(f'calibration: G scale {cal["shear_modulus_scale"]:.4f} +/- '
                     f'{cal["shear_modulus_scale_uncertainty"]:.4f}, hysteresis half-width '
                     f'{cal["hysteresis_half_width_deg"]:.2f} +/- '
                     f'{cal["hysteresis_half_width_uncertainty_deg"]:.2f} deg; RMS '
                     f'{cal["rms_before_deg"]:.2f} -> {cal["rms_after_deg"]:.2f} deg')
    return '\n'.join(lines)


def main(args: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='analyze', description='Analyse a recorded twist experiment (rosbag2 bag): '
        'twist.csv, summary.json, Fig. 8/9 analogues, 3-D centerline, calibration.')
    parser.add_argument('bag', help='bag folder (holding metadata.yaml)')
    parser.add_argument('--output', '-o', default=None,
                        help="output folder (default: the bag's parent folder)")
    parser.add_argument('--config', default=None,
                        help=f'parameter file with the model tubes (default: {default_config()})')
    cal = parser.add_mutually_exclusive_group()
    cal.add_argument('--calibrate', dest='calibrate', action='store_true', default=True,
                     help='fit G scale and hysteresis half-width (default)')
    cal.add_argument('--no-calibrate', dest='calibrate', action='store_false')
    parser.add_argument('--force', action='store_true',
                        help='overwrite the outputs of an earlier analysis')
    ns = parser.parse_args(args)
    try:
        summary = analyze(ns.bag, ns.output, ns.config, ns.calibrate, ns.force)
    except (AnalysisError, OSError, ValueError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f'analyze: {text}', file=sys.stderr)
        return EXIT_USAGE
    out = Path(ns.output) if ns.output else Path(ns.bag).resolve().parent
    print(headline(summary))
    print(f'wrote {", ".join(summary["outputs"].values())} to {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
