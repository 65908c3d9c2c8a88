"""Run the paper's twist experiment: bring the system up, drive the protocol, record, analyse.

Usage::

    python -m ctr_rig_driver.experiment                       # the default: 0 -> 360 -> 0 deg, 1 deg, 3 reps
    experiment --step 30 --repetitions 1 --output runs/quick
    experiment --plant-param hysteresis_width=0 --plant-param friction_noise=0
    experiment --no-bringup                                   # nodes already running (real rig, ros2 launch)

What it does:

1. Bring-up (unless ``--no-bringup``): the model node (``ctr_model.model_node``) and the
   rig driver (``ctr_rig_driver.rig_driver``), each its own process with the parameter
   file (``--config``, default config/rig.yaml) and, for the simulated rig, the
   ``--plant-param`` overrides. Always: the recorder (``ctr_rig_driver.recorder``) writing
   ``<output>/bag`` (rosbag2, MCAP). Their output goes to ``<output>/logs/``. It waits
   (with a timeout) until the nodes subscribe to the command topics and the recorder has
   subscribed to the commands, the rig's readings and the model's twist.
2. Protocol: translation ``--translation`` on ``/ctr/inner_translation/command``, then per
   repetition the inputs start -> end (counter-clockwise) and back in ``--step`` degrees on
   ``/ctr/inner_rotation/command`` (std_msgs/Float64, or ``--command-topic joint_commands``:
   a sensor_msgs/JointState naming both joints), with the contract's COMMAND_QOS, the ROS
   default profile: exactly what ``ros2 topic pub`` sends. After each command it waits until
   the rig's joint states show the indexer at the commanded input (within half a degree,
   the indexer's scale) at rest (velocity 0), and the disk reading has been the same for
   ``--settle-samples`` consecutive samples, the last one after that joint state; then
   ``--dwell`` s more. A step that does not settle within ``--settle-timeout`` s is
   counted and the protocol goes on (the analysis marks it unsettled).
3. Take-down: SIGINT to the model node and the rig driver, wait; then SIGINT to the
   recorder, which drains and closes the bag (every message it received is in it).
4. Analysis (unless ``--no-analyze``): ``ctr_rig_driver.analyze`` on the bag, into the
   output folder: twist.csv, summary.json, the plots; the headline numbers on stdout.

Speed on the simulated rig: the plant's hysteresis and noise are rate-independent, so the
bring-up runs the indexer fast (``plant.rotation_rate`` 20 rad/s) and the driver at
``--publish-rate`` 500 Hz unless told otherwise; a 1 degree step then settles in ~2
samples and the default protocol (2163 steps) takes ~20-30 s.

Output: a new folder per run, ``runs/<YYYYmmdd-HHMMSS>/`` or ``--output``; an existing
``--output`` is refused (one line, exit 2). It holds ``bag/``, ``logs/``,
``experiment.json`` (protocol, options, timing) and the analysis outputs.

Exit status: 0 done; 1 the system failed (a node exited, no rig readings); 2 usage error;
130 interrupted (Ctrl-C or SIGTERM: the protocol stops, everything is taken down, the bag
is closed and left for ``analyze``).
"""
from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, field
from datetime import datetime
import json
import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Any

from ctr_msgs_py import contract

from .plant import PlantParameters
from .progress import Progress

__all__ = ['Protocol', 'parse_args', 'main', 'plant_overrides', 'SystemError_']

DEGREE = math.pi / 180.0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

RECORDER_NODE = 'ctr_recorder'
MODEL_NODE = 'ctr_model'
RIG_NODE = 'ctr_rig_driver'

# Simulated-rig settings the bring-up uses unless --plant-param says otherwise (speed only:
# the plant's readings do not depend on the rate).
FAST_PLANT = {'rotation_rate': 20.0}
DEFAULT_PUBLISH_RATE = 500.0

_INT_PARAMS = {'hysteresis_elements', 'seed'}
_STR_PARAMS = {'model'}


class UsageError(Exception):
    """A user error; ``str()`` is the one-line message."""


class SystemError_(Exception):
    """The system failed (a node died, the rig does not answer); ``str()`` is one line."""


class Interrupted(Exception):
    """SIGINT/SIGTERM during the run."""


# --------------------------------------------------------------------------- the protocol

