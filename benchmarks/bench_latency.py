"""Latency of the model node across processes, against the transport floor measured in the
same run: command published -> Path received.

    .venv/bin/python benchmarks/bench_latency.py [--rates 100 1000] [--duration 5] [--reading pi]
    .venv/bin/python benchmarks/bench_latency.py --tubes three --rates 500   # three loaded tubes

One script of about 460 lines: the echo node it starts is this file (``--echo``), so the
floor and the measurement of it can never drift apart.

Starts two processes in one ROS domain of their own (localhost discovery): the model node
(``python -m ctr_model.node.model_node`` with config/rig.yaml, default markers and diagnostics)
and an echo node (this script with ``--echo``): a trivial node that answers each command
on its own topics with a Path of the same size, taking commands the way the model node
does (:class:`ctr_model.node.command_intake.CommandIntake`), so it is the floor any Python node
of this stack pays: DDS both ways, the wake-up, the take and one publish. From this
process, JointState commands go out at each rate for ``--duration`` seconds to each of
three cases: the echo node, the model node with markers off (``marker_rate`` 0) and the
model node with markers on (its default rate). The cases take turns in blocks of
``--block`` seconds, so load from elsewhere on the machine falls on all of them alike. The send time
(CLOCK_REALTIME, ns) is the command's header stamp; both nodes stamp their Path with it,
so every Path pairs with its command. The benchmark paces with sleeps and collects the
Paths every 20 ms by taking them from a deep subscription, with the reception time the
middleware recorded, so it neither competes with the nodes for the CPU nor adds its own
scheduling to the figures.

Per rate and case it prints, ratios first: the share of commands predicted and p50 / p99
against the echo node's; then, on this machine: commands sent; ``predicted``: distinct
commands a Path was received for; ``superseded``: commands never predicted because a
newer one was predicted (latest wins, not a loss); ``lost``: commands with no prediction
for them or any newer command; the latency of every command to the first Path for it *or
a newer command* (what a subscriber waits for the prediction to be current), p50 / p99 /
max in ms; ``p99 last 1/4`` shows whether latency grows during the run (a backlog). Then
the markers' cost per prediction (their build, encode and publish time in the node, from
its diagnostics), the size of one marker message and what it adds to a bag per minute at
the default marker rate.

``--tubes three``: the model node with config/three_tubes.yaml (three tubes, the general
path), gravity on the tubes' weight (``gravity`` [0, -9.81, 0]) and a 10 g mass on the tip
(a wrench of 0.098 N along -y on /ctr/tip_wrench, sent and predicted before the cases run);
the commands turn the inner tube (``inner_rotation``) as in the two-tube run.
"""
from __future__ import annotations

import argparse
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))
from worktree import SOURCES, claim_domain  # noqa: E402  (tests/worktree.py: the working tree's packages first)

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ctr_msgs_py import contract, convert  # noqa: E402

CONFIG = ROOT / 'config' / 'rig.yaml'
THREE_TUBES = ROOT / 'config' / 'three_tubes.yaml'
GRAVITY = (0.0, -9.81, 0.0)            # m/s^2: --tubes three
TIP_FORCE = (0.0, -0.01 * 9.81, 0.0)   # N: a 10 g mass on the tip, --tubes three
ECHO_COMMANDS = '/bench/echo/commands'
ECHO_CENTERLINE = '/bench/echo/centerline'
STATUS = f'{contract.MODEL_NODE}: prediction'
# A 14-play Prandtl-Ishlinskii reading model (--reading pi): thresholds to 13 deg.
PI_ELEMENTS = 14
PI_READING = ['-p', 'reading.model:=prandtl_ishlinskii',
              '-p', 'reading.thresholds:=[' + ','.join(
                  f'{np.radians(13.0) * (i + 1) / PI_ELEMENTS:.6f}' for i in range(PI_ELEMENTS)) + ']',
              '-p', 'reading.weights:=[' + ','.join([f'{1.0 / PI_ELEMENTS:.6f}'] * PI_ELEMENTS) + ']']


