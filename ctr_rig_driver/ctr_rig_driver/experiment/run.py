"""One experiment run: bring-up, the protocol step by step, faults, the run record.

:class:`ExperimentRun` holds a run's state; :meth:`ExperimentRun.step` commands one input
and waits until the rig has settled on it, and says how that went (:class:`StepOutcome`).
A fault (a node the runner started died, or the rig went silent) goes to the fault policy
(``faults``), which decides whether the run stops or brings the rig back and repeats the
step. :class:`RunRecord` is what ``experiment.json`` holds.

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

:func:`run` is the whole experiment, from checked options to the analysed bag.
"""
from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, field
from datetime import datetime
import enum
import json
import math
from pathlib import Path
import sys
import time
from typing import Callable

from ctr_model.params import default_params_file
from ctr_msgs_py import contract

from ..analysis import report
from ..rig import ROTATION_TOLERANCE
from .errors import EXIT_FAILED, EXIT_INTERRUPTED, Interrupted, SystemFault, UsageError
from .faults import Fault, FaultPolicy
from .history import InputPath
from .processes import Process, bring_up, take_down
from .progress import Progress
from .protocol import Protocol, plant_overrides
from .rig_link import MODEL_RESET_HISTORY, RIG_RESET, RigLink

__all__ = ['RunRecord', 'StepOutcome', 'ExperimentRun', 'run', 'FAST_PLANT',
           'DEFAULT_PUBLISH_RATE']

# Simulated-rig settings the bring-up uses unless --plant-param says otherwise (speed only:
# the plant's readings do not depend on the rate).
FAST_PLANT = {'rotation_rate': 20.0}
DEFAULT_PUBLISH_RATE = 500.0
SILENT_STEPS = 3   # unsettled steps in a row without a rig sample: the rig has gone silent
SERVICE_TIMEOUT = 2.0  # s: a node already in the graph offers its services by then
MODEL_GRACE = 2.0      # s: how long a settled step waits for the model node's answer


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
    resets: list[dict] = field(default_factory=list)
    processes: dict = field(default_factory=dict)

    def write(self, folder: Path) -> Path:
        """Write ``folder/experiment.json``; returns its path."""
        path = folder / 'experiment.json'
        path.write_text(json.dumps(asdict(self), indent=2, default=str) + '\n')
        return path


