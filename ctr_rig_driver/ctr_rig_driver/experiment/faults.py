"""What the runner does when a node it started dies or the rig goes silent, decided
without touching ROS: stop, restart the node, or wait for the rig (``--on-fault``).
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from .errors import UsageError

__all__ = ['Fault', 'FaultDecision', 'FaultPolicy']


@dataclass(frozen=True)
class Fault:
    """What went wrong, where: the step (0-based) and its input (rad), in words, and the
    process that died (its name and restarts so far) or None for a silent rig.
    """

    step: int
    input: float
    what: str
    process: str | None = None
    restarts: int = 0


@dataclass(frozen=True)
class FaultDecision:
    """``action``: 'stop', 'restart' (the process, then wait for it) or 'wait' (for a
    silent rig); ``message``: the line for the user.
    """

    action: str
    message: str


class FaultPolicy:
    """``--on-fault stop|resume``: stop at the first fault, keeping the bag up to it, or
    bring the rig back (restart the dead node, at most ``max_restarts`` times each, or wait
    for a silent rig) and repeat the step. The recorder cannot resume into the same bag.
    """

    def __init__(self, on_fault: str = 'stop', max_restarts: int = 3,
                 fault_timeout: float = 60.0):
        if on_fault not in ('stop', 'resume'):
            raise UsageError(f'--on-fault: expected stop or resume, got {on_fault!r}')
        self.on_fault = on_fault
        self.max_restarts = max_restarts
        self.fault_timeout = fault_timeout

    def where(self, fault: Fault, total_steps: int) -> str:
        return (f'at step {fault.step + 1} of {total_steps} (input '
                f'{math.degrees(fault.input):.0f} deg)')

    def decide(self, fault: Fault, total_steps: int) -> FaultDecision:
        where = self.where(fault, total_steps)
        if self.on_fault == 'resume':
            if fault.process is None:
                return FaultDecision('wait', f'fault: {fault.what} {where}; waiting up to '
                                     f'{self.fault_timeout:g} s for the rig to come back '
                                     '(--on-fault resume)')
            if fault.process != 'recorder' and fault.restarts < self.max_restarts:
                return FaultDecision('restart', f'fault: {fault.what} {where}; restarting it '
                                     'and resuming at that step (--on-fault resume)')
        why = ''
        if self.on_fault == 'resume':
            why = (' (the recorder cannot be resumed into the same bag)'
                   if fault.process == 'recorder' else f' ({self.max_restarts} restarts already)')
        return FaultDecision('stop', f'{fault.what} {where}; stopping{why}: the bag holds '
                             'everything up to the fault')

    def gave_up(self, fault: Fault, total_steps: int) -> str:
        """The line when the rig did not come back within ``fault_timeout``."""
        return (f'{fault.what} {self.where(fault, total_steps)}; it did not come back within '
                f'{self.fault_timeout:g} s; stopping: the bag holds everything up to the fault')
