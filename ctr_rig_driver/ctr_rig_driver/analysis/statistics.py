"""Statistics of an experiment's steps: per-direction means, the loop width, model errors
per repetition and per leg, the reading prediction, and the summary.json content (angles
in degrees, the paper's unit).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from ctr_msgs_py import contract

from .calibration import CalibrationResult
from .steps import Steps

__all__ = ['leg_means', 'leg_groups', 'turning_points', 'largest_difference', 'summarize',
           'clean_json', 'recording_total']


def _key(values: np.ndarray) -> np.ndarray:
    """Inputs as integer keys in micro-radians, so equal commands group together."""
    return np.round(values * 1e6).astype(np.int64)


def leg_means(steps: Steps, direction: int, repetition: int | None = None):
    """(inputs, mean reading, mean model) per distinct input of one direction (settled
    steps only; one repetition or all), sorted by input.
    """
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


def leg_groups(steps: Steps) -> list[dict[str, Any]]:
    """The legs with the same direction and the same inputs (a repeated protocol's
    repetitions) grouped, in the order of their first appearance: ``direction``,
    ``legs`` (their numbers) and per distinct input (sorted along the leg's travel)
    ``input``, mean ``reading``, ``predicted`` (NaN where none) over settled steps.
    """
    groups: dict[tuple, dict[str, Any]] = {}
    for leg in np.unique(steps.leg):
        sel = steps.leg == leg
        keys = tuple(_key(steps.input[sel]).tolist())
        key = (int(steps.direction[sel][0]), keys[0], keys[-1])
        group = groups.setdefault(key, {'direction': key[0], 'legs': [], 'sel': np.zeros(len(steps), bool)})
        group['legs'].append(int(leg))
        group['sel'] |= sel
    out = []
    for group in groups.values():
        sel = group.pop('sel') & steps.settled
        keys = _key(steps.input[sel])
        if keys.size == 0:
            continue
        uniq, inverse = np.unique(keys, return_inverse=True)
        count = np.bincount(inverse)
        mean = lambda v: np.bincount(inverse, weights=v) / count  # noqa: E731
        predicted = steps.predicted_reading[sel]
        has = np.isfinite(predicted)
        n_pred = np.bincount(inverse, weights=has.astype(float))
        with np.errstate(invalid='ignore', divide='ignore'):
            pred = np.bincount(inverse, weights=np.where(has, predicted, 0.0)) / n_pred
        order = np.argsort(uniq) if group['direction'] > 0 else np.argsort(-uniq)
        out.append({**group, 'input': mean(steps.input[sel])[order],
                    'reading': mean(steps.reading[sel])[order],
                    'predicted': np.where(n_pred > 0, pred, np.nan)[order]})
    return out


def turning_points(inputs: np.ndarray) -> list[float]:
    """The input path's first value, every reversal and its last value, rad."""
    x = np.asarray(inputs, dtype=float)
    if x.size == 0:
        return []
    moves = np.flatnonzero(np.diff(x) != 0)
    points = [float(x[0])]
    last_sign = 0
    for i in moves:
        sign = 1 if x[i + 1] > x[i] else -1
        if last_sign and sign != last_sign:
            points.append(float(x[i]))
        last_sign = sign
    if x[-1] != points[-1] or len(points) == 1:
        points.append(float(x[-1]))
    return points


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
    legs = []
    for leg in np.unique(steps.leg):
        sel = steps.leg == leg
        idx = np.flatnonzero(sel)
        legs.append({
            'leg': int(leg),
            'direction': 'forward' if steps.direction[idx[0]] > 0 else 'reverse',
            'repetition': int(steps.repetition[idx[0]]),
            'from_deg': math.degrees(float(steps.input[idx[0]])),
            'to_deg': math.degrees(float(steps.input[idx[-1]])),
            'steps': int(sel.sum()),
            'settled_steps': int((sel & steps.settled).sum()),
            'model_error': _errors(steps.error[sel]),
            'reading_prediction': _errors(steps.reading_error[sel]),
        })
    prediction = _errors(steps.reading_error)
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
        'reading_prediction': {
            'definition': f'settled disk reading - the {contract.MODEL_DISK_READING} the model node '
                          'published for that step (recorded in the bag, not recomputed)',
            **prediction,
            'steps_with_a_prediction': int(np.isfinite(steps.predicted_reading).sum()),
            'steps_without_a_prediction': int((~np.isfinite(steps.predicted_reading)).sum()),
        },
        'repetitions': per_rep,
        'legs': legs,
        'protocol': {
            'steps': len(steps),
            'settled_steps': int(steps.settled.sum()),
            'unsettled_steps': int((~steps.settled).sum()),
            'repetitions': steps.repetitions,
            'legs': len(legs),
            'turning_points_deg': [math.degrees(p) for p in turning_points(steps.input)],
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
    if steps.loaded:
        summary['load'] = load_summary(steps)
    return clean_json(summary)


def load_summary(steps: Steps) -> dict[str, Any]:
    """A loaded run's load and how the reading compares with the loaded and the free
    (unloaded) prediction (settled steps, degrees): summary.json's ``load``.
    """
    rows = sorted({tuple(row) for row in steps.wrench.tolist()})
    free = steps.free_model if steps.free_model is not None else np.full(len(steps), np.nan)
    settled = steps.settled
    return {
        'definition': 'the tip wrench each step was predicted under (N, N m, base frame: the '
                      'force at the tip and the moment about it) and the gravity on the tubes\' '
                      'weight (m/s^2); model_error (above) is the reading minus the loaded '
                      'prediction',
        'tip_wrench': list(rows[0]) if len(rows) == 1 else None,
        'tip_wrenches': [list(r) for r in rows] if len(rows) > 1 else None,
        'gravity': list(steps.gravity) if steps.gravity is not None else None,
        'reading_minus_loaded_model': _errors(steps.error),
        'reading_minus_free_model': _errors(np.where(settled, steps.reading - free, np.nan)),
        'loaded_minus_free_model': _errors(np.where(settled, steps.model - free, np.nan)),
    }


def recording_total(recording: dict[str, dict] | None) -> dict[str, Any]:
    """Totals of a ``{topic: {received, lost}}`` recording: messages received, lost (None if
    any topic's loss is unknown) and whether the bag is complete (True: nothing lost; False:
    a gap; None: unknown). Topics that lost messages are listed with their counts, topics
    whose loss is unknown with the recorder's reason (None where it gave none).
    """
    entries = (recording or {}).values()
    received = sum(int(e.get('received') or 0) for e in entries)
    losses = [e.get('lost') for e in entries]
    known = bool(recording) and None not in losses
    lost = sum(int(k) for k in losses if k is not None)
    complete = False if lost > 0 else (True if known else None)
    return {'received': received, 'lost': lost if known else None,
            'complete': complete,
            'lost_on': {t: e['lost'] for t, e in sorted((recording or {}).items())
                        if e.get('lost')},
            'unknown_on': {t: e.get('reason') for t, e in sorted((recording or {}).items())
                           if e.get('lost') is None}}


def clean_json(value):
    """NaN/inf -> None, numpy scalars -> Python, for strict JSON."""
    if isinstance(value, dict):
        return {k: clean_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean_json(v) for v in value]
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
