"""What comes between the true distal twist and the pointer: hysteresis and stick-slip.

Both are driven by the path of the twist only, never by time, so the same input path read
at any speed or step size gives the same readings (docs/model.md §9). Angles in rad.
"""
from __future__ import annotations

import numpy as np

__all__ = ['PrandtlIshlinskii', 'StickSlip']


class PrandtlIshlinskii:
    """Rate-independent hysteresis: the mean of ``elements`` play (backlash) operators.

    Thresholds r_i = r_max i / n (i = 1..n), equal weights 1/n. Going one way long enough,
    the output lags the input by the mean threshold r_max (n + 1) / (2 n); reversing, it
    sticks, then turns with a slope that grows as the plays engage, so the forward/reverse
    difference of a saturated loop is ``width`` = r_max (n + 1) / n. It is reached after
    2 r_max of travel past a reversal, which is why it is smallest near the ends of a sweep.
    Input and output in rad. Width 0 is the identity, exactly.
    """

    def __init__(self, width: float, elements: int, initial: float = 0.0):
        if width < 0.0:
            raise ValueError(f'hysteresis_width: must not be negative, got {width}')
        n = int(elements)
        r_max = width * n / (n + 1)
        self.width = width
        self.thresholds = r_max * np.arange(1, n + 1) / n
        self.reset(initial)

    def reset(self, value: float) -> None:
        """Relaxed state: every play centred on ``value`` (rad)."""
        self._plays = np.full(self.thresholds.shape, float(value))
        self.input = float(value)
        self.output = float(value)

    def update(self, value: float) -> float:
        """Move the input to ``value`` (rad) along a monotone path; returns the output, rad.

        A play's state after a monotone path depends only on its end point, so calling this
        once per step, at any step size, gives the same result.
        """
        value = float(value)
        self._plays = np.clip(self._plays, value - self.thresholds, value + self.thresholds)
        # Written as input + mean offset so width 0 returns the input bit for bit.
        self.input = value
        self.output = value + float(np.mean(self._plays - value))
        return self.output


class StickSlip:
    """Seeded stick-slip friction noise on a twist path, rad.

    The output sticks while the input moves away from it; when the elastic error reaches the
    breakaway threshold b it slips past the input by ``OVERSHOOT`` * b (a damped slip: part
    of the released elastic energy carries it on), then a new b is drawn uniformly from
    (amplitude / 2, amplitude]. The error stays within [-amplitude, OVERSHOOT * amplitude]
    in the direction of travel, with a mean lag of about 0.2 amplitude.
    Slips are placed where the path crosses a threshold, not where a step happens to end,
    so the readings do not depend on the step size. Amplitude 0 passes the input through.
    """

    # Below 1/2 so a slip never lands past the next threshold (b > amplitude / 2): there is
    # no slip-back cascade and the two loops in update() see the events in path order.
    OVERSHOOT = 0.45

    def __init__(self, amplitude: float, seed: int = 0, initial: float = 0.0):
        if amplitude < 0.0:
            raise ValueError(f'friction_noise: must not be negative, got {amplitude}')
        self.amplitude = amplitude
        self.seed = seed
        self.reset(initial)

    def reset(self, value: float) -> None:
        """Restart the random generator from ``seed`` with the output resting at ``value``."""
        self._rng = np.random.default_rng(self.seed)
        self.output = float(value)
        self.slips = 0
        self._threshold = self._draw()

    def _draw(self) -> float:
        return self.amplitude * (1.0 - 0.5 * self._rng.random())  # (a/2, a]

    def update(self, value: float) -> float:
        """Move the input to ``value`` (rad) along a monotone path; returns the output, rad."""
        value = float(value)
        if self.amplitude == 0.0:
            self.output = value
            return value
        while value - self.output >= self._threshold:
            self.output += (1.0 + self.OVERSHOOT) * self._threshold
            self._threshold = self._draw()
            self.slips += 1
        while self.output - value >= self._threshold:
            self.output -= (1.0 + self.OVERSHOOT) * self._threshold
            self._threshold = self._draw()
            self.slips += 1
        return self.output
