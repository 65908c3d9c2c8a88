"""The hand-operated rig: ``experiment --manual`` runs a protocol with a person in the loop.

The paper's rig has no encoder and no bus: an indexer read on a 1 deg scale and a
graduated disk read by eye. Here the runner starts the model node and the recorder (no
simulated rig), and at each step tells the person what to set ("set the indexer to 53
deg, turning forward") and reads the disk reading they type. It publishes the command as
the runner does for any rig, and the rig's state on the rig's own topics: a joint state
at rest (velocity 0) at the commanded input, the reading on ``RIG_DISK_READING`` and
``RIG_DISK_READING_STAMPED`` with the joint state's stamp. The bag is then what a rig
driver would have left, so ``analyze`` and ``calibrate`` work on it unchanged.

Typed lines (one per line; on a terminal with a prompt, otherwise none, so a script can
feed them):

* a reading in degrees, 0 to 360 as printed on the disk. It is unwrapped to the value
  nearest the previous reading moved by the input's change (the first reading: nearest
  the first input), so 355 then 3 reads 363.
* ``u``: read the step just read again (while the next one is asked for). The new
  reading is published after the old one, at the same input and before any sample of
  the next step, so the analysis's rule (the last reading at rest on a step's input in
  one run of such samples) takes it; a step further back would fall after the next
  step's sample, which is why only the step just read can be read again.
* ``q`` (or the end of the input, or SIGINT): stop; everything is taken down and the bag
  is kept (exit status 130, as an interrupted run).

Once every step is read, one last question: Enter (``q``, the end of the input)
finishes, ``u`` reads the last step again.

Anything else is refused with one line and asked again. The parsing, the unwrapping and
the order of the questions are pure Python (``manual_session``); :class:`ManualRig` and
:class:`ManualRun` are the publishing side.
"""
from __future__ import annotations

import argparse
from collections import deque
import math
import os
import sys
import time

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ctr_model.mechanics import TubeError
from ctr_model.params import default_params_file, load_tube_set
from ctr_msgs_py import contract, convert

from ..rig import DEGREE
from .errors import Interrupted, SystemFault, UsageError
from .manual_session import POLL_S, LineReader, ManualSession, Reading, Refused, Stop
from .processes import bring_up
from .rig_link import RigLink, unmatched_line
from .run import ExperimentRun

__all__ = ['ManualRig', 'ManualRun', 'check_options']

PREDICTION_TIMEOUT_S = 5.0   # the model node answers a command within this

class ManualRig:
    """The rig's topics for a hand-operated rig, on the runner's node: each reading as the
    rig driver publishes a sample (joint state at rest, disk reading, stamped reading with
    the joint state's stamp). Also watches the model's predictions (``MODEL_JOINT_STATES``).
    """

    def __init__(self, node):
        self.clock = node.get_clock()
        self.joints = node.create_publisher(JointState, contract.RIG_JOINT_STATES,
                                            contract.STATE_QOS)
        self.disk = node.create_publisher(Float64, contract.RIG_DISK_READING, contract.STATE_QOS)
        self.stamped = node.create_publisher(JointState, contract.RIG_DISK_READING_STAMPED,
                                             contract.STATE_QOS)
        self.predictions: deque[tuple[int, float, float]] = deque(maxlen=64)
        self._seq = 0
        node.create_subscription(JointState, contract.MODEL_JOINT_STATES, self._on_prediction,
                                 contract.PREDICTION_QOS)

    @property
    def publishers(self) -> list:
        return [self.joints, self.disk, self.stamped]

    def _on_prediction(self, msg) -> None:
        self._seq += 1
        values = dict(zip(msg.name, msg.position))
        self.predictions.append((self._seq, float(values.get(contract.INNER_ROTATION, math.nan)),
                                 float(values.get(contract.INNER_TRANSLATION, math.nan))))

    @property
    def mark(self) -> int:
        return self._seq

    def predicted(self, mark: int, rotation: float | None, translation: float | None) -> bool:
        """Whether a prediction for these joint values arrived after ``mark``."""
        return any(seq > mark and (rotation is None or abs(rot - rotation) <= 1e-9)
                   and (translation is None or abs(tr - translation) <= 1e-12)
                   for seq, rot, tr in self.predictions)

    def publish_reading(self, rotation: float, translation: float, reading: float) -> None:
        """One rig sample: at rest at ``rotation`` rad, ``translation`` m; disk ``reading`` rad."""
        sec, nanosec = self.clock.now().seconds_nanoseconds()
        self.joints.publish(convert.encode_joint_state(
            sec, nanosec, contract.JOINT_NAMES, (rotation, translation), (0.0, 0.0)))
        self.disk.publish(convert.encode_float64(reading))
        self.stamped.publish(convert.encode_joint_state(
            sec, nanosec, (contract.DISK_READING_JOINT,), (reading,)))


