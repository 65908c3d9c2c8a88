"""The command line for N tubes under a tip load: joints by name, units, the load, any joint's
sweep, and one line with status 2 for every bad input (issue 21, item 2).

Most checks call main() in this process, as ``python -m ctr_model`` does (sys.exit(main())):
the same parser, the same output, no interpreter to start. One test runs the processes.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import CONFIG, ROOT, node_env
from ctr_model.__main__ import _json_ready, main
from ctr_model.mechanics import solve
from ctr_model.params import load_tube_set

THREE = ROOT / 'config' / 'three_tubes.yaml'
LOAD = ('--force', '0', '-0.098', '0', '--moment', '0', '0', '0.001', '--gravity', '0', '-9.81', '0')
WRENCH = (0.0, -0.098, 0.0, 0.0, 0.0, 0.001)
GRAVITY = (0.0, -9.81, 0.0)


def strict_json(text: str):
    """JSON as the standard has it: NaN and Infinity are not JSON."""
    def refuse(constant):
        raise AssertionError(f'{constant} in the output: not JSON')
    return json.loads(text, parse_constant=refuse)


def cli(capsys, *args):
    """(exit status, stdout, stderr) of ``python -m ctr_model ARGS``, in this process."""
    try:
        status = main([str(a) for a in args])
    except SystemExit as exit_:
        status = exit_.code
    out = capsys.readouterr()
    return status, out.out, out.err


def assert_same_numbers(got, expected, path='') -> None:
    """Every number of ``got`` within 1e-12 of ``expected``'s (NaN as null), the same keys."""
    if isinstance(expected, dict):
        assert set(got) == set(expected), path
        for key in expected:
            if key != 'solve_time':
                assert_same_numbers(got[key], expected[key], f'{path}.{key}')
    elif isinstance(expected, (list, tuple)):
        assert len(got) == len(expected), path
        for i, (g, e) in enumerate(zip(got, expected)):
            assert_same_numbers(g, e, f'{path}[{i}]')
    elif isinstance(expected, float) and not isinstance(expected, bool):
        if math.isfinite(expected):
            assert abs(got - expected) <= 1e-12, (path, got, expected)
        else:
            assert got is None, path
    else:
        assert got == expected, path


def test_three_tubes_loaded_solve_is_solve(capsys):
    """Joints by name and by --rotation/--translation, units, the wrench and gravity, the
    Jacobian and the compliance: the numbers solve() gives on the same inputs.
    """
    status, out, err = cli(capsys, 'solve', '--params-file', THREE, '--joint', 'middle_rotation=60deg',
                           '--joint', 'middle_translation=-12mm', '--rotation', '90deg',
                           '--translation', '0.02m', *LOAD, '--samples', '11', '--jacobian')
    assert status == 0 and err == ''
    result = strict_json(out)
    expected = solve(load_tube_set(THREE), (0.0, math.radians(60), math.radians(90)), (0.0, -0.012, 0.02),
                     samples=11, wrench=WRENCH, gravity=GRAVITY, jacobian=True)
    assert result['rotations'] == [0.0, math.radians(60), math.radians(90)]
    assert result['translations'] == [0.0, -0.012, 0.02]          # outer at 0: not given
    assert result['wrench'] == list(WRENCH) and result['gravity'] == list(GRAVITY)
    assert result['path'] == 'general' and len(result['tube_twists']) == 3
    assert_same_numbers(result, _json_ready(expected.as_dict()))
    jac = result['jacobian']
    assert jac['rows'] == ['x', 'y', 'z', 'wx', 'wy', 'wz']
    assert jac['columns'] == ['outer_rotation', 'middle_rotation', 'inner_rotation',
                              'outer_translation', 'middle_translation', 'inner_translation']
    assert np.array(jac['tip']).shape == (6, 6) and np.array(jac['compliance']).shape == (6, 6)
    assert jac['compliance_rows'] == jac['rows'] and jac['compliance_columns'] == ['fx', 'fy', 'fz',
                                                                                     'mx', 'my', 'mz']
    assert np.abs(np.array(jac['compliance']) - expected.jacobian.compliance).max() <= 1e-12


