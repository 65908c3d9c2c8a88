#!/usr/bin/env python3
"""Instructions a solve costs, counted by valgrind: a figure the machine's load cannot move.

Timing on a shared machine moves by several per cent between runs, which hides the effect of
a change to the Jacobian or the centerline; the number of instructions executed does not
move. Each case runs in its own process under `valgrind --tool=callgrind`, collecting only
inside the measured loop (a `functools.reduce` over the solves: callgrind toggles on that
C function), so the imports and the warm-up do not count. Needs valgrind (Debian package
`valgrind`); about a minute a case, two at a time. Instructions are not time (numpy's calls
on small arrays run at a lower rate than the solve's), so use the ratios to compare changes
and `bench_mechanics.py` for what they cost.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import functools
import math
import os
import re
import shutil
import site
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_mechanics import EXTENDED  # the same extended rig (three pieces)

ROOT = Path(__file__).resolve().parents[1]
CALLS = 50
CASES = {
    'solve, 101 samples': (0.0, False),
    'solve with jacobian, 101 samples': (0.0, True),
    'solve, 101 samples, extended 50 mm': (EXTENDED, False),
    'solve with jacobian, 101, extended 50 mm': (EXTENDED, True),
}


def inner(case: str, params_file: str) -> None:
    """The measured loop of one case (run under valgrind)."""
    sys.path.insert(0, str(ROOT / 'tests'))
    import worktree  # noqa: F401  (tests/worktree.py: the working tree's packages first)
    import numpy as np
    from ctr_model.mechanics import solve
    from ctr_model.params import load_tube_set
    tubes = load_tube_set(params_file)
    translation, jacobian = CASES[case]
    inputs = list(np.random.default_rng(1).uniform(0.0, 2.0 * math.pi, CALLS))
    for psi in inputs:      # warm every cache
        solve(tubes, psi, translation, jacobian=jacobian)
    functools.reduce(lambda _, psi: solve(tubes, psi, translation, jacobian=jacobian), inputs, None)


def count(case: str, params_file: str) -> float:
    """Instructions per solve of one case."""
    env = dict(os.environ)
    # the interpreter itself (a venv's python is a link valgrind does not follow), with this
    # interpreter's import path
    env['PYTHONPATH'] = os.pathsep.join([p for p in sys.path if p] + site.getsitepackages())
    with tempfile.TemporaryDirectory() as tmp:
        run = subprocess.run(
            ['valgrind', '--tool=callgrind', '--collect-atstart=no', '--toggle-collect=functools_reduce',
             f'--callgrind-out-file={tmp}/out', os.path.realpath(sys.executable), __file__,
             '--inner', case, '--params-file', params_file],
            capture_output=True, text=True, env=env)
    found = re.search(r'Collected\s*:\s*(\d+)', run.stderr)
    if run.returncode != 0 or not found:
        raise RuntimeError(f'{case}: valgrind run failed: {run.stderr.strip().splitlines()[-1:]}')
    return int(found.group(1)) / CALLS


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--params-file', default=str(ROOT / 'config' / 'rig.yaml'))
    parser.add_argument('--inner', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.inner:
        inner(args.inner, args.params_file)
        return 0
    if shutil.which('valgrind') is None:
        print('count_instructions: valgrind is not installed (apt-get install valgrind)', file=sys.stderr)
        return 1
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        counts = dict(zip(CASES, pool.map(lambda case: count(case, args.params_file), CASES)))
    print(f'{"case":44s} {"instructions per solve":>24s}')
    for case, n in counts.items():
        print(f'{case:44s} {n:24,.0f}')
    print()
    paper = counts['solve with jacobian, 101 samples'] / counts['solve, 101 samples']
    extended = (counts['solve with jacobian, 101, extended 50 mm']
                / counts['solve, 101 samples, extended 50 mm'])
    print(f'solve with jacobian / solve: {paper:.3f} (paper\'s rig), {extended:.3f} (extended 50 mm)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
