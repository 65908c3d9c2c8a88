"""The input path since the rig and the model were last reset, by its turning points.

The model node's reading history (and the rig's hysteresis) is rate-independent: after a
monotone move its state depends only on where the move ended. So the path since a reset
is known exactly by where it started, where it turned back and where it is now, and a
model node that lost its history (restarted) gets it back when those points are sent to
it again as ordinary commands, after a reset at the same start. Pure Python; rad.
"""
from __future__ import annotations

__all__ = ['InputPath']


class InputPath:
    """The rotation commands since the last reset, kept as turning points."""

    def __init__(self, origin: float = 0.0):
        self.reset(origin)

    def reset(self, origin: float) -> None:
        """Forget the path: it starts at ``origin`` (rad), where the reset left the rig."""
        self._points = [float(origin)]
        self._direction = 0

    def push(self, rotation: float) -> None:
        """A rotation command (rad) was sent."""
        rotation = float(rotation)
        last = self._points[-1]
        if rotation == last:
            return
        direction = 1 if rotation > last else -1
        if len(self._points) > 1 and direction == self._direction:
            self._points[-1] = rotation          # the same monotone move, further on
        else:
            self._points.append(rotation)        # a reversal at the previous point
        self._direction = direction

    @property
    def origin(self) -> float:
        return self._points[0]

    @property
    def current(self) -> float:
        """The last rotation commanded (the origin if none since the reset)."""
        return self._points[-1]

    def turning_points(self) -> list[float]:
        """Origin, every reversal and the current rotation, in order (rad)."""
        return list(self._points)

    def replay(self) -> list[float]:
        """The commands that rebuild the path from a reset at the origin: every turning point
        after the origin (empty when nothing moved).
        """
        return list(self._points[1:])
