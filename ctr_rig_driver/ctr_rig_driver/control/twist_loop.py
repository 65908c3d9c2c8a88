"""Control of the distal twist without ROS: the model's inverse and the feedback loop.

:class:`FeedForward` inverts the model's elastic twist map psi -> alpha(psi).
:class:`ReadingFeedForward` adds a calibrated reading model (``ctr_model.reading``):
it keeps its own history of what the disk will read along the commands it sent (relaxed
where the rig was reset) and inverts that, so the feed-forward aims at the reading, not at
the elastic twist. :class:`TwistLoop` commands the feed-forward, then corrects on the disk
reading in whole indexer steps until the reading is within the tolerance: by the slope of
the predicted reading with a reading model, by the slope of the elastic twist
(:func:`twist_slope`) without. The node ``twist_controller``
(``ctr_rig_driver.nodes.twist_controller``) wires the loop to the rig's topics.
Angles in rad, translation in m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ctr_model.mechanics import solve, sweep
from ctr_model.reading import ReadingModel, advance, elastic_for_reading, relaxed_state

from ..rig import DEGREE, quantize

__all__ = ['FeedForward', 'ReadingFeedForward', 'LoopState', 'TwistLoop', 'twist_slope']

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


MIN_SLOPE = 0.05   # d twist / d input below this (near a fold) would ask for huge steps


def twist_slope(feedforward: FeedForward, rotation: float, translation: float = 0.0) -> float:
    """d elastic twist / d input at ``rotation`` (rad) and ``translation`` (m), at least
    MIN_SLOPE: the core's analytic derivative (``solve(..., jacobian=True)``) on the branch
    reached from rotation 0, as the feed-forward's table follows it.
    """
    sol = solve(feedforward.tubes, rotation, translation, samples=0, model=feedforward.model,
                jacobian=True)
    return max(float(sol.jacobian.distal_twist[0]), MIN_SLOPE)


class ReadingFeedForward:
    """The inverse of what the disk reads: a reading model on top of the elastic inverse.

    ``model_at(translation)`` gives the reading model at a translation (m) (moment friction
    takes its contact from the tubes there). The state is the model's history along the
    commands sent (:meth:`sent`), starting relaxed where :meth:`relax` says the rig was
    reset; the elastic twist of a command comes from ``feedforward`` (its table). A move
    from one command to the next is one monotone move of the elastic twist.
    """

    def __init__(self, feedforward: FeedForward, model_at: Callable[[float], ReadingModel]):
        self.ff = feedforward
        self.model_at = model_at
        self.state = None
        self.rotation = math.nan
        self.translation = math.nan

    def relax(self, rotation: float, translation: float = 0.0) -> None:
        """The rig was reset (or first seen) at this input: every play centred there."""
        self.rotation, self.translation = float(rotation), float(translation)
        self.state = relaxed_state(self.model_at(translation), self.ff.twist(rotation, translation))

    def _ready(self, translation: float) -> None:
        if self.state is None:
            self.relax(0.0, translation)
        elif translation != self.translation:   # moved by someone else: follow it there
            self.sent(self.rotation, translation)

    def predicted(self, rotation: float, translation: float = 0.0) -> float:
        """The reading (rad) the model predicts after a move from the state to ``rotation``."""
        self._ready(translation)
        x = self.ff.twist(rotation, translation)
        return advance(self.model_at(translation), self.state, x).reading

    def sent(self, rotation: float, translation: float = 0.0) -> None:
        """A command was sent: the history moves to it."""
        if self.state is None:
            self.relax(rotation, translation)
            return
        x = self.ff.twist(rotation, translation)
        self.state = advance(self.model_at(translation), self.state, x)
        self.rotation, self.translation = float(rotation), float(translation)

    def inverse(self, target: float, translation: float = 0.0) -> float:
        """The rotation (rad) whose predicted reading, reached from the state, is ``target``."""
        self._ready(translation)
        x = elastic_for_reading(self.model_at(translation), self.state, target)
        return self.ff.inverse(x, translation)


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
    predicted: float = math.nan
    """The predicted reading at the command (rad); the elastic twist without a reading model."""


class TwistLoop:
    """Feed-forward plus integral feedback on the disk reading, one target at a time.

    ``start(target, translation)`` returns the first command (rad); each
    ``update(reading)`` (the disk reading once the rig is at rest on the last command)
    returns the next command, or None when done (within ``tolerance``, feedback off, or
    ``max_iterations`` corrections made). Commands are multiples of ``indexer_resolution``.

    With ``reading`` (a ReadingFeedForward on the same ``feedforward``) the feed-forward
    inverts the predicted reading and picks, of the two indexer steps around the inverse,
    the one whose predicted reading is nearer the target; a correction moves the predicted
    reading by ``gain`` times the error (its step is the error over the slope of the
    predicted reading along that move, the secant: the reading sticks for a while after a
    reversal, where the tangent is 0). Every command the loop returns goes into that
    history: the caller sends each one.
    """

    def __init__(self, feedforward: FeedForward, indexer_resolution: float = DEGREE,
                 tolerance: float = DEGREE, gain: float = 1.0, max_iterations: int = 30,
                 feedback: bool = True, reading: ReadingFeedForward | None = None):
        self.ff = feedforward
        self.reading = reading
        self.indexer_resolution = indexer_resolution
        self.tolerance = tolerance
        self.gain = gain
        self.max_iterations = max_iterations
        self.feedback = feedback
        self.state = LoopState()

    def _round(self, rotation: float) -> float:
        return quantize(rotation, self.indexer_resolution)

    def _predicted(self, rotation: float, translation: float) -> float:
        if self.reading is not None:
            return self.reading.predicted(rotation, translation)
        return self.ff.twist(rotation, translation)

    def _nearest_step(self, rotation: float, target: float, translation: float) -> float:
        """Of the indexer steps either side of ``rotation``, the one predicted nearer ``target``."""
        res = self.indexer_resolution
        if res <= 0.0:
            return rotation
        low = math.floor(rotation / res + 1e-9) * res
        candidates = [low, low + res] if abs(low - rotation) > 1e-12 else [low]
        return min(candidates, key=lambda c: abs(self._predicted(c, translation) - target))

    def _commit(self, command: float) -> float:
        if self.reading is not None:
            self.reading.sent(command, self.state.translation)
        return command

    def start(self, target: float, translation: float = 0.0) -> float:
        if self.reading is None:
            ff = self.ff.inverse(target, translation)
            command = self._round(ff)
        else:
            ff = self.reading.inverse(target, translation)
            command = self._nearest_step(ff, target, translation)
        self.state = LoopState(target=target, translation=translation, feedforward=ff,
                               command=command,
                               predicted=self._predicted(command, translation))
        return self._commit(self.state.command)

    def correction(self, error: float) -> float:
        """The rotation step (rad, before rounding) for a reading ``error`` (target - reading)."""
        s = self.state
        if self.reading is None:
            return self.gain * error / twist_slope(self.ff, s.command, s.translation)
        aim = self.reading.inverse(s.predicted + self.gain * error, s.translation)
        return aim - s.command

    def within_tolerance(self) -> bool:
        return not math.isnan(self.state.error) and abs(self.state.error) <= self.tolerance + 1e-12

    def update(self, reading: float) -> float | None:
        s = self.state
        s.reading = reading
        s.error = s.target - reading
        if self.within_tolerance() or not self.feedback or s.iterations >= self.max_iterations:
            s.done = True
            return None
        step = self.correction(s.error)
        res = self.indexer_resolution
        if res > 0.0:
            steps = round(step / res)
            if steps == 0:
                steps = 1 if s.error > 0 else -1
            step = steps * res
        s.command = self._round(s.command + step)
        s.predicted = self._predicted(s.command, s.translation)
        s.iterations += 1
        return self._commit(s.command)
