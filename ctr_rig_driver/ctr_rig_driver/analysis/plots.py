"""The analysis's figures: the paper's Fig. 8 and Fig. 9, the centerline, the calibration.

Angles in degrees (the paper's unit), lengths in mm. matplotlib with the Agg backend: no
display needed.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ctr_model.mechanics import TubeSet, solve
from ctr_model.tube_geometry import (TubeBody, silhouette, tube_bodies, tube_colours, tube_names,
                                     tube_surface)

from ..elastic import innermost_joints, solve_at

from .calibration import CalibrationResult, model_twist
from .statistics import leg_groups, leg_means
from .steps import Steps

__all__ = ['plot_fig8', 'plot_fig9', 'centerline_inputs', 'plot_centerline', 'plot_calibration',
           'plot_tubes']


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


def _model_line(steps: Steps, tubes, values: np.ndarray, load=None):
    """(inputs, twist) rad of the forward model line: the core on a fine grid with ``load``
    (smooth at any step), else ``values`` at the forward steps.
    """
    forward = steps.direction > 0
    order = np.argsort(steps.input[forward], kind='stable')
    xm, ym = steps.input[forward][order], values[forward][order]
    if tubes is not None and not isinstance(load, list):
        # the exact path's sweep is cheap at any density; a loaded line solves point by point
        dense = np.linspace(np.min(steps.input), np.max(steps.input), 721 if load is None else 241)
        try:
            return dense, model_twist(tubes, dense, float(np.median(steps.translation)), load=load)
        except Exception:
            pass
    return xm, ym


def _load_label(load) -> str:
    if load is None or isinstance(load, list):
        return 'under the tip load'
    force = np.asarray(load.wrench[:3])
    text = f'|F| {np.linalg.norm(force):.3g} N'
    if any(load.wrench[3:]):
        text += f', |M| {np.linalg.norm(load.wrench[3:]):.3g} N m'
    return f'under the tip load ({text})'


def plot_fig8(steps: Steps, path: Path, tubes=None) -> None:
    """Model line against the input, forward readings averaged over repetitions as dots, and
    the model node's predicted forward and reverse readings where the bag has them. A loaded
    run: the loaded model line (what the readings are compared with) and the free one (the
    same tubes without the load) beside it, and below, both and the readings minus the free
    line, where the load's effect shows at its own scale.
    """
    plt = _pyplot()
    xf, yf, mf = leg_means(steps, +1)
    if steps.loaded:
        fig, (ax, low) = plt.subplots(2, 1, figsize=(6.4, 6.8), dpi=120, sharex=True,
                                      gridspec_kw={'height_ratios': [3, 1.4]})
    else:
        fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=120)
    lo, hi = math.degrees(np.min(steps.input)), math.degrees(np.max(steps.input))
    ax.plot([lo, hi], [lo, hi], color='0.8', lw=1, ls=':', label='output = input')
    if steps.loaded:
        load = steps.load_of()
        xl, yl = _model_line(steps, tubes, steps.model, load)
        ax.plot(np.degrees(xl), np.degrees(yl), color='C0', lw=1.6,
                label=f'model: elastic twist {_load_label(load)}')
        free = steps.free_model if steps.free_model is not None else steps.model
        xm, ym = _model_line(steps, tubes, free)
        ax.plot(np.degrees(xm), np.degrees(ym), color='C7', lw=1.2, ls='--',
                label='model: elastic twist, free (no load)')
        order = np.argsort(xm, kind='stable')
        base = lambda x: np.interp(x, xm[order], ym[order])  # noqa: E731 (the free line)
        low.axhline(0.0, color='C7', lw=1.2, ls='--')
        low.plot(np.degrees(xl), np.degrees(yl - base(xl)), color='C0', lw=1.6)
        low.plot(np.degrees(xf), np.degrees(yf - base(xf)), 'o', ms=3.2, color='C3', mfc='none')
        low.set_xlabel('input rotation of the inner tube [deg]')
        low.set_ylabel('minus the free twist [deg]')
        low.grid(alpha=0.3)
    else:
        xm, ym = _model_line(steps, tubes, steps.model)
        ax.plot(np.degrees(xm), np.degrees(ym), color='C0', lw=1.6, label='model: elastic twist')
    for direction, style, word in ((+1, '-', 'forward'), (-1, '--', 'reverse')):
        xp, yp = _predicted_means(steps, direction)
        if xp.size:
            ax.plot(np.degrees(xp), np.degrees(yp), style, color='C2', lw=1.0,
                    label=f'model: predicted reading, {word}')
    reps = steps.repetitions
    ax.plot(np.degrees(xf), np.degrees(yf), 'o', ms=3.2, color='C3', mfc='none',
            label=f'measured, forward, mean of {_plural(reps, "repetition")}')
    if not steps.loaded:
        ax.set_xlabel('input rotation of the inner tube [deg]')
    ax.set_ylabel('distal twist (disk reading) [deg]')
    ax.set_title('Distal twist against input' + (' under a tip load' if steps.loaded else '')
                 + ' (cf. Fig. 8)')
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


CURVE_COLOURS = ('#1f77b4', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2')
"""The centerline of each input (matplotlib's tab10 without its orange)."""


def _equal_3d(ax, points: np.ndarray, pad: float) -> None:
    """Equal scale on the three axes around ``points`` (mm)."""
    lo, hi = points.min(axis=0) - pad, points.max(axis=0) + pad
    for axis, (a, b) in zip('xyz', zip(lo, hi)):
        getattr(ax, f'set_{axis}lim')(a, b)
    ax.set_box_aspect(hi - lo)


def _part(body: TubeBody, start: float, end: float) -> TubeBody | None:
    """The body between arc lengths ``start`` and ``end`` (m), None if it has no length there."""
    keep = (body.s >= start - 1e-12) & (body.s <= end + 1e-12)
    if keep.sum() < 2:
        return None
    return TubeBody(body.name, body.diameter, body.s[keep], body.positions[keep],
                    body.rotations[keep])


def _draw_bodies_3d(ax, bodies, sides: int = 12, shade: bool = False,
                    window: tuple[float, float] = (-np.inf, np.inf)) -> None:
    """The outer tube opaque and each tube inside it where it is outside the tubes around it
    (matplotlib does not sort surfaces by depth, so a body inside another cannot be drawn
    through it).
    """
    parts = []
    covered = -np.inf   # where the tubes drawn so far end
    for body, colour in zip(bodies, tube_colours(len(bodies))):
        parts.append((_part(body, max(window[0], covered), window[1]), colour))
        covered = max(covered, float(body.s[-1]))
    for body, colour in parts:
        if body is not None:
            x, y, z = (1e3 * a for a in tube_surface(body, sides))
            ax.plot_surface(x, y, z, color=colour, linewidth=0, shade=shade, antialiased=False,
                            rstride=1, cstride=1)


def _draw_body_2d(ax, body: TubeBody, axes: tuple[int, int], colour: str, alpha: float) -> None:
    outline = silhouette(1e3 * body.positions[:, axes], 1e3 * body.diameter)
    ax.fill(outline[:, 0], outline[:, 1], color=colour, alpha=alpha, lw=0)


def _tube_legend(tubes) -> list:
    from matplotlib.patches import Patch
    pairs = tuple(zip(tube_names(tubes), _tube_list(tubes)))
    colours = tube_colours(len(pairs))
    return [Patch(color=colour, alpha=0.6 if k < len(pairs) - 1 else 1.0,
                  label=f'{name} tube, {tube.outer_diameter * 1e3:.2f} mm')
            for k, ((name, tube), colour) in enumerate(zip(pairs, colours))]


def _tube_list(tubes) -> tuple:
    return (tubes.outer, tubes.inner) if isinstance(tubes, TubeSet) else tuple(tubes.tubes)


def plot_centerline(steps: Steps, tubes, path: Path) -> None:
    """The predicted shape at several inputs, true to scale: a 3-D view with equal axes, a
    side view in the plane the tubes bend in and an end view (mm). Each tube is drawn as a
    body of its outer diameter: in the 3-D view the outer tube and the inner where it is
    past the outer's end, in the flat views the inner through a translucent outer. Each
    input's centerline has its own colour and is labelled with the input and the
    predicted distal twist.
    """
    plt = _pyplot()
    from matplotlib.ticker import MaxNLocator
    d = float(np.median(steps.translation))
    load = steps.load_of() if steps.loaded else None
    load = load[0] if isinstance(load, list) else load
    rotation_joint, translation_joint = innermost_joints(tubes)
    shapes = []
    previous = None
    for psi in centerline_inputs(steps):
        sol = solve_at(tubes, {rotation_joint: float(psi), translation_joint: d}, load, samples=61,
                       previous=previous)
        previous = sol
        shapes.append((float(psi), sol))
    inputs = [psi for psi, _ in shapes]
    shapes = [sol for _, sol in shapes]
    points = np.vstack([1e3 * sol.positions for sol in shapes])
    tip = shapes[0].positions[-1]
    side = (1, 2) if abs(tip[1]) >= abs(tip[0]) else (0, 2)   # the plane the tubes bend in
    names = 'xyz'
    fig = plt.figure(figsize=(12.0, 5.4), dpi=120)
    # fixed margins: a layout engine would draw the 3-D axes once more to measure them
    grid = fig.add_gridspec(1, 3, width_ratios=(1.25, 1.0, 0.8), left=0.01, right=0.98,
                            bottom=0.1, top=0.88, wspace=0.28)
    ax3 = fig.add_subplot(grid[0], projection='3d')
    ax_side = fig.add_subplot(grid[1])
    ax_end = fig.add_subplot(grid[2])
    radius = 0.5e3 * _tube_list(tubes)[0].outer_diameter
    labels = []
    all_bodies = [tube_bodies(sol) for sol in shapes]
    colours = tube_colours(len(all_bodies[0]))
    for ax, axes in ((ax_side, side), (ax_end, (0, 1))):
        # tube by tube from the outer one, every tube but the innermost translucent: a view
        # through the tubes around it, so each shows inside them and past their ends
        for k, colour in enumerate(colours):
            for bodies in all_bodies:
                _draw_body_2d(ax, bodies[k], axes, colour, 1.0 if k == len(colours) - 1 else 0.45)
    for i, (psi, sol, bodies) in enumerate(zip(inputs, shapes, all_bodies)):
        colour = CURVE_COLOURS[i % len(CURVE_COLOURS)]
        label = (f'input {math.degrees(psi):.0f} deg: twist '
                 f'{round(math.degrees(sol.distal_twist), 1) + 0.0:.1f} deg')
        p = 1e3 * sol.positions
        _draw_bodies_3d(ax3, bodies)
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], lw=0.9, color=colour)
        ax3.scatter(*p[-1], color=colour, s=10, depthshade=False)
        for ax, (a, b) in ((ax_side, side), (ax_end, (0, 1))):
            ax.plot(p[:, a], p[:, b], lw=0.6, color=colour)
            ax.plot(p[-1, a], p[-1, b], 'o', ms=3, color=colour)
        labels.append(plt.Line2D([], [], color=colour, marker='o', ms=3, lw=1, label=label))
    _equal_3d(ax3, points, radius)
    ax3.view_init(elev=12, azim=-35)
    for axis in names:
        getattr(ax3, f'set_{axis}label')(f'{axis} [mm]', fontsize=8)
        getattr(ax3, f'{axis}axis').set_major_locator(MaxNLocator(4))
    ax3.set_xticks([0.0])   # x is seen nearly end-on here; the end view shows its extent
    ax3.tick_params(labelsize=7)
    ax3.set_title('3-D view, equal axes', fontsize=9)
    ax_side.set_aspect('equal', adjustable='datalim')
    ax_side.set_xlabel(f'{names[side[0]]} [mm]')
    ax_side.set_ylabel(f'{names[side[1]]} [mm]')
    ax_side.set_title('side view, true scale', fontsize=9)
    ax_side.grid(alpha=0.3)
    ax_side.legend(handles=labels + _tube_legend(tubes), fontsize=7, loc='best')
    ax_end.set_aspect('equal', adjustable='datalim')
    ax_end.set_xlabel('x [mm]')
    ax_end.set_ylabel('y [mm]')
    ax_end.set_title('end view (from the tip side), true scale', fontsize=9)
    ax_end.grid(alpha=0.3)
    fig.suptitle(f'Predicted shape of the tubes (model, translation {d * 1e3:.1f} mm'
                 + (f', {_load_label(load)})' if load is not None else ')'))
    fig.savefig(path)
    plt.close(fig)