def check_options(ns: argparse.Namespace) -> None:
    """UsageError (one line) for options a hand-operated rig cannot take."""
    if ns.plant_param:
        raise UsageError('--plant-param: only for the simulated rig, not with --manual')
    if not ns.bringup:
        raise UsageError('--no-bringup: not with --manual (the runner starts the model node '
                         'and the recorder; the person is the rig)')
    if ns.on_fault != 'stop':
        raise UsageError('--on-fault resume: not with --manual (a node that exits stops the '
                         'run; the bag keeps the readings taken)')
    try:
        config = ns.config or default_params_file()
        if os.path.isfile(config):  # a missing file is the runner's to refuse
            load_tube_set(config).check_translation(ns.translation)
    except TubeError as exc:
        raise UsageError(f'--{exc}' if exc.parameter == 'translation'
                         else f'--config: {exc}') from None
    except ValueError as exc:
        raise UsageError(f'--config: {exc}') from None


class ManualRun(ExperimentRun):
    """One run with a person at the rig: the model node and the recorder as processes, the
    questions on the terminal (or lines from a pipe), the answers on the rig's topics.
    """

    def __init__(self, ns: argparse.Namespace, protocol, config, out, overrides, record, stop,
                 model_config=None, *, stdin_fd: int | None = None, load=None):
        super().__init__(ns, protocol, config, out, {}, record, stop, model_config, load)
        record.plant_overrides = {}
        self.session = ManualSession(self.steps)
        fd = sys.stdin.fileno() if stdin_fd is None else stdin_fd
        self.terminal = os.isatty(fd)
        self.lines = LineReader(fd)
        self.rig: ManualRig | None = None
        self._warned = False

    # -- bring-up -----------------------------------------------------------------------
    def bring_up(self) -> list[str]:
        ns = self.ns
        self.procs = bring_up(self.out, self.config, True, ns.publish_rate, {},
                              self.model_config, rig_driver=False,
                              gravity=self.load.gravity if self.load else None)
        self.link = RigLink(self.command_topic)
        if self.loaded:
            self.link.enable_load()
        self.rig = ManualRig(self.link.node)
        self._wait_connected(ns.startup_timeout)
        warnings = self.apply_load('start of the run')
        self.reach_translation()
        self.record.startup_s = time.monotonic() - self.started
        return warnings

    def _own_publishers(self) -> list:
        wrench = [self.link.pub_wrench] if self.loaded else []
        return [self.link.pub_rotation, self.link.pub_translation, *wrench, *self.rig.publishers]

    def _wait_connected(self, timeout: float) -> None:
        """Until the model node takes the commands and the recorder every topic there is, and
        DDS has matched our publishers with all their subscribers.
        """
        link = self.link
        commands = [link.command_topic, contract.TRANSLATION_COMMAND]
        if self.loaded:
            commands.append(contract.TIP_WRENCH)
        ours = [*commands, contract.RIG_JOINT_STATES, contract.RIG_DISK_READING,
                contract.RIG_DISK_READING_STAMPED]
        missing: list[str] = []

        def ready() -> bool:
            missing[:] = [f'the model node on {t}' for t in commands
                          if contract.MODEL_NODE not in link.subscribers(t)]
            wanted = ours + [row.name for row in contract.TOPICS if row.name not in ours
                             and link.publishers(row.name) - {contract.EXPERIMENT_NODE}]
            missing.extend(f'the recorder on {t}' for t in wanted
                           if contract.RECORDER_NODE not in link.subscribers(t))
            if missing:
                return False
            node = link.node
            return all(p.get_subscription_count()
                       >= len(node.get_subscriptions_info_by_topic(p.topic_name))
                       for p in self._own_publishers())

        if not self.wait(ready, timeout):
            raise SystemFault(f'the system did not come up within {timeout:g} s (waiting for '
                              f'{", ".join(missing) or "DDS to match the publishers"})')
        # and the recorder has matched every publisher of what it records (the model
        # node's too), as it counts them itself
        recorded = [row.name for row in contract.TOPICS
                    if contract.RECORDER_NODE in link.subscribers(row.name)]
        unmatched = link.recorder_unmatched(recorded, self.wait, timeout)
        if unmatched:
            raise SystemFault(unmatched_line(unmatched, timeout))

    def reach_translation(self) -> None:
        """Command the protocol's translation (the person sets it before the first step)."""
        translation = self.protocol.translation
        mark = self.rig.mark
        self.link.command_translation(translation)
        self._answered(mark, None, translation)

    def _answered(self, mark: int, rotation: float | None, translation: float | None) -> None:
        """After a command: wait for the model's prediction, so the bag holds command,
        prediction and reading in that order (rmw_fastrtps publishes synchronously: what
        was published before has left for the recorder as well).
        """
        if not self._wait(lambda: self.rig.predicted(mark, rotation, translation),
                          PREDICTION_TIMEOUT_S) and not self._warned:
            self._warned = True
            self._say(f'warning: no prediction from the model node within '
                      f'{PREDICTION_TIMEOUT_S:g} s (see {self.out / "logs" / "model_node.log"}); '
                      'the analysis will use the mechanics core where the bag has none')

    # -- waiting ------------------------------------------------------------------------
    def _check(self) -> None:
        """Interrupted on a stop request; SystemFault when a child has exited."""
        if self.stop():
            raise Interrupted()
        for p in self.procs:
            if not p.alive():
                raise SystemFault(f'{p.name} exited with status {p.proc.returncode}: '
                                  f'{p.tail() or "(no output)"} (log: {p.log_path}); the '
                                  'readings taken are in the bag')

    def _wait(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self._check()
            self.link.spin(0.005)
            if predicate():
                return True
        return bool(predicate())

    def _read_line(self) -> str | None:
        """The next typed line (the prompt first, on a terminal); None at the end of input."""
        if self.terminal:
            self._say(self.session.prompt(), end='', prefix='')
        while True:
            self._check()
            try:
                line = self.lines.read(POLL_S)
            except EOFError:
                if self.terminal:
                    self._say('', prefix='')
                return None
            if line is not None:
                return line
            self.link.spin(0.0)

    def _say(self, text: str, end: str = '\n', prefix: str = 'experiment: ') -> None:
        sys.stderr.write(prefix + text + end)
        sys.stderr.flush()

    # -- the protocol -------------------------------------------------------------------
    def _introduce(self) -> None:
        n, reps = len(self.steps), self.protocol.repetitions
        self._say(f'the hand-operated rig: {n} steps ({reps} repetition{"s" if reps != 1 else ""}). '
                  'At each step set the indexer as told, coming to the mark in the direction '
                  'given without going past it, then type the disk reading in degrees as '
                  'printed on the disk and press Enter. u: read the previous step again; '
                  'q: stop (the bag is kept).')
        self._say(f"the inner tube's translation is {self.protocol.translation * 1e3:g} mm "
                  'throughout: set it before the first step.')

    def run_protocol(self) -> None:
        session = self.session
        steps = self.steps
        translation = self.protocol.translation
        started = time.monotonic()
        commanded = -1
        if self.terminal:
            self._introduce()
        while not session.finished:
            step = session.asked
            if not session.again and commanded < step < len(steps):
                rotation = steps[step][1]
                mark = self.rig.mark
                self.link.command_rotation(rotation)
                self._answered(mark, rotation, None)
                commanded = step
            line = self._read_line()
            if line is None:
                if session.last_question:
                    break
                self._stop(f'the input ended at {session.label()}')
            try:
                answer = session.take(line)
            except Refused as exc:
                self._say(str(exc))
                continue
            if isinstance(answer, Stop):
                self._stop(f'stopped (q) at {session.label()}')
            if isinstance(answer, Reading):
                self.rig.publish_reading(steps[answer.step][1], translation,
                                         answer.reading_deg * DEGREE)
                self.record.steps_done = session.position
        self.record.protocol_s = time.monotonic() - started
        self.record.mean_step_ms = 1e3 * self.record.protocol_s / max(len(steps), 1)

    def _stop(self, why: str) -> None:
        self.record.steps_done = self.session.position
        self._say(f'{why}; {self.session.position} of {len(self.steps)} steps read')
        raise Interrupted()
