"""The rig's actuators and scales: the indexer, the ball screw and the graduated disk.

Each axis moves toward its target at a constant speed and lands on it exactly, so a
settled axis matches its command bit for bit; its scale reads in whole divisions.
Angles rad, lengths m, time s.
"""
from __future__ import annotations

import math
from numbers import Real

from ..rig import quantize

__all__ = ['Indexer', 'BallScrew', 'Disk', 'finite']


def finite(name: str, value) -> float:
    """``value`` as a finite float; ValueError ``name: reason``."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f'{name}: expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{name}: must be finite, got {value}')
    return value


class _RateLimitedAxis:
    """A position that moves toward its target at a constant speed and stops on it exactly."""

    def __init__(self, rate: float, resolution: float, position: float):
        self.rate = rate
        self.resolution = resolution
        self.position = float(position)
        self.target = float(position)
        self.velocity = 0.0

    @property
    def moving(self) -> bool:
        return self.position != self.target

    @property
    def settled(self) -> bool:
        return not self.moving

    @property
    def reading(self) -> float:
        """The scale's reading, quantized to ``resolution``."""
        return quantize(self.position, self.resolution)

    def step(self, dt: float) -> None:
        """Advance ``dt`` s; ``velocity`` becomes the mean speed over the step."""
        before = self.position
        remaining = self.target - self.position
        reach = self.rate * dt
        # Land on the target exactly so a settled axis matches its command bit for bit.
        self.position = self.target if abs(remaining) <= reach else before + math.copysign(reach, remaining)
        self.velocity = (self.position - before) / dt if dt > 0.0 else 0.0

    def place(self, position: float) -> None:
        self.position = self.target = float(position)
        self.velocity = 0.0


class Indexer(_RateLimitedAxis):
    """GN200 dividing head turning the inner tube's base: unlimited rotation, rad.

    ``rate``: rad/s; ``resolution``: rad step of its scale.
    """

    def __init__(self, rate: float, resolution: float, position: float = 0.0):
        super().__init__(rate, resolution, position)

    def command(self, target: float) -> float:
        self.target = finite('rotation', target)
        return self.target


class BallScrew(_RateLimitedAxis):
    """Ball screw translating the inner tube, m, between end stops ``limits`` (m)."""

    def __init__(self, rate: float, resolution: float, limits: tuple[float, float],
                 position: float = 0.0):
        self.limits = (float(limits[0]), float(limits[1]))
        super().__init__(rate, resolution, min(max(position, self.limits[0]), self.limits[1]))

    def command(self, target: float) -> tuple[float, bool]:
        """Set the target, clamped to the stops; returns (target used, whether clamped)."""
        requested = finite('translation', target)
        low, high = self.limits
        self.target = min(max(requested, low), high)
        return self.target, self.target != requested

    @property
    def at_lower_stop(self) -> bool:
        return self.position <= self.limits[0]

    @property
    def at_upper_stop(self) -> bool:
        return self.position >= self.limits[1]


class Disk:
    """The graduated disk on the outer tube: reads the pointer angle on ``resolution`` (rad) steps."""

    def __init__(self, resolution: float):
        self.resolution = resolution

    def read(self, angle: float) -> float:
        return quantize(angle, self.resolution)