def test_units_and_joints_by_name_are_todays_two_tube_call(capsys):
    """On the paper's two tubes --joint inner_* and units give what today's call gives, bit for
    bit, and a negative value with a unit is a value, not an option.
    """
    def numbers(*args):
        status, out, err = cli(capsys, 'solve', '--params-file', CONFIG, '--samples', '5', *args)
        assert status == 0, err
        result = strict_json(out)
        del result['solve_time']
        return result

    today = numbers('--rotation', str(-math.pi / 2), '--translation', '0.01')
    assert numbers('--rotation', '-90deg', '--translation', '10mm') == today
    assert numbers('--joint', 'inner_rotation=-90deg', '--joint', 'inner_translation=10mm') == today
    assert numbers('--joint', f'inner_rotation={-math.pi / 2}rad', '--translation', '0.01m') == today
    assert 'jacobian' not in today and today['path'] == 'exact' and len(today['tube_twists']) == 2
    loaded = numbers('--rotation', '1', '--force', '0', '-1e-3', '0')      # -1e-3: a value
    assert loaded['wrench'] == [0.0, -1e-3, 0.0, 0.0, 0.0, 0.0] and loaded['path'] == 'general'


def test_joint_sweep_is_solve_from_input_to_input(capsys):
    """Three loaded tubes, the middle rotation swept with the other joints fixed: every line
    is solve() continued from the line before (previous=), the first from solve()'s start.
    """
    status, out, err = cli(capsys, 'sweep', '--params-file', THREE, '--joint-sweep',
                           'middle_rotation=0:360deg:60deg', '--joint', 'inner_rotation=1',
                           '--joint', 'middle_translation=-12mm', *LOAD)
    assert status == 0 and err == ''
    lines = [strict_json(line) for line in out.splitlines()]
    assert [ln['middle_rotation'] for ln in lines] == [math.radians(60.0 * k) for k in range(7)]
    tubes = load_tube_set(THREE)
    previous = None
    for line in lines:
        sol = solve(tubes, (0.0, line['middle_rotation'], 1.0), (0.0, -0.012, 0.0), samples=2,
                    previous=previous, wrench=WRENCH, gravity=GRAVITY)
        previous = sol
        expected = {'middle_rotation': line['middle_rotation'], 'distal_twist': sol.distal_twist,
                    'tip_position': sol.tip_position.tolist(), 'tube_twists': sol.tube_twists.tolist(),
                    'equilibria': len(sol.equilibria), 'stable': sol.stable, 'snapped': sol.snapped}
        assert_same_numbers(line, expected)
    status, out, _ = cli(capsys, 'sweep', '--params-file', THREE, '--joint-sweep',
                         'inner_translation=20mm:-20mm:10mm', '--rotation', '45deg')
    assert status == 0
    assert [strict_json(x)['inner_translation'] for x in out.splitlines()] == [0.02, 0.01, 0.0, -0.01, -0.02]
    status, out, _ = cli(capsys, 'sweep', '--params-file', THREE, '--start', '0', '--stop', '90deg',
                         '--step', '45deg', '--joint', 'middle_rotation=1')
    assert status == 0       # --start/--stop/--step: the innermost rotation, today's key
    assert [strict_json(x)['rotation'] for x in out.splitlines()] == [0.0, math.pi / 4, math.pi / 2]