@dataclass(frozen=True)
class Protocol:
    """The experiment's inputs. Degrees (the paper's unit) and m; converted to rad to publish."""

    step_deg: float = 1.0
    start_deg: float = 0.0
    end_deg: float = 360.0
    repetitions: int = 3
    translation: float = 0.0
    dwell: float = 0.0

    def __post_init__(self):
        if not (self.step_deg > 0 and math.isfinite(self.step_deg)):
            raise UsageError(f'--step: must be a positive number of degrees, got {self.step_deg}')
        if not (math.isfinite(self.start_deg) and math.isfinite(self.end_deg)):
            raise UsageError('--range: must be finite')
        if self.end_deg <= self.start_deg:
            raise UsageError(f'--range: end {self.end_deg} deg must be above start '
                             f'{self.start_deg} deg')
        span = self.end_deg - self.start_deg
        n = span / self.step_deg
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise UsageError(f'--step: {self.step_deg} deg does not divide the range '
                             f'{span} deg into whole steps')
        if self.repetitions < 1:
            raise UsageError(f'--repetitions: must be at least 1, got {self.repetitions}')
        if not math.isfinite(self.translation):
            raise UsageError('--translation: must be finite')
        if not (self.dwell >= 0 and math.isfinite(self.dwell)):
            raise UsageError(f'--dwell: must be >= 0 s, got {self.dwell}')

    def one_repetition(self) -> list[float]:
        """Inputs of one repetition, rad: start -> end (inclusive) -> start."""
        n = int(round((self.end_deg - self.start_deg) / self.step_deg))
        up = [math.radians(self.start_deg + k * self.step_deg) for k in range(n + 1)]
        return up + up[-2::-1]

    def steps(self) -> list[tuple[int, float, int]]:
        """(repetition 1-based, input rad, direction +1/-1) for every step."""
        one = self.one_repetition()
        turn = len(one) // 2
        return [(rep, x, 1 if i <= turn else -1)
                for rep in range(1, self.repetitions + 1) for i, x in enumerate(one)]


def plant_overrides(items: list[str]) -> dict[str, Any]:
    """``['hysteresis_width=0', 'plant.seed=3']`` -> ``{'hysteresis_width': 0.0, 'seed': 3}``,
    checked against the plant's parameters (UsageError with one line)."""
    names = set(PlantParameters.__dataclass_fields__) | _STR_PARAMS
    out: dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition('=')
        name = name.strip()
        if name.startswith('plant.'):
            name = name[len('plant.'):]
        if not sep or not name or not text.strip():
            raise UsageError(f'--plant-param: expected name=value, got {item!r}')
        if name not in names:
            raise UsageError(f'--plant-param: unknown plant parameter {name!r} '
                             f'(known: {", ".join(sorted(names))})')
        text = text.strip()
        try:
            if name in _STR_PARAMS:
                value: Any = text
            elif name in _INT_PARAMS:
                value = int(text)
            elif name == 'translation_limits':
                parts = [float(v) for v in text.strip('[]').split(',')]
                value = parts
            else:
                value = float(text)
        except ValueError:
            raise UsageError(f'--plant-param {name}: not a valid value: {text!r}') from None
        out[name] = value
    try:
        PlantParameters.from_mapping({k: v for k, v in out.items() if k not in _STR_PARAMS})
    except ValueError as exc:
        raise UsageError(f'--plant-param {exc}') from None
    return out


def _ros_value(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # always with a '.' or an exponent: a ROS double
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_ros_value(float(v)) for v in value) + ']'
    return str(value)


# --------------------------------------------------------------------------- arguments

