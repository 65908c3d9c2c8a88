"""What a recording received and missed, per topic: the accounting behind ``recording``.

Every message DDS hands a subscription carries its publisher's
``publication_sequence_number`` (1, 2, 3, ... per publisher). On a topic with one
publisher a jump in those numbers is exactly the count of messages lost between the two:
overwritten in the subscriber's keep-last history while it was not taking, or dropped by
the publisher before delivery. The number carries no publisher id, so a number that does
not follow the last one is checked against the graph's publishers of the topic at that
moment (their endpoint GIDs), and only one reading of it is a count:

- the graph shows the one publisher being counted, and the number is higher: a gap of that
  publisher, counted;
- the graph shows one publisher whose GID was never seen on the topic before: a new writer
  (a restarted node, numbering from 1 again or from whatever it sent before it matched):
  a new count, no loss;
- the graph shows several publishers (``/diagnostics``): the numbers interleave; the count
  there comes from DDS's message-lost event, and is unknown (``None``) as soon as the
  subscriber's history could have overflowed (one take found it full), because keep-last
  overwrites are not reported by that event;
- anything else cannot be attributed, and the topic's loss is unknown (``None``, not
  exact, with the reason): no publisher in the graph (it has left: the end of every run,
  where the nodes stop before the recorder drains), only a publisher that was seen before
  but is not the one counted, or a number that goes back while the graph shows only the
  publisher counted (a writer the graph does not show yet). Never 0.

A message without a number (``None``, or rmw's ``UINT64_MAX`` sentinel that rclpy hands on
where the middleware does not number publications) makes the count inexact: DDS's
message-lost event is then the count, unknown once a take found the history full.

:class:`TopicTally` is the per-topic state, pure (no ROS): the recorder feeds it.
:func:`recording_entry` and :func:`total_lost` give the ``{topic: {received, lost}}`` form
that ``summary.json`` and ``experiment.json`` carry under ``recording``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping

__all__ = ['TopicTally', 'recording_entry', 'total_lost', 'RECORDING_KEY',
           'SEQUENCE_UNSUPPORTED']

RECORDING_KEY = 'ctr_recording'
"""Key of the recorder's accounting in the bag's ``metadata.yaml`` ``custom_data`` (JSON)."""

SEQUENCE_UNSUPPORTED = 2**64 - 1
"""rmw's ``RMW_MESSAGE_INFO_SEQUENCE_NUMBER_UNSUPPORTED`` (UINT64_MAX): what rclpy gives as
``publication_sequence_number`` where the middleware does not number publications."""


@dataclass
class TopicTally:
    """Received and lost messages of one recorded topic.

    Args:
        depth: History depth of the subscription (messages): a take that finds this many
            waiting means the history may have overflowed.
        publishers: The topic's publishers (endpoint GIDs) when the subscription was made;
            every GID the graph shows at a later check is added (the GIDs seen so far).
    """

    depth: int
    publishers: frozenset = field(default_factory=frozenset)
    received: int = 0
    gaps: int = 0
    """Messages missing between consecutive sequence numbers of one publisher."""
    lost_events: int = 0
    """Messages DDS reported lost (message-lost event)."""
    several: bool = False
    """Several publishers were seen: sequence numbers no longer identify a gap."""
    unnumbered: bool = False
    """A message came without a sequence number (None, or rmw's UINT64_MAX sentinel)."""
    unattributed: str | None = None
    """Why a jump in the numbers could not be attributed to a publisher (the loss is then
    unknown), or None."""
    full: bool = False
    """Once the count was no longer exact, a take found the history full: keep-last may
    have overwritten messages no event reports."""
    full_at_start: bool = False
    """The first take from a publisher found the history full and did not start at its
    first message: messages before the first one taken may have been overwritten, uncounted."""
    largest_backlog: int = 0
    """Most messages found waiting at one take."""
    longest_wait_s: float = 0.0
    """Longest time a message waited in the history between its arrival and the take."""
    _last: int | None = None
    _counted: tuple | None = None   # GID of the publisher whose numbers are counted, if known
    _events_before: int = 0     # lost events while the count was exact (the gaps hold them)
    _fresh: bool = False        # this batch holds a publisher's first message

    def __post_init__(self) -> None:
        self.publishers = frozenset(self.publishers)
        if len(self.publishers) == 1:
            (self._counted,) = self.publishers

    def on_message(self, sequence: int | None,
                   current_publishers: Callable[[], Iterable]) -> int:
        """Count one message with its publisher's sequence number; returns the messages
        newly found lost (a gap) before it.

        ``current_publishers()`` (the graph's publisher GIDs now) is called only when the
        number does not follow the previous one.
        """
        self.received += 1
        if sequence is None or sequence == SEQUENCE_UNSUPPORTED:
            self._inexact()
            self.unnumbered = True
            return 0
        last, self._last = self._last, sequence
        if last is None:
            self._fresh = sequence > 1     # numbers before the first one taken: unseen
            return 0
        if self.several or sequence == last + 1:
            return 0
        now = frozenset(current_publishers())
        new = now - self.publishers
        self.publishers |= now
        if len(now) > 1:
            self._inexact()
            self.several = True             # interleaved numbers: nothing can be attributed
            return 0
        if new:                             # a GID never seen here: a new writer, a new count
            (self._counted,) = now
            self._fresh = sequence > 1
            return 0
        jump = f'publication sequence number {sequence} after {last}'
        if not now:
            self._unattributed(f'{jump} with no publisher in the graph (it had left)')
        elif self._counted not in now:
            self._unattributed(f'{jump} with only a publisher seen before, not the one '
                               'counted, in the graph')
        elif sequence <= last:
            self._unattributed(f'{jump} while the graph shows only the publisher counted: '
                               'from a writer the graph does not show')
        else:
            missing = sequence - last - 1
            self.gaps += missing
            return missing
        return 0

    def on_batch(self, taken: int, longest_wait_s: float) -> None:
        """One take of ``taken`` messages, the oldest of which had waited ``longest_wait_s``."""
        self.largest_backlog = max(self.largest_backlog, taken)
        self.longest_wait_s = max(self.longest_wait_s, longest_wait_s)
        if taken >= self.depth and not self.exact:
            self.full = True
        if taken >= self.depth and self._fresh:
            self.full_at_start = True
        self._fresh = False

    def on_lost_event(self, count: int) -> None:
        """DDS reported ``count`` more messages lost on this subscription."""
        self.lost_events += max(int(count), 0)

    def _inexact(self) -> None:
        if self.exact:
            self._events_before = self.lost_events

    def _unattributed(self, reason: str) -> None:
        self._inexact()
        if self.unattributed is None:
            self.unattributed = reason

    @property
    def exact(self) -> bool:
        """Whether the loss is counted from the sequence numbers of a single publisher."""
        return not (self.several or self.unnumbered or self.unattributed)

    @property
    def lost(self) -> int | None:
        """Messages lost, or None where that cannot be known (:attr:`reason` says why)."""
        if self.full_at_start or self.unattributed:
            return None
        if self.exact:
            return self.gaps
        return None if self.full else self.gaps + self.lost_events - self._events_before

    @property
    def reason(self) -> str | None:
        """Why :attr:`lost` is unknown, one line; None when it is known."""
        if self.unattributed:
            return self.unattributed
        if self.full_at_start:
            return ('the first take from a publisher found the history full and did not '
                    'begin at its first message: what came before may have been overwritten')
        if self.lost is not None:
            return None
        what = ('several publishers (interleaved sequence numbers)' if self.several
                else 'no publication sequence numbers')
        return (f'{what} and a take found the history full: keep-last overwrites are not '
                'reported by the message-lost event')

    def entry(self) -> dict:
        """``{'received': n, 'lost': k or None, 'exact': bool}``, and ``'reason'`` where
        ``lost`` is None.
        """
        entry = {'received': self.received, 'lost': self.lost, 'exact': self.exact}
        if entry['lost'] is None:
            entry['reason'] = self.reason
        return entry


def recording_entry(tallies: Mapping[str, TopicTally]) -> dict[str, dict]:
    """``{topic: {received, lost}}`` in topic order."""
    return {topic: tallies[topic].entry() for topic in sorted(tallies)}


def total_lost(recording: Mapping[str, Mapping] | None) -> int | None:
    """Sum of ``lost`` over the topics; None if any topic's loss (or the whole) is unknown."""
    if recording is None:
        return None
    total = 0
    for entry in recording.values():
        lost = entry.get('lost')
        if lost is None:
            return None
        total += int(lost)
    return total
