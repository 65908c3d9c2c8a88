"""The tubes' bodies along a predicted centerline: what the model node's markers and the
analysis's figures draw (numpy only, no ROS, no plotting).

* ``body_range``: the arc-length range of each tube's visible body, the one rule: the outer
  tube from the base plate to its end; the inner tube to its distal end at L1 + d and back
  over its own length, but not behind the base plate;
* ``body_ranges``: the same for any tubes: a two-tube TubeSet by ``body_range``, N tubes (a
  TubeStack, docs/model.md §14.1) each from the base plate to its distal end at L1 + d_i (an
  N-tube file's tube reaches back to its carriage, so its body starts at the plate);
* ``TubeBody`` and ``tube_bodies``: each tube's samples, positions and material frames over
  its range (two for a TubeSet, one per tube for a TubeStack, outermost first);
* ``tube_surface``: a body's surface (3-D figures); ``silhouette``: its outline seen side-on;
* ``OUTER_COLOUR``, ``INNER_COLOUR``: the two tubes' colours in every view; ``tube_colours``:
  one per tube of N (the outermost grey-blue, the innermost amber, the tubes between in
  ``MIDDLE_COLOURS``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mechanics import TubeStack

__all__ = ['OUTER_COLOUR', 'INNER_COLOUR', 'MIDDLE_COLOURS', 'colour_rgba', 'tube_colours', 'body_range',
           'body_ranges', 'tube_names', 'TubeBody', 'tube_bodies', 'tube_surface', 'silhouette']

OUTER_COLOUR = '#8496b0'
"""The outer tube's body (grey-blue, drawn translucent over the inner)."""
INNER_COLOUR = '#e0851b'
"""The inner tube's body (amber)."""
MIDDLE_COLOURS = ('#4e9a5b', '#8c5fb0', '#2f8fa8', '#b5524a', '#a8922f')
"""The bodies of the tubes between the outermost and the innermost of N (green, violet, teal,
brick, ochre; repeated beyond five)."""


def tube_colours(count: int) -> tuple[str, ...]:
    """One colour per tube of ``count`` (>= 2), outermost first: OUTER_COLOUR, the tubes between
    in MIDDLE_COLOURS, INNER_COLOUR; two tubes are OUTER_COLOUR and INNER_COLOUR.
    """
    middle = tuple(MIDDLE_COLOURS[k % len(MIDDLE_COLOURS)] for k in range(count - 2))
    return (OUTER_COLOUR,) + middle + (INNER_COLOUR,)


def colour_rgba(colour: str, alpha: float) -> tuple[float, float, float, float]:
    """'#rrggbb' and an opacity as (r, g, b, a) in [0, 1] (a marker's ColorRGBA)."""
    red, green, blue = (int(colour[i:i + 2], 16) / 255.0 for i in (1, 3, 5))
    return red, green, blue, alpha


Span = tuple[float, float]


def body_range(tubes, translation: float, tip_length: float) -> tuple[Span, Span]:
    """Arc-length ranges (m, from the base plate) of the outer and the inner tube's bodies,
    for ``tubes`` (a TubeSet) at ``translation`` (m) on a centerline of ``tip_length`` (m).
    """
    outer_end = min(tubes.outer.length, tip_length)
    inner_end = min(tubes.outer.length + translation, tip_length)
    inner_start = max(0.0, inner_end - tubes.inner.length)
    return (0.0, outer_end), (inner_start, inner_end)


def body_ranges(tubes, translations, tip_length: float) -> tuple[Span, ...]:
    """Arc-length ranges (m) of every tube's body, outermost first: for a TubeSet
    ``body_range`` at ``translations`` (the inner's, m, or a sequence whose last entry it is);
    for a TubeStack at ``translations`` (one per tube, m), tube i from the base plate to
    min(L1 + d_i, ``tip_length``).
    """
    if isinstance(tubes, TubeStack):
        l1 = tubes.outer_length
        return tuple((0.0, min(l1 + float(d), tip_length)) for d in translations)
    translation = translations[-1] if hasattr(translations, '__len__') else translations
    return body_range(tubes, float(translation), tip_length)


