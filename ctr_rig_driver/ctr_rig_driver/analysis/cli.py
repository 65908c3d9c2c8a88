"""The analysis commands: ``analyze BAG`` (everything) and ``calibrate BAG`` (the fit alone).

Usage::

    analyze runs/20250101-120000/bag [--output DIR] [--config rig.yaml] [--no-calibrate] [--force]
    calibrate runs/20250101-120000/bag [--config rig.yaml]

Errors (a bag that cannot be read or analysed, an output that exists): one line, exit 2.
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys

from ctr_model.params import default_params_file, load_tube_set

from .calibration import calibrate_steps
from .report import AnalysisError, analyze, headline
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
    cal = parser.add_mutually_exclusive_group()
    cal.add_argument('--calibrate', dest='calibrate', action='store_true', default=True,
                     help='fit G scale and hysteresis half-width (default)')
    cal.add_argument('--no-calibrate', dest='calibrate', action='store_false')
    parser.add_argument('--force', action='store_true',
                        help='overwrite the outputs of an earlier analysis')
    ns = parser.parse_args(args)
    try:
        summary = analyze(ns.bag, ns.output, ns.config, ns.calibrate, ns.force)
    except (AnalysisError, OSError, ValueError) as exc:
        print(f'analyze: {_one_line(exc)}', file=sys.stderr)
        return EXIT_USAGE
    out = Path(ns.output) if ns.output else Path(ns.bag).resolve().parent
    print(headline(summary))
    print(f'wrote {", ".join(summary["outputs"].values())} to {out}')
    return 0


def calibrate_main(args: list[str] | None = None) -> int:
    """``calibrate BAG``: fit and print (no plots, no files)."""
    parser = argparse.ArgumentParser(prog='calibrate', description=calibrate_main.__doc__)
    parser.add_argument('bag', help='rosbag2 bag folder (the one holding metadata.yaml)')
    parser.add_argument('--config', default=None, help='parameter file with the model tubes '
                        '(default: the rig\'s, config/rig.yaml)')
    ns = parser.parse_args(args)
    try:
        tubes = load_tube_set(ns.config or default_params_file())
        steps = extract_steps(read_experiment_bag(ns.bag), tubes)
        result = calibrate_steps(steps, tubes)
    except (OSError, ValueError, AnalysisError) as exc:
        print(f'calibrate: {_one_line(exc)}', file=sys.stderr)
        return EXIT_USAGE
    print(result.describe())
    return 0
