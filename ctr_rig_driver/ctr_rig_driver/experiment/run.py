"""One experiment run: bring-up, the protocol step by step, faults, the run record.

:class:`ExperimentRun` holds a run's state; :meth:`ExperimentRun.step` commands one input
and waits until the rig has settled on it, and says how that went (:class:`StepOutcome`).
A fault (a node the runner started died, or the rig went silent) goes to the fault policy
(``faults``), which decides whether the run stops or brings the rig back and repeats the
step. ``record.RunRecord`` is what ``experiment.json`` holds.

History: the rig's hysteresis and the model node's predicted reading both remember the
input path, so they must start together. At the start of a run the runner resets the rig
(``~/reset``: rotation 0, hysteresis relaxed) and then the model's history
(``~/reset_history``, relaxed at the model's current input, which it first brings to the
rig's). It keeps the path since then by its dominant turning points
(``history.InputPath``). After a fault: a restarted model node is reset at the same start
and the turning points are commanded again, the rig settling on each (the model rebuilds
its history exactly; the rig, walking back through reversals it already had, returns to
the state it was in); a restarted rig driver (fresh hysteresis) is reset, and the model's
history with it, at the rig's input. Either way the extra commands are in the bag, as
ordinary steps. A node without the service is warned about once.

A step is done when the rig has settled on it and, while a model node answers, the model
has predicted for it: a model node kept busy would supersede commands (and leave steps
without a prediction in the bag). A model node that has not answered two steps in a row
within MODEL_GRACE is no longer waited for, until it answers again.
"""
from __future__ import annotations

import argparse
import enum
import math
from pathlib import Path
import sys
import time
from typing import Callable

from ctr_msgs_py import contract

from ..analysis import report
from ..analysis.statistics import recording_total
from ..bag import read as bag_read
from .errors import Interrupted, SystemFault
from .faults import Fault, FaultPolicy
from .input_path import InputPath
from .load import TipLoad, check_driven
from .processes import Process, bring_up, take_down
from .progress import Progress
from .protocol import Protocol
from .record import RunRecord
from .resets import HistoryResets
from .rig_link import RigLink, unmatched_line

__all__ = ['StepOutcome', 'ExperimentRun', 'FAST_PLANT',
           'DEFAULT_PUBLISH_RATE']

# Simulated-rig settings the bring-up uses unless --plant-param says otherwise (speed only:
# the plant's readings do not depend on the rate).
FAST_PLANT = {'rotation_rate': 20.0}
DEFAULT_PUBLISH_RATE = 500.0
SILENT_STEPS = 3   # unsettled steps in a row without a rig sample: the rig has gone silent
MODEL_GRACE = 2.0      # s: how long a settled step waits for the model node's answer


class StepOutcome(enum.Enum):
    SETTLED = 'settled'        # the rig settled on the input
    UNSETTLED = 'unsettled'    # not within --settle-timeout; the protocol goes on
    REPEAT = 'repeat'          # a fault was resumed from: command this step again


