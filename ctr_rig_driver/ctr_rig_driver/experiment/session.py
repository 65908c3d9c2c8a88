"""The whole experiment, from the checked command line to the analysed bag: the output
folder, the protocol and configuration, the run (simulated, running or hand-operated rig),
the take-down and the analysis.
"""
from __future__ import annotations

import argparse
from dataclasses import asdict
from datetime import datetime
from pathlib import Path
import sys

from ctr_model.params import default_params_file

from ..analysis import report
from . import manual
from .errors import EXIT_FAILED, EXIT_INTERRUPTED, Interrupted, SystemFault, UsageError
from .load import TipLoad, check_driven, load_from_options, simulated_rig_joints
from ..sim.parameters import plant_overrides
from .protocol import Protocol
from .record import RunRecord
from .run import FAST_PLANT, ExperimentRun

__all__ = ['new_output', 'run']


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


def _checked(ns: argparse.Namespace) -> tuple[Protocol, dict, Path, Path | None, TipLoad | None]:
    """The protocol, the plant overrides, the configuration and the model's, the load, or
    UsageError; a simulated rig that would not drive the protocol's joints is refused here.
    """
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
    if ns.manual:
        manual.check_options(ns)
    if ns.settle_timeout <= 0 or ns.settle_samples < 1 or ns.startup_timeout <= 0:
        raise UsageError('--settle-timeout, --startup-timeout: must be > 0 s; '
                         '--settle-samples: at least 1')
    if not (1.0 <= ns.publish_rate <= 1000.0):
        raise UsageError(f'--publish-rate: must be in [1, 1000] Hz, got {ns.publish_rate}')
    if ns.plant_param and not ns.bringup:
        raise UsageError('--plant-param: only for the simulated rig the runner brings up '
                         '(not with --no-bringup)')
    try:
        overrides = {**FAST_PLANT, **plant_overrides(ns.plant_param)} if ns.bringup else {}
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    config = Path(ns.config) if ns.config else default_params_file()
    if not config.is_file():
        raise UsageError(f'--config: no such file {config}')
    model_config = Path(ns.model_config) if ns.model_config else None
    if model_config is not None and not model_config.is_file():
        raise UsageError(f'--model-config: no such file {model_config}')
    load = load_from_options(ns, config, model_config)
    if ns.bringup and not ns.manual:
        check_driven(simulated_rig_joints(config, overrides), 'plant.joints')
    return protocol, overrides, config, model_config, load


def _experiment(ns: argparse.Namespace, *args, load: TipLoad | None = None) -> ExperimentRun:
    """The run: the simulated or running rig, or (``--manual``) a person at the rig."""
    kind = manual.ManualRun if ns.manual else ExperimentRun
    return kind(ns, *args, load=load)


def run(ns: argparse.Namespace, stop=lambda: False, result: dict | None = None) -> int:
    """The whole experiment; returns the exit status. ``result`` (if given) receives
    ``output`` (the run folder), ``record`` (RunRecord) and ``summary`` (the analysis).
    """
    result = result if result is not None else {}
    protocol, overrides, config, model_config, load = _checked(ns)
    out = new_output(ns.output)
    result['output'] = out
    record = RunRecord(command=sys.argv[:], protocol=asdict(protocol),
                       options={k: v for k, v in vars(ns).items() if k != 'plant_param'},
                       plant_overrides=overrides,
                       started_at=datetime.now().isoformat(timespec='seconds'),
                       load=None if load is None else load.as_record())
    result['record'] = record
    print(f'experiment: output in {out}', flush=True)
    print(f'experiment: protocol {protocol.describe()}'
          + (f'; model configuration {model_config}' if model_config else ''), flush=True)
    if load is not None:
        print(f'experiment: under load: {load.describe()}', flush=True)
    experiment = _experiment(ns, protocol, config, out, overrides, record, stop, model_config,
                             load=load)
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
