"""A render of the tubes at one input: ``python -m ctr_rig_driver.analysis.render``.

Usage::

    python -m ctr_rig_driver.analysis.render -o docs/tubes_render.png --rotation 90 --translation 0.02

Each tube is drawn as a body of its outer diameter along the predicted centerline (the
geometry the model node's markers carry), with the tip frame and the predicted twist:
the whole robot and its distal end, both with equal axes (``plots.plot_tubes``). The
tubes come from the parameter file (``--config``, default config/rig.yaml). Errors (an
output that exists without ``--force``, a translation outside the limits, a bad
parameter file): one line, exit 2.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys

from ctr_model.params import default_params_file, load_tube_set

from .plots import plot_tubes

__all__ = ['main']

EXIT_USAGE = 2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m ctr_rig_driver.analysis.render',
                                     description='Render the tubes at one input (PNG).')
    parser.add_argument('--output', '-o', required=True, metavar='PNG', help='image to write')
    parser.add_argument('--rotation', type=float, default=90.0, metavar='DEG',
                        help='input rotation of the inner tube, degrees (default 90)')
    parser.add_argument('--translation', type=float, default=0.02, metavar='M',
                        help='inner tube translation, m (default 0.02)')
    parser.add_argument('--config', default=None, metavar='YAML',
                        help='parameter file with the tubes (default config/rig.yaml)')
    parser.add_argument('--force', action='store_true', help='overwrite the image')
    ns = parser.parse_args(argv)
    out = Path(ns.output)
    try:
        if out.exists() and not ns.force:
            raise ValueError(f'{out} exists; use --force to overwrite it')
        if not out.parent.is_dir():
            raise ValueError(f'{out.parent}: no such folder')
        tubes = load_tube_set(ns.config or default_params_file())
        plot_tubes(tubes, math.radians(ns.rotation), ns.translation, out)
    except (ValueError, OSError) as exc:
        print(f'render: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}',
              file=sys.stderr)
        return EXIT_USAGE
    print(f'render: wrote {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
