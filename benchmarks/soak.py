"""Soak: the project's load, fault and bad-input promises, measured in one command.

Usage (from the repository root, in the venv)::

    python benchmarks/soak.py            # the long soak: ~3 minutes
    python benchmarks/soak.py --short    # what tests/test_soak_short.py runs: ~30 s
    python benchmarks/soak.py --json results.json

One script of about 700 lines on purpose: every phase is a choreography of processes that is
read and run only here (tests/test_soak_short.py runs the file as a whole), and a reader
follows one phase from its function to its row in the table without leaving the file.

The soak runs in its own ROS domain (``--domain``, default 101; an inherited
``ROS_DOMAIN_ID`` is ignored, so it never floods a live rig's command topics; other
processes in that domain would disturb the counts), with localhost-only discovery.

Phases, each against real node processes over DDS:

1. flood: the model node under a 5 kHz JointState command flood (long 30 s, short 5 s).
   Held if the node stays up, builds no backlog (latest wins: the median age of a
   prediction, time since the command it answers was sent, in the last quarter of the
   flood is at most twice that of the first quarter + 50 ms), the last command is answered
   and equals ``ctr_model.mechanics.solve``, nothing is rejected, and its resident memory
   (VmRSS) after the flood is within ``--rss-slack-mib`` of what it was after the warm-up:
   at least 1 s and WARM_PREDICTIONS predictions, enough to fill the core's caches of
   layouts and plans (256 each: random translations make a new layout almost every
   prediction, so a loaded machine that predicts slowly would otherwise count the caches
   filling as growth), and its account adds up: every command sent was accepted or
   overwritten by DDS before the node took it (``commands_overwritten``; one command is
   answered before the flood, so the node has the publisher's numbers from 1). The flood
   runs its length after the warm-up; its row says the rate it reached, which a loaded
   machine may hold below the 5 kHz asked.
   The long soak also bounds every age by ``--max-age`` (1 s); the short mode, which must
   hold on a loaded machine, does not bound speed.
2. record: the recorder under 1 kHz on each of 3 topics (long 60 s, short 5 s). Held if
   every message published (and acknowledged) is in the closed bag, in order (lost =
   published - recorded = 0), and the recorder's own account in the bag (what
   ``summary.json`` reports as ``recording``) says the same. Reports the longest time a
   message waited in the recorder's history and the largest backlog one take found.
3. faults (long: 3 rounds, short: 1): the rig driver SIGKILLed and restarted while the
   model node runs (the model answers throughout; the driver's readings come back on the
   same subscription); the model node SIGKILLed and restarted (a client repeating its
   command gets predictions again, same subscriptions); the recorder SIGKILLed right after
   a 1 kHz burst with the default flush period (readable gap-free prefix; the loss is
   reported: it is the "lost on SIGKILL" figure of docs/guarantees.md).
4. bad input: random hostile commands (NaN, inf, huge, -0.0, empty and mismatched arrays,
   unknown / duplicate / long names) at the model node (long 3000, short 300), in bursts
   the node takes without DDS dropping any; held if its rejected counter equals what
   ``ctr_msgs_py.validate`` rejects and it still answers a valid command correctly.

Prints a table (load held, faults survived, bad inputs tried, messages lost) and exits 0
when every promise held, 1 otherwise.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))
from worktree import CONFIG, SOURCES  # noqa: E402  (tests/worktree.py: the working tree's packages first)

# The soak floods the command topics: never in the rig's domain. It ignores an inherited
# ROS_DOMAIN_ID and uses --domain (default 101: outside the 1..100 the test suites use).
DEFAULT_DOMAIN = 101
os.environ['ROS_DOMAIN_ID'] = str(DEFAULT_DOMAIN)
for _i, _arg in enumerate(sys.argv):
    if _arg == '--domain' and _i + 1 < len(sys.argv):
        os.environ['ROS_DOMAIN_ID'] = sys.argv[_i + 1]
    elif _arg.startswith('--domain='):
        os.environ['ROS_DOMAIN_ID'] = _arg.split('=', 1)[1]
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
_venv = Path(sys.prefix)   # the venv itself: its python is only a link to the base interpreter
if str(_venv) not in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
    os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join(
        p for p in (str(_venv), os.environ.get('AMENT_PREFIX_PATH', '')) if p)

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from ctr_model.mechanics import solve  # noqa: E402
from ctr_model.params import load_tube_set  # noqa: E402
from ctr_msgs_py import contract, convert, validate  # noqa: E402
from ctr_msgs_py.validate import CommandRejected  # noqa: E402
from ctr_rig_driver.bag import read as bagio  # noqa: E402

TUBES = load_tube_set(CONFIG, 'ctr_model')
LIMITS = TUBES.translation_limits
COMMAND_TOPIC = {'js': contract.JOINT_COMMANDS, 'rot': contract.ROTATION_COMMAND,
                 'trans': contract.TRANSLATION_COMMAND}
MODEL_STATUS = 'ctr_model: prediction'
TOL = 1e-9


class SoakError(AssertionError):
    pass


# --------------------------------------------------------------------------- processes

class Proc:
    """A project node in its own process; output to a log file."""

    def __init__(self, name: str, args: list[str], logs: Path):
        self.name = name
        self.log = logs / f'{name}-{time.monotonic_ns()}.log'
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(SOURCES + [env.get('PYTHONPATH', '')]).rstrip(
            os.pathsep)
        env['PYTHONUNBUFFERED'] = '1'
        self._out = open(self.log, 'w')
        self.proc = subprocess.Popen([sys.executable, *args], stdout=self._out,
                                     stderr=subprocess.STDOUT, env=env, cwd=ROOT)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def rss_kib(self) -> int:
        for line in Path(f'/proc/{self.proc.pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
        raise SoakError(f'{self.name}: no VmRSS')

    def stop(self, sig=signal.SIGINT, timeout=15.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._out.close()
        return self.proc.returncode

    def output(self) -> str:
        return self.log.read_text(errors='replace')


MODEL = ['-m', 'ctr_model.node.model_node', '--ros-args', '--params-file', str(CONFIG),
         '-p', 'diagnostics_period:=0.05']
RIG = ['-m', 'ctr_rig_driver.nodes.rig_driver', '--ros-args', '--params-file', str(CONFIG),
       '-p', 'diagnostics_period:=0.2']


def recorder_args(output: Path, **params) -> list[str]:
    args = ['-m', 'ctr_rig_driver.nodes.recorder', '--ros-args', '-p', f'output:={output}',
            '-p', 'status_period:=0.0']
    for k, v in params.items():
        args += ['-p', f'{k}:={v}']
    return args


# --------------------------------------------------------------------------- the client

class Client:
    """The soak's own node; an executor thread receives while the main thread publishes."""

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('ctr_soak', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.01)
            except Exception:  # shutting down
                if not self.context.ok():
                    return

    def collect(self, msg_type, topic, qos=10, hook=None) -> list:
        received = []

        def on(msg):
            if hook is not None:
                hook(msg)
            received.append(msg)
        self.node.create_subscription(msg_type, topic, on, qos)
        return received

    def close(self):
        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def wait(predicate, timeout: float, what: str, interval=0.01) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(interval)
    if not predicate():
        raise SoakError(f'timed out after {timeout:g} s waiting for {what}')


