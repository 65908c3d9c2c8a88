#!/usr/bin/env python3
"""Speed of the general path (N tubes under a load) as ratios to a plain scipy solver, in one process.

The baseline (benchmarks/ntube_baseline.py) is the solver a user writes for the same equations:
state p, R, m and each tube's angle and twist rate, a numpy right-hand side, solve_ivp DOP853 at
rtol 1e-8 / atol 1e-11 split at every tube end and curved-section start, scipy.optimize.root
(hybr) on the N + 2 base unknowns, warm-started from the previous input's unknowns (a sweep) or
cold from zero torsion with the rigid model's base moment, a 101-sample centerline. The core is
solve() on a TubeStack with the same load, 101 samples, at its default tolerance (1e-6 m and rad;
the baseline's rtol 1e-8 gives about 1e-9 m). Cases: a warm step (0.5 deg of one tube's rotation
from the previous solution, the node's common case) and a cold solve (no previous solution).
Baseline and core run interleaved, round after round, each timed in this process's CPU time; each
figure is the median over the rounds, and the ratio is the median of the rounds' own ratios, so
that load changing between rounds cancels. Ratios come first; absolute times are what they mean
on this machine only.
"""
from __future__ import annotations

import argparse
import math
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for sub in ('ctr_model', 'tests', 'benchmarks'):
    sys.path.insert(0, str(ROOT / sub))
sys.path.insert(0, str(ROOT / "ctr_msgs_py"))

import ntube_baseline as baseline  # noqa: E402

from ctr_model.mechanics import solve  # noqa: E402
from ctr_model.params import load_tube_set  # noqa: E402

STEP = math.radians(0.5)


# config/three_tubes.yaml: the paper's two tubes and a 1.0 mm inner tube, a 10 g mass at the tip
# (0.098 N along -y, the rig mounted horizontally) and the tubes' own weight
ROTATIONS = (0.0, 1.0, 2.0)
TRANSLATIONS = (0.0, 0.02, 0.05)
WRENCH = (0.0, -0.0981, 0.0, 0.0, 0.0, 0.0)
GRAVITY = (0.0, -9.81, 0.0)


def three_tubes():
    """The three-tube configuration and its loaded input (tubes as mappings for the baseline)."""
    stack = load_tube_set(ROOT / 'config' / 'three_tubes.yaml')
    tubes = [dict(t.as_dict(), density=rho) for t, rho in zip(stack.tubes, stack.densities)]
    return stack, dict(tubes=tubes, rotations=list(ROTATIONS), translations=list(TRANSLATIONS), wrench=WRENCH,
                       gravity=GRAVITY)


def cpu(fn):
    start = time.process_time()
    out = fn()
    return time.process_time() - start, out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rounds', type=int, default=15, help='interleaved rounds (median over them)')
    parser.add_argument('--steps', type=int, default=40, help='warm steps of the core per round')
    args = parser.parse_args()
    stack, case = three_tubes()
    tubes, rot, trans = case['tubes'], list(case['rotations']), case['translations']
    wrench, gravity = case['wrench'], case['gravity']
    load = dict(wrench=wrench, gravity=gravity)
    moving = len(tubes) - 1
    # warm-up: compile (numba's cache) and fill the layout caches
    first = solve(stack, rot, trans, **load)
    for _ in range(3):
        first = solve(stack, [r + (STEP if k == moving else 0.0) for k, r in enumerate(first.rotations)],
                      trans, previous=first, **load)
    rows = {'warm': [], 'cold': []}
    for _ in range(args.rounds):
        # the baseline's warm step and cold solve
        b_cold, b_first = cpu(lambda: baseline.baseline_solve(tubes, rot, trans, wrench, gravity))
        stepped = list(rot)
        stepped[moving] += STEP
        b_warm, _ = cpu(lambda: baseline.baseline_solve(tubes, stepped, trans, wrench, gravity,
                                                        start=b_first))
        # the core: a cold solve, and warm steps following the branch
        c_cold, sol = cpu(lambda: solve(stack, rot, trans, **load))

        def steps(sol=sol):
            for _ in range(args.steps):
                r = list(sol.rotations)
                r[moving] += STEP
                sol = solve(stack, r, trans, previous=sol, **load)
            return sol
        c_warm, _ = cpu(steps)
        c_warm /= args.steps
        rows['warm'].append((c_warm, b_warm))
        rows['cold'].append((c_cold, b_cold))
    print(f'general path, config/three_tubes.yaml, a 10 g tip mass and the tubes\' weight, 101 samples '
          f'({args.rounds} rounds, CPU time)')
    print(f'{"case":52s} {"baseline / core":>15s} {"core":>10s} {"baseline":>10s}')
    labels = {'warm': 'warm step (0.5 deg of one rotation from the previous)',
              'cold': 'cold solve (no previous)'}
    for key, label in labels.items():
        ratio = statistics.median(b / c for c, b in rows[key])
        core = statistics.median(c for c, _ in rows[key])
        base = statistics.median(b for _, b in rows[key])
        print(f'{label:52s} {ratio:14.0f}x {_fmt(core):>10s} {_fmt(base):>10s}')
    print(f'\n{platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}')
    return 0


def _fmt(seconds: float) -> str:
    return f'{seconds * 1e3:.2f} ms' if seconds >= 1e-3 else f'{seconds * 1e6:.0f} us'


if __name__ == '__main__':
    sys.exit(main())