def _env(domain: int) -> dict:
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(SOURCES + [env.get('PYTHONPATH', '')]).rstrip(os.pathsep)
    env['ROS_DOMAIN_ID'] = str(domain)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    venv = Path(sys.executable).resolve().parents[1]
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        p for p in (str(venv), env.get('AMENT_PREFIX_PATH', '')) if p)
    return env


def start_node(domain: int, samples: int, extra=(), config=CONFIG) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'ctr_model.node.model_node', '--ros-args',
                             '--params-file', str(config), '-p', f'samples:={samples}', *extra],
                            env=_env(domain), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)


def start_echo(domain: int, samples: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, '--echo', '--samples', str(samples)],
                            env=_env(domain), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)


# --- the echo node ------------------------------------------------------------------------


def echo_main(samples: int) -> int:
    """Answer each JointState on ECHO_COMMANDS with a Path of ``samples`` poses carrying its
    stamp, on ECHO_CENTERLINE, until SIGINT."""
    from ctr_model.node.command_intake import CommandIntake

    rclpy.init()
    node = rclpy.create_node('bench_echo')
    positions = np.zeros((samples, 3))
    positions[:, 2] = np.linspace(0.0, 0.2, samples)
    quaternions = np.tile([0.0, 0.0, 0.0, 1.0], (samples, 1))
    pub = node.create_publisher(PathMsg, ECHO_CENTERLINE, contract.PREDICTION_QOS)

    def answer(data: bytes) -> None:
        sec, nsec = struct.unpack_from('<iI', data, 4)
        pub.publish(convert.encode_path(sec, nsec, contract.DEFAULT_FRAME_ID, positions,
                                        quaternions))

    sub = node.create_subscription(JointState, ECHO_COMMANDS, answer, contract.COMMAND_QOS,
                                   raw=True)
    intake = CommandIntake([sub], node=node)
    try:
        while rclpy.ok():
            intake.wait(0.1)
            intake.drain()
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# --- the benchmark ------------------------------------------------------------------------


class Receiver:
    """Paths of one topic, taken without a wait set, with the middleware's reception time."""

    def __init__(self, node, topic: str):
        self.received: list[tuple[int, int]] = []   # (stamp ns, receive ns)
        # Deep enough that nothing is overwritten between two takes (reliable, volatile:
        # matches PREDICTION_QOS).
        self.sub = node.create_subscription(PathMsg, topic, self._on_path, QoSProfile(depth=5000),
                                            raw=True)

    def _on_path(self, data: bytes, info=None) -> None:
        # The time the middleware received the Path (Fast DDS's reception timestamp,
        # CLOCK_REALTIME), so the benchmark's own scheduling does not count; the callback
        # time when the middleware does not give it.
        now = time.time_ns()
        received = info.get('received_timestamp', 0) if isinstance(info, dict) else 0
        sec, nsec = struct.unpack_from('<iI', data, 4)   # after the CDR encapsulation header
        self.received.append((sec * 1_000_000_000 + nsec, received or now))

    def take_all(self) -> None:
        while True:
            with self.sub.handle:
                taken = self.sub.handle.take_message(self.sub.msg_type, self.sub.raw)
            if taken is None:
                return
            self._on_path(*taken)


