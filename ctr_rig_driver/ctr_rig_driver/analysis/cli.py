"""The analysis commands: ``analyze BAG`` (everything) and ``calibrate BAG...`` (the fits).

Usage::

    analyze runs/20250101-120000/bag [--output DIR] [--config rig.yaml] [--model-config FILE]
            [--no-calibrate] [--force]
    calibrate runs/A/bag [runs/B/bag ...] [--config rig.yaml] [--write-config calibrated.yaml]
            [--reading-model auto|prandtl_ishlinskii|moment_friction] [--elements 14] [--force]

``calibrate`` prints the least-squares fit of the G scale and a hysteresis half-width
(``model -/+ h``) for each bag, then fits the G scale and a reading model to all of them
together (``reading_calibration``); ``--write-config`` writes the result as a complete
parameter file for the model node and the twist controller.

Errors (a bag that cannot be read or analysed, an output that exists): one line, exit 2.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys

from ctr_model.params import default_params_file, load_tube_set

from ctr_model.mechanics import TubeError

from .calibration import calibrate_steps
from .reading_calibration import FIT_KINDS, fit_reading, run_from_steps, run_metadata, write_parameter_file
from .report import AnalysisError, analyze, headline, run_gravity
from .steps import extract_steps, read_experiment_bag

__all__ = ['analyze_main', 'calibrate_main']

EXIT_USAGE = 2


def _one_line(exc: BaseException) -> str:
    text = str(exc)
    return text.splitlines()[0] if text else type(exc).__name__


def analyze_main(args: list[str] | None = None) -> int:
    """``analyze BAG``: summary.json, twist.csv, the figures and the calibration."""
    parser = argparse.ArgumentParser(
        prog='analyze', description='Analyse a recorded twist experiment (rosbag2 bag): '
        'twist.csv, summary.json, Fig. 8/9 analogues, 3-D centerline, calibration.')
    parser.add_argument('bag', help='bag folder (holding metadata.yaml)')
    parser.add_argument('--output', '-o', default=None,
                        help="output folder (default: the bag's parent folder)")
    parser.add_argument('--config', default=None,
                        help='parameter file with the model tubes (default: the rig\'s, '
                             'config/rig.yaml)')
    parser.add_argument('--model-config', default=None,
                        help='parameter file the model node was given, if not --config (its '
                             'elastic line and the predictions where the bag has none)')
    cal = parser.add_mutually_exclusive_group()
    cal.add_argument('--calibrate', dest='calibrate', action='store_true', default=True,
                     help='fit G scale and hysteresis half-width (default)')
    cal.add_argument('--no-calibrate', dest='calibrate', action='store_false')
    parser.add_argument('--force', action='store_true',
                        help='overwrite the outputs of an earlier analysis')
    ns = parser.parse_args(args)
    try:
        summary = analyze(ns.bag, ns.output, ns.config, ns.calibrate, ns.force, ns.model_config)
    except (AnalysisError, OSError, ValueError) as exc:
        print(f'analyze: {_one_line(exc)}', file=sys.stderr)
        return EXIT_USAGE
    out = Path(ns.output) if ns.output else Path(ns.bag).resolve().parent
    print(headline(summary))
    print(f'wrote {", ".join(summary["outputs"].values())} to {out}')
    return 0


def calibrate_main(args: list[str] | None = None) -> int:
    """``calibrate BAG...``: fit, print, and with ``--write-config`` write the parameter file."""
    parser = argparse.ArgumentParser(
        prog='calibrate', description='Fit the model to recorded runs: the G scale and a '
        'hysteresis half-width per bag, then the G scale and a reading model to all bags '
        'together (runs may be at different translations).')
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='rosbag2 bag folder (the one holding metadata.yaml)')
    parser.add_argument('--config', default=None, help='parameter file with the model tubes '
                        '(default: the rig\'s, config/rig.yaml); --write-config starts from it')
    parser.add_argument('--write-config', default=None, metavar='OUT.yaml',
                        help='write the configuration with the calibrated G and reading.* '
                             '(model node and twist controller read it)')
    parser.add_argument('--reading-model', choices=FIT_KINDS, default='auto',
                        help='form of the reading model (default auto: moment_friction only '
                             'when the readings need it)')
    parser.add_argument('--elements', type=int, default=14, metavar='N',
                        help='plays of the reading model (default 14)')
    parser.add_argument('--force', action='store_true', help='replace an existing --write-config file')
    ns = parser.parse_args(args)
    try:
        config = Path(ns.config) if ns.config else default_params_file()
        tubes = load_tube_set(config)
        if ns.write_config and Path(ns.write_config).exists() and not ns.force:
            raise ValueError(f'--write-config: {ns.write_config} already exists (use --force '
                             'to replace it)')
        runs = []
        for bag in ns.bags:
            steps = extract_steps(read_experiment_bag(bag), tubes, gravity=run_gravity(bag))
            result = calibrate_steps(steps, tubes)
            prefix = f'{bag}: ' if len(ns.bags) > 1 else ''
            print(prefix + result.describe().replace('\n', '\n' + prefix))
            runs.append(run_from_steps(steps, str(bag), run_metadata(bag)))
        calibration = fit_reading(tubes, runs, ns.reading_model, ns.elements)
        print(calibration.describe())
        if ns.write_config:
            path = write_parameter_file(ns.write_config, config, calibration, tubes, ns.force)
            print(f'wrote {path} (model node and twist controller: --params-file {path})')
    except (OSError, ValueError, AnalysisError, TubeError) as exc:
        print(f'calibrate: {_one_line(exc)}', file=sys.stderr)
        return EXIT_USAGE
    return 0
