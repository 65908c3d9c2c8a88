"""The command line: JSON out, and one line with status 2 for every user error."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from conftest import CONFIG, ROOT, node_env
from ctr_model.mechanics import solve
from ctr_model.params import load_tube_set


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, '-m', 'ctr_model', *args], capture_output=True, text=True,
                          env=node_env(), cwd=cwd, timeout=60)


def test_solve_prints_one_json_object():
    out = run('solve', '--params-file', str(CONFIG), '--rotation', str(math.pi / 2), '--samples', '11')
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    for key in ('distal_twist', 'tip_position', 'tip_orientation', 'centerline', 's', 'twist_profile',
                'lambda', 'equilibria'):
        assert key in result
    assert math.degrees(result['distal_twist']) == pytest.approx(66.4169, abs=5e-5)
    assert len(result['centerline']) == 11 and len(result['s']) == 11
    assert result['equilibria'] == [{'distal_twist': result['distal_twist'], 'stable': True}]
    expected = solve(load_tube_set(CONFIG), math.pi / 2, samples=11)
    assert result['tip_position'] == pytest.approx(expected.tip_position.tolist(), abs=1e-15)


def test_sweep_prints_one_line_per_input():
    out = run('sweep', '--params-file', str(CONFIG), '--start', '0', '--stop', str(2 * math.pi),
              '--step', str(math.pi / 4), '--translation', '0.01')
    assert out.returncode == 0, out.stderr
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(lines) == 9
    assert [ln['rotation'] for ln in lines] == pytest.approx([k * math.pi / 4 for k in range(9)])
    tubes = load_tube_set(CONFIG)
    for line in lines:
        expected = solve(tubes, line['rotation'], 0.01).distal_twist
        assert line['distal_twist'] == pytest.approx(expected, abs=1e-12)
        assert line['equilibria'] == 1 and len(line['tip_position']) == 3


def test_reverse_sweep_runs_downwards():
    out = run('sweep', '--params-file', str(CONFIG), '--start', '1', '--stop', '0', '--step', '0.5')
    assert [json.loads(x)['rotation'] for x in out.stdout.splitlines()] == [1.0, 0.5, 0.0]


@pytest.mark.parametrize('args, message', [
    (['solve', '--params-file', 'missing.yaml', '--rotation', '1'],
     'ctr_model: params-file missing.yaml: no such file'),
    (['solve', '--params-file', str(CONFIG), '--rotation', 'nan'],
     'python -m ctr_model solve: argument --rotation: must be finite, got nan'),
    (['solve', '--params-file', str(CONFIG), '--rotation', '1', '--translation', '0.3'],
     'ctr_model: translation: 0.3 m is outside the limits [-0.1, 0.1] m'),
    (['sweep', '--params-file', str(CONFIG), '--start', '0', '--stop', '1', '--step', '0'],
     'ctr_model: step: must be positive, got 0.0'),
    (['solve', '--params-file', str(CONFIG), '--rotation', '1', '--model', 'x'],
     "python -m ctr_model solve: argument --model: invalid choice: 'x' "
     "(choose from 'torsion', 'rigid', 'in_plane')"),
])
def test_bad_input_exits_2_with_one_line(args, message):
    out = run(*args)
    assert out.returncode == 2
    assert out.stdout == ''
    assert out.stderr.strip() == message
    assert 'Traceback' not in out.stderr


@pytest.mark.parametrize('yaml_text, message', [
    ('/**:\n  ros__parameters:\n    tubes:\n      outer: {outer_diameter: -1}\n',
     'tubes.outer.outer_diameter: must be positive, got -1.0'),
    ('/**:\n  ros__parameters:\n    tubes: {}\n', 'tubes.outer.outer_diameter: missing'),
    ('other_node:\n  ros__parameters: {}\n',
     "no section applies to any node (no /** section) (sections: 'other_node')"),
    ('/**: [unclosed\n', 'not valid YAML at line'),
])
def test_bad_tube_files(tmp_path, yaml_text, message):
    text = CONFIG.read_text()
    path = tmp_path / 'bad.yaml'
    if 'outer_diameter: -1' in yaml_text:
        text = text.replace('outer_diameter: 2.591e-3', 'outer_diameter: -1')
        path.write_text(text)
    else:
        path.write_text(yaml_text)
    out = run('solve', '--params-file', str(path), '--rotation', '1')
    assert out.returncode == 2
    assert message in out.stderr and out.stderr.count('\n') == 1
    assert 'Traceback' not in out.stderr


def test_wall_thicker_than_radius(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text(CONFIG.read_text().replace('wall_thickness: 0.200e-3', 'wall_thickness: 0.9e-3'))
    out = run('solve', '--params-file', str(path), '--rotation', '1')
    assert out.returncode == 2
    assert out.stderr.strip() == ('ctr_model: tubes.inner.wall_thickness: 0.0009 m is thicker than the '
                                  'radius 0.0008 m')


def test_mixed_integer_float_array_is_refused_like_rcl_does(tmp_path):
    path = tmp_path / 'mixed.yaml'
    path.write_text(CONFIG.read_text().replace('translation_limits: [-0.1, 0.1]',
                                               'translation_limits: [-0.1, 0]'))
    out = run('solve', '--params-file', str(path), '--rotation', '1')
    assert out.returncode == 2
    assert out.stderr.strip() == (f'ctr_model: params-file {path}: translation_limits: [-0.1, 0] mixes '
                                  'integers and floats (write 0 as 0.0: ROS arrays hold one type)')


def test_solve_prints_the_jacobian():
    out = run('solve', '--params-file', str(CONFIG), '--rotation', '1.0', '--samples', '2', '--jacobian')
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    jac = result['jacobian']
    assert jac['rows'] == ['x', 'y', 'z', 'wx', 'wy', 'wz'] and jac['columns'] == ['rotation', 'translation']
    assert len(jac['tip']) == 6 and all(len(row) == 2 for row in jac['tip'])
    expected = solve(load_tube_set(CONFIG), 1.0, samples=2, jacobian=True).jacobian
    assert np.array_equal(np.array(jac['tip']), expected.tip)
    assert np.array_equal(np.array(jac['tip_retracting']), expected.tip_retracting)
    assert jac['distal_twist'] == pytest.approx(expected.distal_twist.tolist(), abs=1e-15)
    assert jac['one_sided'] is True        # translation 0: the tube ends meet
    assert 'extending' in jac['translation_column']
    plain = json.loads(run('solve', '--params-file', str(CONFIG), '--rotation', '1.0',
                           '--samples', '2').stdout)
    assert 'jacobian' not in plain
