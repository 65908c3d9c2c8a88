"""Command line: ``python -m ctr_model solve|sweep ...``, JSON out, for people and scripts.

solve  prints one JSON object: distal_twist (rad), tip pose, centerline, twist profile,
       lambda and every equilibrium; with --jacobian also "jacobian": d (tip pose, distal
       twist) / d (rotation, translation), rows x y z wx wy wz, columns rotation
       translation, the translation column for increasing translation (extending) and
       "tip_retracting" for decreasing (they differ only where tube ends meet, e.g. 0).
sweep  prints one JSON line per input, following the branch in the sweep's direction.
Bad input exits with status 2 and one line naming the parameter and the reason.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from .mechanics import MODELS, TubeError, solve, sweep
from .params import ParameterFileError, load_tube_set


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and status 2, like every other user error here
        print(f'{self.prog}: {message}', file=sys.stderr)
        raise SystemExit(2)


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'must be finite, got {text}')
    return value


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog='python -m ctr_model', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    common = _Parser(add_help=False)
    common.add_argument('--params-file', required=True, help='ROS 2 parameter file with the tubes')
    common.add_argument('--node-name', default=None,
                        help='read the sections for this node too (default: the /** section only)')
    common.add_argument('--translation', type=_number, default=0.0, help='inner tube translation, m')
    common.add_argument('--model', choices=MODELS, default='torsion')
    one = sub.add_parser('solve', parents=[common], help='one input')
    one.add_argument('--rotation', type=_number, required=True, help='inner tube rotation, rad')
    one.add_argument('--samples', type=int, default=101, help='centerline points (0: none)')
    one.add_argument('--jacobian', action='store_true',
                     help='also print d (tip pose, distal twist) / d (rotation, translation)')
    many = sub.add_parser('sweep', parents=[common], help='a sweep of inputs')
    many.add_argument('--start', type=_number, required=True, help='first rotation, rad')
    many.add_argument('--stop', type=_number, required=True, help='last rotation, rad (included)')
    many.add_argument('--step', type=_number, required=True, help='rotation step, rad (> 0)')
    return parser


def _sweep_inputs(start: float, stop: float, step: float) -> np.ndarray:
    if step <= 0.0:
        raise TubeError('step', f'must be positive, got {step}')
    count = int(math.floor(abs(stop - start) / step + 1e-9)) + 1
    if count > 10_000_000:
        raise TubeError('step', f'{count} inputs is too many (at most 10000000)')
    direction = 1.0 if stop >= start else -1.0
    return start + direction * step * np.arange(count)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        tubes = load_tube_set(args.params_file, args.node_name)
        if args.command == 'solve':
            result = solve(tubes, args.rotation, args.translation, samples=args.samples, model=args.model,
                           jacobian=args.jacobian)
            json.dump(result.as_dict(), sys.stdout)
            sys.stdout.write('\n')
        else:
            inputs = _sweep_inputs(args.start, args.stop, args.step)
            result = sweep(tubes, inputs, args.translation, model=args.model, with_tips=True)
            for i, psi in enumerate(result.rotations):
                sys.stdout.write(json.dumps({
                    'rotation': float(psi),
                    'distal_twist': float(result.distal_twist[i]),
                    'tip_position': result.tip_position[i].tolist(),
                    'equilibria': int(result.n_equilibria[i]),
                    'stable': bool(result.stable[i]),
                    'snapped': bool(result.snapped[i]),
                }) + '\n')
    except (TubeError, ParameterFileError) as err:
        print(f'ctr_model: {err}', file=sys.stderr)
        return 2
    except BrokenPipeError:  # `... | head` closed the pipe: not an error
        return 0
    return 0


if __name__ == '__main__':
    sys.exit(main())
