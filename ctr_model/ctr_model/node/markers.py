"""The predicted robot as RViz markers: tube bodies, the tip frame and the predicted twist.

Built from a :class:`~ctr_model.mechanics.Solution` (its centerline positions, arc lengths
and tip frame) and the tube set (the bodies' ranges and colours: ``ctr_model.tube_geometry``),
as :class:`ctr_msgs_py.convert.MarkerSpec` for ``convert.encode_marker_array``; no ROS here.

Namespaces and ids are stable, so every message replaces the previous one in a viewer:

* ``tubes``: id 0 the outer tube, id 1 the inner tube. Each a LINE_STRIP along the
  predicted centerline whose width (``scale.x``) is the tube's outer diameter: the outer
  tube from the base to its end (translucent, so the inner tube shows inside it), the
  inner tube from where it enters the base (or its proximal end, if that is beyond the
  base) to its distal end, so its extension beyond the outer tube is visible. N tubes (a
  TubeStack): id i the i-th tube, outermost first (0 the outermost), each from the base
  plate to its distal end in its own colour (``tube_geometry.tube_colours``), every tube
  but the innermost translucent.
* ``tip_frame``: ids 0, 1, 2 the x, y, z axes of the tip frame as arrows (red, green, blue).
* ``twist``: id 0 the predicted distal twist (and the disk reading, when a reading model
  is configured) as a TEXT_VIEW_FACING marker beside the tip.

``clear=True`` puts a DELETEALL first, for a viewer that still shows markers of other
tubes. A body has at most :data:`MAX_BODY_POINTS` points (evenly picked centerline
samples, the ends always included), so a message stays small at any sample count.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ctr_msgs_py.convert import MarkerSpec

from ..mechanics import rotation_of
from ..tube_geometry import INNER_COLOUR, OUTER_COLOUR, body_ranges, colour_rgba, tube_colours

__all__ = ['MarkerSchedule', 'TUBES_NS', 'TIP_FRAME_NS', 'TWIST_NS', 'OUTER_ID', 'INNER_ID',
           'MAX_BODY_POINTS', 'LINE_STRIP', 'ARROW', 'TEXT_VIEW_FACING', 'ADD', 'DELETEALL',
           'marker_specs']

# visualization_msgs/Marker constants
ARROW = 0
LINE_STRIP = 4
TEXT_VIEW_FACING = 9
ADD = 0
DELETEALL = 3

TUBES_NS = 'tubes'
TIP_FRAME_NS = 'tip_frame'
TWIST_NS = 'twist'
OUTER_ID = 0
INNER_ID = 1
MAX_BODY_POINTS = 64

OUTER_ALPHA = 0.45      # translucent, so the tubes inside show
OUTER_RGBA = colour_rgba(OUTER_COLOUR, OUTER_ALPHA)
INNER_RGBA = colour_rgba(INNER_COLOUR, 1.0)
AXIS_COLOURS = ((0.9, 0.1, 0.1, 1.0), (0.1, 0.8, 0.1, 1.0), (0.15, 0.3, 1.0, 1.0))
TEXT_COLOUR = (1.0, 1.0, 1.0, 1.0)
AXIS_FRACTION = 0.08     # arrow length as a fraction of the robot's length
TEXT_FRACTION = 0.05     # text height as a fraction of the robot's length


@lru_cache(maxsize=64)
def _thinned(count: int) -> np.ndarray:
    """Indices of MAX_BODY_POINTS - 2 samples evenly picked among ``count``."""
    return np.linspace(0, count - 1, MAX_BODY_POINTS - 2).round().astype(int)


def _at(s: np.ndarray, positions: np.ndarray, value: float, j: int) -> np.ndarray:
    """The centerline point at arc length ``value``, linear between samples j - 1 and j."""
    j = min(max(j, 1), len(s) - 1)
    w = (value - s[j - 1]) / (s[j] - s[j - 1])
    return positions[j - 1] + w * (positions[j] - positions[j - 1])


def _along(s: np.ndarray, positions: np.ndarray, start: float, end: float) -> np.ndarray:
    """Centerline points from arc length ``start`` to ``end``: the samples inside and the
    two ends interpolated, thinned to MAX_BODY_POINTS.
    """
    first = int(np.searchsorted(s, start, 'right'))    # first sample beyond start
    stop = int(np.searchsorted(s, end, 'left'))        # first sample at or beyond end
    inside = positions[first:stop]
    if len(inside) > MAX_BODY_POINTS - 2:
        inside = inside[_thinned(len(inside))]
    out = np.empty((len(inside) + 2, 3))
    out[0] = _at(s, positions, start, first)
    out[1:-1] = inside
    out[-1] = _at(s, positions, end, stop)
    return out


def _rotation(q) -> np.ndarray:
    """Rotation matrix of the unit quaternion (x, y, z, w)."""
    return np.array(rotation_of(*(float(v) for v in q))).reshape(3, 3)


@lru_cache(maxsize=16)
def _bodies(tubes) -> tuple:
    """(diameter, colour) of every tube of ``tubes`` (a TubeSet or a TubeStack), outermost first."""
    if hasattr(tubes, 'outer'):
        return ((tubes.outer.outer_diameter, OUTER_RGBA), (tubes.inner.outer_diameter, INNER_RGBA))
    colours = tube_colours(tubes.count)
    return tuple((tube.outer_diameter, colour_rgba(colour, 1.0 if k == tubes.count - 1 else OUTER_ALPHA))
                 for k, (tube, colour) in enumerate(zip(tubes.tubes, colours)))


def marker_specs(solution, tubes, disk_reading: float | None = None,
                 clear: bool = False) -> list[MarkerSpec]:
    """The markers of ``solution`` (a Solution with a centerline) for ``tubes`` (its
    TubeSet or TubeStack). ``disk_reading`` (rad): shown beside the twist when given.
    """
    s = np.asarray(solution.s, dtype=float)
    positions = np.asarray(solution.positions, dtype=float)
    markers = [MarkerSpec('', 0, 0, DELETEALL)] if clear else []
    if len(s) < 2:
        return markers
    length = float(s[-1])
    bodies = _bodies(tubes)
    stack = not hasattr(tubes, 'outer')
    ranges = body_ranges(tubes, solution.translations if stack else solution.translation, length)
    for marker_id, ((diameter, color), (start, end)) in enumerate(zip(bodies, ranges)):
        points = _along(s, positions, start, end) if end > start else np.empty((0, 3))
        markers.append(MarkerSpec(TUBES_NS, marker_id, LINE_STRIP, ADD, scale=(diameter, 0.0, 0.0),
                                  color=color, points=points))
    tip = positions[-1]
    axes = _rotation(solution.quaternions[-1])
    arrow = AXIS_FRACTION * length
    shaft = max(bodies[0][0], 0.1 * arrow) * 0.5
    for k in range(3):
        markers.append(MarkerSpec(TIP_FRAME_NS, k, ARROW, ADD, scale=(shaft, 2.0 * shaft, 3.0 * shaft),
                                  color=AXIS_COLOURS[k], points=np.vstack([tip, tip + arrow * axes[:, k]])))
    text = f'twist {math.degrees(solution.distal_twist):.1f} deg'
    if disk_reading is not None:
        text += (f', disk {math.degrees(disk_reading):.1f} deg' if math.isfinite(disk_reading)
                 else ', disk: no prediction (history failed)')
    height = TEXT_FRACTION * length
    at = tip + 1.5 * arrow * axes[:, 0] + height * axes[:, 2]
    markers.append(MarkerSpec(TWIST_NS, 0, TEXT_VIEW_FACING, ADD,
                              pose=(*at, 0.0, 0.0, 0.0, 1.0), scale=(0.0, 0.0, height),
                              color=TEXT_COLOUR, text=text))
    return markers


class MarkerSchedule:
    """When markers go out: at most ``rate`` (Hz) messages a second, the newest prediction
    drawn as soon as the rate allows (a trailing publish: the last prediction is always
    drawn), a DELETEALL first after start and whenever :meth:`clear` is asked. Time is
    ``time.monotonic()``; 0 Hz draws nothing.
    """

    def __init__(self, rate: float):
        self.rate = rate
        self.due = False          # the last prediction is not drawn yet
        self.next = 0.0           # the earliest time of the next message
        self.clear_first = True   # DELETEALL in the next message
        self.published = 0
        self.seconds = 0.0        # spent building, encoding and publishing, in all
        self.last_bytes = 0

    def set_rate(self, rate: float) -> None:
        self.rate = rate
        self.next = 0.0
        self.due = self.due and rate > 0.0

    def clear(self) -> None:
        self.clear_first = True

    def new_prediction(self) -> None:
        self.due = self.rate > 0.0

    def ready(self, now: float) -> bool:
        return self.due and now >= self.next

    def wait(self, now: float) -> float:
        """Seconds until a due message may go out (inf when none is due)."""
        return self.next - now if self.due else math.inf

    def sent(self, now: float, size: int, seconds: float) -> None:
        self.due = self.clear_first = False
        self.next = now + 1.0 / self.rate
        self.published += 1
        self.last_bytes = size
        self.seconds += seconds

    def values(self) -> dict:
        """For the node's diagnostics."""
        return {'marker_rate': self.rate, 'markers_published': self.published,
                'marker_time_total_ms': self.seconds * 1e3, 'marker_message_bytes': self.last_bytes}
