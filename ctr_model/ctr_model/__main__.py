"""Command line: ``python -m ctr_model solve|sweep ...``, JSON out, for people and scripts.

solve  prints one JSON object: distal_twist (rad), tip pose, centerline, twist profile,
       lambda, every equilibrium and tube_twists (every tube's distal twist); with
       --jacobian also "jacobian": for two unloaded tubes d (tip pose, distal twist) /
       d (rotation, translation), rows x y z wx wy wz, columns rotation translation, the
       translation column for increasing translation (extending) and "tip_retracting" for
       decreasing (they differ only where tube ends meet, e.g. 0); for N tubes or a load one
       column per joint (named) and the tip compliance (rows x..wz, columns fx..mz).
sweep  prints one JSON line per input, following the branch in the sweep's direction: the
       inner rotation (--start/--stop/--step) or any one joint (--joint-sweep
       JOINT=START:STOP:STEP), the other joints fixed, under the load if one is given.
Joints by name: --joint JOINT=VALUE (repeatable; a joint not given stays at 0); --rotation
and --translation are the innermost tube's. A tip load: --force FX FY FZ (N), --moment MX MY
MZ (N m, about the tip), base frame; --gravity GX GY GZ (m/s^2, on the tubes with a density).
An angle or a length takes a unit: 90deg, 1.5708rad, -12mm, 0.02m (a bare number is rad or m).
Bad input exits with status 2 and one line naming the parameter and the reason.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys

from .cli_arguments import (ACCELERATION, ANGLE, FORCE, LENGTH, MOMENT, ArgumentProblem, Joints,
                            joint_setting, joint_sweep, sweep_values, value_of)
from .mechanics import MODELS, TubeError, TubeSet, solve, sweep
from .params import ParameterFileError, load_tube_set

PROG = 'python -m ctr_model'
# argparse takes an argument that starts with '-' and is not a plain negative number for an
# option: -90deg, -12mm and -1e-3 are values here (no option starts with a digit)
_NEGATIVE_VALUE = re.compile(r'^-\.?\d')


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_VALUE

    def error(self, message):  # one line and status 2, like every other user error here
        print(f'{self.prog}: {message}', file=sys.stderr)
        raise SystemExit(2)


# What each command needs, in argparse's order (its message lists them so): (dest, option,
# given instead by).
_REQUIRED = {
    'solve': (('params_file', '--params-file', None), ('rotation', '--rotation', 'joint')),
    'sweep': (('params_file', '--params-file', None), ('start', '--start', 'joint_sweep'),
              ('stop', '--stop', 'joint_sweep'), ('step', '--step', 'joint_sweep')),
}


def _parser() -> tuple[argparse.ArgumentParser, dict]:
    parser = _Parser(prog=PROG, description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    common = _Parser(add_help=False)
    common.add_argument('--params-file', help='ROS 2 parameter file with the tubes (required)')
    common.add_argument('--node-name', default=None,
                        help='read the sections for this node too (default: the /** section only)')
    common.add_argument('--translation', type=value_of(LENGTH, 'a translation'), default=None,
                        help='innermost tube translation, m (or mm); default 0')
    common.add_argument('--model', choices=MODELS, default='torsion')
    common.add_argument('--joint', action='append', type=joint_setting, metavar='JOINT=VALUE',
                        help='a joint by name, e.g. middle_translation=-12mm or inner_rotation=90deg '
                             '(repeatable; a joint not given stays at 0)')
    common.add_argument('--force', nargs=3, type=value_of(FORCE, 'a force'), metavar=('FX', 'FY', 'FZ'),
                        help='force at the tip, N, base frame')
    common.add_argument('--moment', nargs=3, type=value_of(MOMENT, 'a moment'), metavar=('MX', 'MY', 'MZ'),
                        help='moment about the tip, N m, base frame')
    common.add_argument('--gravity', nargs=3, type=value_of(ACCELERATION, 'an acceleration'),
                        metavar=('GX', 'GY', 'GZ'),
                        help='m/s^2, base frame, on the tubes whose density the file gives')
    one = sub.add_parser('solve', parents=[common], help='one input')
    one.add_argument('--rotation', type=value_of(ANGLE, 'a rotation'), default=None,
                     help='innermost tube rotation, rad (or deg); required unless --joint is given')
    one.add_argument('--samples', type=int, default=101, help='centerline points (0: none)')
    one.add_argument('--jacobian', action='store_true',
                     help='also print d (tip pose, twists) / d (joints) (and the compliance under a load '
                          'or for N tubes)')
    many = sub.add_parser('sweep', parents=[common], help='a sweep of inputs')
    many.add_argument('--start', type=value_of(ANGLE, 'a rotation'),
                      help='first innermost rotation, rad (or deg)')
    many.add_argument('--stop', type=value_of(ANGLE, 'a rotation'),
                      help='last innermost rotation, rad (included)')
    many.add_argument('--step', type=value_of(ANGLE, 'a rotation'), help='rotation step, rad (> 0)')
    many.add_argument('--joint-sweep', type=joint_sweep, metavar='JOINT=START:STOP:STEP',
                      help='sweep any one joint instead, e.g. middle_rotation=0:360deg:1deg or '
                           'inner_translation=-20mm:20mm:1mm (stop included)')
    many.add_argument('--rotation', type=value_of(ANGLE, 'a rotation'), default=None,
                      help='innermost tube rotation while --joint-sweep sweeps another joint')
    return parser, {'solve': one, 'sweep': many}


def _parse(argv) -> argparse.Namespace:
    """parse_args, with the options that --joint or --joint-sweep make optional checked as
    argparse checks required ones (the same message) and before unknown arguments.
    """
    parser, commands = _parser()
    args, extras = parser.parse_known_args(argv)
    missing = [option for dest, option, instead in _REQUIRED[args.command]
               if getattr(args, dest) is None and not (instead and getattr(args, instead))]
    if missing:
        commands[args.command].error('the following arguments are required: ' + ', '.join(missing))
    if extras:
        parser.error('unrecognized arguments: ' + ' '.join(extras))
    args.prog = commands[args.command].prog
    return args


def _loads(args, tubes) -> tuple:
    """(wrench, gravity) for solve(): None where not given; a force without a moment has a
    zero moment and the other way round.
    """
    wrench = None
    if args.force is not None or args.moment is not None:
        wrench = tuple(args.force or (0.0,) * 3) + tuple(args.moment or (0.0,) * 3)
    gravity = None if args.gravity is None else tuple(args.gravity)
    if gravity is not None and (isinstance(tubes, TubeSet) or all(rho is None for rho in tubes.densities)):
        raise ArgumentProblem('--gravity', 'no tube in the parameter file has a density '
                              '(tubes.<name>.density, kg/m^3): gravity would act on nothing')
    return wrench, gravity


def _json_ready(value):
    """``value`` with every NaN or infinity as None (JSON has neither)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    return value


