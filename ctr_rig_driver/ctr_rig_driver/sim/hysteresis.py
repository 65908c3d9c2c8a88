"""What comes between the true distal twist and the pointer: hysteresis and stick-slip.

Two hysteresis mechanisms (``plant.hysteresis_model``): :class:`PrandtlIshlinskii`, NiTi
hysteresis and friction of constant width, and :class:`MomentFriction`, Coulomb friction
at the distal contact whose width follows the bending interaction moment there. Both, and
the stick-slip noise, are driven by the path of the twist only, never by time, so the same
input path read at any speed or step size gives the same readings (docs/model.md §9).
Angles in rad, translations in m.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ['HYSTERESIS_MODELS', 'PrandtlIshlinskii', 'MomentFriction', 'StickSlip']

HYSTERESIS_MODELS = ('prandtl_ishlinskii', 'moment_friction')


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

    def reset(self, value: float, translation: float = 0.0) -> None:
        """Relaxed state: every play centred on ``value`` (rad); the translation is not used."""
        self._plays = np.full(self.thresholds.shape, float(value))
        self.input = float(value)
        self.output = float(value)

    def _half_widths(self, value: float, translation: float) -> np.ndarray:
        return self.thresholds

    def update(self, value: float, translation: float = 0.0) -> float:
        """Move the input to ``value`` (rad) along a monotone path; returns the output, rad.

        A play's state after a monotone path depends only on its end point, so calling this
        once per step, at any step size, gives the same result.
        """
        value = float(value)
        half = self._half_widths(value, translation)
        self._plays = np.clip(self._plays, value - half, value + half)
        # Written as input + mean offset so width 0 returns the input bit for bit.
        self.input = value
        self.output = value + float(np.mean(self._plays - value))
        return self.output


class MomentFriction(PrandtlIshlinskii):
    """Coulomb friction at the distal contact: the mean of ``elements`` plays whose
    thresholds follow the contact, r_i s(x, d), with r_i as for Prandtl-Ishlinskii and
    ``shape(x, d)`` in [0, 1] (``contact.DistalContact.shape``: the friction torque,
    proportional to the bending interaction moment there, times the torsional compliance
    that turns it into twist, normalised to 1 where the tubes fight most).

    So ``width`` is the saturated forward/reverse difference where s = 1, and the loop is
    narrower wherever the interaction moment is smaller. Iwan's parallel slip elements: a
    spread of thresholds rounds the corners. A monotone move clips every play to
    x -+ r_i s(x) at its end point, exact (rate-independent) while r_max |ds/dx| < 1, which
    ``check_slope`` enforces. Input and output in rad; the translation d in m.
    """

    def __init__(self, width: float, elements: int, shape: Callable[[float, float], float],
                 initial: float = 0.0, translation: float = 0.0):
        self.shape = shape
        super().__init__(width, elements, initial)
        self.reset(initial, translation)

    def check_slope(self, steepest: float) -> None:
        """ValueError unless r_max times the steepest |ds/dx| is below 1."""
        r_max = float(self.thresholds[-1]) if self.thresholds.size else 0.0
        if r_max * steepest >= 1.0:
            raise ValueError(f'hysteresis_width: {self.width:g} rad is too wide for moment '
                             f'friction on these tubes (its largest play {r_max:g} rad times '
                             f'the steepest slope of the friction shape, {steepest:g}, is not '
                             'below 1)')

    def _half_widths(self, value: float, translation: float) -> np.ndarray:
        return self.thresholds * self.shape(value, translation)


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
