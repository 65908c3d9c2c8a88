"""The experiment's inputs: the protocol. Pure Python.

Every protocol is a list of turning points walked in ``step_deg`` steps, each turning point
once; ``repetitions`` walks the list again from its first point:

* ``paper`` (the default, the paper's experiment): start -> end -> start (``--range``,
  default 0 -> 360 -> 0 deg), 3 repetitions by default.
* ``minor-loops``: 0, 180, 90, 270, 150, 210, 170, 190, 176, 184, 180, 360, 0 deg
  (:data:`MINOR_LOOP_TURNS`): reversals inside the range of shrinking amplitude, 180 down to
  4 deg, all around 180 deg where the tubes fight most, so loops that are not saturated;
  then one full sweep up and back.
* ``random``: a seeded walk (``protocol_seed``) from the start of ``--range``, forward
  first, that reverses ``reversals`` times; each leg's amplitude is drawn uniformly from
  the multiples of the step in [2, 90] deg that keep the walk in the range.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from .errors import UsageError

__all__ = ['PROTOCOLS', 'MINOR_LOOP_TURNS', 'RANDOM_AMPLITUDE_DEG', 'DEFAULT_REVERSALS', 'Protocol', 'walk']

PROTOCOLS = ('paper', 'minor-loops', 'random')
MINOR_LOOP_TURNS = (0, 180, 90, 270, 150, 210, 170, 190, 176, 184, 180, 360, 0)
"""deg: the turning points of the minor-loops protocol."""
RANDOM_AMPLITUDE_DEG = (2.0, 90.0)
"""deg: the range the random walk draws its leg amplitudes from."""
DEFAULT_REVERSALS = 20
_REPETITIONS = {'paper': 3, 'minor-loops': 1, 'random': 1}


def walk(turning_points_deg, step_deg: float) -> list[float]:
    """Inputs (deg) through the turning points in ``step_deg`` steps, each point once.
    UsageError unless the step divides every leg into whole steps.
    """
    points = [float(p) for p in turning_points_deg]
    out = [points[0]]
    for a, b in zip(points[:-1], points[1:]):
        n = (b - a) / step_deg
        if abs(n - round(n)) > 1e-9 * max(1.0, abs(n)):
            raise UsageError(f'--step: {step_deg:g} deg does not divide the leg {a:g} -> {b:g} '
                             'deg into whole steps')
        n = int(round(n))
        sign = 1 if n > 0 else -1
        out += [a + sign * k * step_deg for k in range(1, abs(n) + 1)]
    return out


@dataclass(frozen=True)
class Protocol:
    """The experiment's inputs. Degrees (the paper's unit) and m; converted to rad to publish.

    ``repetitions`` None means the protocol's own default (paper 3, the others 1).
    """

    step_deg: float = 1.0
    start_deg: float = 0.0
    end_deg: float = 360.0
    repetitions: int | None = None
    translation: float = 0.0
    dwell: float = 0.0
    kind: str = 'paper'
    seed: int = 0
    reversals: int = DEFAULT_REVERSALS

    def __post_init__(self):
        if self.kind not in PROTOCOLS:
            raise UsageError(f'--protocol: expected one of {", ".join(PROTOCOLS)}, got {self.kind!r}')
        if self.repetitions is None:
            object.__setattr__(self, 'repetitions', _REPETITIONS[self.kind])
        if not (self.step_deg > 0 and math.isfinite(self.step_deg)):
            raise UsageError(f'--step: must be a positive number of degrees, got {self.step_deg}')
        if not (math.isfinite(self.start_deg) and math.isfinite(self.end_deg)):
            raise UsageError('--range: must be finite')
        if self.end_deg <= self.start_deg:
            raise UsageError(f'--range: end {self.end_deg} deg must be above start '
                             f'{self.start_deg} deg')
        if self.kind == 'paper':
            span = self.end_deg - self.start_deg
            n = span / self.step_deg
            if abs(n - round(n)) > 1e-9 * max(1.0, n):
                raise UsageError(f'--step: {self.step_deg} deg does not divide the range '
                                 f'{span} deg into whole steps')
        if self.kind == 'random':
            if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
                raise UsageError(f'--protocol-seed: expected an integer >= 0, got {self.seed!r}')
            if isinstance(self.reversals, bool) or not isinstance(self.reversals, int) \
                    or self.reversals < 1:
                raise UsageError(f'--reversals: must be at least 1, got {self.reversals!r}')
            low, high = self._amplitude_steps()
            if low > high or (self.end_deg - self.start_deg) < low * self.step_deg:
                raise UsageError(f'--step: {self.step_deg:g} deg leaves no leg amplitude in '
                                 f'[{RANDOM_AMPLITUDE_DEG[0]:g}, {RANDOM_AMPLITUDE_DEG[1]:g}] '
                                 'deg inside the range')
        if self.repetitions < 1:
            raise UsageError(f'--repetitions: must be at least 1, got {self.repetitions}')
        if not math.isfinite(self.translation):
            raise UsageError('--translation: must be finite')
        if not (self.dwell >= 0 and math.isfinite(self.dwell)):
            raise UsageError(f'--dwell: must be >= 0 s, got {self.dwell}')
        self.one_repetition()  # every leg in whole steps, or UsageError now

    def _amplitude_steps(self) -> tuple[int, int]:
        low, high = RANDOM_AMPLITUDE_DEG
        return (int(math.ceil(low / self.step_deg - 1e-9)),
                int(math.floor(high / self.step_deg + 1e-9)))

    def turning_points(self) -> list[float]:
        """The turning points (deg) of one repetition, first and last included."""
        if self.kind == 'paper':
            return [self.start_deg, self.end_deg, self.start_deg]
        if self.kind == 'minor-loops':
            return [float(p) for p in MINOR_LOOP_TURNS]
        rng = np.random.default_rng(self.seed)
        low, high = self._amplitude_steps()
        points, direction = [self.start_deg], 1
        for _ in range(self.reversals + 1):
            here = points[-1]
            room = (self.end_deg - here) if direction > 0 else (here - self.start_deg)
            most = min(high, int(math.floor(room / self.step_deg + 1e-9)))
            points.append(here + direction * int(rng.integers(low, most + 1)) * self.step_deg)
            direction = -direction
        return points

    def one_repetition(self) -> list[float]:
        """Inputs of one repetition, rad."""
        return [math.radians(d) for d in walk(self.turning_points(), self.step_deg)]

    def steps(self) -> list[tuple[int, float, int]]:
        """(repetition 1-based, input rad, direction +1/-1) for every step: a step's
        direction is that of the leg it ends (the first step: that of the first leg).
        """
        one = self.one_repetition()
        directions = []
        for i in range(len(one)):
            change = one[i] - one[i - 1] if i else one[1] - one[0] if len(one) > 1 else 1.0
            directions.append(1 if change > 0 else -1)
        return [(rep, x, d) for rep in range(1, self.repetitions + 1)
                for x, d in zip(one, directions)]

    def describe(self) -> str:
        """One line for the run record and the terminal."""
        points = ', '.join(f'{p:g}' for p in self.turning_points())
        extra = f', seed {self.seed}' if self.kind == 'random' else ''
        return (f'{self.kind}: turning points {points} deg in {self.step_deg:g} deg steps, '
                f'{self.repetitions} repetition{"s" if self.repetitions != 1 else ""}{extra}')