def _write(obj) -> None:
    sys.stdout.write(json.dumps(_json_ready(obj), allow_nan=False) + '\n')


def _solve(args, tubes, joints: Joints) -> None:
    wrench, gravity = _loads(args, tubes)
    rotation, translation = joints.inputs()
    result = solve(tubes, rotation, translation, samples=args.samples, model=args.model,
                   jacobian=args.jacobian, wrench=wrench, gravity=gravity)
    _write(result.as_dict())


def _sweep(args, tubes, joints: Joints) -> None:
    wrench, gravity = _loads(args, tubes)
    if args.joint_sweep is not None:
        given = [f'--{dest}' for dest in ('start', 'stop', 'step') if getattr(args, dest) is not None]
        if given:
            raise ArgumentProblem('--joint-sweep', f'not allowed with argument {given[0]}')
        joint, inputs = joints.sweep(args.joint_sweep)
        key = joint
    else:
        joint, key = joints.innermost['rotation'], 'rotation'
        if joint in joints.given_by:
            raise ArgumentProblem(joints.given_by[joint], f'{joint} is swept by --start/--stop/--step, so '
                                  f'{joints.given_by[joint]} cannot fix it')
        inputs = sweep_values(args.start, args.stop, args.step)
        if isinstance(tubes, TubeSet) and wrench is None and gravity is None:
            _exact_sweep(args, tubes, inputs, joints.values[joints.innermost['translation']])
            return
    joints.check(joints.with_value(joint, float(inputs[-1])))   # the whole range before the first line
    previous = None
    for value in inputs.tolist():
        rotation, translation = joints.inputs(joints.with_value(joint, value))
        sol = solve(tubes, rotation, translation, samples=2, model=args.model, previous=previous,
                    wrench=wrench, gravity=gravity)
        previous = sol
        _write({key: value, 'distal_twist': sol.distal_twist, 'tip_position': sol.tip_position.tolist(),
                'tube_twists': sol.tube_twists.tolist(), 'equilibria': len(sol.equilibria),
                'stable': sol.stable, 'snapped': sol.snapped})


def _exact_sweep(args, tubes, inputs, translation: float) -> None:
    """Two unloaded tubes swept in the inner rotation: mechanics.sweep, as it always was."""
    result = sweep(tubes, inputs, translation, model=args.model, with_tips=True)
    for i, psi in enumerate(result.rotations):
        sys.stdout.write(json.dumps({
            'rotation': float(psi),
            'distal_twist': float(result.distal_twist[i]),
            'tip_position': result.tip_position[i].tolist(),
            'equilibria': int(result.n_equilibria[i]),
            'stable': bool(result.stable[i]),
            'snapped': bool(result.snapped[i]),
        }) + '\n')


def main(argv=None) -> int:
    args = _parse(argv)
    try:
        tubes = load_tube_set(args.params_file, args.node_name)
        joints = Joints(tubes)
        try:
            joints.set_all(args.joint, args.rotation, args.translation)
            (_solve if args.command == 'solve' else _sweep)(args, tubes, joints)
        except TubeError as err:   # named as the user gave it: --translation, --joint inner_translation
            raise TubeError(joints.label(err.parameter), err.reason) from None
    except ArgumentProblem as err:
        print(f'{args.prog}: {err}', file=sys.stderr)
        return 2
    except (TubeError, ParameterFileError) as err:
        print(f'ctr_model: {err}', file=sys.stderr)
        return 2
    except BrokenPipeError:  # `... | head` closed the pipe: not an error
        return 0
    return 0


if __name__ == '__main__':
    sys.exit(main())
