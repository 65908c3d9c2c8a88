"""The experiment's inputs: the protocol, and the simulated rig's overrides. Pure Python."""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from ..sim.parameters import PLANT_PARAMETERS, PlantParameters
from .errors import UsageError

__all__ = ['Protocol', 'plant_overrides']


@dataclass(frozen=True)
class Protocol:
    """The experiment's inputs. Degrees (the paper's unit) and m; converted to rad to publish."""

    step_deg: float = 1.0
    start_deg: float = 0.0
    end_deg: float = 360.0
    repetitions: int = 3
    translation: float = 0.0
    dwell: float = 0.0

    def __post_init__(self):
        if not (self.step_deg > 0 and math.isfinite(self.step_deg)):
            raise UsageError(f'--step: must be a positive number of degrees, got {self.step_deg}')
        if not (math.isfinite(self.start_deg) and math.isfinite(self.end_deg)):
            raise UsageError('--range: must be finite')
        if self.end_deg <= self.start_deg:
            raise UsageError(f'--range: end {self.end_deg} deg must be above start '
                             f'{self.start_deg} deg')
        span = self.end_deg - self.start_deg
        n = span / self.step_deg
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise UsageError(f'--step: {self.step_deg} deg does not divide the range '
                             f'{span} deg into whole steps')
        if self.repetitions < 1:
            raise UsageError(f'--repetitions: must be at least 1, got {self.repetitions}')
        if not math.isfinite(self.translation):
            raise UsageError('--translation: must be finite')
        if not (self.dwell >= 0 and math.isfinite(self.dwell)):
            raise UsageError(f'--dwell: must be >= 0 s, got {self.dwell}')

    def one_repetition(self) -> list[float]:
        """Inputs of one repetition, rad: start -> end (inclusive) -> start."""
        n = int(round((self.end_deg - self.start_deg) / self.step_deg))
        up = [math.radians(self.start_deg + k * self.step_deg) for k in range(n + 1)]
        return up + up[-2::-1]

    def steps(self) -> list[tuple[int, float, int]]:
        """(repetition 1-based, input rad, direction +1/-1) for every step."""
        one = self.one_repetition()
        turn = len(one) // 2
        return [(rep, x, 1 if i <= turn else -1)
                for rep in range(1, self.repetitions + 1) for i, x in enumerate(one)]


def plant_overrides(items: list[str]) -> dict[str, Any]:
    """``['hysteresis_width=0', 'plant.seed=3']`` -> ``{'hysteresis_width': 0.0, 'seed': 3}``,
    checked against the plant's parameters (UsageError with one line).
    """
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition('=')
        name = name.strip()
        if name.startswith('plant.'):
            name = name[len('plant.'):]
        if not sep or not name or not text.strip():
            raise UsageError(f'--plant-param: expected name=value, got {item!r}')
        if name not in PLANT_PARAMETERS:
            raise UsageError(f'--plant-param: unknown plant parameter {name!r} '
                             f'(known: {", ".join(sorted(PLANT_PARAMETERS))})')
        text = text.strip()
        kind = PLANT_PARAMETERS[name].kind
        try:
            out[name] = text if kind == 'str' else int(text) if kind == 'int' else float(text)
        except ValueError:
            raise UsageError(f'--plant-param {name}: not a valid value: {text!r}') from None
    try:
        PlantParameters.from_mapping(out)
    except ValueError as exc:
        raise UsageError(f'--plant-param {exc}') from None
    return out
