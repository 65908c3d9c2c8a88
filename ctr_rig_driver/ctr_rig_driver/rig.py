"""What every part of this package agrees on about the rig: its units and when it has settled.

The rig's scales read in degrees (the paper's unit); the software works in rad and m. The
rig has settled on a target when a joint state shows the joint on the target, within half
a division of its scale, and at rest. The runner, the analysis and the twist controller
all decide that with :func:`on_target` and :func:`at_rest`, so a step the runner waited
for is the step the analysis reads. Pure Python.
"""
from __future__ import annotations

import math

__all__ = ['DEGREE', 'PAPER_LOOP_WIDTH_DEG', 'PAPER_LOOP_PERCENT', 'REST_SPEED',
           'ROTATION_TOLERANCE', 'TRANSLATION_TOLERANCE', 'quantize', 'on_target', 'at_rest']

DEGREE = math.pi / 180.0
"""rad: one division of the indexer's scale and of the graduated disk."""

PAPER_LOOP_WIDTH_DEG = 14.0
PAPER_LOOP_PERCENT = 3.9
"""The paper's largest forward/reverse difference: 14 deg, 3.9 % of full scale."""

REST_SPEED = 1e-6
"""rad/s or m/s: a joint whose reported velocity is at most this is at rest. A driver
publishes the mean speed over its last step, exactly 0 once the axis stands still."""

ROTATION_TOLERANCE = 0.5 * DEGREE
"""rad: on target within half a division of the indexer's scale."""

TRANSLATION_TOLERANCE = 5e-5
"""m: on target within five divisions of the ball screw's 10 um scale."""

_ROUNDING = 1e-9  # a reading exactly half a division away counts as on target


def quantize(value: float, resolution: float) -> float:
    """``round(value / resolution) * resolution`` (half to even); 0 resolution reads exactly."""
    if resolution == 0.0:
        return float(value)
    return round(value / resolution) * resolution


def on_target(position: float, target: float, tolerance: float = ROTATION_TOLERANCE) -> bool:
    """Whether ``position`` reads ``target`` (same units) within ``tolerance``."""
    return abs(position - target) <= tolerance + _ROUNDING


def at_rest(velocity: float, position: float | None = None,
            previous_position: float | None = None) -> bool:
    """Whether a joint is at rest: its velocity is at most REST_SPEED, or, for a driver that
    reports no velocity (NaN), its position repeats the previous sample's.
    """
    if math.isfinite(velocity):
        return abs(velocity) <= REST_SPEED
    return previous_position is not None and position == previous_position