def test_a_loaded_bistable_sweep_follows_its_branch_both_ways(tmp_path, capsys):
    """Forward and reverse sweeps under a tip force part where the branch folds (hysteresis):
    each line is solve() continued from the one before.
    """
    bistable = tmp_path / 'bistable.yaml'
    bistable.write_text(CONFIG.read_text().replace('precurvature: 4.2372881356', 'precurvature: 10.0')
                        .replace('precurvature: 3.4013605442', 'precurvature: 10.0'))
    tubes = load_tube_set(bistable)
    twist = {}
    for spec in ('0:360deg:20deg', '360deg:0:20deg'):
        status, out, err = cli(capsys, 'sweep', '--params-file', bistable, '--joint-sweep',
                               f'inner_rotation={spec}', '--force', '0', '-0.01', '0')
        assert status == 0, err
        previous = None
        for line in map(strict_json, out.splitlines()):
            sol = solve(tubes, line['inner_rotation'], samples=2, previous=previous,
                        wrench=(0.0, -0.01, 0.0, 0.0, 0.0, 0.0))
            previous = sol
            assert abs(line['distal_twist'] - sol.distal_twist) <= 1e-12
            assert line['tip_position'] == pytest.approx(sol.tip_position.tolist(), abs=1e-12)
            assert line['snapped'] == sol.snapped
            twist[spec, round(math.degrees(line['inner_rotation']))] = line['distal_twist']
    forward, reverse = twist['0:360deg:20deg', 220], twist['360deg:0:20deg', 220]
    assert math.degrees(reverse - forward) > 180.0       # two branches at 220 deg


def _transmissions(tmp_path):
    """Three tubes whose middle and inner carriages sit 0.3 m and 0.35 m behind the plate."""
    text = THREE.read_text()
    head, middle = text.split('      middle:')
    middle, inner = middle.split('      inner:')
    path = tmp_path / 'transmissions.yaml'
    rigid = 'transmission_length: 0.0'
    path.write_text(head + '      middle:' + middle.replace(rigid, 'transmission_length: 0.3')
                    + '      inner:' + inner.replace(rigid, 'transmission_length: 0.35'))
    return path


JOINTS = ('outer_rotation, middle_rotation, inner_rotation, outer_translation, middle_translation, '
          'inner_translation')
SOLVE = 'python -m ctr_model solve: '
SWEEP = 'python -m ctr_model sweep: '


