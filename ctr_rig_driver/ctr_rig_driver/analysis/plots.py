"""The analysis's figures: the paper's Fig. 8 and Fig. 9, the centerline, the calibration.

Angles in degrees (the paper's unit), lengths in mm. matplotlib with the Agg backend: no
display needed.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ctr_model.mechanics import solve

from .calibration import CalibrationResult, model_twist
from .statistics import leg_groups, leg_means
from .steps import Steps

__all__ = ['plot_fig8', 'plot_fig9', 'centerline_inputs', 'plot_centerline', 'plot_calibration']


def _pyplot():
    import matplotlib
    matplotlib.use('Agg', force=True)
    import matplotlib.pyplot as plt
    return plt


def _predicted_means(steps: Steps, direction: int):
    """(inputs, mean predicted reading) per distinct input of one direction, where the bag
    has the model node's predicted reading (settled steps only), sorted by input.
    """
    sel = (steps.direction == direction) & steps.settled & np.isfinite(steps.predicted_reading)
    keys = np.round(steps.input[sel] * 1e6).astype(np.int64)
    if keys.size == 0:
        return np.zeros(0), np.zeros(0)
    _, inverse = np.unique(keys, return_inverse=True)
    count = np.bincount(inverse)
    return (np.bincount(inverse, weights=steps.input[sel]) / count,
            np.bincount(inverse, weights=steps.predicted_reading[sel]) / count)


def _plural(n: int, word: str) -> str:
    return f'{n} {word}{"s" if n != 1 else ""}'


def plot_fig8(steps: Steps, path: Path, tubes=None) -> None:
    """Model line against the input, forward readings averaged over repetitions as dots, and
    the model node's predicted forward and reverse readings where the bag has them.
    """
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
    ax.plot(np.degrees(xm), np.degrees(ym), color='C0', lw=1.6, label='model: elastic twist')
    for direction, style, word in ((+1, '-', 'forward'), (-1, '--', 'reverse')):
        xp, yp = _predicted_means(steps, direction)
        if xp.size:
            ax.plot(np.degrees(xp), np.degrees(yp), style, color='C2', lw=1.0,
                    label=f'model: predicted reading, {word}')
    reps = steps.repetitions
    ax.plot(np.degrees(xf), np.degrees(yf), 'o', ms=3.2, color='C3', mfc='none',
            label=f'measured, forward, mean of {_plural(reps, "repetition")}')
    ax.set_xlabel('input rotation of the inner tube [deg]')
    ax.set_ylabel('distal twist (disk reading) [deg]')
    ax.set_title('Distal twist against input (cf. Fig. 8)')
    ax.grid(alpha=0.3)
    ax.legend(loc='upper left', fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_fig9(steps: Steps, summary: dict, path: Path) -> None:
    """Every leg's readings (legs repeated over the repetitions averaged), forward and
    reverse in their own colours, the model node's predicted readings dashed beside them,
    the largest forward/reverse difference annotated; below, the same legs as the reading
    minus the elastic twist, where the loops (minor ones too) show at their own scale.
    """
    plt = _pyplot()
    fig, (ax, low) = plt.subplots(2, 1, figsize=(6.4, 7.6), dpi=120, sharex=True,
                                  gridspec_kw={'height_ratios': [3, 2]})
    groups = leg_groups(steps)
    keys = np.round(steps.input * 1e6).astype(np.int64)
    labelled = set()
    for group in groups:
        forward = group['direction'] > 0
        word = 'forward (CCW)' if forward else 'reverse (CW)'
        colour, dashed = ('C0', 'C2') if forward else ('C1', 'C4')
        x = np.degrees(group['input'])
        # the elastic twist at these inputs (the model's, the same for every leg)
        sel = np.isin(steps.leg, group['legs']) & steps.settled
        order = {k: v for k, v in zip(keys[sel], steps.model[sel])}
        elastic = np.array([order[k] for k in np.round(group['input'] * 1e6).astype(np.int64)])
        first = ('m', forward) not in labelled
        ax.plot(x, np.degrees(group['reading']), '-', color=colour, lw=1.2,
                label=f'measured, {word}' if first else None)
        low.plot(x, np.degrees(group['reading'] - elastic), '-', color=colour, lw=1.0)
        labelled.add(('m', forward))
        if np.any(np.isfinite(group['predicted'])):
            first = ('p', forward) not in labelled
            ax.plot(x, np.degrees(group['predicted']), '--', color=dashed, lw=1.0,
                    label=f'predicted, {word}' if first else None)
            low.plot(x, np.degrees(group['predicted'] - elastic), '--', color=dashed, lw=1.0)
            labelled.add(('p', forward))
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
    reps, legs = steps.repetitions, int(np.max(steps.leg)) if len(steps) else 0
    ax.set_ylabel('disk reading [deg]')
    ax.set_title(f'Forward against reverse readings (cf. Fig. 9): {_plural(legs, "leg")}, '
                 f'{_plural(reps, "repetition")}', fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc='lower right', fontsize=8)
    low.axhline(0.0, color='k', lw=0.6)
    low.set_xlabel('input rotation of the inner tube [deg]')
    low.set_ylabel('reading - elastic twist [deg]')
    low.grid(alpha=0.3)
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