def plot_tubes(tubes, rotation: float, translation: float, path: Path) -> None:
    """A render of the tubes at one input (rad) and translation (m): each tube as a body of
    its outer diameter along the predicted centerline, the tip frame as three arrows (x
    red, y green, z blue) and the predicted twist, as the model node's markers draw them;
    the whole robot and the distal end, both with equal axes (mm).
    """
    plt = _pyplot()
    from matplotlib.ticker import MaxNLocator
    sol = solve(tubes, rotation=float(rotation), translation=float(translation), samples=161)
    bodies = tube_bodies(sol)
    p = 1e3 * sol.positions
    frame = max(bodies, key=lambda body: body.s[-1]).rotations[-1]   # the tip's frame
    fig = plt.figure(figsize=(9.6, 5.6), dpi=130)
    whole = fig.add_subplot(1, 2, 1, projection='3d')
    close = fig.add_subplot(1, 2, 2, projection='3d')
    tip_s = float(sol.s[-1])
    near = (tubes.outer.length - 0.015, tip_s)   # the last 15 mm of the outer tube and beyond
    for ax, window, arrow in ((whole, (-np.inf, np.inf), 25.0), (close, near, 4.0)):
        _draw_bodies_3d(ax, bodies, sides=24, shade=True, window=window)
        for k, colour in enumerate(('#d62728', '#2ca02c', '#1f77b4')):
            ax.quiver(*p[-1], *(arrow * frame[:, k]), color=colour, lw=1.4,
                      arrow_length_ratio=0.25)
        inside = (sol.s >= window[0] - 1e-12) & (sol.s <= window[1] + 1e-12)
        _equal_3d(ax, p[inside], 1.2 * arrow)
        ax.view_init(elev=16, azim=-62)
        for axis in 'xyz':
            getattr(ax, f'set_{axis}label')(f'{axis} [mm]', fontsize=8)
            getattr(ax, f'{axis}axis').set_major_locator(MaxNLocator(4))
        ax.tick_params(labelsize=7)
    close.text(*(p[-1] + 6.0 * frame[:, 2] + 2.0 * frame[:, 0]),
               f'twist {math.degrees(sol.distal_twist):.1f} deg', fontsize=8)
    whole.set_title('the robot, equal axes', fontsize=9)
    close.set_title('the distal end' + (f' (inner {translation * 1e3:g} mm past the outer)'
                                        if translation > 0 else ''), fontsize=9)
    fig.legend(handles=_tube_legend(tubes), loc='lower center', ncol=2, fontsize=8)
    fig.suptitle(f'Tubes at input {math.degrees(rotation):.0f} deg, translation '
                 f'{translation * 1e3:g} mm: predicted distal twist '
                 f'{math.degrees(sol.distal_twist):.1f} deg')
    fig.tight_layout(rect=(0, 0.09, 1, 1))
    fig.savefig(path)
    plt.close(fig)