class Model:
    """Publishers to and subscriptions of the model node (kept across restarts)."""

    def __init__(self, client: Client, hook=None):
        self.client = client
        self.joints = client.collect(JointState, contract.MODEL_JOINT_STATES,
                                     contract.PREDICTION_QOS, hook=hook)
        self.diagnostics = client.collect(DiagnosticArray, contract.DIAGNOSTICS,
                                          contract.DIAGNOSTICS_QOS)
        q = contract.COMMAND_QOS
        node = client.node
        self.pubs = {'js': node.create_publisher(JointState, contract.JOINT_COMMANDS, q),
                     'rot': node.create_publisher(Float64, contract.ROTATION_COMMAND, q),
                     'trans': node.create_publisher(Float64, contract.TRANSLATION_COMMAND, q)}
        self._stamp = 500_000
        self.sent = 0            # commands published by ask()

    def values(self) -> dict:
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == MODEL_STATUS:
                    return {kv.key: kv.value for kv in status.values}
        return {}

    def wait_ready(self, proc: Proc, timeout=30.0):
        def ready():
            if not proc.alive():
                raise SoakError(f'{proc.name} exited: {proc.output()[-500:]}')
            return (all(p.get_subscription_count() > 0 for p in self.pubs.values())
                    and self.values())
        wait(ready, timeout, 'the model node')

    def ask(self, rotation, translation, timeout=10.0, retry=0.5) -> float:
        """Send a stamped command (repeated every ``retry`` s) until its prediction comes;
        check it against solve(); returns the seconds it took."""
        start = time.monotonic()
        deadline = start + timeout
        while time.monotonic() < deadline:
            self._stamp += 1
            stamp = (self._stamp, 7)
            mark = len(self.joints)
            self.pubs['js'].publish(convert.encode_joint_state(
                *stamp, contract.JOINT_NAMES, (rotation, translation)))
            self.sent += 1
            end = min(deadline, time.monotonic() + retry)
            while time.monotonic() < end:
                for js in self.joints[mark:]:
                    if (js.header.stamp.sec, js.header.stamp.nanosec) == stamp:
                        expected = (rotation + 0.0, translation + 0.0)
                        if max(abs(a - b) for a, b in zip(js.position, expected)) > TOL:
                            raise SoakError(f'prediction for {expected} has {js.position}')
                        return time.monotonic() - start
                time.sleep(0.005)
        raise SoakError(f'no prediction for ({rotation}, {translation}) in {timeout:g} s')

    def wait_counts(self, accepted, rejected, timeout=10.0) -> dict:
        def match():
            v = self.values()
            return (v.get('commands_accepted') == str(accepted)
                    and v.get('commands_rejected') == str(rejected))
        try:
            wait(match, timeout, 'the diagnostics counts')
        except SoakError:
            v = self.values()
            raise SoakError(f'model node counts accepted {v.get("commands_accepted")} '
                            f'rejected {v.get("commands_rejected")}, expected {accepted} '
                            f'and {rejected}') from None
        return self.values()


