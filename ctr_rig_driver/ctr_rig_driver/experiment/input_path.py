"""The input path since the rig and the model were last reset, by its dominant turning points.

The rig's hysteresis and the model node's reading history are rate-independent (after a
monotone move the state depends only on where it ended), have return-point memory (coming
back to a reversal point restores the state there) and wipe out (passing a reversal point
erases the loops inside it). So the path since a reset is known by where it started and
its dominant reversals: alternating maxima and minima, each pair nested inside the one
before; the other reversals were wiped out. Sent again from a reset at the same start,
those points rebuild the model's history exactly; walked by the rig, they bring it back to
the state it was in, since every excursion among them closes on a point it already had.
Pure Python; rad.
"""
from __future__ import annotations

__all__ = ['InputPath']


class InputPath:
    """The rotation commands since the last reset, kept as dominant turning points."""

    def __init__(self, origin: float = 0.0):
        self.reset(origin)

    def reset(self, origin: float) -> None:
        """Forget the path: it starts at ``origin`` (rad), where the reset left the rig."""
        self._points = [float(origin)]
        self._direction = 0

    def push(self, rotation: float) -> None:
        """A rotation command (rad) was sent."""
        rotation = float(rotation)
        points = self._points
        if rotation == points[-1]:
            return
        direction = 1 if rotation > points[-1] else -1
        if len(points) > 1 and direction == self._direction:
            points[-1] = rotation          # the same monotone move, further on
        else:
            points.append(rotation)        # a reversal at the previous point
        self._direction = direction
        # passing the reversal before the last one wipes out the loop between them (the
        # start is no reversal: the relaxed state it left is not wiped out)
        while len(points) >= 4 and direction * (points[-1] - points[-3]) >= 0.0:
            del points[-3:-1]

    @property
    def origin(self) -> float:
        return self._points[0]

    @property
    def current(self) -> float:
        """The last rotation commanded (the origin if none since the reset)."""
        return self._points[-1]

    def turning_points(self) -> list[float]:
        """Origin, the dominant reversals and the current rotation, in order (rad)."""
        return list(self._points)

    def replay(self) -> list[float]:
        """The commands that rebuild the path from a reset at the origin: the turning
        points after the origin (empty when nothing moved).
        """
        return list(self._points[1:])