def _range(text: str) -> tuple[float, float]:
    parts = text.replace(',', ':').split(':')
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected END or START:END in degrees, got {text!r}')
    if len(values) == 1:
        return 0.0, values[0]
    if len(values) == 2:
        return values[0], values[1]
    raise argparse.ArgumentTypeError(f'expected END or START:END in degrees, got {text!r}')


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='experiment',
        description="Run the paper's twist experiment (0 -> 360 deg CCW and back, 3 "
                    'repetitions) on the simulated rig or a real one, record it as a rosbag2 '
                    'bag and analyse it.')
    g = p.add_argument_group('protocol')
    g.add_argument('--step', type=float, default=1.0, metavar='DEG',
                   help='input step, degrees (default 1)')
    g.add_argument('--range', type=_range, default=(0.0, 360.0), metavar='[START:]END',
                   help='input range, degrees (default 0:360); each repetition goes '
                        'START -> END and back')
    g.add_argument('--repetitions', type=int, default=3, metavar='N', help='default 3')
    g.add_argument('--translation', type=float, default=0.0, metavar='M',
                   help='inner tube translation during the sweep, m (default 0)')
    g.add_argument('--dwell', type=float, default=0.0, metavar='S',
                   help='extra wait after each step has settled, s (default 0)')
    g.add_argument('--settle-timeout', type=float, default=5.0, metavar='S',
                   help='give up waiting for a step to settle after this long, s (default 5)')
    g.add_argument('--settle-samples', type=int, default=2, metavar='N',
                   help='consecutive equal disk readings that make a reading steady (default 2)')
    g.add_argument('--command-topic', choices=('rotation', 'joint_commands'), default='rotation',
                   help=f'publish inputs as Float64 on {contract.ROTATION_COMMAND} (default) '
                        f'or as JointState on {contract.JOINT_COMMANDS}')
    o = p.add_argument_group('output')
    o.add_argument('--output', '-o', default=None, metavar='DIR',
                   help='output folder, must not exist (default runs/<YYYYmmdd-HHMMSS>)')
    o.add_argument('--no-analyze', dest='analyze', action='store_false',
                   help='record only; run "analyze <output>/bag" later')
    o.add_argument('--progress', choices=('auto', 'bar', 'lines', 'off'), default='auto',
                   help='progress display on stderr (default: a bar on a terminal, else lines)')
    s = p.add_argument_group('system')
    s.add_argument('--config', default=None, metavar='YAML',
                   help='parameter file for the nodes and the analysis (default config/rig.yaml)')
    s.add_argument('--no-bringup', dest='bringup', action='store_false',
                   help='do not start the model node and rig driver: use the running ones '
                        '(real rig, ros2 launch); the recorder is still started')
    s.add_argument('--plant-param', action='append', default=[], metavar='NAME=VALUE',
                   help='simulated rig parameter (plant.NAME), repeatable, e.g. '
                        'hysteresis_width=0, friction_noise=0, seed=3, shear_modulus_scale=0.9')
    s.add_argument('--publish-rate', type=float, default=DEFAULT_PUBLISH_RATE, metavar='HZ',
                   help=f'simulated rig publish rate, Hz (default {DEFAULT_PUBLISH_RATE:g})')
    s.add_argument('--on-fault', choices=('stop', 'resume'), default='stop',
                   help='when a node the runner started dies (or, with --no-bringup, the rig '
                        'goes silent): stop, keeping the bag up to the fault (default), or '
                        'restart it (wait for the rig) and resume at the step it was on')
    s.add_argument('--fault-timeout', type=float, default=60.0, metavar='S',
                   help='with --on-fault resume: how long to wait for a restarted node or a '
                        'silent rig to come back, s (default 60)')
    s.add_argument('--max-restarts', type=int, default=3, metavar='N',
                   help='with --on-fault resume: restarts per node before giving up (default 3)')
    s.add_argument('--startup-timeout', type=float, default=30.0, metavar='S',
                   help='how long to wait for the nodes and the recorder (default 30)')
    return p


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    return build_parser().parse_args(argv)


# --------------------------------------------------------------------------- processes

