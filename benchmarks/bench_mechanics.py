#!/usr/bin/env python3
"""Speed of the mechanics core beside the slow independent solver, in one process.

Prints a table of medians. The slow solver (tests/reference.py) shoots on alpha'(0)
with scipy's DOP853 and brentq; for the comparison it is run at a tolerance that gives
the same 1e-9 accuracy the core is held to, and is handed a bracket of the root (it
does not have to search for every equilibrium, so the ratio flatters it).
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for sub in ('ctr_model', 'tests'):
    sys.path.insert(0, str(ROOT / sub))

from ctr_model.mechanics import solve, sweep  # noqa: E402
from ctr_model.mechanics.torsion import branches  # noqa: E402
from ctr_model.params import load_tube_set  # noqa: E402

import reference  # noqa: E402


def timed(func, repeat):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times), max(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--params-file', default=str(ROOT / 'config' / 'rig.yaml'))
    parser.add_argument('--repeat', type=int, default=200)
    args = parser.parse_args()
    tubes = load_tube_set(args.params_file)
    rng = np.random.default_rng(1)
    inputs = iter(rng.uniform(0, 2 * math.pi, 10 * args.repeat))

    rows = []
    med, worst = timed(lambda: solve(tubes, next(inputs), samples=101), args.repeat)
    rows.append(('torsion solve, 101-sample centerline', med, worst, 1))
    solve_median = med
    med, worst = timed(lambda: solve(tubes, next(inputs), samples=0), args.repeat)
    rows.append(('torsion solve, twist only', med, worst, 1))
    twist_median = med

    def cold():
        branches.cache_clear()
        solve(tubes, next(inputs), samples=101)
    med, worst = timed(cold, max(20, args.repeat // 10))
    rows.append(('torsion solve, new tube set (cold cache)', med, worst, 1))

    grid = np.radians(np.arange(3600) / 10.0)
    med, worst = timed(lambda: sweep(tubes, grid), 7)
    rows.append(('sweep of 3600 inputs, twist only', med, worst, 3600))
    med, worst = timed(lambda: sweep(tubes, grid, with_tips=True), 3)
    rows.append(('sweep of 3600 inputs, with tip positions', med, worst, 3600))

    ref = reference.Reference(tubes, 0.0)
    saved = reference.RTOL, reference.ATOL
    reference.RTOL, reference.ATOL = 1e-10, 1e-12   # the tolerance that still meets 1e-9

    def slow_twist():
        psi = next(inputs)
        sol = solve(tubes, psi, samples=0)
        p0 = _base_slope(ref, psi, sol.distal_twist)
        return ref._shoot(psi, p0)[0][0]

    def slow_full():
        psi = next(inputs)
        sol = solve(tubes, psi, samples=0)
        p0 = _base_slope(ref, psi, sol.distal_twist)
        return ref.tip_pose(psi, p0)

    med, worst = timed(slow_twist, 10)
    rows.append(('slow solver: twist (shooting, DOP853 + brentq)', med, worst, 1))
    slow_twist_median = med
    med, worst = timed(slow_full, 5)
    rows.append(('slow solver: twist + tip pose (12 ODEs)', med, worst, 1))
    slow_full_median = med
    reference.RTOL, reference.ATOL = saved

    print(f'{"case":48s} {"median":>12s} {"max":>12s} {"per input":>12s}')
    for name, med, worst, count in rows:
        print(f'{name:48s} {_fmt(med):>12s} {_fmt(worst):>12s} {_fmt(med / count):>12s}')
    print()
    print(f'ratio slow/core, twist only:          {slow_twist_median / twist_median:8.0f}x')
    print(f'ratio slow/core, twist + centerline:  {slow_full_median / solve_median:8.0f}x')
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
            if best is None or abs(ref._shoot(psi, p)[0][0] - twist) < abs(ref._shoot(psi, best)[0][0] - twist):
                best = p
    return best


def _fmt(seconds: float) -> str:
    if seconds >= 1.0:
        return f'{seconds:.2f} s'
    if seconds >= 1e-3:
        return f'{seconds * 1e3:.2f} ms'
    return f'{seconds * 1e6:.0f} us'


if __name__ == '__main__':
    sys.exit(main())
