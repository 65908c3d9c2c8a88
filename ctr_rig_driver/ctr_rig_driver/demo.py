"""``make demo``: the paper's experiment end to end on the simulated rig, then the report.

Usage::

    python -m ctr_rig_driver.demo                 # 0 -> 360 -> 0 deg, 1 deg steps, 3 repetitions
    python -m ctr_rig_driver.demo --step 10       # any experiment option passes through

Brings up the model node, the simulated rig (the paper's hysteresis and friction noise)
and the recorder, runs the default protocol, takes everything down, analyses the bag and
prints where everything went and the headline numbers.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from .experiment import cli as experiment


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    started = time.monotonic()
    print('demo: the twist experiment of Bai & Xing (ROBIO 2012) on the simulated rig: '
          'input 0 -> 360 -> 0 deg, model node + rig driver + recorder', flush=True)
    result: dict = {}
    status = experiment.main(argv, result=result)
    total = time.monotonic() - started
    out = result.get('output')
    summary = result.get('summary')
    if status != 0 or summary is None or out is None:
        print(f'demo: failed (status {status}) after {total:.0f} s'
              + (f'; see {out}/logs/' if out else ''), file=sys.stderr)
        return status or 1
    out = Path(out).resolve()
    print()
    print(f'demo: done in {total:.0f} s. Outputs in {out}/')
    descriptions = {
        'fig8': 'model twist vs input (line), forward readings averaged (dots)  [Fig. 8]',
        'fig9': 'forward vs reverse readings, largest difference annotated    [Fig. 9]',
        'centerline': '3-D predicted centerline at several inputs',
        'calibration': 'residuals before/after the least-squares calibration',
        'csv': 'one row per step: input, direction, repetition, reading, model',
        'summary': 'loop width, model errors per repetition, calibration, message counts',
    }
    print(f'  {"bag/":22s} rosbag2 bag (MCAP), every topic under /ctr and /diagnostics')
    for kind, name in summary['outputs'].items():
        print(f'  {name:22s} {descriptions.get(kind, "")}')
    print(f'  {"experiment.json":22s} protocol, options, timing;  logs/: the nodes\' output')
    return 0


if __name__ == '__main__':
    sys.exit(main())
