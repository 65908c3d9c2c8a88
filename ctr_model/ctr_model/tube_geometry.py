"""The tubes' bodies along a predicted centerline: what the model node's markers and the
analysis's figures draw (numpy only, no ROS, no plotting).

* ``body_range``: the arc-length range of each tube's visible body, the one rule: the outer
  tube from the base plate to its end; the inner tube to its distal end at L1 + d and back
  over its own length, but not behind the base plate;
* ``TubeBody`` and ``tube_bodies``: each tube's samples, positions and material frames over
  its range;
* ``tube_surface``: a body's surface (3-D figures); ``silhouette``: its outline seen side-on;
* ``OUTER_COLOUR``, ``INNER_COLOUR``: the tubes' colours in every view.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ['OUTER_COLOUR', 'INNER_COLOUR', 'colour_rgba', 'body_range', 'TubeBody', 'tube_bodies',
           'tube_surface', 'silhouette']

OUTER_COLOUR = '#8496b0'
"""The outer tube's body (grey-blue, drawn translucent over the inner)."""
INNER_COLOUR = '#e0851b'
"""The inner tube's body (amber)."""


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


def tube_bodies(sol) -> tuple[TubeBody, TubeBody]:
    """The outer and the inner tube of a solve (a Solution with samples), each of its outer
    diameter over its ``body_range``.
    """
    from scipy.spatial.transform import Rotation

    s = np.asarray(sol.s, dtype=float)
    positions = np.asarray(sol.positions, dtype=float)
    rotations = Rotation.from_quat(np.asarray(sol.quaternions, dtype=float)).as_matrix()
    ranges = body_range(sol.tubes, sol.translation, float(s[-1]))
    return tuple(TubeBody(name, tube.outer_diameter, *_cut(s, positions, rotations, *span))
                 for name, tube, span in (('outer', sol.tubes.outer, ranges[0]),
                                          ('inner', sol.tubes.inner, ranges[1])))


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