class Bench:
    def __init__(self, domain: int):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('bench_latency', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        cq = contract.COMMAND_QOS
        self.targets = {
            'model': (self.node.create_publisher(JointState, contract.JOINT_COMMANDS, cq),
                      Receiver(self.node, contract.MODEL_CENTERLINE)),
            'echo': (self.node.create_publisher(JointState, ECHO_COMMANDS, cq),
                     Receiver(self.node, ECHO_CENTERLINE)),
        }
        self.status: dict = {}
        self.node.create_subscription(DiagnosticArray, contract.DIAGNOSTICS, self._on_diagnostics,
                                      contract.DIAGNOSTICS_QOS)
        self.set_client = self.node.create_client(
            SetParameters, f'/{contract.MODEL_NODE}/set_parameters')

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name == STATUS:
                self.status = {kv.key: kv.value for kv in status.values}

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def send(self, target: str, i: int) -> int:
        stamp = time.time_ns()
        sec, nsec = divmod(stamp, 1_000_000_000)
        self.targets[target][0].publish(convert.encode_joint_state(
            sec, nsec, contract.JOINT_NAMES, (0.001 * (i % 6000), 0.0)))
        return stamp

    def wait_ready(self, procs, timeout=30.0) -> None:
        def up():
            return all(pub.get_subscription_count() > 0 and self.node.count_publishers(
                rx.sub.topic_name) > 0 for pub, rx in self.targets.values()) and bool(self.status)
        ok = self.spin_until(lambda: any(p.poll() is not None for p in procs) or up(), timeout)
        for proc in procs:
            if proc.poll() is not None:
                raise SystemExit(f'a node did not start: {proc.stderr.read()}')
        if not ok or not self.set_client.wait_for_service(timeout_sec=10.0):
            raise SystemExit('the nodes did not come up (timeout)')
        for target, (_, rx) in self.targets.items():   # warm up: a few answered commands
            for i in range(5):
                stamp = self.send(target, i)
                if not self.spin_until(lambda: any(s == stamp for s, _ in rx.received), 10.0):
                    raise SystemExit(f'{target} node does not answer')

    def load_tip(self, force, timeout=10.0) -> None:
        """Put a wrench on the tip (the model node's /ctr/tip_wrench) and wait until a
        prediction was made under it (the diagnostics show it)."""
        pub = self.node.create_publisher(WrenchStamped, contract.TIP_WRENCH, contract.COMMAND_QOS)
        if not self.spin_until(lambda: pub.get_subscription_count() > 0, timeout):
            raise SystemExit('the model node does not take the tip wrench')
        msg = WrenchStamped()
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = force
        pub.publish(msg)
        if not self.spin_until(lambda: self.status.get('tip_force') == str(list(force)), timeout):
            raise SystemExit(f'the model node did not predict under the tip wrench {force}')

    def set_marker_rate(self, rate: float) -> None:
        request = SetParameters.Request(parameters=[
            Parameter('marker_rate', value=float(rate)).to_parameter_msg()])
        future = self.set_client.call_async(request)
        if not self.spin_until(future.done, 10.0) or not future.result().results[0].successful:
            raise SystemExit(f'cannot set marker_rate to {rate}')

    def fresh_status(self, timeout=5.0) -> dict:
        self.status = {}
        self.spin_until(lambda: bool(self.status), timeout)
        return self.status

    def run(self, target: str, rate: float, duration: float) -> dict:
        pub, rx = self.targets[target]
        rx.received.clear()
        period = 1.0 / rate
        count = int(round(rate * duration))
        sent = []
        start = time.monotonic()
        next_take = start
        for i in range(count):
            deadline = start + i * period
            left = deadline - time.monotonic()
            if left > 0:
                time.sleep(left)
            sent.append(self.send(target, i))
            if time.monotonic() >= next_take:   # collect receipts every 20 ms
                rx.take_all()
                next_take += 0.02
        rx.take_all()
        last = sent[-1]
        self.spin_until(lambda: any(s >= last for s, _ in rx.received), 2.0)
        end = time.monotonic() + 0.1   # let stragglers in
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        rx.take_all()
        return sent, list(rx.received)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def latencies(sent, received) -> tuple[np.ndarray, int, int]:
    """(latency of each answered command, ms; commands predicted; commands lost) of one block."""
    rx = sorted(received, key=lambda r: r[1])
    stamps = np.array([s for s, _ in rx], dtype=np.int64)
    times = np.array([t for _, t in rx], dtype=np.int64)
    predicted = len(set(stamps.tolist()) & set(sent))
    # first receive time of a prediction for a command at least as new as each command
    newest = np.maximum.accumulate(stamps) if len(stamps) else stamps
    latency = []
    lost = 0
    for stamp in sent:
        j = np.searchsorted(newest, stamp, side='left')
        if j >= len(newest):
            lost += 1
            continue
        latency.append((times[j] - stamp) / 1e6)
    return np.array(latency), predicted, lost


def summarize(rate, blocks) -> dict:
    """One row from the blocks [(sent, received)] of one case at one rate."""
    parts = [latencies(sent, received) for sent, received in blocks]
    latency = np.concatenate([p[0] for p in parts]) if parts else np.empty(0)
    last = parts[-max(1, len(parts) // 4):]
    quarter = np.concatenate([p[0] for p in last]) if last else np.empty(0)
    sent = sum(len(b[0]) for b in blocks)
    predicted = sum(p[1] for p in parts)
    lost = sum(p[2] for p in parts)

    def pct(a, q):
        return float(np.percentile(a, q)) if len(a) else float('nan')
    return {'rate': rate, 'sent': sent, 'predicted': predicted,
            'superseded': sent - predicted - lost, 'lost': lost,
            'p50': pct(latency, 50), 'p99': pct(latency, 99),
            'max': float(latency.max()) if len(latency) else float('nan'),
            'p99_last_quarter': pct(quarter, 99)}


def intake_cost(domain: int, count: int = 2000) -> tuple[float, float]:
    """Mean s to wake for and take one queued command, in one process: the model node's way
    (CommandIntake: its kept wait set, then a take) and rclpy's ``executor.spin_once``."""
    from ctr_model.node.command_intake import CommandIntake
    from std_msgs.msg import Float64

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('bench_intake', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got = []
    subs = [node.create_subscription(Float64, f'/bench/intake_{k}', got.append,
                                     contract.COMMAND_QOS) for k in range(3)]
    node.create_timer(1.0, lambda: None)      # as the node's diagnostics timer
    pub = node.create_publisher(Float64, '/bench/intake_0', contract.COMMAND_QOS)
    intake = CommandIntake(subs, node=node)
    data = convert.encode_float64(1.0)
    deadline = time.monotonic() + 10.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)

    def mean(take_one) -> float:
        start = time.perf_counter()
        for _ in range(count):
            pub.publish(data)
            before = len(got)
            while len(got) == before:
                take_one()
        return (time.perf_counter() - start) / count

    def own() -> None:
        intake.wait(0.5)
        intake.drain()
    try:
        mean(own)                                   # warm up
        return mean(own), mean(lambda: executor.spin_once(timeout_sec=0.5))
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _delta(after: dict, before: dict, key: str) -> float:
    return float(after.get(key, 'nan')) - float(before.get(key, 'nan'))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rates', type=float, nargs='+', default=[100.0, 1000.0], help='Hz')
    parser.add_argument('--duration', type=float, default=5.0, help='s per rate and case')
    parser.add_argument('--samples', type=int, default=101, help='centerline samples')
    parser.add_argument('--block', type=float, default=0.5,
                        help='s: the cases take turns in blocks this long')
    parser.add_argument('--warmup', type=float, default=1.0, help='s at 100 Hz, not reported')
    parser.add_argument('--reading', choices=['none', 'pi'], default='none',
                        help='reading model of the model node (pi: 14 Prandtl-Ishlinskii plays)')
    parser.add_argument('--tubes', choices=['two', 'three'], default='two',
                        help="the model node's tubes: two (config/rig.yaml, the exact path) or three "
                             '(config/three_tubes.yaml under gravity and a 10 g tip mass: the general path)')
    parser.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--domain', type=int, default=None)
    args = parser.parse_args(argv)
    if args.echo:
        return echo_main(args.samples)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

    with claim_domain() as claimed:
        domain = claimed if args.domain is None else args.domain
        return _bench(args, domain)


def _bench(args, domain: int) -> int:
    extra = PI_READING if args.reading == 'pi' else []
    config = CONFIG
    if args.tubes == 'three':
        extra = [*extra, '-p', f'gravity:={list(GRAVITY)}']
        config = THREE_TUBES
    procs = [start_node(domain, args.samples, extra, config), start_echo(domain, args.samples)]
    bench = Bench(domain)
    rows = []
    marker_rate = None
    try:
        bench.wait_ready(procs)
        if args.tubes == 'three':
            bench.load_tip(TIP_FORCE)
        marker_rate = float(bench.fresh_status().get('marker_rate', 30.0))
        if args.warmup > 0:
            for target in ('echo', 'model'):
                bench.run(target, 100.0, args.warmup)   # not reported: first-second transients
        cases = (('echo', 'echo', None), ('markers off', 'model', 0.0),
                 ('markers on', 'model', marker_rate))
        blocks = max(1, int(round(args.duration / args.block)))
        for rate in args.rates:
            # The cases take turns in short blocks, so a burst of load elsewhere on the
            # machine falls on all of them alike.
            runs = {case: [] for case, _, _ in cases}
            before = dict(bench.fresh_status())
            for _ in range(blocks):
                for case, target, markers in cases:
                    if markers is not None:
                        bench.set_marker_rate(markers)
                    runs[case].append(bench.run(target, rate, args.duration / blocks))
            after = dict(bench.fresh_status())
            for case, _, markers in cases:
                row = summarize(rate, runs[case])
                row['case'] = case
                if markers:
                    row['marker_ms'] = _delta(after, before, 'marker_time_total_ms') / row['predicted']
                    row['markers'] = _delta(after, before, 'markers_published')
                    row['marker_bytes'] = int(after.get('marker_message_bytes', 0))
                    row['solve_ms'] = float(after.get('solve_time_ms', 'nan'))
                rows.append(row)
    finally:
        bench.close()
        for proc in procs:
            proc.send_signal(2)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
    intake = intake_cost(domain)
    report(args, rows, marker_rate, intake)
    return 0


def report(args, rows, marker_rate, intake) -> None:
    echo = {r['rate']: r for r in rows if r['case'] == 'echo'}
    off = {r['rate']: r for r in rows if r['case'] == 'markers off'}
    tubes = ('config/rig.yaml, two tubes' if args.tubes == 'two' else
             f'config/three_tubes.yaml, three tubes, gravity {list(GRAVITY)} m/s^2, tip force '
             f'{list(TIP_FORCE)} N')
    print(f'model node latency, command published -> Path received ({tubes}; {args.samples} samples, '
          f'reading model {args.reading}, {args.duration:g} s per rate and case, one run)')
    print()
    print('| rate (Hz) | case | predicted | lost | p50 / echo p50 | p99 / echo p99 '
          '| p50 / markers-off p50 |')
    print('|---:|---|---:|---:|---:|---:|---:|')
    for r in rows:
        e = echo[r['rate']]
        vs_off = (f"{r['p50'] / off[r['rate']]['p50']:.2f}" if r['case'] == 'markers on'
                  and r['rate'] in off else '')
        print(f"| {r['rate']:g} | {r['case']} | {100.0 * r['predicted'] / r['sent']:.1f} % | "
              f"{r['lost']} | {r['p50'] / e['p50']:.2f} | {r['p99'] / e['p99']:.2f} | {vs_off} |")
    print()
    print(f'on this machine ({os.cpu_count()} CPUs):')
    print()
    print('| rate (Hz) | case | sent | predicted | superseded | lost | p50 (ms) | p99 (ms) '
          '| max (ms) | p99 last 1/4 (ms) |')
    print('|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|')
    for r in rows:
        print(f"| {r['rate']:g} | {r['case']} | {r['sent']} | {r['predicted']} | "
              f"{r['superseded']} | {r['lost']} | {r['p50']:.2f} | {r['p99']:.2f} | "
              f"{r['max']:.2f} | {r['p99_last_quarter']:.2f} |")
    print()
    for r in rows:
        if r['case'] == 'markers on':
            size = r['marker_bytes']
            per_minute = size * marker_rate * 60.0 / 1e6
            print(f"markers at {r['rate']:g} Hz: {r['marker_ms'] * 1e3:.1f} us a prediction "
                  f"(build, encode, publish; {r['markers']:.0f} marker messages), "
                  f"{size} bytes a message, {per_minute:.1f} MB a minute in a bag at "
                  f"{marker_rate:g} Hz; last solve {r['solve_ms']:.3f} ms")
    own, spin = intake
    print(f'wake for and take one command (publish included, one process): executor.spin_once '
          f'{spin / own:.1f}x the node\'s own wait set and take ({spin * 1e6:.0f} us against '
          f'{own * 1e6:.0f} us on this machine)')


if __name__ == '__main__':
    sys.exit(main())
