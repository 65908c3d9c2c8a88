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
values and tip wrench, the stamp to give it, and whether a newer command may supersede it.

:class:`Overwrites` counts the commands DDS overwrote in a subscription's keep-last
history before the intake took them (they never reach the node), from the publishers'
publication sequence numbers, so the node's account adds up: every command sent is
accepted, rejected or overwritten.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

__all__ = ['CommandIntake', 'PendingPrediction', 'Overwrites', 'SEQUENCE_UNSUPPORTED']

SEQUENCE_UNSUPPORTED = 2**64 - 1
"""rmw's ``RMW_MESSAGE_INFO_SEQUENCE_NUMBER_UNSUPPORTED``: a publication not numbered."""


@dataclass(frozen=True)
class PendingPrediction:
    """A prediction to make: the joint values (rad, m; in the node's joint order), the tip
    wrench (fx, fy, fz, mx, my, mz; N, N m) and the stamp (sec, nanosec) it carries.

    ``from_command``: made for a command (a newer command supersedes it, and that is
    counted); False for the prediction at start or after a parameter change.
    """

    joints: tuple
    wrench: tuple
    stamp: tuple[int, int]
    from_command: bool = True


@dataclass
class Overwrites:
    """Commands overwritten in one subscription's history before they were taken.

    A jump in the publication sequence numbers (1, 2, 3, ... per publisher) while the graph
    shows only the publisher being counted (its GID) is that many overwritten; a GID the
    topic never showed is a new writer (a restarted node), a new count. Anything else (no
    publisher in the graph, several, only one seen before that is not the one counted, a
    number going back, a message without a number) cannot be attributed: the count is
    unknown from then on (:attr:`value` None, :attr:`unknown` says why), never 0. So is a
    publisher's first take that found the history full (``depth`` waiting) and did not
    begin at its message 1: what came before it may have been overwritten, uncounted.
    ``publishers()`` gives the topic's publisher GIDs now; it is asked at the first message
    and at a jump only.
    """

    publishers: Callable[[], Iterable]
    depth: int = 10
    count: int = 0
    unknown: str | None = None
    _last: int | None = None
    _counted: tuple | None = None
    _seen: set = field(default_factory=set)
    _fresh: bool = False         # this batch holds a publisher's first message, not its 1st

    def on_message(self, sequence: int | None) -> None:
        if self.unknown is not None:
            return
        if sequence is None or sequence == SEQUENCE_UNSUPPORTED:
            self.unknown = 'a command without a publication sequence number'
            return
        last, self._last = self._last, sequence
        if last is not None and sequence == last + 1:
            return
        now = {tuple(gid) for gid in self.publishers()}
        new = now - self._seen
        self._seen |= now
        if last is None:
            self._counted = next(iter(now)) if len(now) == 1 else None
            self._fresh = sequence > 1
        elif len(now) > 1:
            self.unknown = 'several publishers (interleaved sequence numbers)'
        elif new:
            (self._counted,) = now      # a new writer: a new count
            self._fresh = sequence > 1
        elif self._counted not in now or sequence <= last:
            self.unknown = (f'publication sequence number {sequence} after {last} that no '
                            'publisher in the graph accounts for')
        else:
            self.count += sequence - last - 1

    def on_batch(self, taken: int) -> None:
        """One take of ``taken`` messages from the subscription."""
        if self._fresh and taken >= self.depth and self.unknown is None:
            self.unknown = ('the first take from a publisher found the history full: what '
                            'came before it may have been overwritten')
        self._fresh = False

    @property
    def value(self) -> int | None:
        return None if self.unknown is not None else self.count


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
        self.overwrites = [Overwrites(self._gids(sub.topic_name), _depth(sub))
                           for sub in self.subscriptions]
        # every take, the intake's or the executor's, goes through the count: the callbacks
        # take the message info too (two arguments: rclpy then hands it on)
        for sub, overwrites in zip(self.subscriptions, self.overwrites):
            sub.callback = _counting(sub.callback, overwrites)

    def _gids(self, topic: str):
        def gids():
            if self.node is None:
                return []
            try:
                return [info.endpoint_gid for info in self.node.get_publishers_info_by_topic(topic)]
            except Exception:   # the graph is gone (shutting down): nothing to attribute to
                return []
        return gids

    def overwritten(self) -> tuple[int | None, str | None]:
        """Commands DDS overwrote before they were taken, over every subscription (None when
        that cannot be known), and why it cannot be (None when it can).
        """
        if not self.available:
            return None, 'the commands are taken by the executor'
        for overwrites in self.overwrites:
            if overwrites.unknown is not None:
                return None, overwrites.unknown
        return sum(o.count for o in self.overwrites), None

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
        for sub, overwrites in zip(self.subscriptions, self.overwrites):
            taken_here = 0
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
                taken_here += 1
                sub.callback(taken[0], taken[1] if len(taken) > 1 else None)
            if taken_here:
                overwrites.on_batch(taken_here)
        return count


def _counting(callback, overwrites: Overwrites):
    """``callback(message)`` as a two-argument callback that counts the message first."""
    def with_info(message, info):
        sequence = info.get('publication_sequence_number') if isinstance(info, dict) else None
        overwrites.on_message(sequence)
        callback(message)
    return with_info


def _depth(subscription) -> int:
    try:
        return int(subscription.qos_profile.depth) or 10
    except Exception:
        return 10