@pytest.mark.parametrize('args, message', [
    # unknown joints
    (['--joint', 'wrist_rotation=1'],
     SOLVE + f"argument --joint: unknown joint 'wrist_rotation' (the tubes' joints: {JOINTS})"),
    (['--params-file', CONFIG, '--joint', 'outer_rotation=1'],
     SOLVE + "argument --joint: unknown joint 'outer_rotation' (the tubes' joints: inner_rotation, "
     "inner_translation)"),
    # a unit on the wrong quantity, an unknown unit
    (['--joint', 'middle_translation=90deg'],
     SOLVE + "argument --joint: middle_translation=90deg: 'deg' is a unit of angle, but middle_translation "
     "is a length (mm or m; a bare number is m)"),
    (['--rotation', '12mm'],
     SOLVE + "argument --rotation: 'mm' is a unit of length, but a rotation is an angle (deg or rad; a bare "
     "number is rad)"),
    (['--rotation', '1', '--translation', '2deg'],
     SOLVE + "argument --translation: 'deg' is a unit of angle, but a translation is a length (mm or m; a "
     "bare number is m)"),
    (['--rotation', '1', '--force', '0', '1mm', '0'],
     SOLVE + "argument --force: 'mm' is a unit of length, but a force is a bare number in N"),
    (['--rotation', '1', '--gravity', '0', '-9.81m', '0'],
     SOLVE + "argument --gravity: 'm' is a unit of length, but an acceleration is a bare number in m/s^2"),
    (['--rotation', '90degrees'],
     SOLVE + "argument --rotation: unknown unit 'degrees' in '90degrees': a rotation is an angle (deg or "
     "rad; a bare number is rad)"),
    (['--rotation', '1', '--force', '0', '3N', '0'],
     SOLVE + "argument --force: unknown unit 'N' in '3N': a force is a bare number in N"),
    # malformed values
    (['--joint', 'inner_rotation'],
     SOLVE + "argument --joint: expected NAME=VALUE (e.g. inner_rotation=90deg), got 'inner_rotation'"),
    (['--joint', 'inner_rotation=ninety'],
     SOLVE + "argument --joint: inner_rotation=ninety: expected a number, got 'ninety'"),
    (['--joint', 'inner_rotation=nan'],
     SOLVE + 'argument --joint: inner_rotation=nan: must be finite, got nan'),
    (['--rotation', '1', '--moment', '0', 'x', '0'],
     SOLVE + "argument --moment: expected a number, got 'x'"),
    # a wrench or gravity with the wrong count
    (['--rotation', '1', '--force', '1', '2'], SOLVE + 'argument --force: expected 3 arguments'),
    (['--rotation', '1', '--moment', '1'], SOLVE + 'argument --moment: expected 3 arguments'),
    (['--rotation', '1', '--gravity', '0', '-9.81'], SOLVE + 'argument --gravity: expected 3 arguments'),
    (['--rotation', '1', '--force', '1', '2', '3', '4'], 'python -m ctr_model: unrecognized arguments: 4'),
    # outside the limits (the core's line, named as the user gave the joint)
    (['--joint', 'middle_translation=200mm'],
     'ctr_model: middle_translation: 0.2 m is outside the limits [-0.1, 0.1] m'),
    (['--rotation', '1', '--translation', '-150mm'],
     'ctr_model: translation: -0.15 m is outside the limits [-0.1, 0.1] m'),
    (['--params-file', CONFIG, '--joint', 'inner_translation=0.3'],
     'ctr_model: inner_translation: 0.3 m is outside the limits [-0.1, 0.1] m'),
    (['--joint', 'middle_rotation=2e9'],
     'ctr_model: middle_rotation: 2e+09 rad is beyond +-1e+09 rad, where a float no longer resolves the '
     'twist'),
    # a joint given twice
    (['--joint', 'inner_rotation=1', '--joint', 'inner_rotation=2'],
     SOLVE + 'argument --joint: inner_rotation is given twice'),
    (['--rotation', '1', '--joint', 'inner_rotation=1'],
     SOLVE + 'argument --joint: inner_rotation is given by --rotation too (give it once)'),
    # gravity with nothing to act on; the joints missing
    (['--params-file', CONFIG, '--rotation', '1', '--gravity', '0', '0', '-9.81'],
     SOLVE + 'argument --gravity: no tube in the parameter file has a density (tubes.<name>.density, '
     'kg/m^3): gravity would act on nothing'),
    (['--translation', '10mm'], SOLVE + 'the following arguments are required: --rotation'),
    (['sweep'], SWEEP + 'the following arguments are required: --start, --stop, --step'),
    # sweeps
    (['sweep', '--joint-sweep', 'middle_rotation=0:360deg'],
     SWEEP + "argument --joint-sweep: expected NAME=START:STOP:STEP (e.g. middle_rotation=0:360deg:1deg), "
     "got 'middle_rotation=0:360deg'"),
    (['sweep', '--joint-sweep', 'middle_rotation=10:360deg:1deg'],
     SWEEP + "argument --joint-sweep: '10' has no unit beside parts that have one: give each part its unit "
     "(a bare number is rad)"),
    (['sweep', '--joint-sweep', 'middle_translation=0:10mm:1deg'],
     SWEEP + "argument --joint-sweep: middle_translation=1deg: 'deg' is a unit of angle, but "
     "middle_translation is a length (mm or m; a bare number is m)"),
    (['sweep', '--joint-sweep', 'middle_rotation=0:360deg:0deg'],
     SWEEP + 'argument --joint-sweep: step must be positive, got 0.0'),
    (['sweep', '--joint-sweep', 'elbow_rotation=0:1:1'],
     SWEEP + f"argument --joint-sweep: unknown joint 'elbow_rotation' (the tubes' joints: {JOINTS})"),
    (['sweep', '--joint-sweep', 'middle_rotation=0:1:1', '--start', '0'],
     SWEEP + 'argument --joint-sweep: not allowed with argument --start'),
    (['sweep', '--joint-sweep', 'middle_rotation=0:1:1', '--joint', 'middle_rotation=1'],
     SWEEP + 'argument --joint-sweep: middle_rotation is swept, so --joint cannot fix it'),
    (['sweep', '--start', '0', '--stop', '1', '--step', '1', '--rotation', '1'],
     SWEEP + 'argument --rotation: inner_rotation is swept by --start/--stop/--step, so --rotation cannot '
     'fix it'),
    (['sweep', '--joint-sweep', 'middle_translation=0:150mm:50mm'],      # refused before the first line
     'ctr_model: middle_translation: 0.15 m is outside the limits [-0.1, 0.1] m'),
])
def test_bad_input_is_one_line_and_status_2(capsys, args, message):
    command = args[0] if args[0] in ('solve', 'sweep') else 'solve'
    rest = args[1:] if args[0] in ('solve', 'sweep') else args
    if '--params-file' not in rest:
        rest = ['--params-file', THREE, *rest]
    status, out, err = cli(capsys, command, *rest)
    assert status == 2
    assert out == ''
    assert err == message + '\n'


