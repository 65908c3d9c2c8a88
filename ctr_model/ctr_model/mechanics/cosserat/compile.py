"""Compile the general path's integrator into numba's cache.

``python -m ctr_model.mechanics.cosserat.compile``.

The kernels (kernel.py) are compiled on their first call and cached beside their source
(__pycache__), so that every later process loads them in a fraction of a second. `make install`
runs this once, in parallel with the package installation, so that no test and no node pays the
compilation (about 15 s of CPU); anywhere else the first general-path solve does it once.
"""
from __future__ import annotations

import sys
import time


def compile_kernels() -> float:
    """One small solve that calls every kernel (a two-tube stack under a tip force, with the
    Jacobian); returns the seconds it took.
    """
    from ..tubes import Tube
    from ..solver import solve
    from .stack import TubeStack
    started = time.perf_counter()
    outer = Tube(2.591e-3, 0.292e-3, 7.0e10, 2.3e10, 4.0, 0.2)
    inner = Tube(1.6e-3, 0.2e-3, 7.0e10, 2.3e10, 3.0, 0.2, straight_length=0.1)
    stack = TubeStack((outer, inner), ('outer', 'inner'), ((0.0, 0.0), (-0.05, 0.05)))
    solve(stack, (0.0, 1.0), (0.0, 0.01), wrench=(0.01, 0.0, 0.0, 0.0, 0.0, 0.0), jacobian=True)
    return time.perf_counter() - started


if __name__ == '__main__':
    seconds = compile_kernels()
    print(f'ctr_model: the general path\'s integrator is compiled and cached ({seconds:.1f} s)',
          file=sys.stderr)