# --------------------------------------------------------------------------- the run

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
                 model_config: Path | None = None):
        self.ns = ns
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
                              self.model_config)
        self.link = RigLink(self.command_topic)
        warnings = self._wait_ready(ns.bringup, ns.startup_timeout)
        self._matched = self.link.matched()
        self.reach_translation()
        self.reset_together('start of the run', 0)
        self.record.startup_s = time.monotonic() - self.started
        return warnings

    def _wait_ready(self, bringup: bool, timeout: float) -> list[str]:
        link = self.link
        command_topics = [link.command_topic, contract.TRANSLATION_COMMAND]

        def nodes_ready() -> bool:
            for topic in command_topics:
                subs = link.subscribers(topic)
                if bringup and not {contract.MODEL_NODE, contract.RIG_NODE} <= subs:
                    return False
                if not subs - {contract.RECORDER_NODE}:
                    return False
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
        # the recorder's subscriptions are in the graph; give discovery two rig samples to
        # match them with the publishers before the first command
        mark = link.seq
        self.wait(lambda: sum(1 for j in link.joints if j[0] > mark) >= 2, 2.0)
        return warnings

    def reach_translation(self) -> None:
        """Command the protocol's translation and wait for it (the ball screw is slow), and
        for a model node's answer: sent again until one comes, as a node just (re)started
        may not have matched the command's publisher yet.
        """
        link = self.link
        translation = self.protocol.translation
        mark = link.command_translation(translation)
        if not self.wait(lambda: link.settled(mark, None, translation, self.ns.settle_samples),
                         max(60.0, self.ns.settle_timeout)):
            raise SystemFault(f'the rig did not reach translation {translation} m')
        if not (self.ns.bringup or link.publishers(contract.MODEL_JOINT_STATES)):
            return
        deadline = time.monotonic() + max(self.ns.settle_timeout, 10.0)
        while time.monotonic() < deadline:
            count = link.model_count
            if self.wait(lambda: link.model_count > count
                         and abs(link.model_translation - translation) <= 1e-12, 0.5):
                return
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
            answered = link.model_at(rotation, translation)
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
        self.reach_translation()
        if restarted is None and not self._rig_where_left():
            restarted = 'rig driver'   # a silent rig that came back elsewhere: restarted
        if restarted == 'rig driver':
            self.reset_together('the rig driver restarted (fresh hysteresis)', fault.step)
        elif restarted == 'model node':
            self.rebuild_model_history(fault.step, model_mark)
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

    def _rig_where_left(self) -> bool:
        """Whether the rig's latest joint state shows it at the last commanded rotation."""
        joints = self.link.joints
        rotation = joints[-1][1] if joints else math.nan
        return not math.isfinite(rotation) or abs(rotation - self.path.current) <= 2 * ROTATION_TOLERANCE

    def _bring_model_to(self, rotation: float) -> None:
        """Command ``rotation`` unless the model is there; wait until the model has predicted
        for it at the run's translation (and the rig has settled on it).
        """
        link = self.link
        translation = self.protocol.translation
        here = link.model_rotation if math.isfinite(link.model_rotation) else self.path.current
        if here != rotation:
            self._answered(link.command_rotation(rotation), rotation,
                           max(self.ns.settle_timeout, 10.0))
        elif link.model_count:   # a model node that publishes its joint states
            self.wait(lambda: link.model_at(rotation, translation), SERVICE_TIMEOUT)

    def reset_together(self, why: str, step: int) -> None:
        """Reset the rig (rotation 0, relaxed) and the model's history at the same input."""
        link = self.link
        entry = {'step': step, 'why': why}
        rig = link.call_trigger(RIG_RESET, self.wait, SERVICE_TIMEOUT)
        entry['rig'] = rig[1] if rig else None
        if rig is None or not rig[0]:
            self._warn_once('rig', f'the rig offers no {RIG_RESET} (std_srvs/Trigger)'
                            + (f' or refused it ({rig[1]})' if rig else '')
                            + ': its hysteresis starts from wherever it is')
            joints = link.joints
            origin = joints[-1][1] if joints and math.isfinite(joints[-1][1]) else self.path.current
        else:
            origin = 0.0
            mark = link.seq  # the reset puts the rotation at 0 at once: wait to see it there
            self.wait(lambda: link.settled(mark, 0.0, None, 1), max(self.ns.settle_timeout, 5.0))
        self._bring_model_to(origin)
        model = link.call_trigger(MODEL_RESET_HISTORY, self.wait, SERVICE_TIMEOUT)
        entry['model'] = model[1] if model else None
        if model is None or not model[0]:
            self._warn_once('model', f'the model node offers no {MODEL_RESET_HISTORY} '
                            '(std_srvs/Trigger)' + (f' or refused it ({model[1]})' if model else '')
                            + ': its predicted reading keeps its own history')
        self.path.reset(origin)
        entry['origin_deg'] = math.degrees(origin)
        self.record.resets.append(entry)

    def rebuild_model_history(self, step: int, model_mark: int) -> None:
        """A restarted model node: reset at the run's start, then the turning points again,
        the rig settling on each. ``model_mark``: the model joint states received before
        the restart.
        """
        link = self.link
        entry = {'step': step, 'why': 'the model node restarted (history rebuilt)'}
        origin, translation = self.path.origin, self.protocol.translation
        # The new node starts where it is configured to and must be at the origin to reset.
        # Its first predictions may go out before this link has matched it, so the
        # translation (where the rig already is) is sent again until one is heard.
        deadline = time.monotonic() + max(self.ns.settle_timeout, 10.0)
        while not (link.model_count > model_mark and link.model_at(origin, translation)) \
                and time.monotonic() < deadline:
            link.command_translation(translation)
            self.wait(lambda: link.model_count > model_mark and link.model_at(origin, translation),
                      0.5)
        model = None
        if link.model_count > model_mark and link.model_at(origin, translation):
            model = link.call_trigger(MODEL_RESET_HISTORY, self.wait, SERVICE_TIMEOUT)
        entry['model'] = model[1] if model else None
        if model is None or not model[0]:
            self._warn_once('model', f'the model node offers no {MODEL_RESET_HISTORY} '
                            '(std_srvs/Trigger)' + (f' or refused it ({model[1]})' if model else '')
                            + ': its predicted reading keeps its own history')
        replay = self.path.replay()
        for rotation in replay:
            mark = link.command_rotation(rotation)
            self.path.push(rotation)
            self._answered(mark, rotation, self.ns.settle_timeout)
        entry['replayed_deg'] = [math.degrees(r) for r in replay]
        self.record.resets.append(entry)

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
        self.record.write(self.out)


