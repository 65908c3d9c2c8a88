#!/usr/bin/env python3
"""Speed of the mechanics core as ratios to the slow independent solver, in one process.

The slow solver (tests/reference.py, unchanged) shoots on alpha'(0) with scipy's DOP853
and integrates R and p as 12 ODEs, at a tolerance that still meets the 1e-9 the core is
held to (rtol 1e-10, atol 1e-12). What each baseline does:

- a single solve from scratch (``slow solver: twist``): it scans 31 starting slopes
  alpha'(0) in [-15, 15] rad/m, one full DOP853 shooting run each, refines every bracket
  of a sign change with brentq (xtol 1e-13) and keeps the root whose distal twist is
  nearest the core's: it finds every equilibrium, and is then told which one the core
  followed (it does not choose a branch itself). ``twist + tip pose`` adds the 12-ODE
  centerline at that root. The single-solve rows are divided by these.
- a sweep as a scipy user would write it (``slow solver, warm-started``): each input of
  the sweep's grid starts from the previous input's root, secant steps from it
  (``scipy.optimize.newton`` without a derivative, tol 1e-13; about 5 shooting runs an
  input on the paper's rig), a bracket grown around it and brentq should they fail; per
  input, on runs of WARM_RUN consecutive grid inputs (the root at the input before each
  run found from scratch, untimed). The sweep rows are divided by these first, then by
  the from-scratch solve.

Every case and baseline run interleaved, round after round, each timed in this process's
CPU time (time spent descheduled on a shared machine does not count), and each figure is
the median over the rounds, so load hits both sides alike. Ratios come first; absolute
times are what they mean on this machine only. ``make bench`` runs it with the default
``--rounds`` (ROUNDS, the number the README quotes).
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
sys.path.insert(0, str(ROOT / 'tests'))
import worktree  # noqa: E402,F401  (tests/worktree.py: the working tree's packages first)

from ctr_model.mechanics import clear_caches, quaternions_from_matrices, solve, sweep  # noqa: E402
from ctr_model.params import load_tube_set  # noqa: E402

import reference  # noqa: E402

EXTENDED = 0.05   # m: the inner tube extended, the robot in three pieces (straight, curved, straight)
ROUNDS = 31       # interleaved rounds by default: make bench and the README's figures
WARM_RUN = 12     # consecutive grid inputs a warm-started slow sweep is timed on, per round


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--params-file', default=str(ROOT / 'config' / 'rig.yaml'))
    parser.add_argument('--rounds', type=int, default=ROUNDS,
                        help=f'interleaved rounds (median over them; default {ROUNDS})')
    parser.add_argument('--calls', type=int, default=100, help='single solves per case and round')
    args = parser.parse_args()
    tubes = load_tube_set(args.params_file)
    rng = np.random.default_rng(1)
    pool = rng.uniform(0.0, 2.0 * math.pi, 100_000)
    state = {'i': 0}

    def nxt() -> float:
        state['i'] = (state['i'] + 1) % len(pool)
        return float(pool[state['i']])

    grid = np.radians(np.arange(3600) / 10.0)
    ref = reference.Reference(tubes, 0.0)
    reference.RTOL, reference.ATOL = 1e-10, 1e-12   # the tolerance that still meets 1e-9

    def slow_twist():
        psi = nxt()
        p0 = _base_slope(ref, psi, solve(tubes, psi, samples=0).distal_twist)
        return ref._shoot(psi, p0)[0][0]

    def slow_full():
        psi = nxt()
        p0 = _base_slope(ref, psi, solve(tubes, psi, samples=0).distal_twist)
        return ref.tip_pose(psi, p0)

    def cold():
        clear_caches()
        solve(tubes, nxt(), samples=101)

    # The slow sweep, warm-started: a run of WARM_RUN consecutive grid inputs from a random
    # place, each from the previous input's root (the one before the run from scratch,
    # outside the timing).
    warm_state = {}

    def warm_start():
        k = int(rng.integers(1, grid.size - WARM_RUN))
        psi = float(grid[k - 1])
        warm_state['k'] = k
        warm_state['p0'] = _base_slope(ref, psi, solve(tubes, psi, samples=0).distal_twist)

    def slow_sweep(tips: bool):
        def run():
            k, p0 = warm_state['k'], warm_state['p0']
            for psi in grid[k:k + WARM_RUN]:
                p0 = _root_near(ref, float(psi), p0)
                if tips:
                    ref.tip_pose(float(psi), p0)
                else:
                    ref._shoot(float(psi), p0)
        return run

    matrices = np.stack([np.eye(3)] * 101)
    sol = solve(tubes, 1.0)
    x, y, z, w = sol.quaternions.T
    matrices = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                         np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                         np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)],
                        -2)
    from scipy.spatial.transform import Rotation

    # (name, function, inputs per call, calls per round, baseline)
    cases = [
        ('solve, 101-sample centerline', lambda: solve(tubes, nxt(), samples=101), 1, args.calls, 'full'),
        ('solve, 2-sample centerline (base, tip)', lambda: solve(tubes, nxt(), samples=2), 1, args.calls,
         'full'),
        ('solve with jacobian, 101-sample centerline',
         lambda: solve(tubes, nxt(), samples=101, jacobian=True),
         1, args.calls, 'full'),
        ('solve, 101 samples, extended 50 mm', lambda: solve(tubes, nxt(), EXTENDED, samples=101), 1,
         args.calls, None),
        ('solve with jacobian, 101, extended 50 mm',
         lambda: solve(tubes, nxt(), EXTENDED, samples=101, jacobian=True), 1, args.calls, None),
        ('solve, twist only', lambda: solve(tubes, nxt(), samples=0), 1, args.calls, 'twist'),
        ('solve, cold tube set (caches cleared), 101', cold, 1, 3, 'full'),
        ('sweep of 3600 inputs, twist only', lambda: sweep(tubes, grid), 3600, 1, 'twist'),
        ('sweep of 3600 inputs, with tips', lambda: sweep(tubes, grid, with_tips=True), 3600, 1, 'full'),
        ('slow solver: twist (shooting, DOP853 + brentq)', slow_twist, 1, 1, None),
        ('slow solver: twist + tip pose (12 ODEs)', slow_full, 1, 1, None),
        ('slow solver, warm-started: sweep, twist', slow_sweep(False), WARM_RUN, 1, None),
        ('slow solver, warm-started: sweep, with tips', slow_sweep(True), WARM_RUN, 1, None),
        ('quaternions of 101 frames: core', lambda: quaternions_from_matrices(matrices), 1, args.calls, None),
        ('quaternions of 101 frames: scipy Rotation', lambda: Rotation.from_matrix(matrices).as_quat(), 1,
         args.calls, None),
    ]
    warm_start()
    for _, func, _, _, _ in cases:   # warm every cache once
        func()
    samples = {name: [] for name, *_ in cases}
    for _ in range(args.rounds):
        for name, func, per_call, calls, _ in cases:
            if name.startswith('slow solver, warm-started'):
                warm_start()
            start = time.process_time()
            for _ in range(calls):
                func()
            samples[name].append((time.process_time() - start) / (calls * per_call))
    median = {name: statistics.median(v) for name, v in samples.items()}
    slow = {'twist': median['slow solver: twist (shooting, DOP853 + brentq)'],
            'full': median['slow solver: twist + tip pose (12 ODEs)']}

    warm = {'twist': median['slow solver, warm-started: sweep, twist'],
            'full': median['slow solver, warm-started: sweep, with tips']}

    print(f'{"case":46s} {"slow / core":>12s} {"per input on this machine":>27s}')
    for name, _, _, _, base in cases:
        ratio = f'{slow[base] / median[name]:10.0f}x' if base else ''
        if base and name.startswith('sweep'):
            ratio = f'{warm[base] / median[name]:.0f}x (scratch {slow[base] / median[name]:.0f}x)'
        print(f'{name:46s} {ratio:>12s} {_fmt(median[name]):>27s}')
    print()
    def paired(case: str, baseline: str) -> float:
        # the median of the rounds' own ratios: load that changes between rounds cancels
        return statistics.median(a / b for a, b in zip(samples[case], samples[baseline]))

    solve_101 = 'solve, 101-sample centerline'
    with_jac = paired('solve with jacobian, 101-sample centerline', solve_101)
    print(f'solve with jacobian / solve (101 samples): {with_jac:6.2f}'
          f'   (the jacobian alone / solve: {with_jac - 1.0:.2f})')
    extended = paired('solve with jacobian, 101, extended 50 mm', 'solve, 101 samples, extended 50 mm')
    print(f'the same, extended 50 mm (three pieces):  {extended:6.2f}')
    two = paired('solve, 2-sample centerline (base, tip)', solve_101)
    quats = paired('quaternions of 101 frames: scipy Rotation', 'quaternions of 101 frames: core')
    print(f'solve 2 samples / solve 101 samples:   {two:6.2f}')
    print(f'scipy / core quaternions of 101 frames: {quats:5.2f}'
          ' (the solve itself builds none: its frames come as quaternions)')
    print(f'baseline for "twist" rows: slow twist; for the others: slow twist + tip pose; for '
          'the sweeps: the slow solver warm-started from the previous input (then from scratch). '
          f'Machine: {platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}; '
          f'CPU time, medians of {args.rounds} interleaved rounds (the ratios above: medians of '
          f'the rounds\' own ratios).')
    return 0


def _base_slope(ref, psi, twist):
    """alpha'(0) of the slow solver's root nearest the core's twist (bracketed scan)."""
    from scipy.optimize import brentq
    grid = np.linspace(-15.0, 15.0, 31)
    values = [ref.residual(psi, p) for p in grid]
    best = None
    for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
        if fa * fb <= 0.0:
            p = brentq(lambda p: ref.residual(psi, p), a, b, xtol=1e-13)
            if best is None or (abs(ref._shoot(psi, p)[0][0] - twist)
                                < abs(ref._shoot(psi, best)[0][0] - twist)):
                best = p
    return best


