"""Control of the distal twist without ROS: the model's inverse and the feedback loop.

:class:`FeedForward` inverts the model's twist map psi -> alpha(psi); :class:`TwistLoop`
commands the feed-forward, then corrects on the disk reading in whole indexer steps until
the reading is within the tolerance. The node ``twist_controller``
(``ctr_rig_driver.nodes.twist_controller``) wires the loop to the rig's topics.
Angles in rad, translation in m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ctr_model.mechanics import sweep

from ..rig import DEGREE, quantize

__all__ = ['FeedForward', 'LoopState', 'TwistLoop']

TWO_PI = 2.0 * math.pi


class FeedForward:
    """The inverse of the model's twist map psi -> alpha(psi) (rad), per translation (m).

    One turn is swept in ``step`` (rad) steps and inverted by linear interpolation (the
    interpolation error is ~1e-5 rad with the default 0.5 degree step); other turns follow
    from alpha(psi + 2 pi k) = alpha(psi) + 2 pi k. Tables are cached per translation
    (rounded to 1e-6 m).
    """

    def __init__(self, tubes, model: str = 'torsion', step: float = 0.5 * DEGREE):
        self.tubes = tubes
        self.model = model
        self.rotations = np.linspace(0.0, TWO_PI, int(round(TWO_PI / step)) + 1)
        self._tables: dict[int, np.ndarray] = {}
        self.monotone = True

    def table(self, translation: float) -> np.ndarray:
        key = int(round(translation * 1e6))
        if key not in self._tables:
            twist = np.asarray(sweep(self.tubes, rotations=self.rotations,
                                     translation=translation, model=self.model).distal_twist,
                                 dtype=float)
            twist = twist - twist[0]  # alpha(0) = 0: coplanar tubes
            if np.any(np.diff(twist) <= 0.0):
                # Several equilibria (a snapping rig): invert the rising envelope instead.
                self.monotone = False
                twist = np.maximum.accumulate(twist) + 1e-12 * np.arange(len(twist))
            self._tables[key] = twist
        return self._tables[key]

    def twist(self, rotation: float, translation: float = 0.0) -> float:
        """alpha(rotation), rad, from the table."""
        turns = math.floor(rotation / TWO_PI)
        return float(np.interp(rotation - turns * TWO_PI, self.rotations,
                               self.table(translation))) + turns * TWO_PI

    def inverse(self, target: float, translation: float = 0.0) -> float:
        """The rotation (rad) whose model twist is ``target`` (rad)."""
        table = self.table(translation)
        turns = math.floor(target / table[-1])
        return float(np.interp(target - turns * table[-1], table, self.rotations)) + turns * TWO_PI

    def slope(self, rotation: float, translation: float = 0.0) -> float:
        """d alpha / d psi at ``rotation`` (finite difference on the table), > 0."""
        table = self.table(translation)
        h = self.rotations[1]
        r = rotation - math.floor(rotation / TWO_PI) * TWO_PI
        i = min(int(r / h), len(table) - 2)
        return max(float(table[i + 1] - table[i]) / h, 0.05)


@dataclass
class LoopState:
    target: float = math.nan
    translation: float = 0.0
    feedforward: float = math.nan
    command: float = math.nan
    reading: float = math.nan
    error: float = math.nan
    iterations: int = 0
    done: bool = False


class TwistLoop:
    """Feed-forward plus integral feedback on the disk reading, one target at a time.

    ``start(target, translation)`` returns the first command (rad); each
    ``update(reading)`` (the disk reading once the rig is at rest on the last command)
    returns the next command, or None when done (within ``tolerance``, feedback off, or
    ``max_iterations`` corrections made). Commands are multiples of ``indexer_resolution``.
    """

    def __init__(self, feedforward: FeedForward, indexer_resolution: float = DEGREE,
                 tolerance: float = DEGREE, gain: float = 1.0, max_iterations: int = 30,
                 feedback: bool = True):
        self.ff = feedforward
        self.indexer_resolution = indexer_resolution
        self.tolerance = tolerance
        self.gain = gain
        self.max_iterations = max_iterations
        self.feedback = feedback
        self.state = LoopState()

    def _round(self, rotation: float) -> float:
        return quantize(rotation, self.indexer_resolution)

    def start(self, target: float, translation: float = 0.0) -> float:
        ff = self.ff.inverse(target, translation)
        self.state = LoopState(target=target, translation=translation, feedforward=ff,
                               command=self._round(ff))
        return self.state.command

    def within_tolerance(self) -> bool:
        return not math.isnan(self.state.error) and abs(self.state.error) <= self.tolerance + 1e-12

    def update(self, reading: float) -> float | None:
        s = self.state
        s.reading = reading
        s.error = s.target - reading
        if self.within_tolerance() or not self.feedback or s.iterations >= self.max_iterations:
            s.done = True
            return None
        step = self.gain * s.error / self.ff.slope(s.command, s.translation)
        res = self.indexer_resolution
        if res > 0.0:
            steps = round(step / res)
            if steps == 0:
                steps = 1 if s.error > 0 else -1
            step = steps * res
        s.command = self._round(s.command + step)
        s.iterations += 1
        return s.command
