"""Latest wins: take every command already queued, then solve once for the newest.

:class:`CommandIntake` runs the callbacks of every message waiting on a set of
subscriptions, straight from the subscriptions (``subscription.handle.take_message``, as
rclpy's executor does), without building a wait set: in rclpy a wait set costs about a
millisecond, a take some microseconds, and a node that answers a 1 kHz control loop has a
millisecond in all. The take is rclpy's own API below the executor, not a published one;
if an rclpy release removes it the intake says so once and the node falls back to the
executor alone (one command per wait).

:class:`PendingPrediction` is the one prediction waiting to be made: the newest joint
values, the stamp to give it, and whether a newer command may supersede it.
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ['CommandIntake', 'PendingPrediction']


@dataclass(frozen=True)
class PendingPrediction:
    """A prediction to make: joint values (rad, m) and the stamp (sec, nanosec) it carries.

    ``from_command``: made for a command (a newer command supersedes it, and that is
    counted); False for the prediction at start or after a parameter change.
    """

    rotation: float
    translation: float
    stamp: tuple[int, int]
    from_command: bool = True


class CommandIntake:
    """Runs the callbacks of every message already queued on ``subscriptions``.

    ``per_subscription`` bounds the messages taken from one subscription per call, so one
    call's latency stays bounded under a flood (keep-last history bounds the queue anyway).
    """

    def __init__(self, subscriptions, per_subscription: int = 200):
        self.subscriptions = list(subscriptions)
        self.per_subscription = per_subscription
        self.available = True

    def drain(self) -> int:
        """Take and dispatch every queued message; returns how many."""
        count = 0
        if not self.available:
            return count
        for sub in self.subscriptions:
            for _ in range(self.per_subscription):
                try:
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                except AttributeError:        # an rclpy without it: the executor alone
                    self.available = False
                    return count
                except Exception:             # the context is shutting down
                    return count
                if taken is None:
                    break
                count += 1
                sub.callback(taken[0])
        return count