def test_a_constraint_between_tube_ends_is_one_line(tmp_path, capsys):
    path = _transmissions(tmp_path)
    line = ('ctr_model: {}: 0.1 m puts the carriage of inner at or in front of the carriage of middle '
            '(0.25 m against 0.3 m behind the base plate)\n')
    assert cli(capsys, 'solve', '--params-file', path, '--rotation', '0', '--translation', '100mm') == (
        2, '', line.format('translation'))
    assert cli(capsys, 'sweep', '--params-file', path, '--joint-sweep', 'inner_translation=0:100mm:50mm') == (
        2, '', line.format('inner_translation'))
    status, out, _ = cli(capsys, 'solve', '--params-file', path, '--joint', 'inner_translation=40mm',
                         '--samples', '0')
    assert status == 0 and strict_json(out)['tip_position'] is None      # 0 samples: null


def test_json_has_no_nan():
    assert _json_ready({'a': [float('nan'), 1.0, (float('inf'), 2)], 'b': 'x'}) == {
        'a': [None, 1.0, [None, 2]], 'b': 'x'}


def test_the_process_prints_what_main_prints():
    """``python -m ctr_model`` itself (two processes at once): a three-tube loaded solve's JSON,
    and a bad value's one line with status 2 and no traceback.
    """
    solve_args = ['solve', '--params-file', str(THREE), '--joint', 'inner_rotation=-90deg',
                  '--joint', 'middle_translation=-12mm', *LOAD, '--samples', '3']
    bad_args = ['sweep', '--params-file', str(THREE), '--joint-sweep', 'inner_translation=0:1deg:1mm']
    procs = [subprocess.Popen([sys.executable, '-m', 'ctr_model', *args], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=node_env(), cwd=ROOT)
             for args in (solve_args, bad_args)]
    (out, err), (bad_out, bad_err) = (p.communicate(timeout=60) for p in procs)
    assert procs[0].returncode == 0, err
    expected = solve(load_tube_set(THREE), (0.0, 0.0, -math.pi / 2), (0.0, -0.012, 0.0), samples=3,
                     wrench=WRENCH, gravity=GRAVITY)
    assert_same_numbers(strict_json(out), _json_ready(expected.as_dict()))
    assert procs[1].returncode == 2 and bad_out == ''
    assert bad_err == (SWEEP + "argument --joint-sweep: inner_translation=1deg: 'deg' is a unit of angle, "
                       'but inner_translation is a length (mm or m; a bare number is m)\n')