def tube_names(tubes) -> tuple[str, ...]:
    """The tubes' names, outermost first (a TubeSet's: outer, inner)."""
    return tuple(tubes.names) if isinstance(tubes, TubeStack) else ('outer', 'inner')


def _tubes_of(tubes) -> tuple:
    return tuple(tubes.tubes) if isinstance(tubes, TubeStack) else (tubes.outer, tubes.inner)


@dataclass(frozen=True)
class TubeBody:
    """One tube's body along the predicted centerline, over its ``body_range``.

    diameter: the tube's outer diameter, m; s (N,): arc length from the base plate, m;
    positions (N, 3): m, in the base frame; rotations (N, 3, 3): the material frames
    (columns x, y, z; z along the centerline).
    """

    name: str
    diameter: float
    s: np.ndarray
    positions: np.ndarray
    rotations: np.ndarray


def _cut(s: np.ndarray, positions: np.ndarray, rotations: np.ndarray, start: float, end: float):
    """The samples at start < s < end, closed by points interpolated at ``start`` and ``end``."""
    out = []
    for value in (start, end):
        if value <= s[0] + 1e-12 or value >= s[-1] - 1e-12:
            out.append(None)
            continue
        j = int(np.searchsorted(s, value))
        w = (value - s[j - 1]) / (s[j] - s[j - 1])
        out.append((value, (1.0 - w) * positions[j - 1] + w * positions[j],
                    rotations[j - 1] if w < 0.5 else rotations[j]))
    keep = (s > start + 1e-12 if out[0] is not None else s >= s[0]) & \
        (s < end - 1e-12 if out[1] is not None else s <= s[-1])
    parts = [(s[keep], positions[keep], rotations[keep])]
    if out[0] is not None:
        value, point, frame = out[0]
        parts.insert(0, (np.array([value]), point[None], frame[None]))
    if out[1] is not None:
        value, point, frame = out[1]
        parts.append((np.array([value]), point[None], frame[None]))
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))


def tube_bodies(sol) -> tuple[TubeBody, ...]:
    """Every tube of a solve (a Solution with samples), outermost first, each of its outer
    diameter over its range (``body_ranges``): the outer and the inner tube of a TubeSet, each
    tube of a TubeStack under its name.
    """
    from scipy.spatial.transform import Rotation

    s = np.asarray(sol.s, dtype=float)
    positions = np.asarray(sol.positions, dtype=float)
    rotations = Rotation.from_quat(np.asarray(sol.quaternions, dtype=float)).as_matrix()
    tubes = sol.tubes
    translations = sol.translations if isinstance(tubes, TubeStack) else sol.translation
    ranges = body_ranges(tubes, translations, float(s[-1]))
    return tuple(TubeBody(name, tube.outer_diameter, *_cut(s, positions, rotations, *span))
                 for name, tube, span in zip(tube_names(tubes), _tubes_of(tubes), ranges))


def tube_surface(body: TubeBody, sides: int = 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body's surface as X, Y, Z grids (N, sides + 1), m: a circle of the tube's radius
    about each sample, in the plane of the material frame's x and y.
    """
    theta = np.linspace(0.0, 2.0 * np.pi, sides + 1)
    ring = (np.cos(theta)[None, :, None] * body.rotations[:, None, :, 0]
            + np.sin(theta)[None, :, None] * body.rotations[:, None, :, 1])
    points = body.positions[:, None, :] + 0.5 * body.diameter * ring
    return points[..., 0], points[..., 1], points[..., 2]


def silhouette(points: np.ndarray, diameter: float) -> np.ndarray:
    """The outline (2N, 2) of a tube whose axis projects to ``points`` (N, 2): a cylinder
    seen side-on is a band of its diameter about its projected axis.
    """
    tangent = np.gradient(points, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-15)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]]) * 0.5 * diameter
    return np.vstack([points + normal, (points - normal)[::-1]])