# --------------------------------------------------------------------------- phases

BACKLOG_FACTOR = 2.0
WARM_PREDICTIONS = 300   # more than the core's layout and plan caches hold (256)
BACKLOG_SLACK_S = 0.05


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[len(ordered) // 2] if ordered else math.inf


def phase_flood(client: Client, logs: Path, seconds: float, rate: float, max_age: float,
                rss_slack_mib: float) -> dict:
    proc = Proc('model_node', MODEL, logs)
    sent_at: dict[int, float] = {}
    ages: list[float] = []
    predicted = [0]
    lock = threading.Lock()

    def on_prediction(js):
        now = time.monotonic()
        with lock:
            t = sent_at.get(js.header.stamp.sec)
            predicted[0] += 1
        if t is not None:
            ages.append(now - t)
    model = Model(client, hook=on_prediction)
    try:
        model.wait_ready(proc)
        pub = model.pubs['js']
        model.ask(0.0, 0.0)      # the node takes this publisher's numbers from its message 1
        start = time.monotonic()
        sent = 0
        batch = 10
        rss_warm = warm_at = None
        rng = random.Random(1)
        while True:
            now = time.monotonic()
            if warm_at is not None and now - warm_at >= seconds:
                break
            # warm when the caches are full (or after the flood's length in any case)
            if warm_at is None and now - start >= 1.0 and (predicted[0] >= WARM_PREDICTIONS
                                                           or now - start >= seconds):
                rss_warm, warm_at = proc.rss_kib(), now
                with lock:
                    ages.clear()                          # the warm-up does not count
            for _ in range(batch):
                sent += 1
                with lock:
                    sent_at[sent] = time.monotonic()
                pub.publish(convert.encode_joint_state(
                    sent, 0, contract.JOINT_NAMES,
                    (rng.uniform(-6.0, 6.0), rng.uniform(-0.1, 0.1))))
            delay = start + sent / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        elapsed = time.monotonic() - start
        if not proc.alive():
            raise SoakError(f'model node died under the flood: {proc.output()[-500:]}')
        answer_s = model.ask(0.4, -0.02, timeout=10.0)
        rss_end = proc.rss_kib()
        wait(lambda: model.values().get('rotation') == '0.4', 5.0, 'diagnostics')
        values = model.values()
        growth_mib = (rss_end - rss_warm) / 1024.0
        total = sent + model.sent
        overwritten = values.get('commands_overwritten')
        adds_up = (overwritten is not None and overwritten.isdigit()
                   and int(values.get('commands_accepted', -1)) + int(overwritten) == total)
        achieved = sent / elapsed
        ages_sorted = sorted(ages)
        p99 = ages_sorted[int(0.99 * (len(ages_sorted) - 1))] if ages else math.inf
        worst = ages_sorted[-1] if ages else math.inf
        # no backlog: the ages of the last quarter of the flood do not grow against the
        # first quarter's (a backlog grows without bound; scheduling noise does not)
        quarter = max(len(ages) // 4, 1)
        early, late = _median(ages[:quarter]), _median(ages[-quarter:])
        no_backlog = late <= BACKLOG_FACTOR * early + BACKLOG_SLACK_S
        ok = (no_backlog and (max_age is None or worst <= max_age)
              and growth_mib <= rss_slack_mib and adds_up
              and values.get('commands_rejected') == '0' and values.get('solve_failures') == '0')
        exact = solve(TUBES, 0.4, -0.02)
        twist_ok = abs(float(values['distal_twist']) - exact.distal_twist) <= TOL
        rate_hz, seconds = round(achieved), round(elapsed, 1)   # the row says what the details say
        return dict(
            phase='flood', ok=bool(ok and twist_ok),
            load=f'{rate_hz / 1000:.1f} kHz x {seconds:.0f} s model node',
            faults='-', bad='-', lost='-',
            details=dict(commands=sent, seconds=seconds,
                         rate_hz=rate_hz, asked_rate_hz=round(rate),
                         predictions=len(ages), commands_sent=total,
                         accepted=values.get('commands_accepted'),
                         superseded=values.get('commands_superseded'),
                         overwritten=overwritten, account_adds_up=adds_up,
                         age_p99_ms=round(1e3 * p99, 1), age_max_ms=round(1e3 * worst, 1),
                         age_p50_first_quarter_ms=round(1e3 * early, 1),
                         age_p50_last_quarter_ms=round(1e3 * late, 1), no_backlog=no_backlog,
                         max_age_ms=None if max_age is None else 1e3 * max_age,
                         answer_after_ms=round(1e3 * answer_s, 1),
                         warm_up_s=round(warm_at - start, 1), warm_predictions=WARM_PREDICTIONS,
                         rss_warm_mib=round(rss_warm / 1024, 1),
                         rss_end_mib=round(rss_end / 1024, 1),
                         rss_growth_mib=round(growth_mib, 2), rss_slack_mib=rss_slack_mib))
    finally:
        status = proc.stop()
        if status != 0 or 'Traceback' in proc.output():
            raise SoakError(f'model node exit {status}: {proc.output()[-500:]}')


def phase_record(client: Client, logs: Path, seconds: float, rate: float, topics=3) -> dict:
    out = logs / f'record-{time.monotonic_ns()}' / 'bag'
    out.parent.mkdir()
    proc = Proc('recorder', recorder_args(out), logs)
    qos = QoSProfile(depth=1000)
    names = [f'/ctr/soak/topic_{k}' for k in range(topics)]
    pubs = [client.node.create_publisher(Float64, t, qos) for t in names]
    try:
        wait(lambda: all(p.get_subscription_count() > 0 for p in pubs) or not proc.alive(),
             20.0, 'the recorder to subscribe')
        if not proc.alive():
            raise SoakError(f'recorder exited: {proc.output()[-500:]}')
        n = int(seconds * rate)
        start = time.monotonic()
        for i in range(n):
            for p in pubs:
                p.publish(Float64(data=float(i)))
            delay = start + (i + 1) / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        elapsed = time.monotonic() - start
        acked = all(p.wait_for_all_acked(Duration(seconds=10.0)) for p in pubs)
    finally:
        status = proc.stop(signal.SIGINT, timeout=30.0)
        for p in pubs:
            client.node.destroy_publisher(p)
    counts = bagio.topic_counts(out)
    recorded = sum(counts.get(t, 0) for t in names)
    published = n * topics
    in_order = all(
        [m.data for _, m in msgs] == [float(i) for i in range(n)]
        for t, msgs in bagio.read_bag(out, names).items())
    lost = published - recorded
    # what the recorder itself says it missed (summary.json's ``recording``)
    accounting = bagio.recorder_accounting(out) or {}
    said = {t: (accounting.get('recording') or {}).get(t, {}).get('lost') for t in names}
    said_lost = None if None in said.values() else sum(said.values())
    ok = status == 0 and acked and lost == 0 and in_order and said_lost == lost
    return dict(phase='record', ok=bool(ok),
                load=f'{topics} x {rate / 1000:g} kHz x {seconds:g} s recorder',
                faults='-', bad='-', lost=f'{lost} of {published}',
                details=dict(published=published, recorded=recorded, lost=lost,
                             recorder_says_lost=said_lost,
                             longest_wait_ms=round(1e3 * accounting.get('longest_wait_s', math.nan), 1),
                             largest_backlog=accounting.get('largest_backlog'),
                             history_depth=accounting.get('history_depth'),
                             achieved_rate_hz=round(n / elapsed), all_acked=acked,
                             in_order=in_order, recorder_exit=status))


def phase_faults(client: Client, logs: Path, rounds: int) -> dict:
    tried = survived = 0
    notes: list[str] = []
    figures: dict[str, list] = {'rig_rejoin_s': [], 'model_rejoin_s': [],
                                'recorder_lost': [], 'recorder_lost_s': []}
    model_proc = Proc('model_node', MODEL, logs)
    rig_proc = Proc('rig_driver', RIG, logs)
    model = Model(client)
    rig_joints = client.collect(JointState, contract.RIG_JOINT_STATES, contract.STATE_QOS)
    try:
        model.wait_ready(model_proc)
        wait(lambda: len(rig_joints) > 5, 20.0, 'rig joint states')
        for k in range(rounds):
            # the rig driver killed and restarted while the model node runs
            tried += 1
            try:
                rig_proc.stop(signal.SIGKILL)
                model.ask(0.1 * k, 0.0, timeout=5.0)                     # unaffected
                seen = len(rig_joints)
                t0 = time.monotonic()
                rig_proc = Proc('rig_driver', RIG, logs)
                wait(lambda: len(rig_joints) > seen + 5, 30.0, 'the restarted rig driver')
                figures['rig_rejoin_s'].append(round(time.monotonic() - t0, 2))
                model.ask(-0.1 * k, 0.01, timeout=5.0)
                survived += 1
            except SoakError as exc:
                notes.append(f'rig driver kill {k + 1}: {exc}')
            # the model node killed and restarted
            tried += 1
            try:
                model_proc.stop(signal.SIGKILL)
                t0 = time.monotonic()
                model_proc = Proc('model_node', MODEL, logs)
                model.ask(0.5 + k, 0.02, timeout=30.0)
                figures['model_rejoin_s'].append(round(time.monotonic() - t0, 2))
                survived += 1
            except SoakError as exc:
                notes.append(f'model node kill {k + 1}: {exc}')
            # the recorder killed right after a burst (default flush period)
            tried += 1
            try:
                lost, lost_s = _recorder_kill(client, logs, k)
                figures['recorder_lost'].append(lost)
                figures['recorder_lost_s'].append(lost_s)
                survived += 1
            except SoakError as exc:
                notes.append(f'recorder kill {k + 1}: {exc}')
    finally:
        for p in (model_proc, rig_proc):
            p.stop()
    worst = max(figures['recorder_lost'], default=0)
    return dict(phase='faults', ok=survived == tried, load='-',
                faults=f'{survived} of {tried}', bad='-',
                lost=f'<= {worst} on recorder SIGKILL',
                details=dict(figures, notes=notes))


SIGKILL_LOSS_S = 0.25
"""What a SIGKILL of the recorder may lose: the last 0.25 s (docs/guarantees.md)."""


def _recorder_kill(client: Client, logs: Path, k: int, rate=1000.0) -> tuple:
    out = logs / f'kill-{k}-{time.monotonic_ns()}' / 'bag'
    out.parent.mkdir()
    proc = Proc('recorder', recorder_args(out), logs)        # the default flush_period
    # a topic of its own: a killed recorder's reader stays in the graph until its lease ends
    topic = f'/ctr/soak/kill_{k}'
    pub = client.node.create_publisher(Float64, topic, QoSProfile(depth=2000))
    try:
        wait(lambda: pub.get_subscription_count() > 0 or not proc.alive(), 20.0,
             'the recorder to subscribe')
        # A recorder in its steady state: the first messages reached the file (right after
        # matching, DDS may deliver a burst late, in one go, on its reliable repair).
        warm = 10
        for i in range(warm):
            pub.publish(Float64(data=float(i)))

        def flushed():
            try:
                return len(bagio.scan_mcap(out).messages.get(topic, [])) >= warm
            except (OSError, ValueError):      # not created yet / header not flushed yet
                return False
        wait(flushed, 15.0, 'the first messages in the file', interval=0.05)
        # the kill falls at a random phase of the flush timer (which the wait above
        # aligned with the burst's start): up to one flush period of messages is lost
        n = warm + 1000 + random.Random(k).randrange(1000)
        start = time.monotonic()
        for i in range(warm, n):
            pub.publish(Float64(data=float(i)))
            delay = start + (i - warm + 1) / rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        # killed right after the last publish: the worst case (no ack awaited)
    finally:
        status = proc.stop(signal.SIGKILL)
        client.node.destroy_publisher(pub)
    if status != -signal.SIGKILL:
        raise SoakError(f'recorder exited with {status} before the kill')
    messages = bagio.read_mcap_tolerant(out).get(topic, [])
    values = [m.data for _, m in messages]
    if values != [float(i) for i in range(len(values))]:
        raise SoakError('what survived the SIGKILL is not a gap-free prefix')
    lost = n - len(values)
    if lost > SIGKILL_LOSS_S * rate:
        raise SoakError(f'lost {lost} messages on SIGKILL (more than {SIGKILL_LOSS_S:g} s)')
    return lost, round(lost / rate, 3)


SPECIAL = [math.nan, math.inf, -math.inf, -0.0, 0.0, 1e300, -1e300, 5e-324, 0.1, -0.1,
           0.10000000000000002, 3.0, 1e-3]
NAMES = list(contract.JOINT_NAMES) + ['', 'elbow', 'inner_rotation ', 'INNER_ROTATION',
                                      'x' * 5000, '\u00e9l\u00e9ment/../..']


def _hostile(rng: random.Random):
    def value():
        r = rng.random()
        if r < 0.5:
            return rng.choice(SPECIAL)
        if r < 0.8:
            return rng.uniform(-0.2, 0.2)
        return rng.uniform(-1.0, 1.0) * 10.0 ** rng.randint(-300, 300)
    kind = rng.choice(['js', 'js', 'rot', 'trans'])
    if kind != 'js':
        return kind, Float64(data=value())
    names = [rng.choice(NAMES) for _ in range(rng.randint(0, 3))]
    if names and rng.random() < 0.2:
        names.append(rng.choice(names))
    count = len(names) if rng.random() < 0.7 else rng.randint(0, 4)
    return kind, JointState(name=names, position=[value() for _ in range(count)])


def phase_bad_input(client: Client, logs: Path, count: int) -> dict:
    proc = Proc('model_node', MODEL, logs)
    model = Model(client)
    rng = random.Random(6)
    accepted = rejected = tried = 0
    try:
        model.wait_ready(proc)
        base = model.values()
        accepted, rejected = int(base['commands_accepted']), int(base['commands_rejected'])
        while tried < count:
            per_topic = {'js': 0, 'rot': 0, 'trans': 0}
            for _ in range(min(12, count - tried)):
                kind, msg = _hostile(rng)
                if per_topic[kind] >= 8:          # the command QoS keeps 10 per topic
                    continue
                per_topic[kind] += 1
                tried += 1
                try:
                    validate.from_command(COMMAND_TOPIC[kind], msg, LIMITS)
                    accepted += 1
                except CommandRejected:
                    rejected += 1
                model.pubs[kind].publish(msg)
            model.wait_counts(accepted, rejected)
        model.ask(-0.8, 0.05, timeout=10.0)
        accepted += 1
        values = model.wait_counts(accepted, rejected)
        exact = solve(TUBES, -0.8, 0.05)
        twist_ok = abs(float(values['distal_twist']) - exact.distal_twist) <= TOL
        alive = proc.alive()
    finally:
        status = proc.stop()
    ok = alive and twist_ok and status == 0 and 'Traceback' not in proc.output()
    return dict(phase='bad input', ok=bool(ok), load='-', faults='-',
                bad=f'{tried} ({rejected} rejected)', lost='-',
                details=dict(tried=tried, rejected=rejected, accepted=accepted - 1,
                             still_correct=twist_ok, exit=status))


# --------------------------------------------------------------------------- main

def table(rows: list[dict]) -> str:
    head = ('phase', 'ok', 'load held', 'faults survived', 'bad inputs tried', 'messages lost')
    body = [(r['phase'], 'yes' if r['ok'] else 'NO', r['load'], r['faults'], r['bad'],
             r['lost']) for r in rows]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body)]

    def line(cells):
        return '| ' + ' | '.join(str(c).ljust(w) for c, w in zip(cells, widths)) + ' |'
    out = [line(head), '|' + '|'.join('-' * (w + 2) for w in widths) + '|']
    out += [line(b) for b in body]
    return '\n'.join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--short', action='store_true', help='the CI mode (~40 s)')
    p.add_argument('--json', metavar='FILE', help='also write the results as JSON')
    p.add_argument('--domain', type=int, default=DEFAULT_DOMAIN,
                   help='ROS domain id of the soak (default %(default)s; an inherited '
                        'ROS_DOMAIN_ID is ignored so a soak never floods a live rig)')
    p.add_argument('--phases', default='flood,record,faults,bad',
                   help='comma-separated subset of flood,record,faults,bad')
    p.add_argument('--max-age', type=float, default=None,
                   help='largest allowed age of a prediction under the flood, s (default: '
                        '1 in the long soak; none in --short, which holds under load)')
    p.add_argument('--rss-slack-mib', type=float, default=16.0,
                   help='allowed growth of the model node RSS under the flood, MiB')
    ns = p.parse_args(argv)
    if not 0 <= ns.domain <= 232 or str(ns.domain) != os.environ['ROS_DOMAIN_ID']:
        p.error(f'--domain: expected an integer 0..232, got {ns.domain}')
    short = ns.short
    if ns.max_age is None and not short:
        ns.max_age = 1.0
    phases = set(ns.phases.split(','))
    print(f'soak ({"short" if short else "long"}) in ROS_DOMAIN_ID '
          f'{os.environ["ROS_DOMAIN_ID"]}, localhost discovery', flush=True)
    rows: list[dict] = []
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix='ctr-soak-') as tmp:
        logs = Path(tmp)
        client = Client()
        try:
            plan = [
                ('flood', lambda: phase_flood(client, logs, 5.0 if short else 30.0, 5000.0,
                                              ns.max_age, ns.rss_slack_mib)),
                ('record', lambda: phase_record(client, logs, 5.0 if short else 60.0, 1000.0)),
                ('faults', lambda: phase_faults(client, logs, 1 if short else 3)),
                ('bad', lambda: phase_bad_input(client, logs, 300 if short else 3000)),
            ]
            for name, run in plan:
                if name not in phases:
                    continue
                t0 = time.monotonic()
                try:
                    row = run()
                except Exception as exc:  # a failed promise, or the soak's own error
                    row = dict(phase=name, ok=False, load='-', faults='-', bad='-', lost='-',
                               details=dict(error=f'{type(exc).__name__}: {exc}'))
                row['seconds'] = round(time.monotonic() - t0, 1)
                rows.append(row)
                print(f'{name}: {"held" if row["ok"] else "FAILED"} in {row["seconds"]} s: '
                      f'{json.dumps(row["details"])}', flush=True)
        finally:
            client.close()
    print()
    print(table(rows))
    ok = all(r['ok'] for r in rows)
    print(f'\nsoak {"held" if ok else "FAILED"} in {time.monotonic() - started:.0f} s')
    if ns.json:
        Path(ns.json).write_text(json.dumps(dict(ok=ok, short=short, rows=rows), indent=2))
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
