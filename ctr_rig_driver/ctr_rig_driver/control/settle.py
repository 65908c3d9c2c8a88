"""When the rig has settled on a command: the twist controller's settle rule, ROS-free.

After each command the rig moves (``MOVING``); it has settled (``SETTLED``) once
``samples`` consecutive joint states show it on the command (within half an indexer step)
and at rest (``ctr_rig_driver.rig``), and two disk readings were taken at rest: stamped no
earlier than the first joint state at rest (a reading without a stamp counts as it
arrives). It has failed (``FAILED``) when that does not happen within the timeout. Times
are seconds of ``time.monotonic()``, stamps nanoseconds.
"""
from __future__ import annotations

from collections.abc import Iterable

from ..rig import at_rest, on_target

__all__ = ['IDLE', 'MOVING', 'SETTLED', 'FAILED', 'SettleWatch']

IDLE, MOVING, SETTLED, FAILED = 'idle', 'moving', 'settled', 'failed'


class SettleWatch:
    """The settle state of the latest command: ``state`` is IDLE before the first."""

    def __init__(self):
        self.state = IDLE
        self.rest_count = 0              # consecutive joint states at rest on the command
        self.rest_stamp: int | None = None   # ns, the first of them
        self.disk_at_rest = 0            # disk readings taken at rest since then
        self.t_command = 0.0             # s, when the latest command went out

    def commanded(self, now: float) -> None:
        """A command went out at ``now``: the rig moves."""
        self.state = MOVING
        self.rest_count = 0
        self.rest_stamp = None
        self.t_command = now

    def disk_reading(self, stamp: int | None) -> None:
        """A disk reading arrived, stamped ``stamp`` (ns; None: unstamped)."""
        if self.rest_stamp is not None and (stamp is None or stamp >= self.rest_stamp):
            self.disk_at_rest += 1

    def timed_out(self, now: float, timeout: float) -> bool:
        """Whether the rig, moving, has missed the timeout (s) at ``now``: then it FAILED."""
        if self.state == MOVING and now - self.t_command > timeout:
            self.state = FAILED
            return True
        return False

    def joint_state(self, rotation: float | None, speeds: Iterable[float], command: float,
                    resolution: float, stamp: int, samples: int) -> bool:
        """Fold in one joint state (rotation rad or None, joint speeds, stamp ns) of a moving
        rig commanded to ``command`` (rad) with an indexer of ``resolution`` (rad); True when
        the rig has settled on it (``samples`` such states and two disk readings at rest).
        """
        at_command = (rotation is not None and on_target(rotation, command, resolution / 2.0)
                      and all(at_rest(v) for v in speeds))
        if not at_command:
            self.rest_count = 0
            self.rest_stamp = None
            return False
        self.rest_count += 1
        if self.rest_count == 1:
            self.rest_stamp = stamp
            self.disk_at_rest = 0
        return self.rest_count >= samples and self.disk_at_rest >= 2

    def settle(self) -> None:
        """The controller is done with the target: SETTLED."""
        self.state = SETTLED