def plot_calibration(steps: Steps, tubes, result: CalibrationResult, path: Path,
                     reading=None, reading_residuals=None) -> list[str]:
    """Residuals against the input on one pair of axes: before the fit (the elastic
    model), after the ``model -/+ h`` fit and, when given, after the reading model's fit
    (``reading``: a ReadingCalibration of this run, ``reading_residuals`` its residuals at
    every step, rad), each RMS in the legend. Returns the legend's labels.
    """
    plt = _pyplot()
    sel = steps.settled
    x, d, y = steps.input[sel], steps.direction[sel], steps.reading[sel]
    tr = float(np.median(steps.translation[sel]))
    load = steps.load_of(sel)
    before = y - model_twist(tubes, x, tr, load=load)
    after = y - (model_twist(tubes, x, tr, result.shear_modulus_scale, load)
                 - d * result.hysteresis_half_width)
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    ax.plot(np.degrees(x), np.degrees(before), '.', ms=2, color='0.6',
            label=f'elastic model, before (RMS {math.degrees(result.rms_before):.2f} deg)')
    ax.plot(np.degrees(x), np.degrees(after), '.', ms=2, color='C2',
            label=f'model -/+ h (RMS {math.degrees(result.rms_after):.2f} deg)')
    title = (f'Calibration: G scale {result.shear_modulus_scale:.4f} '
             f'± {result.shear_modulus_scale_uncertainty:.4f}, h '
             f'{math.degrees(result.hysteresis_half_width):.2f} '
             f'± {math.degrees(result.hysteresis_half_width_uncertainty):.2f} deg')
    if reading is not None:
        ax.plot(np.degrees(x), np.degrees(np.asarray(reading_residuals)[sel]), '.', ms=2,
                color='C3', label=f'reading model, {reading.kind} (RMS '
                                  f'{math.degrees(reading.fit.rms):.2f} deg)')
        title += (f'\nreading model: G scale {reading.shear_modulus_scale:.4f} '
                  f'± {reading.fit.shear_modulus_scale_uncertainty:.4f}, '
                  f'{reading.fit.active} weights')
    ax.axhline(0, color='k', lw=0.6)
    ax.set_xlabel('input rotation [deg]')
    ax.set_ylabel('reading - model [deg]')
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    legend = ax.legend(fontsize=8, markerscale=4)
    labels = [t.get_text() for t in legend.get_texts()]
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return labels