def _terminate_with_parent() -> None:
    """In the child, before exec: SIGTERM when the parent dies (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: children are stopped by the runner only
        pass


class Process:
    """One child node, its output in a log file."""

    def __init__(self, name: str, args: list[str], log: Path):
        self.name = name
        self.log_path = log
        self._log = open(log, 'w')
        env = dict(os.environ)  # inherited: ROS_DOMAIN_ID, PYTHONPATH, AMENT_PREFIX_PATH
        env.setdefault('PYTHONUNBUFFERED', '1')
        self.args = [sys.executable, '-m', *args]
        self._env = env
        self.restarts = 0
        self._start()

    def _start(self) -> None:
        # Its own process group: a Ctrl-C at the terminal reaches the runner only, which
        # then stops the children in order (nodes first, the recorder last). And a
        # SIGTERM when the runner dies, even by SIGKILL, so no child outlives it.
        self.proc = subprocess.Popen(self.args, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=self._env, process_group=0,
                                     preexec_fn=_terminate_with_parent)
        self._interrupted = False

    def restart(self) -> None:
        """Start the same command again (after a fault), appending to the same log."""
        self.restarts += 1
        self._log.write(f'\n--- experiment: restart {self.restarts} of {self.name} ---\n')
        self._log.flush()
        self._start()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def tail(self, lines: int = 3) -> str:
        try:
            text = self.log_path.read_text(errors='replace').strip().splitlines()
        except OSError:
            return ''
        return ' | '.join(text[-lines:])

    def interrupt(self) -> None:
        """Send SIGINT once (a second one would cut a node's own clean shutdown short)."""
        if not self._interrupted and self.proc.poll() is None:
            self._interrupted = True
            try:
                self.proc.send_signal(signal.SIGINT)
            except ProcessLookupError:
                pass

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGINT (once), wait; then SIGTERM, wait; then SIGKILL. Returns the exit status."""
        self.interrupt()
        for sig, wait in ((None, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if self.proc.poll() is not None:
                break
            if sig is not None:
                try:
                    self.proc.send_signal(sig)
                except ProcessLookupError:
                    break
            try:
                self.proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        self._log.close()
        return self.proc.returncode


# --------------------------------------------------------------------------- ROS side

class Runner:
    """The runner's node: command publishers, rig subscriptions, settle detection."""

    def __init__(self, command_topic: str):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64

        self.rclpy = rclpy
        self.JointState, self.Float64 = JointState, Float64
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('ctr_experiment', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.command_topic = command_topic
        if command_topic == contract.JOINT_COMMANDS:
            self.pub_rotation = self.node.create_publisher(JointState, contract.JOINT_COMMANDS,
                                                           contract.COMMAND_QOS)
        else:
            self.pub_rotation = self.node.create_publisher(Float64, contract.ROTATION_COMMAND,
                                                           contract.COMMAND_QOS)
        self.pub_translation = self.node.create_publisher(Float64, contract.TRANSLATION_COMMAND,
                                                          contract.COMMAND_QOS)
        self.node.create_subscription(JointState, contract.RIG_JOINT_STATES, self._on_joints,
                                      contract.STATE_QOS)
        self.node.create_subscription(Float64, contract.RIG_DISK_READING, self._on_disk,
                                      contract.STATE_QOS)
        self.seq = 0
        self.joints: list[tuple[int, float, float, float, float]] = []  # seq, rot, vrot, tr, vtr
        self.disk: list[tuple[int, float]] = []
        self.translation = 0.0

    # -- callbacks: keep only what settle detection needs
    def _on_joints(self, msg) -> None:
        self.seq += 1
        names = list(msg.name)

        def get(seq, name):
            if name in names:
                i = names.index(name)
                if i < len(seq):
                    return float(seq[i])
            return math.nan
        self.joints.append((self.seq, get(msg.position, contract.INNER_ROTATION),
                            get(msg.velocity, contract.INNER_ROTATION),
                            get(msg.position, contract.INNER_TRANSLATION),
                            get(msg.velocity, contract.INNER_TRANSLATION)))
        if len(self.joints) > 64:
            del self.joints[:32]

    def _on_disk(self, msg) -> None:
        self.seq += 1
        self.disk.append((self.seq, float(msg.data)))
        if len(self.disk) > 64:
            del self.disk[:32]

    def spin(self, timeout: float = 0.005) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    # -- commands, exactly as `ros2 topic pub` sends them
    def command_rotation(self, rotation: float) -> int:
        if self.command_topic == contract.JOINT_COMMANDS:
            msg = self.JointState()
            msg.header.stamp = self.node.get_clock().now().to_msg()
            msg.name = [contract.INNER_ROTATION, contract.INNER_TRANSLATION]
            msg.position = [float(rotation), float(self.translation)]
        else:
            msg = self.Float64(data=float(rotation))
        mark = self.seq
        self.pub_rotation.publish(msg)
        return mark

    def command_translation(self, translation: float) -> int:
        self.translation = float(translation)
        mark = self.seq
        self.pub_translation.publish(self.Float64(data=float(translation)))
        return mark

    # -- settle detection
    def settled(self, mark: int, rotation: float | None, translation: float | None,
                samples: int, rot_tol: float = 0.5 * DEGREE + 1e-9,
                tr_tol: float = 5e-5) -> bool:
        """Whether, since the message count ``mark``, the rig showed the targets at rest and
        the disk then read the same ``samples`` times in a row."""
        at_rest_seq = None
        previous = None
        for seq, rot, vrot, tr, vtr in self.joints:
            if seq <= mark:
                previous = (rot, tr)
                continue
            ok = True
            if rotation is not None:
                ok &= abs(rot - rotation) <= rot_tol
                # velocity: the mean speed over the rig's last step; a rig that publishes
                # none is at rest when the position repeats
                ok &= (abs(vrot) <= 1e-9) if math.isfinite(vrot) else (previous is not None
                                                                       and previous[0] == rot)
            if translation is not None:
                ok &= abs(tr - translation) <= tr_tol
                ok &= (abs(vtr) <= 1e-12) if math.isfinite(vtr) else (previous is not None
                                                                       and previous[1] == tr)
            previous = (rot, tr)
            if ok:
                at_rest_seq = seq
                break
        if at_rest_seq is None:
            return False
        recent = [(s, v) for s, v in self.disk if s > mark]
        if len(recent) < samples:
            return False
        last = recent[-samples:]
        return last[-1][0] > at_rest_seq and all(v == last[-1][1] for _, v in last)

    def heard_from_rig(self, mark: int) -> bool:
        return bool(self.joints) and self.joints[-1][0] > mark

    def subscribers(self, topic: str) -> set[str]:
        return {info.node_name for info in self.node.get_subscriptions_info_by_topic(topic)}

    def publishers(self, topic: str) -> set[str]:
        return {info.node_name for info in self.node.get_publishers_info_by_topic(topic)}

    def close(self) -> None:
        try:
            self.executor.shutdown(timeout_sec=1.0)
            self.node.destroy_node()
        finally:
            self.rclpy.try_shutdown(context=self.context)


# --------------------------------------------------------------------------- the run

@dataclass
class RunRecord:
    """What experiment.json holds."""

    command: list[str]
    protocol: dict
    options: dict
    plant_overrides: dict = field(default_factory=dict)
    started_at: str = ''
    startup_s: float | None = None
    protocol_s: float | None = None
    teardown_s: float | None = None
    steps_done: int = 0
    unsettled_steps: list[int] = field(default_factory=list)
    mean_step_ms: float | None = None
    interrupted: bool = False
    faults: list[dict] = field(default_factory=list)
    processes: dict = field(default_factory=dict)


def _new_output(requested: str | None) -> Path:
    if requested is not None:
        out = Path(requested)
        if out.exists():
            raise UsageError(f'output folder {out} already exists; choose another')
        try:
            out.mkdir(parents=True)
        except FileExistsError:
            raise UsageError(f'output folder {out} already exists; choose another') from None
        except OSError as exc:
            raise UsageError(f'--output: cannot create {out}: {exc.strerror or exc}') from None
        return out
    base = Path('runs') / datetime.now().strftime('%Y%m%d-%H%M%S')
    for k in range(1, 100):
        out = base if k == 1 else base.with_name(f'{base.name}-{k}')
        try:
            out.mkdir(parents=True)
            return out
        except FileExistsError:
            continue
        except OSError as exc:
            raise UsageError(f'cannot create {out}: {exc.strerror or exc}') from None
    raise UsageError(f'cannot find a free output folder next to {base}')


def _wait(runner: Runner, predicate, timeout: float, procs: list[Process], stop) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if stop():
            raise Interrupted()
        for p in procs:
            if not p.alive():
                raise SystemError_(f'{p.name} exited with status {p.proc.returncode} during '
                                   f'start-up: {p.tail() or "(no output)"} (log: {p.log_path})')
        runner.spin(0.01)
        if predicate():
            return True
    return bool(predicate())


def _wait_ready(runner: Runner, bringup: bool, timeout: float, procs, stop) -> list[str]:
    """Wait until the nodes and the recorder are connected; returns warnings."""
    command_topics = [runner.command_topic, contract.TRANSLATION_COMMAND]

    def nodes_ready() -> bool:
        for topic in command_topics:
            subs = runner.subscribers(topic)
            if bringup and not {MODEL_NODE, RIG_NODE} <= subs:
                return False
            if not subs - {RECORDER_NODE}:
                return False
        return runner.heard_from_rig(0)

    if not _wait(runner, nodes_ready, timeout, procs, stop):
        heard = 'no rig joint states' if not runner.heard_from_rig(0) else 'no subscriber'
        raise SystemError_(f'the system did not come up within {timeout:g} s ({heard} on '
                           f'{contract.RIG_JOINT_STATES} / {runner.command_topic}); '
                           'is the rig driver running in this ROS_DOMAIN_ID?')
    warnings = []
    required = command_topics + [contract.RIG_JOINT_STATES, contract.RIG_DISK_READING]
    if bringup or runner.publishers(contract.MODEL_DISTAL_TWIST):
        required += [contract.MODEL_DISTAL_TWIST, contract.MODEL_JOINT_STATES]
    else:
        warnings.append(f'no model node publishes {contract.MODEL_DISTAL_TWIST}: the analysis '
                        'will use the mechanics core for the predictions')
    wanted = list(required)

    def recorder_ready() -> bool:
        # also every other contract topic that has a publisher by now (the recorder takes
        # them all), so the bag is complete from the first command on
        for row in contract.TOPICS:
            if row.name not in wanted and runner.publishers(row.name) - {'ctr_experiment'}:
                wanted.append(row.name)
        return all(RECORDER_NODE in runner.subscribers(t) for t in wanted)

    if not _wait(runner, recorder_ready, timeout, procs, stop):
        missing = [t for t in wanted if RECORDER_NODE not in runner.subscribers(t)]
        text = f'the recorder did not subscribe to {", ".join(missing)} within {timeout:g} s'
        if any(t in required for t in missing):
            raise SystemError_(text)
        warnings.append(text + f' (see {RECORDER_NODE}\'s log); recording the rest')
    # the recorder's subscriptions are in the graph; give discovery two rig samples to
    # match them with the publishers before the first command
    mark = runner.seq
    _wait(runner, lambda: sum(1 for j in runner.joints if j[0] > mark) >= 2, 2.0, procs, stop)
    return warnings


def _bringup(out: Path, config: Path, ns, overrides: dict) -> list[Process]:
    logs = out / 'logs'
    logs.mkdir()
    procs = []
    if ns.bringup:
        procs.append(Process('model node', ['ctr_model.model_node', '--ros-args',
                                            '--params-file', str(config)],
                             logs / 'model_node.log'))
        rig_args = ['ctr_rig_driver.rig_driver', '--ros-args', '--params-file', str(config),
                    '-p', f'publish_rate:={_ros_value(float(ns.publish_rate))}']
        for name, value in overrides.items():
            rig_args += ['-p', f'plant.{name}:={_ros_value(value)}']
        procs.append(Process('rig driver', rig_args, logs / 'rig_driver.log'))
    procs.append(Process('recorder', ['ctr_rig_driver.recorder', '--ros-args',
                                      '-p', f'output:={out / "bag"}'], logs / 'recorder.log'))
    return procs


def _teardown(procs: list[Process]) -> dict:
    """Nodes first (so the recorder drains quickly once they are quiet), recorder last."""
    status = {}
    nodes = [p for p in procs if p.name != 'recorder']
    for p in nodes:
        p.interrupt()
    for p in nodes:
        status[p.name] = p.stop(timeout=10.0)
    for p in procs:
        if p.name == 'recorder':
            status[p.name] = p.stop(timeout=20.0)
    return status


def run(ns: argparse.Namespace, stop=lambda: False, result: dict | None = None) -> int:
    """The whole experiment; returns the exit status. ``result`` (if given) receives
    ``output`` (the run folder), ``record`` (RunRecord) and ``summary`` (the analysis)."""
    result = result if result is not None else {}
    from . import analyze

    protocol = Protocol(step_deg=ns.step, start_deg=ns.range[0], end_deg=ns.range[1],
                        repetitions=ns.repetitions, translation=ns.translation, dwell=ns.dwell)
    if ns.settle_timeout <= 0 or ns.settle_samples < 1 or ns.startup_timeout <= 0:
        raise UsageError('--settle-timeout, --startup-timeout: must be > 0 s; '
                         '--settle-samples: at least 1')
    if not (1.0 <= ns.publish_rate <= 1000.0):
        raise UsageError(f'--publish-rate: must be in [1, 1000] Hz, got {ns.publish_rate}')
    if ns.plant_param and not ns.bringup:
        raise UsageError('--plant-param: only for the simulated rig the runner brings up '
                         '(not with --no-bringup)')
    overrides = {**FAST_PLANT, **plant_overrides(ns.plant_param)} if ns.bringup else {}
    config = Path(ns.config) if ns.config else analyze.default_config()
    if not config.is_file():
        raise UsageError(f'--config: no such file {config}')
    out = _new_output(ns.output)
    result['output'] = out
    command_topic = (contract.JOINT_COMMANDS if ns.command_topic == 'joint_commands'
                     else contract.ROTATION_COMMAND)
    record = RunRecord(command=sys.argv[:], protocol=asdict(protocol),
                       options={k: v for k, v in vars(ns).items()
                                if k not in ('plant_param',)},
                       plant_overrides=overrides,
                       started_at=datetime.now().isoformat(timespec='seconds'))
    print(f'experiment: output in {out}', flush=True)
    steps = protocol.steps()
    procs: list[Process] = []
    runner = None
    status = 0
    progress = None
    t_start = time.monotonic()
    try:
        procs = _bringup(out, config, ns, overrides)
        runner = Runner(command_topic)
        for warning in _wait_ready(runner, ns.bringup, ns.startup_timeout, procs, stop):
            print(f'experiment: warning: {warning}', file=sys.stderr, flush=True)

        def reach_translation() -> None:
            # the ball screw is slow: a generous timeout
            mark = runner.command_translation(protocol.translation)
            if not _wait(runner, lambda: runner.settled(mark, None, protocol.translation,
                                                        ns.settle_samples),
                         max(60.0, ns.settle_timeout), procs, stop):
                raise SystemError_(f'the rig did not reach translation {protocol.translation} m')

        def fault(step: int, rotation: float, what: str, process: Process | None) -> None:
            """Report a fault in words; stop (raise), or with --on-fault resume bring the rig
            back and return, so that the step is commanded again."""
            where = f'at step {step + 1} of {len(steps)} (input {math.degrees(rotation):.0f} deg)'
            entry = {'step': step, 'input_deg': math.degrees(rotation), 'what': what,
                     'process': process.name if process else None,
                     'time_s': round(time.monotonic() - t_start, 3)}
            record.faults.append(entry)
            resumable = (ns.on_fault == 'resume' and
                         (process is None or (process.name != 'recorder'
                                              and process.restarts < ns.max_restarts)))
            if not resumable:
                entry['action'] = 'stopped'
                why = '' if ns.on_fault == 'stop' else (
                    ' (the recorder cannot be resumed into the same bag)'
                    if process is not None and process.name == 'recorder'
                    else f' ({ns.max_restarts} restarts already)')
                raise SystemError_(f'{what} {where}; stopping{why}: the bag holds everything '
                                   'up to the fault')
            if progress is not None:
                progress.clear()
            mark = runner.seq
            if process is not None:
                print(f'experiment: fault: {what} {where}; restarting it and resuming at '
                      f'that step (--on-fault resume)', file=sys.stderr, flush=True)
                process.restart()
                name = MODEL_NODE if process.name == 'model node' else RIG_NODE

                def back() -> bool:
                    subscribed = name in runner.subscribers(runner.command_topic)
                    return subscribed and (name != RIG_NODE or runner.heard_from_rig(mark))
            else:
                print(f'experiment: fault: {what} {where}; waiting up to {ns.fault_timeout:g} s '
                      'for the rig to come back (--on-fault resume)', file=sys.stderr, flush=True)

                def back() -> bool:
                    return runner.heard_from_rig(mark)
            if not _wait(runner, back, ns.fault_timeout, procs, stop):
                entry['action'] = 'stopped'
                raise SystemError_(f'{what} {where}; it did not come back within '
                                   f'{ns.fault_timeout:g} s; stopping: the bag holds everything '
                                   'up to the fault')
            entry['action'] = 'resumed'
            entry['resumed_after_s'] = round(time.monotonic() - t_start - entry['time_s'], 3)
            reach_translation()
            print(f'experiment: resumed at step {step + 1} after {entry["resumed_after_s"]:.1f} s '
                  '(a restarted rig starts with fresh hysteresis)', file=sys.stderr, flush=True)

        def dead_process() -> Process | None:
            return next((p for p in procs if not p.alive()), None)

        def process_fault(step: int, rotation: float) -> bool:
            dead = dead_process()
            if dead is None:
                return False
            fault(step, rotation, f'{dead.name} exited with status {dead.proc.returncode}: '
                  f'{dead.tail() or "(no output)"} (log: {dead.log_path})', dead)
            return True

        reach_translation()
        progress = Progress(len(steps), protocol.repetitions, mode=ns.progress)
        started = time.monotonic()
        record.startup_s = started - t_start
        silent = 0
        i = 0
        while i < len(steps):
            rep, rotation, direction = steps[i]
            if stop():
                raise Interrupted()
            if process_fault(i, rotation):
                continue                                 # resumed: this step again
            mark = runner.command_rotation(rotation)
            deadline = time.monotonic() + ns.settle_timeout
            ok = False
            while time.monotonic() < deadline:
                runner.spin(0.005)
                if runner.settled(mark, rotation, None, ns.settle_samples):
                    ok = True
                    break
                if stop():
                    raise Interrupted()
            if not ok:
                if process_fault(i, rotation):
                    continue
                silent = 0 if runner.heard_from_rig(mark) else silent + 1
                if silent >= 3:
                    silent = 0
                    fault(i, rotation, f'no rig joint states on {contract.RIG_JOINT_STATES} '
                          f'for {3 * ns.settle_timeout:g} s', None)
                    continue
                record.unsettled_steps.append(i)
            if protocol.dwell > 0:
                end = time.monotonic() + protocol.dwell
                while time.monotonic() < end:
                    runner.spin(min(0.01, max(end - time.monotonic(), 0.0)))
            record.steps_done = i + 1
            progress.update(i + 1, rep, f'input {math.degrees(rotation):5.0f} deg '
                                        f'{"fwd" if direction > 0 else "rev"}')
            i += 1
        record.protocol_s = time.monotonic() - started
        record.mean_step_ms = 1e3 * record.protocol_s / max(len(steps), 1)
        progress.close()
        progress = None
        print(f'experiment: {len(steps)} steps in {record.protocol_s:.1f} s '
              f'({record.mean_step_ms:.1f} ms per step), {len(record.unsettled_steps)} not '
              f'settled within {ns.settle_timeout:g} s', flush=True)
    except Interrupted:
        record.interrupted = True
        status = EXIT_INTERRUPTED
    except SystemError_ as exc:
        print(f'experiment: {exc}', file=sys.stderr, flush=True)
        status = EXIT_FAILED
    finally:
        if progress is not None:
            progress.close()
        if runner is not None:
            runner.close()
        t_down = time.monotonic()
        record.processes = _teardown(procs)
        record.teardown_s = time.monotonic() - t_down
        (out / 'experiment.json').write_text(json.dumps(record.__dict__, indent=2,
                                                        default=str) + '\n')
    bag = out / 'bag'
    result['record'] = record
    if status == EXIT_INTERRUPTED:
        print(f'experiment: interrupted after {record.steps_done} steps; everything stopped, '
              f'the bag is closed: {bag} (analyze it with: analyze {bag})', file=sys.stderr)
        return status
    if status:
        return status
    if record.processes.get('recorder') not in (0, None):
        print(f'experiment: the recorder exited with status {record.processes["recorder"]} '
              f'(log: {out / "logs" / "recorder.log"})', file=sys.stderr)
        return EXIT_FAILED
    print(f'experiment: recorded {bag}', flush=True)
    if ns.analyze:
        try:
            summary = analyze.analyze(bag, out, config)
        except analyze.AnalysisError as exc:
            print(f'experiment: analysis failed: {exc}', file=sys.stderr)
            return EXIT_FAILED
        result['summary'] = summary
        print(analyze.headline(summary), flush=True)
        print(f'experiment: wrote {", ".join(summary["outputs"].values())} to {out}', flush=True)
    return 0


class _Stop:
    def __init__(self):
        self.count = 0

    def __call__(self, signum=None, frame=None):
        self.count += 1
        if self.count > 2:  # a third Ctrl-C: the user insists
            raise KeyboardInterrupt

    def __bool__(self):
        return self.count > 0


def main(argv: list[str] | None = None, result: dict | None = None) -> int:
    ns = parse_args(argv)
    stop = _Stop()
    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return run(ns, stop=lambda: bool(stop), result=result)
    except UsageError as exc:
        print(f'experiment: {exc}', file=sys.stderr)
        return EXIT_USAGE
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


if __name__ == '__main__':
    sys.exit(main())
