"""Latest wins: wait for a command, take every command already queued, then solve once for
the newest.

:class:`CommandIntake` runs the callbacks of every message waiting on a set of
subscriptions, straight from the subscriptions (``subscription.handle.take_message``, as
rclpy's executor does), without building a wait set, and :meth:`CommandIntake.wait`
sleeps until a command (or any other work of the node) is ready on one wait set that it
keeps from call to call. rclpy's executor instead gathers the node's entities, builds a
new wait set and a task for every callback on each ``spin_once``: that costs many times a
take plus a wait on a kept wait set (README, "Measured figures"), and a node that answers
a 1 kHz control loop has a millisecond in all. So the node waits here, takes its commands
here, and hands only the rare rest (parameter and other services, timers) to the
executor. The take and the wait set are rclpy's own API below the executor, not a
published one; if an rclpy release removes them the intake says so once and the node
falls back to the executor alone (one command per wait).

:class:`PendingPrediction` is the one prediction waiting to be made: the newest joint
values, the stamp to give it, and whether a newer command may supersede it.
"""
from __future__ import annotations

from dataclasses import dataclass

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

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

    def __init__(self, subscriptions, per_subscription: int = 200, node=None):
        self.subscriptions = list(subscriptions)
        self.per_subscription = per_subscription
        self.available = True
        self.node = node
        self._wait_set = None
        self._counts: tuple = ()

    def wait(self, timeout: float) -> bool:
        """Sleep until a command, a service request or a timer of ``node`` is ready, or
        ``timeout`` (s) has passed. Returns True when something other than a command is
        ready (hand it to the executor: ``spin_once(timeout_sec=0)``); commands are left
        for :meth:`drain`. Without a node or the wait-set API: returns True at once, so the
        caller spins the executor.
        """
        if not self.available or self.node is None:
            return True
        timers = [t.handle for t in self.node.timers]
        services = [s.handle for s in self.node.services]
        counts = (len(self.subscriptions), len(timers), len(services))
        try:
            if counts != self._counts:
                self._wait_set = _rclpy.WaitSet(counts[0], 0, counts[1], 0, counts[2], 0,
                                                self.node.context.handle)
                self._counts = counts
            wait_set = self._wait_set
            wait_set.clear_entities()
            for sub in self.subscriptions:
                wait_set.add_subscription(sub.handle)
            for handle in timers:
                wait_set.add_timer(handle)
            for handle in services:
                wait_set.add_service(handle)
            wait_set.wait(max(1, int(timeout * 1e9)))
            return bool(wait_set.get_ready_entities('timer')
                        or wait_set.get_ready_entities('service'))
        except AttributeError:        # an rclpy without it: the executor alone
            self.available = False
            return True
        except Exception:             # the context is shutting down
            return True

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