class ExperimentRun:
    """The state of one run: processes, the link to the rig, the record, the fault policy.

    ``stop()`` is polled everywhere the run waits; once true the run raises Interrupted.
    """

    def __init__(self, ns: argparse.Namespace, protocol: Protocol, config: Path, out: Path,
                 overrides: dict, record: RunRecord, stop: Callable[[], bool],
                 model_config: Path | None = None, load: TipLoad | None = None):
        self.ns = ns
        self.load = load
        self.protocol = protocol
        self.steps = protocol.steps()
        self.config = config
        self.model_config = model_config
        self.path = InputPath(0.0)
        self._warned: set[str] = set()
        self._matched = (0, 0)   # command subscriptions matched once the system was up
        self._model_misses = 0   # steps in a row the model node did not answer
        self.out = out
        self.overrides = overrides
        self.record = record
        self.stop = stop
        self.policy = FaultPolicy(ns.on_fault, ns.max_restarts, ns.fault_timeout)
        self.command_topic = (contract.JOINT_COMMANDS if ns.command_topic == 'joint_commands'
                              else contract.ROTATION_COMMAND)
        self.procs: list[Process] = []
        self.link: RigLink | None = None
        self.progress: Progress | None = None
        self.started = time.monotonic()
        self._silent = 0

    # -- waiting ------------------------------------------------------------------------
    def wait(self, predicate, timeout: float) -> bool:
        """Spin until ``predicate()``, at most ``timeout`` s; a child that dies is a
        SystemFault, a stop request Interrupted.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.stop():
                raise Interrupted()
            for p in self.procs:
                if not p.alive():
                    raise SystemFault(f'{p.name} exited with status {p.proc.returncode} during '
                                      f'start-up: {p.tail() or "(no output)"} (log: {p.log_path})')
            self.link.spin(0.01)
            if predicate():
                return True
        return bool(predicate())

    # -- bring-up -----------------------------------------------------------------------
    def bring_up(self) -> list[str]:
        """Start the processes and wait until the nodes and the recorder are connected;
        returns warnings.
        """
        ns = self.ns
        self.procs = bring_up(self.out, self.config, ns.bringup, ns.publish_rate, self.overrides,
                              self.model_config, gravity=self.load.gravity if self.load else None)
        self.link = RigLink(self.command_topic)
        if self.loaded:
            self.link.enable_load()
        self.resets = HistoryResets(self.link, self.path, self.protocol, ns, self.record, self.wait,
                                    self._answered, self._warn_once)
        warnings = self._wait_ready(ns.bringup, ns.startup_timeout)
        if not ns.bringup:   # the joints the rig drives: the ones its joint states name
            check_driven(self.link.joint_names, f'its joint states on {contract.RIG_JOINT_STATES}')
        self._matched = self.link.matched()
        warnings += self.apply_load('start of the run')
        self.reach_translation()
        self.resets.reset_together('start of the run', 0)
        self.record.startup_s = time.monotonic() - self.started
        return warnings

    @property
    def loaded(self) -> bool:
        """Whether the run sends a tip wrench (a load with gravity alone sends none)."""
        return self.load is not None and self.load.has_wrench

    def _wait_ready(self, bringup: bool, timeout: float) -> list[str]:
        link = self.link
        command_topics = [link.command_topic, contract.TRANSLATION_COMMAND]
        if self.loaded:
            command_topics.append(contract.TIP_WRENCH)

        def nodes_ready() -> bool:
            for topic in command_topics:
                subs = link.subscribers(topic)
                if bringup and not {contract.MODEL_NODE, contract.RIG_NODE} <= subs:
                    return False
                if topic != contract.TIP_WRENCH and not subs - {contract.RECORDER_NODE}:
                    return False   # a real rig need not take the wrench: it carries the load
            return link.heard_from_rig(0)

        if not self.wait(nodes_ready, timeout):
            heard = 'no rig joint states' if not link.heard_from_rig(0) else 'no subscriber'
            raise SystemFault(f'the system did not come up within {timeout:g} s ({heard} on '
                              f'{contract.RIG_JOINT_STATES} / {link.command_topic}); '
                              'is the rig driver running in this ROS_DOMAIN_ID?')
        warnings = []
        required = command_topics + [contract.RIG_JOINT_STATES, contract.RIG_DISK_READING]
        if bringup or link.publishers(contract.MODEL_DISTAL_TWIST):
            required += [contract.MODEL_DISTAL_TWIST, contract.MODEL_JOINT_STATES]
        else:
            warnings.append(f'no model node publishes {contract.MODEL_DISTAL_TWIST}: the '
                            'analysis will use the mechanics core for the predictions')
        wanted = list(required)

        def recorder_ready() -> bool:
            # also every other contract topic that has a publisher by now (the recorder
            # takes them all), so the bag is complete from the first command on
            for row in contract.TOPICS:
                if row.name not in wanted and link.publishers(row.name) - {contract.EXPERIMENT_NODE}:
                    wanted.append(row.name)
            return all(contract.RECORDER_NODE in link.subscribers(t) for t in wanted)

        if not self.wait(recorder_ready, timeout):
            missing = [t for t in wanted if contract.RECORDER_NODE not in link.subscribers(t)]
            text = f'the recorder did not subscribe to {", ".join(missing)} within {timeout:g} s'
            if any(t in required for t in missing):
                raise SystemFault(text)
            warnings.append(text + f" (see {contract.RECORDER_NODE}'s log); recording the rest")
        # the recorder's subscriptions are in the graph; before the first command, DDS must
        # have matched them with every publisher (volatile: what is sent before is not
        # delivered to the recorder), as the recorder itself counts them
        recorded = [t for t in wanted if contract.RECORDER_NODE in link.subscribers(t)]
        unmatched = link.recorder_unmatched(recorded, self.wait, timeout)
        if unmatched:
            needed = {t: n for t, n in unmatched.items() if t in required}
            if needed:
                raise SystemFault(unmatched_line(needed, timeout))
            warnings.append(unmatched_line(unmatched, timeout) + '; recording the rest')
        return warnings

    def apply_load(self, why: str) -> list[str]:
        """A loaded run: publish its tip wrench on TIP_WRENCH and wait until the model node (its
        echo on MODEL_TIP_WRENCH, stamped as the wrench) and the simulated rig (its
        /diagnostics) have taken it, before any command; recorded in experiment.json.
        Returns warnings; SystemFault when a node that should take it does not.
        """
        if not self.loaded:
            return []
        link, ns = self.link, self.ns
        timeout = max(ns.settle_timeout, 10.0)
        warnings = []
        model = ns.bringup or bool(link.publishers(contract.MODEL_DISTAL_TWIST))
        if model and not link.publishers(contract.MODEL_TIP_WRENCH):
            raise SystemFault(f'the model node publishes no {contract.MODEL_TIP_WRENCH}: it does not '
                              f'take {contract.TIP_WRENCH} and would predict without the tip load')
        rig = contract.RIG_NODE in link.subscribers(contract.TIP_WRENCH)
        if not rig and getattr(ns, 'manual', False):
            warnings.append(f'hang the load on the tip before the first step ({self.load.describe()}): '
                            'the model node predicts under it')
        elif not rig:
            warnings.append(f'the rig does not take {contract.TIP_WRENCH}: a real rig carries the '
                            'load hung on its tip, the model node predicts under the wrench sent')
        # DDS must have matched the publisher with every subscription the graph shows
        # (volatile: what goes out before is not delivered)
        self.wait(lambda: link.pub_wrench.get_subscription_count()
                  >= len(link.node.get_subscriptions_info_by_topic(contract.TIP_WRENCH)), timeout)
        stamp = link.publish_wrench(self.load.wrench)

        def waiting() -> list[str]:
            who = []
            if model and not (link.model_wrench and link.model_wrench[0] == stamp
                              and link.model_wrench[1] == tuple(self.load.wrench)):
                who.append('the model node')
            if rig and link.rig_wrench_stamp != stamp:
                who.append('the rig driver')
            return who

        if not self.wait(lambda: not waiting(), timeout):
            raise SystemFault(f'{" and ".join(waiting())} did not take the tip wrench on '
                              f'{contract.TIP_WRENCH} within {timeout:g} s (rejected? see the logs '
                              f'in {self.out / "logs"})')
        self.record.load.setdefault('sent', []).append(
            {'why': why, 'stamp_ns': stamp, 'taken_by': [w for w, ok in (('model node', model),
                                                                         ('rig driver', rig)) if ok]})
        return warnings

    def reach_translation(self) -> None:
        """Command the protocol's translation and wait for it (the ball screw is slow), and
        for a model node's answer: sent again until one comes, as a node just (re)started
        may not have matched the command's publisher yet.
        """
        link = self.link
        translation = self.protocol.translation
        count = link.model_count   # before the command: the answer may come before the rig
        mark = link.command_translation(translation)
        if not self.wait(lambda: link.settled(mark, None, translation, self.ns.settle_samples),
                         max(60.0, self.ns.settle_timeout)):
            raise SystemFault(f'the rig did not reach translation {translation} m')
        if not (self.ns.bringup or link.publishers(contract.MODEL_JOINT_STATES)):
            return
        deadline = time.monotonic() + max(self.ns.settle_timeout, 10.0)
        while time.monotonic() < deadline:
            # an answer to this command: at its translation and stamped no earlier than it was
            # sent (the model's prediction at start, at the same translation, arriving late is
            # none; a rotation sent at once would supersede the command, its prediction lost)
            if self.wait(lambda: link.model_count > count and link.model_stamp >= link.command_stamp
                         and abs(link.model_translation - translation) <= 1e-12, 0.5):
                return
            count = link.model_count
            link.command_translation(translation)

    # -- the protocol -------------------------------------------------------------------
    def step(self, i: int) -> StepOutcome:
        """Command step ``i`` and wait until the rig has settled on it."""
        _, rotation, _ = self.steps[i]
        if self.stop():
            raise Interrupted()
        if self._dead_process_fault(i):
            return StepOutcome.REPEAT
        mark = self.link.command_rotation(rotation)
        self.path.push(rotation)
        if self._answered(mark, rotation, self.ns.settle_timeout):
            self._silent = 0
            self._dwell()
            return StepOutcome.SETTLED
        if self._dead_process_fault(i):
            return StepOutcome.REPEAT
        self._silent = 0 if self.link.heard_from_rig(mark) else self._silent + 1
        if self._silent >= SILENT_STEPS:
            self._silent = 0
            self.handle_fault(Fault(i, rotation, f'no rig joint states on '
                                    f'{contract.RIG_JOINT_STATES} for '
                                    f'{SILENT_STEPS * self.ns.settle_timeout:g} s'))
            return StepOutcome.REPEAT
        self._dwell()
        return StepOutcome.UNSETTLED

    def _answered(self, mark: int, rotation: float, timeout: float) -> bool:
        """Wait until the rig has settled on ``rotation`` (commanded at message count
        ``mark``) and the model node has answered (see the module's docstring); False when
        the rig did not settle within ``timeout`` s or a child process died.
        """
        link = self.link
        translation = self.protocol.translation
        deadline = time.monotonic() + timeout
        settled_at = None
        while time.monotonic() < deadline:
            link.spin(0.005)
            if self.stop():
                raise Interrupted()
            if not all(p.alive() for p in self.procs):
                return False
            answered = link.model_answered(rotation, translation)
            if settled_at is None and link.settled(mark, rotation, None, self.ns.settle_samples):
                settled_at = time.monotonic()
            if settled_at is not None:
                waiting = bool(link.model_count) and self._model_misses < 2
                if answered or not waiting or time.monotonic() - settled_at > MODEL_GRACE:
                    self._model_misses = 0 if answered else self._model_misses + int(waiting)
                    return True
        return False

    def _dwell(self) -> None:
        if self.protocol.dwell > 0:
            end = time.monotonic() + self.protocol.dwell
            while time.monotonic() < end:
                self.link.spin(min(0.01, max(end - time.monotonic(), 0.0)))

    def run_protocol(self) -> None:
        """Every step in order; a fault resumed from repeats its step."""
        steps = self.steps
        self.progress = Progress(len(steps), self.protocol.repetitions, mode=self.ns.progress)
        started = time.monotonic()
        i = 0
        while i < len(steps):
            outcome = self.step(i)
            if outcome is StepOutcome.REPEAT:
                continue
            if outcome is StepOutcome.UNSETTLED:
                self.record.unsettled_steps.append(i)
            rep, rotation, direction = steps[i]
            self.record.steps_done = i + 1
            self.progress.update(i + 1, rep, f'input {math.degrees(rotation):5.0f} deg '
                                             f'{"fwd" if direction > 0 else "rev"}')
            i += 1
        self.record.protocol_s = time.monotonic() - started
        self.record.mean_step_ms = 1e3 * self.record.protocol_s / max(len(steps), 1)
        self.progress.close()
        self.progress = None

    # -- faults -------------------------------------------------------------------------
    def _dead_process_fault(self, i: int) -> bool:
        dead = next((p for p in self.procs if not p.alive()), None)
        if dead is None:
            return False
        self.handle_fault(Fault(i, self.steps[i][1],
                                f'{dead.name} exited with status {dead.proc.returncode}: '
                                f'{dead.tail() or "(no output)"} (log: {dead.log_path})',
                                dead.name, dead.restarts))
        return True

    def handle_fault(self, fault: Fault) -> None:
        """Record the fault and act on the policy's decision: raise SystemFault to stop, or
        bring the rig back and return (the caller repeats the step).
        """
        entry = {'step': fault.step, 'input_deg': math.degrees(fault.input), 'what': fault.what,
                 'process': fault.process,
                 'time_s': round(time.monotonic() - self.started, 3)}
        self.record.faults.append(entry)
        decision = self.policy.decide(fault, len(self.steps))
        if decision.action == 'stop':
            entry['action'] = 'stopped'
            raise SystemFault(decision.message)
        if self.progress is not None:
            self.progress.clear()
        print(f'experiment: {decision.message}', file=sys.stderr, flush=True)
        link = self.link
        mark = link.seq
        model_mark = link.model_count
        restarted = None
        if decision.action == 'restart':
            process = next(p for p in self.procs if p.name == fault.process)
            process.restart()
            restarted = process.name
            name = contract.MODEL_NODE if process.name == 'model node' else contract.RIG_NODE

            def back() -> bool:
                subscribed = name in link.subscribers(link.command_topic)
                matched = all(now >= then for now, then in zip(link.matched(), self._matched))
                return subscribed and matched and (name != contract.RIG_NODE
                                                   or link.heard_from_rig(mark))
        else:
            def back() -> bool:
                return link.heard_from_rig(mark)
        if not self.wait(back, self.policy.fault_timeout):
            entry['action'] = 'stopped'
            raise SystemFault(self.policy.gave_up(fault, len(self.steps)))
        for warning in self.apply_load(f'resumed at step {fault.step + 1}'):
            self._warn_once('load', warning)
        self.reach_translation()
        if restarted is None and not self.resets.rig_where_left():
            restarted = 'rig driver'   # a silent rig that came back elsewhere: restarted
        if restarted == 'rig driver':
            self.resets.reset_together('the rig driver restarted (fresh hysteresis)', fault.step)
        elif restarted == 'model node':
            self.resets.rebuild_model_history(fault.step, model_mark)
        entry['action'] = 'resumed'
        entry['resumed_after_s'] = round(time.monotonic() - self.started - entry['time_s'], 3)
        what = {'rig driver': ' (the restarted rig starts with fresh hysteresis: rig and model '
                              'reset together)',
                'model node': ' (the model\'s reading history rebuilt from the turning points '
                              'so far)'}.get(restarted, '')
        print(f'experiment: resumed at step {fault.step + 1} after '
              f'{entry["resumed_after_s"]:.1f} s{what}', file=sys.stderr, flush=True)

    # -- history ------------------------------------------------------------------------
    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            if self.progress is not None:
                self.progress.clear()
            print(f'experiment: warning: {text}', file=sys.stderr, flush=True)

    # -- take-down ----------------------------------------------------------------------
    def take_down(self) -> None:
        """Stop everything (nodes first, the recorder last) and write experiment.json."""
        if self.progress is not None:
            self.progress.close()
            self.progress = None
        if self.link is not None:
            self.link.close()
        t_down = time.monotonic()
        self.record.processes = take_down(self.procs)
        self.record.teardown_s = time.monotonic() - t_down
        self.record.recording = bag_read.recording(self.out / 'bag')
        total = recording_total(self.record.recording)
        if total['complete'] is False or any(total['unknown_on'].values()):
            print(f'experiment: warning: {report.recording_line(total)}', file=sys.stderr,
                  flush=True)
        self.record.write(self.out)
