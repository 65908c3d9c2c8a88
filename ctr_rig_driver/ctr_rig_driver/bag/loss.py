"""What a recording received and missed, per topic: the accounting behind ``recording``.

Every message DDS hands a subscription carries its publisher's
``publication_sequence_number`` (1, 2, 3, ... per publisher). On a topic with one
publisher a jump in those numbers is exactly the count of messages lost between the two:
overwritten in the subscriber's keep-last history while it was not taking, or dropped by
the publisher before delivery. The number carries no publisher id, so:

- a number that does not follow the last one is checked against the graph's publishers
  of the topic at that moment: the same single publisher means a gap (counted); another
  single publisher (a restarted node starts again from 1, or from whatever it had sent
  before it matched) means a new count, no loss;
- on a topic with several publishers (``/diagnostics``) the numbers interleave and no gap
  can be attributed: the count there comes from DDS's message-lost event, and is unknown
  (``None``) as soon as the subscriber's history could have overflowed (one take found it
  full), because keep-last overwrites are not reported by that event.

:class:`TopicTally` is the per-topic state, pure (no ROS): the recorder feeds it.
:func:`recording_entry` and :func:`total_lost` give the ``{topic: {received, lost}}`` form
that ``summary.json`` and ``experiment.json`` carry under ``recording``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable, Mapping

__all__ = ['TopicTally', 'recording_entry', 'total_lost', 'RECORDING_KEY']

RECORDING_KEY = 'ctr_recording'
"""Key of the recorder's accounting in the bag's ``metadata.yaml`` ``custom_data`` (JSON)."""


@dataclass
class TopicTally:
    """Received and lost messages of one recorded topic.

    Args:
        depth: History depth of the subscription (messages): a take that finds this many
            waiting means the history may have overflowed.
        publishers: The topic's publishers (endpoint GIDs) when the subscription was made.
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
    """A message came without a sequence number (an rmw that does not fill it)."""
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
    _events_before: int = 0     # lost events while the count was exact (the gaps hold them)
    _fresh: bool = False        # this batch holds a publisher's first message

    def on_message(self, sequence: int | None,
                   current_publishers: Callable[[], Iterable]) -> int:
        """Count one message with its publisher's sequence number; returns the messages
        newly found lost (a gap) before it.

        ``current_publishers()`` (the graph's publisher GIDs now) is called only when the
        number does not follow the previous one.
        """
        self.received += 1
        if sequence is None:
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
        if len(now) > 1:
            self._inexact()
            self.several = True             # interleaved numbers: nothing can be attributed
            return 0
        if now != self.publishers:
            self.publishers = now           # another publisher (a restart): a new count
            self._fresh = sequence > 1
            return 0
        if sequence <= last:
            return 0                        # a writer's numbers only grow: not a gap
        missing = sequence - last - 1
        self.gaps += missing
        return missing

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

    @property
    def exact(self) -> bool:
        """Whether the loss is counted from the sequence numbers of a single publisher."""
        return not (self.several or self.unnumbered)

    @property
    def lost(self) -> int | None:
        """Messages lost, or None where that cannot be known."""
        if self.full_at_start:
            return None
        if self.exact:
            return self.gaps
        return None if self.full else self.gaps + self.lost_events - self._events_before

    def entry(self) -> dict:
        """``{'received': n, 'lost': k or None}``."""
        return {'received': self.received, 'lost': self.lost}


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
