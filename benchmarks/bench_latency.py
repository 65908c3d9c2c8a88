"""Latency of the model node across processes: command published -> Path received.

    .venv/bin/python benchmarks/bench_latency.py [--rates 100 1000] [--duration 5]

Starts ``python -m ctr_model.model_node`` with config/rig.yaml in its own process (own
ROS domain, localhost discovery), then, from this process, publishes JointState
commands on /ctr/joint_commands at each rate for ``--duration`` seconds. The send time
(CLOCK_REALTIME, ns) is the command's header stamp; the node stamps its predictions with
a non-zero command stamp, so the Path on /ctr/model/centerline echoes it and pairs with
its command. The benchmark paces with sleeps and collects the Paths every 20 ms by taking
them from a deep subscription, with the reception time the middleware recorded, so it
neither competes with the node for the CPU nor adds its own scheduling to the figures.

Per rate it prints: commands sent; ``predicted``: distinct commands a Path was received
for; ``superseded``: commands never predicted because a newer one was predicted (latest
wins, not a loss); ``lost``: commands with no prediction for them or any newer command;
and the latency of every command to the first Path for it *or a newer command* (what a
subscriber waits for the prediction to be current), p50 / p99 / max in ms; ``p99 last
1/4`` shows whether latency grows during the run (a backlog).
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
SOURCES = [str(ROOT / name) for name in ('ctr_msgs_py', 'ctr_model', 'ctr_rig_driver')]
sys.path[:0] = [p for p in SOURCES if p not in sys.path]

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ctr_msgs_py import contract, convert  # noqa: E402

CONFIG = ROOT / 'config' / 'rig.yaml'


def start_node(domain: int, samples: int) -> subprocess.Popen:
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(SOURCES + [env.get('PYTHONPATH', '')]).rstrip(os.pathsep)
    env['ROS_DOMAIN_ID'] = str(domain)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    venv = Path(sys.executable).resolve().parents[1]
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        p for p in (str(venv), env.get('AMENT_PREFIX_PATH', '')) if p)
    return subprocess.Popen([sys.executable, '-m', 'ctr_model.model_node', '--ros-args',
                             '--params-file', str(CONFIG), '-p', f'samples:={samples}'],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


class Bench:
    def __init__(self, domain: int):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('bench_latency', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.pub = self.node.create_publisher(JointState, contract.JOINT_COMMANDS,
                                              contract.COMMAND_QOS)
        self.received: list[tuple[int, int]] = []   # (stamp ns, receive ns)
        self.lag: list[int] = []                      # callback time - reception time, ns
        # Deep enough that nothing is overwritten between two takes (reliable, volatile:
        # matches the node's PREDICTION_QOS).
        self.sub = self.node.create_subscription(PathMsg, contract.MODEL_CENTERLINE,
                                                 self._on_path, QoSProfile(depth=5000), raw=True)

    def _on_path(self, data: bytes, info) -> None:
        # The time the middleware received the Path (Fast DDS's reception timestamp,
        # CLOCK_REALTIME), so the benchmark's own scheduling does not count; the callback
        # time when the middleware does not give it.
        now = time.time_ns()
        received = info.get('received_timestamp', 0) if isinstance(info, dict) else 0
        self.lag.append(now - received if received else 0)
        now = received or now
        sec, nsec = struct.unpack_from('<iI', data, 4)   # after the CDR encapsulation header
        self.received.append((sec * 1_000_000_000 + nsec, now))

    def take_all(self) -> None:
        """Take every Path already received, without a wait set (cheap: the benchmark must
        not compete with the node for the CPU); the reception time comes from the middleware."""
        while True:
            with self.sub.handle:
                taken = self.sub.handle.take_message(self.sub.msg_type, self.sub.raw)
            if taken is None:
                return
            self._on_path(*taken)

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def send(self, i: int) -> int:
        stamp = time.time_ns()
        sec, nsec = divmod(stamp, 1_000_000_000)
        self.pub.publish(convert.encode_joint_state(sec, nsec, contract.JOINT_NAMES,
                                                    (0.001 * (i % 6000), 0.0)))
        return stamp

    def wait_ready(self, proc, timeout=30.0) -> None:
        ok = self.spin_until(lambda: proc.poll() is not None or (
            self.pub.get_subscription_count() > 0
            and self.node.count_publishers(contract.MODEL_CENTERLINE) > 0), timeout)
        if not ok or proc.poll() is not None:
            why = proc.stderr.read() if proc.poll() is not None else 'timeout'
            raise SystemExit(f'model node did not start: {why}')
        for i in range(5):   # warm up: a few answered commands
            stamp = self.send(i)
            if not self.spin_until(lambda: any(s == stamp for s, _ in self.received), 10.0):
                raise SystemExit('model node does not answer')

    def run(self, rate: float, duration: float) -> dict:
        self.received.clear()
        self.lag.clear()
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
            sent.append(self.send(i))
            if time.monotonic() >= next_take:   # collect receipts every 20 ms
                self.take_all()
                next_take += 0.02
        self.take_all()
        last = sent[-1]
        self.spin_until(lambda: any(s >= last for s, _ in self.received), 2.0)
        # let stragglers in
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        return self.summarize(rate, sent)

    def summarize(self, rate, sent) -> dict:
        sent_arr = np.array(sent, dtype=np.int64)
        rx = sorted(self.received, key=lambda r: r[1])
        stamps = np.array([s for s, _ in rx], dtype=np.int64)
        times = np.array([t for _, t in rx], dtype=np.int64)
        predicted = len(set(stamps.tolist()) & set(sent))
        # first receive time of a prediction for a command at least as new as each command
        newest = np.maximum.accumulate(stamps) if len(stamps) else stamps
        latency = []
        lost = 0
        for stamp in sent_arr:
            j = np.searchsorted(newest, stamp, side='left')
            if j >= len(newest):
                lost += 1
                continue
            latency.append((times[j] - stamp) / 1e6)
        latency = np.array(latency)
        quarter = latency[-max(1, len(latency) // 4):] if len(latency) else latency

        def pct(a, q):
            return float(np.percentile(a, q)) if len(a) else float('nan')
        return {'rate': rate, 'sent': len(sent), 'predicted': predicted,
                'superseded': len(sent) - predicted - lost, 'lost': lost,
                'p50': pct(latency, 50), 'p99': pct(latency, 99),
                'max': float(latency.max()) if len(latency) else float('nan'),
                'p99_last_quarter': pct(quarter, 99),
                'callback_lag_p99': pct(np.array(self.lag) / 1e6, 99)}

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rates', type=float, nargs='+', default=[100.0, 1000.0], help='Hz')
    parser.add_argument('--duration', type=float, default=5.0, help='s per rate')
    parser.add_argument('--samples', type=int, default=101, help='centerline samples')
    parser.add_argument('--warmup', type=float, default=1.0, help='s at 100 Hz, not reported')
    parser.add_argument('--domain', type=int,
                        default=int(os.environ.get('ROS_DOMAIN_ID', os.getpid() % 100 + 1)))
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    proc = start_node(args.domain, args.samples)
    bench = Bench(args.domain)
    rows = []
    try:
        bench.wait_ready(proc)
        if args.warmup > 0:
            bench.run(100.0, args.warmup)      # not reported: first-second transients
        for rate in args.rates:
            rows.append(bench.run(rate, args.duration))
    finally:
        bench.close()
        proc.send_signal(2)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
    print(f'model node latency, command published -> Path received ({args.samples} samples, '
          f'{os.cpu_count()} CPUs, {args.duration:g} s per rate)')
    print('| rate (Hz) | sent | predicted | superseded | lost | p50 (ms) | p99 (ms) | max (ms) '
          '| p99 last 1/4 (ms) | bench callback lag p99 (ms) |')
    print('|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    for r in rows:
        print(f"| {r['rate']:g} | {r['sent']} | {r['predicted']} | {r['superseded']} | "
              f"{r['lost']} | {r['p50']:.2f} | {r['p99']:.2f} | {r['max']:.2f} | "
              f"{r['p99_last_quarter']:.2f} | {r['callback_lag_p99']:.2f} |")
    return 0


if __name__ == '__main__':
    sys.exit(main())
