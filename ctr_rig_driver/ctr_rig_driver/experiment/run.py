"""One experiment run: bring-up, the protocol step by step, faults, the run record.

:class:`ExperimentRun` holds a run's state; :meth:`ExperimentRun.step` commands one input
and waits until the rig has settled on it, and says how that went (:class:`StepOutcome`).
A fault (a node the runner started died, or the rig went silent) goes to the fault policy
(``faults``), which decides whether the run stops or brings the rig back and repeats the
step. :class:`RunRecord` is what ``experiment.json`` holds.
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
from ..analysis.statistics import recording_total
from ..bag import read as bag_read
from .errors import EXIT_FAILED, EXIT_INTERRUPTED, Interrupted, SystemFault, UsageError
from .faults import Fault, FaultPolicy
from .processes import Process, bring_up, take_down
from .progress import Progress
from .protocol import Protocol, plant_overrides
from .rig_link import RigLink

__all__ = ['RunRecord', 'StepOutcome', 'ExperimentRun', 'run', 'FAST_PLANT',
           'DEFAULT_PUBLISH_RATE']

# Simulated-rig settings the bring-up uses unless --plant-param says otherwise (speed only:
# the plant's readings do not depend on the rate).
FAST_PLANT = {'rotation_rate': 20.0}
DEFAULT_PUBLISH_RATE = 500.0
SILENT_STEPS = 3   # unsettled steps in a row without a rig sample: the rig has gone silent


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
    recording: dict | None = None
    """The bag's ``{topic: {received, lost}}`` (bag.read.recording), as summary.json's."""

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
                 overrides: dict, record: RunRecord, stop: Callable[[], bool]):
        self.ns = ns
        self.protocol = protocol
        self.steps = protocol.steps()
        self.config = config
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
        self.procs = bring_up(self.out, self.config, ns.bringup, ns.publish_rate, self.overrides)
        self.link = RigLink(self.command_topic)
        warnings = self._wait_ready(ns.bringup, ns.startup_timeout)
        self.reach_translation()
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
        """Command the protocol's translation and wait for it (the ball screw is slow)."""
        translation = self.protocol.translation
        mark = self.link.command_translation(translation)
        if not self.wait(lambda: self.link.settled(mark, None, translation,
                                                   self.ns.settle_samples),
                         max(60.0, self.ns.settle_timeout)):
            raise SystemFault(f'the rig did not reach translation {translation} m')

    # -- the protocol -------------------------------------------------------------------
    def step(self, i: int) -> StepOutcome:
        """Command step ``i`` and wait until the rig has settled on it."""
        _, rotation, _ = self.steps[i]
        if self.stop():
            raise Interrupted()
        if self._dead_process_fault(i):
            return StepOutcome.REPEAT
        mark = self.link.command_rotation(rotation)
        deadline = time.monotonic() + self.ns.settle_timeout
        while time.monotonic() < deadline:
            self.link.spin(0.005)
            if self.link.settled(mark, rotation, None, self.ns.settle_samples):
                self._silent = 0
                self._dwell()
                return StepOutcome.SETTLED
            if self.stop():
                raise Interrupted()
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
        if decision.action == 'restart':
            process = next(p for p in self.procs if p.name == fault.process)
            process.restart()
            name = contract.MODEL_NODE if process.name == 'model node' else contract.RIG_NODE

            def back() -> bool:
                subscribed = name in link.subscribers(link.command_topic)
                return subscribed and (name != contract.RIG_NODE or link.heard_from_rig(mark))
        else:
            def back() -> bool:
                return link.heard_from_rig(mark)
        if not self.wait(back, self.policy.fault_timeout):
            entry['action'] = 'stopped'
            raise SystemFault(self.policy.gave_up(fault, len(self.steps)))
        entry['action'] = 'resumed'
        entry['resumed_after_s'] = round(time.monotonic() - self.started - entry['time_s'], 3)
        self.reach_translation()
        print(f'experiment: resumed at step {fault.step + 1} after '
              f'{entry["resumed_after_s"]:.1f} s (a restarted rig starts with fresh '
              'hysteresis)', file=sys.stderr, flush=True)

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
        if recording_total(self.record.recording)['complete'] is False:
            print(f'experiment: warning: {report.recording_line(recording_total(self.record.recording))}',
                  file=sys.stderr, flush=True)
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


def _checked(ns: argparse.Namespace) -> tuple[Protocol, dict, Path]:
    """The protocol, the plant overrides and the configuration, or UsageError."""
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
    config = Path(ns.config) if ns.config else default_params_file()
    if not config.is_file():
        raise UsageError(f'--config: no such file {config}')
    return protocol, overrides, config


def run(ns: argparse.Namespace, stop=lambda: False, result: dict | None = None) -> int:
    """The whole experiment; returns the exit status. ``result`` (if given) receives
    ``output`` (the run folder), ``record`` (RunRecord) and ``summary`` (the analysis).
    """
    result = result if result is not None else {}
    protocol, overrides, config = _checked(ns)
    out = new_output(ns.output)
    result['output'] = out
    record = RunRecord(command=sys.argv[:], protocol=asdict(protocol),
                       options={k: v for k, v in vars(ns).items() if k != 'plant_param'},
                       plant_overrides=overrides,
                       started_at=datetime.now().isoformat(timespec='seconds'))
    result['record'] = record
    print(f'experiment: output in {out}', flush=True)
    experiment = ExperimentRun(ns, protocol, config, out, overrides, record, stop)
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
            summary = report.analyze(bag, out, config)
        except report.AnalysisError as exc:
            print(f'experiment: analysis failed: {exc}', file=sys.stderr)
            return EXIT_FAILED
        result['summary'] = summary
        print(report.headline(summary), flush=True)
        print(f'experiment: wrote {", ".join(summary["outputs"].values())} to {out}', flush=True)
    return 0
