"""Record ROS 2 topics into a rosbag2 bag (MCAP storage) through rosbags.

Usage::

    python -m ctr_rig_driver.recorder --ros-args -p output:=runs/exp1/bag
    recorder --ros-args -p topics:="['/ctr/joint_states', '/diagnostics']"

Node ``ctr_recorder``. It discovers topics every ``discovery_period`` seconds and
subscribes once to each topic that matches (``topics`` list if given, else
``topic_regex``) and has at least one publisher. Messages are taken serialized
(``raw=True``) and written byte for byte, so what is in the bag is exactly what
went over the wire. The log time of each message (ns since the Unix epoch) is the
DDS receive time (``log_time:=receive``, like ``ros2 bag record``) or the
publisher's source timestamp (``log_time:=source``). Each connection carries the
message definition and RIHS01 hash from the rosbags Jazzy typestore and the
publishers' QoS profiles, as ``ros2 bag record`` writes them.

Stopping: SIGINT and SIGTERM both stop discovery, drain what has already arrived
(spin until no message came for ``drain_quiet`` s, at most ``drain_timeout`` s),
close the bag (MCAP summary + ``metadata.yaml`` with message counts per topic),
print one summary line to stdout and exit 0. A second signal skips the drain.
User errors (existing output folder, bad parameter) print one line
``recorder: ...`` to stdout and exit with status 2.

What a SIGKILL loses (rosbags 0.11.9, measured in tests/test_recorder.py):
rosbags' MCAP writer keeps the current chunk in memory and writes it only when
it exceeds 1 MiB (hard-coded, not configurable) or on ``close()``; the summary
section, the footer and ``metadata.yaml`` are written only on ``close()``.
Without help a SIGKILL therefore loses up to 1 MiB of messages (~24 000
std_msgs/Float64, 43 B each in the chunk) and leaves a file no strict reader
(rosbags, ``ros2 bag``) opens; a short run leaves an empty file, as even the MCAP
header still sits in the file object's buffer. This recorder closes the chunk and
flushes the file every ``flush_period`` s (default 1.0 s; 0 = rosbags' behaviour),
so a SIGKILL loses at most the messages of the last ``flush_period`` seconds plus
whatever was still queued in DDS/rclpy (measured: 1000 + 500 Float64 at 1 kHz,
killed right after the last one with flush_period 0.2 s: 118-177 lost, all from
the end; what survives is a gap-free prefix). The file stays without summary and
footer, and there
is no ``metadata.yaml``; ``ctr_rig_driver.bagio.read_mcap_tolerant`` reads every
complete chunk of such a file. The flushed data is in the OS page cache, which
survives the process being killed but not a power failure (no fsync).
The periodic flush uses ``McapWriter.close_chunk()`` and its file object, which
are not documented rosbags API; if they are missing (another rosbags version)
the recorder warns and falls back to rosbags' 1 MiB chunks.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
import functools
import importlib
from pathlib import Path
import re
import signal
import sys
import time
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from rosbags.typesys.base import TypesysError

NODE_NAME = 'ctr_recorder'
DEFAULT_REGEX = r'^/ctr/.*|^/diagnostics$'
EXIT_USAGE = 2


class UsageError(Exception):
    """A user error; ``str()`` is the one-line message shown to the user."""


@dataclass
class RecorderConfig:
    """Validated recorder parameters (periods in s)."""

    output: Path
    topics: list[str]
    topic_regex: re.Pattern[str] | None
    discovery_period: float = 0.5
    flush_period: float = 1.0
    status_period: float = 5.0
    drain_quiet: float = 0.3
    drain_timeout: float = 3.0
    qos_depth: int = 1000
    log_time: str = 'receive'

    def matches(self, topic: str) -> bool:
        """Whether ``topic`` is to be recorded."""
        if self.topics:
            return topic in self.topics
        assert self.topic_regex is not None
        return self.topic_regex.search(topic) is not None


@dataclass
class _Recorded:
    """One recorded topic."""

    connection: Connection
    subscription: Any
    count: int = 0


@dataclass
class _Stats:
    total: int = 0
    skipped: set[str] = field(default_factory=set)


def _qos_time(nanoseconds: int) -> QosTime:
    return QosTime(nanoseconds // 10**9, nanoseconds % 10**9)


def to_rosbags_qos(profile: QoSProfile) -> Qos:
    """Convert an rclpy QoS profile (as discovered for a publisher) to rosbags' Qos."""
    def enum(target, value, unknown):
        try:
            return target[value.name]
        except KeyError:
            return unknown

    return Qos(
        history=enum(QosHistory, profile.history, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
        durability=enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
        deadline=_qos_time(profile.deadline.nanoseconds),
        lifespan=_qos_time(profile.lifespan.nanoseconds),
        liveliness=enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(publishers: list[TopicEndpointInfo], depth: int) -> QoSProfile:
    """Choose a QoS that matches every publisher, as ``ros2 bag record`` adapts it.

    Reliable only if all publishers are reliable (a reliable reader does not match a
    best-effort writer); transient local only if all publishers offer it.
    """
    profiles = [p.qos_profile for p in publishers]
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        liveliness=LivelinessPolicy.AUTOMATIC,
    )


_MSG_TYPE = re.compile(r'^[A-Za-z][A-Za-z0-9_]*/msg/[A-Z][A-Za-z0-9]*$')


def import_message_class(msgtype: str) -> type:
    """``'std_msgs/msg/Float64'`` -> the generated rclpy message class.

    The type name comes from the graph, i.e. from any program in the domain: only a
    well-formed ``pkg/msg/Name`` whose ``.msg`` definition is installed in the ament index
    is imported, so a made-up type can never import (and run) an arbitrary module.
    """
    if not _MSG_TYPE.match(msgtype) or _find_msg_file(msgtype) is None:
        raise ValueError(f'{msgtype!r} is not an installed message type')
    package, _, name = msgtype.rpartition('/')
    module = importlib.import_module(package.replace('/', '.'))
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise ValueError(f'{msgtype!r} is not an installed message type')
    return cls


def _find_msg_file(msgtype: str) -> Path | None:
    """Find the installed ``.msg`` definition of ``msgtype`` (``share/<pkg>/msg/<Name>.msg``)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:  # pragma: no cover - ament_index_python ships with rclpy
        return None
    package, _, name = msgtype.split('/', 2)
    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError:
        return None
    path = share / 'msg' / f'{name.rpartition("/")[2]}.msg'
    return path if path.is_file() else None


def ensure_type(typestore, msgtype: str) -> tuple[str, str]:
    """Message definition and RIHS01 hash of ``msgtype``.

    Types missing from the Jazzy typestore (project messages) are loaded from their
    installed ``.msg`` files, dependencies included. Raises KeyError if not found.
    """
    for _ in range(64):
        try:
            msgdef, _ = typestore.generate_msgdef(msgtype, ros_version=2)
            return msgdef, typestore.hash_rihs01(msgtype)
        except (TypesysError, KeyError) as exc:
            missing = re.search(r"'([^']+/[^']+)'", str(exc))
            name = missing.group(1) if missing else msgtype
            path = _find_msg_file(name)
            if path is None or name in typestore.fielddefs:
                raise KeyError(f'no message definition found for {name}') from None
            typestore.register(get_types_from_msg(path.read_text(), name))
    raise KeyError(f'message definition of {msgtype} is too deeply nested')


class Recorder(Node):
    """Subscribes to matching topics and writes what it receives into an MCAP bag."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.recorded: dict[str, _Recorded] = {}
        self.stats = _Stats()
        self.writer: Writer | None = None
        self.config: RecorderConfig | None = None
        self._timers: list[Any] = []
        self._discovery_timer = None
        self._flush_ok = True
        try:
            self._declare()
        except UsageError:
            self.destroy_node()
            raise

    # -- parameters ---------------------------------------------------------------------
    def _declare(self) -> None:
        number = dict(dynamic_typing=True)  # accept 1 as well as 1.0 on the command line
        specs: list[tuple[str, Any, ParameterDescriptor]] = [
            ('output', '', ParameterDescriptor(
                description='Bag folder to create (must not exist); '
                            'empty: runs/<YYYYmmdd-HHMMSS>/bag relative to the working dir')),
            ('topics', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
                description='Topics to record (absolute names); if set, topic_regex is ignored')),
            ('topic_regex', DEFAULT_REGEX, ParameterDescriptor(
                description='Python regex (re.search) selecting the topics to record '
                            'when topics is not set')),
            ('discovery_period', 0.5, ParameterDescriptor(
                description='Period of the topic discovery, s', **number)),
            ('flush_period', 1.0, ParameterDescriptor(
                description='Close the MCAP chunk and flush the file every this many s, '
                            'bounding what a SIGKILL loses; 0: only every 1 MiB', **number)),
            ('status_period', 5.0, ParameterDescriptor(
                description='Period of the status log line, s; 0: off', **number)),
            ('drain_quiet', 0.3, ParameterDescriptor(
                description='On shutdown, stop draining after this long without a message, s',
                **number)),
            ('drain_timeout', 3.0, ParameterDescriptor(
                description='On shutdown, drain at most this long, s', **number)),
            ('qos_depth', 1000, ParameterDescriptor(
                description='History depth of each subscription, messages')),
            ('log_time', 'receive', ParameterDescriptor(
                description="Bag log time of a message: 'receive' (DDS receive time) or "
                            "'source' (publisher's source timestamp), ns since epoch")),
        ]
        for name, default, descriptor in specs:
            try:
                self.declare_parameter(name, default, descriptor)
            except Exception as exc:  # rclpy raises several types for a bad -p value
                raise UsageError(f'parameter {name}: {_first_line(exc)}') from None

    def _number(self, name: str, minimum: float, allow_zero: bool = False) -> float:
        value = self.get_parameter(name).value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UsageError(f'parameter {name}: expected a number, got {value!r}')
        if not (value > minimum or (allow_zero and value == 0)):
            raise UsageError(f'parameter {name}: must be > {minimum}, got {value}')
        return float(value)

    def read_config(self) -> RecorderConfig:
        """Validate the parameters; raises UsageError with a one-line message."""
        output = self.get_parameter('output').value
        if not isinstance(output, str):
            raise UsageError(f'parameter output: expected a string, got {output!r}')
        if not output:
            output = str(Path('runs') / datetime.now().strftime('%Y%m%d-%H%M%S') / 'bag')
        try:
            topics = list(self.get_parameter('topics').value)
        except ParameterUninitializedException:
            topics = []
        for topic in topics:
            if not topic.strip():
                raise UsageError('parameter topics: empty topic name')
        topics = [t if t.startswith('/') else '/' + t for t in (t.strip() for t in topics)]

        regex_text = self.get_parameter('topic_regex').value
        regex = None
        if not topics:
            try:
                regex = re.compile(regex_text)
            except (re.error, TypeError) as exc:
                raise UsageError(
                    f'parameter topic_regex: invalid regular expression {regex_text!r}: {exc}'
                ) from None

        log_time = self.get_parameter('log_time').value
        if log_time not in ('receive', 'source'):
            raise UsageError(
                f"parameter log_time: expected 'receive' or 'source', got {log_time!r}")
        depth = self.get_parameter('qos_depth').value
        if depth < 1:
            raise UsageError(f'parameter qos_depth: must be >= 1, got {depth}')
        return RecorderConfig(
            output=Path(output),
            topics=topics,
            topic_regex=regex,
            discovery_period=self._number('discovery_period', 0.0),
            flush_period=self._number('flush_period', 0.0, allow_zero=True),
            status_period=self._number('status_period', 0.0, allow_zero=True),
            drain_quiet=self._number('drain_quiet', 0.0),
            drain_timeout=self._number('drain_timeout', 0.0, allow_zero=True),
            qos_depth=int(depth),
            log_time=log_time,
        )

    # -- life cycle ---------------------------------------------------------------------
    def start(self, config: RecorderConfig) -> None:
        """Create the bag and start discovering; raises UsageError if the bag can't be made."""
        self.config = config
        if config.output.exists():
            raise UsageError(f'output folder {config.output} already exists; choose another')
        writer = Writer(config.output, version=9, storage_plugin=StoragePlugin.MCAP)
        try:
            writer.open()
        except WriterError:  # created by someone else between the check and now
            raise UsageError(
                f'output folder {config.output} already exists; choose another') from None
        except OSError as exc:
            raise UsageError(f'parameter output: cannot create {config.output}: '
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
        assert self.config is not None and self.writer is not None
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
        assert self.config is not None and self.writer is not None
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
        recorded = _Recorded(connection, None)
        recorded.subscription = self.create_subscription(
            msg_class, topic, functools.partial(self._on_message, recorded),
            subscription_qos(publishers, self.config.qos_depth), raw=True)
        self.recorded[topic] = recorded
        self.get_logger().info(f'subscribed to {topic} [{msgtype}]')

    def _on_message(self, recorded: _Recorded, data: bytes, info: dict) -> None:
        assert self.writer is not None and self.config is not None
        key = 'source_timestamp' if self.config.log_time == 'source' else 'received_timestamp'
        stamp = info.get(key) if isinstance(info, dict) else None
        self.writer.write(recorded.connection, int(stamp) if stamp else time.time_ns(), data)
        recorded.count += 1
        self.stats.total += 1

    def flush(self) -> None:
        """Write the pending MCAP chunk and flush the file, so a SIGKILL loses less."""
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

    def _log_status(self) -> None:
        self.get_logger().info(f'status: {self.summary()}')

    def summary(self) -> str:
        """Messages per recorded topic, one line."""
        per_topic = ', '.join(f'{t}: {r.count}' for t, r in sorted(self.recorded.items()))
        return f'{self.stats.total} messages ({per_topic or "no topics"})'

    def stop_discovery(self) -> None:
        """Stop discovering: no new subscriptions from now on."""
        if self._discovery_timer is not None:
            self._discovery_timer.cancel()

    def drain(self, executor, should_abort=lambda: False) -> None:
        """Take what has arrived: spin until quiet for drain_quiet s, drain_timeout s at most."""
        assert self.config is not None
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

    def close_bag(self) -> None:
        """Unsubscribe and close the bag (summary, index and metadata.yaml)."""
        for recorded in self.recorded.values():
            if recorded.subscription is not None and self.context.ok():
                self.destroy_subscription(recorded.subscription)
                recorded.subscription = None
        for timer in self._timers:
            timer.cancel()
        if self.writer is not None and self.writer.storage is not None:
            self.writer.close()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


class _StopRequest:
    """Set by SIGINT/SIGTERM; a second signal asks to skip the drain."""

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, signum, frame) -> None:
        self.count += 1

    def __bool__(self) -> bool:
        return self.count > 0


def main(args: list[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM; return the exit status (0; 2 on user error)."""
    # rclpy's own handlers would shut the context down on SIGINT/SIGTERM, and then the
    # messages still queued could no longer be taken; ours only request a clean stop.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = _StopRequest()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    node: Recorder | None = None
    status = 0
    try:
        node = Recorder()
        node.start(node.read_config())
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop:
            executor.spin_once(timeout_sec=0.1)
        node.stop_discovery()
        node.drain(executor, should_abort=lambda: stop.count > 1)
    except UsageError as exc:
        print(f'recorder: {exc}', flush=True)
        status = EXIT_USAGE
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # the bag is still closed below, only the drain is skipped
    finally:
        if node is not None:
            if node.writer is not None and node.writer.storage is not None:
                node.close_bag()
                print(f'recorder: wrote {node.summary()} to {node.config.output}', flush=True)
            node.destroy_node()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