def new_output(requested: str | None) -> Path:
    """The run's folder: ``requested`` (must not exist) or a new ``runs/<timestamp>``."""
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


def _checked(ns: argparse.Namespace) -> tuple[Protocol, dict, Path, Path | None]:
    """The protocol, the plant overrides, the configuration and the model's, or UsageError."""
    if ns.protocol == 'minor-loops' and ns.range is not None:
        raise UsageError('--range: the minor-loops protocol has its own turning points')
    if ns.protocol != 'random' and (ns.protocol_seed is not None or ns.reversals is not None):
        raise UsageError('--protocol-seed, --reversals: only for --protocol random')
    start, end = ns.range if ns.range is not None else (0.0, 360.0)
    extra = {}
    if ns.protocol == 'random':
        extra = {'seed': 0 if ns.protocol_seed is None else ns.protocol_seed}
        if ns.reversals is not None:
            extra['reversals'] = ns.reversals
    protocol = Protocol(step_deg=ns.step, start_deg=start, end_deg=end,
                        repetitions=ns.repetitions, translation=ns.translation, dwell=ns.dwell,
                        kind=ns.protocol, **extra)
    if ns.settle_timeout <= 0 or ns.settle_samples < 1 or ns.startup_timeout <= 0:
        raise UsageError('--settle-timeout, --startup-timeout: must be > 0 s; '
                         '--settle-samples: at least 1')
    if not (1.0 <= ns.publish_rate <= 1000.0):
        raise UsageError(f'--publish-rate: must be in [1, 1000] Hz, got {ns.publish_rate}')
    if ns.plant_param and not ns.bringup:
        raise UsageError('--plant-param: only for the simulated rig the runner brings up '
                         '(not with --no-bringup)')
    overrides = {**FAST_PLANT, **plant_overrides(ns.plant_param)} if ns.bringup else {}
    config = Path(ns.config) if ns.config else default_params_file()
    if not config.is_file():
        raise UsageError(f'--config: no such file {config}')
    model_config = Path(ns.model_config) if ns.model_config else None
    if model_config is not None and not model_config.is_file():
        raise UsageError(f'--model-config: no such file {model_config}')
    return protocol, overrides, config, model_config


def run(ns: argparse.Namespace, stop=lambda: False, result: dict | None = None) -> int:
    """The whole experiment; returns the exit status. ``result`` (if given) receives
    ``output`` (the run folder), ``record`` (RunRecord) and ``summary`` (the analysis).
    """
    result = result if result is not None else {}
    protocol, overrides, config, model_config = _checked(ns)
    out = new_output(ns.output)
    result['output'] = out
    record = RunRecord(command=sys.argv[:], protocol=asdict(protocol),
                       options={k: v for k, v in vars(ns).items() if k != 'plant_param'},
                       plant_overrides=overrides,
                       started_at=datetime.now().isoformat(timespec='seconds'))
    result['record'] = record
    print(f'experiment: output in {out}', flush=True)
    print(f'experiment: protocol {protocol.describe()}'
          + (f'; model configuration {model_config}' if model_config else ''), flush=True)
    experiment = ExperimentRun(ns, protocol, config, out, overrides, record, stop, model_config)
    status = 0
    try:
        for warning in experiment.bring_up():
            print(f'experiment: warning: {warning}', file=sys.stderr, flush=True)
        experiment.run_protocol()
        print(f'experiment: {len(experiment.steps)} steps in {record.protocol_s:.1f} s '
              f'({record.mean_step_ms:.1f} ms per step), {len(record.unsettled_steps)} not '
              f'settled within {ns.settle_timeout:g} s', flush=True)
    except Interrupted:
        record.interrupted = True
        status = EXIT_INTERRUPTED
    except SystemFault as exc:
        print(f'experiment: {exc}', file=sys.stderr, flush=True)
        status = EXIT_FAILED
    finally:
        experiment.take_down()
    bag = out / 'bag'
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
            summary = report.analyze(bag, out, config, model_config=model_config)
        except report.AnalysisError as exc:
            print(f'experiment: analysis failed: {exc}', file=sys.stderr)
            return EXIT_FAILED
        result['summary'] = summary
        print(report.headline(summary), flush=True)
        print(f'experiment: wrote {", ".join(summary["outputs"].values())} to {out}', flush=True)
    return 0
