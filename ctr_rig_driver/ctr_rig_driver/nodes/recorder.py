"""Record ROS 2 topics into a rosbag2 bag (MCAP storage) through rosbags: node ``ctr_recorder``.

Usage::

    recorder --ros-args -p output:=runs/exp1/bag
    recorder --ros-args -p topics:="['/ctr/joint_commands', '/diagnostics']"

It discovers topics every ``discovery_period`` s and subscribes once to each topic that
matches (``topics`` if given, else ``topic_regex``) and has a publisher. Messages are taken
serialized (``raw=True``) and written byte for byte, so the bag holds exactly what went
over the wire. The log time of a message (ns since the Unix epoch) is the DDS receive time
(``log_time: receive``, as ``ros2 bag record``) or the publisher's source timestamp
(``log_time: source``). Each connection carries the message definition, RIHS01 hash and
the publishers' QoS (``ctr_rig_driver.bag.write``).

What it missed: each message's ``publication_sequence_number`` (and, on topics with several
publishers, DDS's message-lost event) is counted per topic (``ctr_rig_driver.bag.loss``
says the rule: a jump no publisher in the graph accounts for makes the loss unknown);
the first loss on a topic is warned about once, and the bag's ``metadata.yaml`` carries
``{topic: {received, lost, exact}}`` (``lost`` null where it cannot be known, with a
``reason``) under ``custom_data.ctr_recording``, which ``analyze`` reports and the
experiment runner copies.

Never stalling its subscriptions: each time the executor hands it a message, it takes
everything else already waiting, on every recorded topic, in the same call (a batch), then
lets the next batch gather for ``BATCH_PERIOD``; the per-message cost is a take and an
append, not a trip through the executor, and the history (``qos_depth``) only has to cover
the longest time a message waits to be taken. Batching, not a writer thread: a thread
shares the GIL, and the cost was in the taking, not in the writing.

Service ``~/matched`` (std_srvs/Trigger): the message is ``{topic: publishers matched}`` as
JSON, for every recorded topic (its subscription's matched publisher count), so a runner
can wait until the recorder has matched every publisher before it sends a first command
(what a volatile publisher sends before it matched a subscriber never reaches it).

Stopping: SIGINT and SIGTERM stop discovery, drain what has already arrived (until no
message came for ``drain_quiet`` s, at most ``drain_timeout`` s), close the bag (MCAP
summary and ``metadata.yaml``), print one summary line to stdout and exit 0; a second
signal skips the drain. A bad parameter or an existing output folder: one line, exit 2.

A SIGKILL loses what arrived since the last flush: at least every ``flush_period`` s
(checked after each batch, and by a timer when nothing arrives) the recorder closes the
MCAP chunk and flushes the file (rosbags itself writes a chunk only at 1 MiB or on close);
``bag.read.read_mcap_tolerant`` reads every complete chunk of such a file. The flush uses
rosbags' ``McapWriter.close_chunk()``, which is not documented API; without it the recorder
warns once and keeps rosbags' behaviour. docs/guarantees.md gives the measured losses.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
import functools
import json
from pathlib import Path
import re
import time
from typing import Any

from rclpy.event_handler import QoSMessageLostInfo, SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import get_typestore, Stores
from std_srvs.srv import Trigger

from ctr_msgs_py import contract
from ctr_msgs_py.node import StopRequest, declare_parameters, run_node
from ctr_msgs_py.parameters import ConfigError, ParameterSpec

from ..bag.loss import RECORDING_KEY, recording_entry, TopicTally, total_lost
from ..bag.write import ensure_type, import_message_class, subscription_qos, to_rosbags_qos

NODE_NAME = contract.RECORDER_NODE
BATCH_PERIOD = 0.005
"""After a batch, the recorder waits this long (s) before it takes again, so each wake-up
is shared by many messages; the history holds ``qos_depth`` messages per topic meanwhile."""
DEFAULT_REGEX = r'^/ctr/.*|^/diagnostics$'

PARAMETERS: dict[str, ParameterSpec] = {
    'output': ParameterSpec('', 'bag folder to create (must not exist); empty: '
                            'runs/<YYYYmmdd-HHMMSS>/bag relative to the working directory'),
    'topics': ParameterSpec([], 'topics to record (absolute names); if set, topic_regex is '
                            'ignored', list_of=str),
    'topic_regex': ParameterSpec(DEFAULT_REGEX, 'Python regular expression (re.search) '
                                 'selecting the topics to record when topics is not set'),
    'discovery_period': ParameterSpec(0.5, 'period of the topic discovery', 's', (1e-3, 3600.0)),
    'flush_period': ParameterSpec(0.15, 'close the MCAP chunk and flush the file at least this '
                                  'often, bounding what a SIGKILL loses; 0: only every 1 MiB',
                                  's', (0.0, 3600.0)),
    'status_period': ParameterSpec(5.0, 'period of the status log line; 0: off', 's',
                                   (0.0, 3600.0)),
    'drain_quiet': ParameterSpec(0.3, 'on shutdown, stop draining after this long without a '
                                 'message', 's', (1e-3, 60.0)),
    'drain_timeout': ParameterSpec(3.0, 'on shutdown, drain at most this long', 's', (0.0, 600.0)),
    'qos_depth': ParameterSpec(1000, 'history depth of each subscription, messages',
                               bounds=(1, 1_000_000)),
    'log_time': ParameterSpec('receive', "bag log time of a message: the DDS receive time or "
                              "the publisher's source timestamp, ns since the epoch",
                              one_of=('receive', 'source')),
}


@dataclass
class RecorderConfig:
    """Checked recorder parameters (periods in s)."""

    output: Path
    topics: list[str]
    topic_regex: re.Pattern[str] | None
    discovery_period: float
    flush_period: float
    status_period: float
    drain_quiet: float
    drain_timeout: float
    qos_depth: int
    log_time: str

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> 'RecorderConfig':
        """From checked parameter values; ConfigError for what the specs cannot say."""
        output = values['output'] or str(Path('runs') / datetime.now().strftime('%Y%m%d-%H%M%S')
                                         / 'bag')
        topics = [t.strip() for t in values['topics']]
        if any(not t for t in topics):
            raise ConfigError('topics', 'empty topic name')
        topics = [t if t.startswith('/') else '/' + t for t in topics]
        regex = None
        if not topics:
            try:
                regex = re.compile(values['topic_regex'])
            except re.error as exc:
                raise ConfigError('topic_regex', f'invalid regular expression '
                                  f'{values["topic_regex"]!r}: {exc}') from None
        plain = {k: v for k, v in values.items() if k not in ('output', 'topics', 'topic_regex')}
        return cls(output=Path(output), topics=topics, topic_regex=regex, **plain)

    def matches(self, topic: str) -> bool:
        """Whether ``topic`` is to be recorded."""
        if self.topics:
            return topic in self.topics
        return self.topic_regex.search(topic) is not None


@dataclass
class _Recorded:
    """One recorded topic."""

    topic: str
    connection: Connection
    msg_class: type
    tally: TopicTally
    subscription: Any = None
    warned: bool = False

    @property
    def count(self) -> int:
        return self.tally.received


@dataclass
class _Stats:
    total: int = 0
    skipped: set[str] = field(default_factory=set)


class Recorder(Node):
    """Subscribes to matching topics and writes what it receives into an MCAP bag; raises
    ConfigError when its parameters or output folder cannot be used.
    """

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.recorded: dict[str, _Recorded] = {}
        self.stats = _Stats()
        self.writer: Writer | None = None
        self._timers: list[Any] = []
        self._discovery_timer = None
        self._flush_ok = True
        self._next_flush = 0.0
        self._took = False
        self.config = RecorderConfig.from_values(declare_parameters(self, PARAMETERS))
        self.create_service(Trigger, '~/matched', self._on_matched)
        self.start()

    # -- life cycle ---------------------------------------------------------------------
    def start(self) -> None:
        """Create the bag and start discovering; ConfigError if the bag can't be made."""
        config = self.config
        taken = f'folder {config.output} already exists; choose another'
        if config.output.exists():
            raise ConfigError('output', taken)
        writer = Writer(config.output, version=9, storage_plugin=StoragePlugin.MCAP)
        try:
            writer.open()
        except WriterError:  # created by someone else between the check and now
            raise ConfigError('output', taken) from None
        except OSError as exc:
            raise ConfigError('output', f'cannot create {config.output}: '
                              f'{exc.strerror or exc}') from None
        self.writer = writer
        self._discovery_timer = self.create_timer(config.discovery_period, self.discover)
        if config.flush_period > 0:
            self._timers.append(self.create_timer(config.flush_period, self.flush))
        if config.status_period > 0:
            self._timers.append(self.create_timer(config.status_period, self._log_status))
        what = (f'topics {config.topics}' if config.topics
                else f'topics matching {config.topic_regex.pattern!r}')
        self.get_logger().info(f'recording {what} into {config.output}')
        self.discover()

    def discover(self) -> None:
        """Subscribe to every new matching topic that has a publisher."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.recorded or topic in self.stats.skipped:
                continue
            if not self.config.matches(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # QoS to record and to match come from the publishers
            self._subscribe(topic, types, publishers)

    def _subscribe(self, topic: str, types: list[str],
                   publishers: list[TopicEndpointInfo]) -> None:
        msgtype = types[0]
        if len(types) > 1:
            self.get_logger().warning(f'{topic} has several types {types}; recording {msgtype}')
        publishers = [p for p in publishers if p.topic_type == msgtype] or publishers
        try:
            msg_class = import_message_class(msgtype)
            msgdef, rihs01 = ensure_type(self.typestore, msgtype)
        except (ImportError, AttributeError, KeyError, ValueError) as exc:
            self.get_logger().error(f'not recording {topic} ({msgtype}): {exc}')
            self.stats.skipped.add(topic)
            return
        connection = self.writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01,
            offered_qos_profiles=[to_rosbags_qos(p.qos_profile) for p in publishers])
        recorded = _Recorded(topic, connection, msg_class, TopicTally(
            self.config.qos_depth, frozenset(_gid(p) for p in publishers)))
        recorded.subscription = self.create_subscription(
            msg_class, topic, functools.partial(self._on_message, recorded),
            subscription_qos(publishers, self.config.qos_depth), raw=True,
            event_callbacks=SubscriptionEventCallbacks(
                message_lost=functools.partial(self._on_lost, recorded)))
        self.recorded[topic] = recorded
        self.get_logger().info(f'subscribed to {topic} [{msgtype}]')

    def _on_message(self, recorded: _Recorded, data: bytes, info: dict) -> None:
        """Write this message and every other one already waiting, on every topic (a batch)."""
        self._write(recorded, data, info)
        self._drain(recorded, 1, info)
        for other in self.recorded.values():
            if other is not recorded and other.subscription is not None:
                self._drain(other, 0, None)
        self._took = True
        if self.config.flush_period > 0 and time.monotonic() >= self._next_flush:
            self.flush()

    def _drain(self, recorded: _Recorded, taken: int, first_info: dict | None) -> None:
        """Take what waits in the history of ``recorded`` (``taken`` already written)."""
        now_ns = time.time_ns()
        try:
            handle = recorded.subscription.handle
            with handle:
                while taken < self.config.qos_depth:
                    item = handle.take_message(recorded.msg_class, True)
                    if item is None:
                        break
                    if first_info is None:
                        first_info = item[1]
                    self._write(recorded, *item)
                    taken += 1
        except InvalidHandle:   # destroyed while shutting down
            pass
        if taken:
            arrived = first_info.get('received_timestamp') if isinstance(first_info, dict) else None
            waited = max(now_ns - int(arrived), 0) * 1e-9 if arrived else 0.0
            recorded.tally.on_batch(taken, waited)

    def _write(self, recorded: _Recorded, data: bytes, info: dict) -> None:
        info = info if isinstance(info, dict) else {}
        key = 'source_timestamp' if self.config.log_time == 'source' else 'received_timestamp'
        stamp = info.get(key)
        self.writer.write(recorded.connection, int(stamp) if stamp else time.time_ns(), data)
        self.stats.total += 1
        tally = recorded.tally
        known = tally.unattributed is None
        missing = tally.on_message(info.get('publication_sequence_number'),
                                   functools.partial(self._publisher_gids, recorded.topic))
        if missing:
            self._warn_lost(recorded, f'{missing} messages missing before publication '
                                      f'sequence number {info.get("publication_sequence_number")}')
        elif known and tally.unattributed is not None:
            self._warn_lost(recorded, f'{tally.unattributed}: how many messages it lost is '
                                      'unknown', ' (the reason is in the summary)')

    def _on_lost(self, recorded: _Recorded, event: QoSMessageLostInfo) -> None:
        recorded.tally.on_lost_event(event.total_count_change)
        self._warn_lost(recorded, f'DDS reported {event.total_count_change} messages lost')

    def _warn_lost(self, recorded: _Recorded, what: str,
                   then: str = '; the bag is incomplete (the count is in the summary)') -> None:
        if not recorded.warned:
            recorded.warned = True
            self.get_logger().warning(f'{recorded.topic}: {what}{then}')

    def _publisher_gids(self, topic: str) -> list[tuple]:
        try:
            return [_gid(p) for p in self.get_publishers_info_by_topic(topic)]
        except Exception:   # the graph is gone (shutting down): nothing can be attributed
            return []

    def flush(self) -> None:
        """Write the pending MCAP chunk and flush the file, so a SIGKILL loses less."""
        self._next_flush = time.monotonic() + self.config.flush_period
        storage = self.writer.storage if self.writer is not None else None
        if storage is None or not self._flush_ok:
            return
        try:
            if not storage.chunk.msgs:
                return
            storage.close_chunk()
            storage.bio.flush()
        except AttributeError:
            self._flush_ok = False
            self.get_logger().warning(
                'this rosbags version has no McapWriter.close_chunk(); data reaches the file '
                'only in 1 MiB chunks (a SIGKILL loses up to 1 MiB)')

    def matched(self) -> dict[str, int]:
        """``{topic: publishers matched}`` of every recorded topic."""
        counts = {}
        for topic, recorded in sorted(self.recorded.items()):
            try:
                counts[topic] = recorded.subscription.get_publisher_count()
            except Exception:   # destroyed while shutting down
                counts[topic] = 0
        return counts

    def _on_matched(self, request, response):
        response.success = True
        response.message = json.dumps(self.matched(), sort_keys=True)
        return response

    def _log_status(self) -> None:
        self.get_logger().info(f'status: {self.summary()}')

    def recording(self) -> dict[str, dict]:
        """``{topic: {received, lost}}`` so far (``lost`` None where unknown)."""
        return recording_entry({t: r.tally for t, r in self.recorded.items()})

    def summary(self) -> str:
        """Messages per recorded topic and what was lost, one line."""
        recording = self.recording()
        per_topic = ', '.join(
            f'{t}: {e["received"]}' + ('' if e['lost'] == 0 else
                                      f' ({"?" if e["lost"] is None else e["lost"]} lost)')
            for t, e in recording.items())
        lost = total_lost(recording) if recording else 0
        tallies = [r.tally for r in self.recorded.values()]
        backlog = max((t.largest_backlog for t in tallies), default=0)
        wait = max((t.longest_wait_s for t in tallies), default=0.0)
        return (f'{self.stats.total} messages ({per_topic or "no topics"}), '
                f'{"unknown" if lost is None else lost} lost; largest backlog {backlog} '
                f'of history {self.config.qos_depth}, longest wait {1e3 * wait:.0f} ms')

    def stop_discovery(self) -> None:
        """Stop discovering: no new subscriptions from now on."""
        if self._discovery_timer is not None:
            self._discovery_timer.cancel()

    def run(self, stop: StopRequest) -> None:
        """Record until SIGINT/SIGTERM, drain what has arrived, close the bag. Further
        signals meanwhile only skip the drain: they never cut the closing short (whatever
        else ends the run, ``destroy_node`` closes the bag).
        """
        executor = SingleThreadedExecutor()
        executor.add_node(self)
        try:
            while not stop:
                executor.spin_once(timeout_sec=0.1)
                if self._took:      # let the next batch gather (the history holds it)
                    self._took = False
                    time.sleep(BATCH_PERIOD)
            self.stop_discovery()
            self.drain(executor, should_abort=lambda: stop.count > 1)
        finally:
            executor.shutdown(timeout_sec=0.5)
            self.finish()

    def finish(self) -> None:
        """Close the bag (if open) and say what it holds."""
        if self.writer is not None and self.writer.storage is not None:
            self.close_bag()
            print(f'recorder: wrote {self.summary()} to {self.config.output}', flush=True)

    def drain(self, executor, should_abort=lambda: False) -> None:
        """Take what has arrived: spin until quiet for drain_quiet s, drain_timeout s at most."""
        start = last_change = time.monotonic()
        last_total = self.stats.total
        while not should_abort():
            now = time.monotonic()
            if (now - start >= self.config.drain_timeout
                    or now - last_change >= self.config.drain_quiet):
                break
            executor.spin_once(timeout_sec=0.02)
            if self.stats.total != last_total:
                last_total, last_change = self.stats.total, time.monotonic()

    def destroy_node(self) -> None:
        """Close the bag, say what it holds, then destroy the node."""
        self.finish()
        super().destroy_node()

    def close_bag(self) -> None:
        """Unsubscribe and close the bag (summary, index and metadata.yaml)."""
        for recorded in self.recorded.values():
            if recorded.subscription is not None and self.context.ok():
                self.destroy_subscription(recorded.subscription)
                recorded.subscription = None
        for timer in self._timers:
            timer.cancel()
        if self.writer is not None and self.writer.storage is not None:
            tallies = [r.tally for r in self.recorded.values()]
            self.writer.set_custom_data(RECORDING_KEY, json.dumps({
                'recording': self.recording(),
                'history_depth': self.config.qos_depth,
                'largest_backlog': max((t.largest_backlog for t in tallies), default=0),
                'longest_wait_s': round(max((t.longest_wait_s for t in tallies), default=0.0), 6),
            }, sort_keys=True))
            self.writer.close()


def _gid(endpoint: TopicEndpointInfo) -> tuple:
    return tuple(endpoint.endpoint_gid)


def main(args: list[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM; 0, or 2 for a bad parameter or output folder."""
    return run_node(Recorder, NODE_NAME, args, spin=Recorder.run)


if __name__ == '__main__':
    raise SystemExit(main())