def _root_near(ref, psi, p0, step=0.01, xtol=1e-13):
    """alpha'(0) of the slow solver's root at ``psi`` started from ``p0`` (the previous
    input's root): secant steps from p0 (tol ``xtol``); should they fail, a bracket grown
    around p0 (``step``, doubling) and brentq at the same tolerance.
    """
    from scipy.optimize import brentq, newton
    try:
        return float(newton(lambda p: ref.residual(psi, p), p0, x1=p0 + 1e-3, tol=xtol,
                            maxiter=50))
    except (RuntimeError, OverflowError):
        pass
    f0 = ref.residual(psi, p0)
    if f0 == 0.0:
        return p0
    h = step
    while h < 64.0:
        for q in (p0 - h, p0 + h):
            fq = ref.residual(psi, q)
            if f0 * fq <= 0.0:
                a, b = sorted((p0, q))
                return brentq(lambda p: ref.residual(psi, p), a, b, xtol=xtol)
        h *= 2.0
    raise RuntimeError(f'no root near {p0} at input {psi}')


def _fmt(seconds: float) -> str:
    if seconds >= 1.0:
        return f'{seconds:.2f} s'
    if seconds >= 1e-3:
        return f'{seconds * 1e3:.2f} ms'
    return f'{seconds * 1e6:.1f} us'


if __name__ == '__main__':
    sys.exit(main())
