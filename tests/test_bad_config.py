"""Bad configuration, at start and at runtime, for the model node and the rig driver.

Promise: a configuration a node cannot use is refused at start with exit status 2 and ONE
line on stderr (``<node>: parameter: reason``), never a traceback; an integer where a
double is expected (``1`` for ``1.0``) is accepted, as ROS users expect. At runtime a bad
change through the SetParameters service is refused with a reason and leaves the node
exactly as it was (parameters and behaviour).
"""
from __future__ import annotations

import math

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.parameter import Parameter

from conftest import CONFIG
from ctr_model.mechanics import solve
from ctr_model.node.model_node import startup_check as model_startup_check
from ctr_msgs_py import contract
from ctr_msgs_py.node import startup_problem
from ctr_rig_driver.nodes.rig_driver import startup_check as rig_startup_check
from test_model_node import NODE as MODEL, TUBES, ModelHarness, assert_matches

RIG = ('-m', 'ctr_rig_driver.nodes.rig_driver')
NODES = {'ctr_model': MODEL, 'ctr_rig_driver': RIG}
STARTUP_CHECKS = {'ctr_model': model_startup_check, 'ctr_rig_driver': rig_startup_check}

FILES = {
    # a string where a double is expected
    'string_double': '/**:\n  ros__parameters:\n    tubes:\n      inner:\n'
                     '        precurvature: "abc"\n',
    'bool_double': '/**:\n  ros__parameters:\n    tubes:\n      outer:\n'
                   '        youngs_modulus: true\n',
    'nan_double': '/**:\n  ros__parameters:\n    tubes:\n      outer:\n'
                  '        curved_length: .nan\n',
    # the inner tube does not fit in the outer one
    'impossible': '/**:\n  ros__parameters:\n    tubes:\n      inner:\n'
                  '        outer_diameter: 3.0e-3\n',
    'thick_wall': '/**:\n  ros__parameters:\n    tubes:\n      outer:\n'
                  '        wall_thickness: 0.01\n',
    'bad_limits': '/**:\n  ros__parameters:\n    translation_limits: [0.1, -0.1]\n',
    # keyed to a node name that does not exist (a typo): rcl would silently ignore it
    'other_node': '/ctr_modle:\n  ros__parameters:\n    tubes:\n      inner:\n'
                  '        precurvature: 4.0\n',
    'mixed_array': '/**:\n  ros__parameters:\n    translation_limits: [-0.1, 0]\n',
    'not_a_mapping': '- 1\n- 2\n',
    'empty': '',
}

# Refused by the start-up check before rclpy.init (ctr_msgs_py.node.startup_problem):
# checked in process for both node names (fast), and across processes for a few below.
FILE_PROBLEMS = [
    ('string_double', "tubes.inner.precurvature: expected a number, got 'abc'"),
    ('bool_double', 'tubes.outer.youngs_modulus: expected a number, got True'),
    ('nan_double', 'tubes.outer.curved_length: must be finite'),
    ('impossible', 'tubes.inner.outer_diameter: 0.003 m does not fit in the outer tube'),
    ('thick_wall', 'tubes.outer.wall_thickness: '),
    ('bad_limits', 'translation_limits'),
    ('other_node', 'no section applies to node'),
    ('not_a_mapping', 'expected node sections'),
    ('empty', 'expected node sections'),
]

CASES = [
    # (id, ros args after --ros-args, text expected in the one line)
    ('missing-file', ['--params-file', 'no/such/rig.yaml'], 'no such file'),
    ('string-for-double-file', ['--params-file', '{string_double}'],
     "tubes.inner.precurvature: expected a number, got 'abc'"),
    ('other-node', ['--params-file', '{other_node}'], 'no section applies to node'),
    ('impossible-tubes-arg', ['-p', 'tubes.inner.outer_diameter:=0.003'],
     'tubes.inner.outer_diameter: '),
    ('string-for-double-arg', ['-p', 'tubes.inner.precurvature:=abc'],
     "tubes.inner.precurvature: expected a number, got 'abc' (-p tubes.inner.precurvature)"),
    ('string-for-node-double', ['-p', 'diagnostics_period:=fast'], 'diagnostics_period: '),
    # rcl would silently drop a -p whose type differs from the file's value: checked first
    ('string-for-double-arg-over-file',
     ['--params-file', str(CONFIG), '-p', 'tubes.inner.precurvature:=abc'],
     "tubes.inner.precurvature: expected a number, got 'abc' (-p tubes.inner.precurvature)"),
]


def _files(tmp_path):
    paths = {}
    for name, text in FILES.items():
        paths[name] = tmp_path / f'{name}.yaml'
        paths[name].write_text(text)
    return paths


def run_to_exit(start_process, node, args, timeout=20.0):
    """Start the node; its exit status and non-empty stderr lines. A node still running
    after ``timeout`` (scaled; a start takes ~2 s) accepted the configuration: None."""
    proc = start_process(*NODES[node], '--ros-args', *args)
    if proc.wait_exit(timeout) is None:
        proc.stop()
        return None, [], proc
    status = proc.stop()
    return status, [line for line in proc.stderr.splitlines() if line.strip()], proc


def _case(c):
    if hasattr(c, 'marks'):
        return pytest.param(*c.values[1:], id=c.values[0], marks=c.marks)
    return pytest.param(*c[1:], id=c[0])


@pytest.mark.parametrize('node', sorted(NODES))
@pytest.mark.parametrize('name, text', FILE_PROBLEMS, ids=[f[0] for f in FILE_PROBLEMS])
def test_params_file_problems_are_one_line(node, name, text, tmp_path):
    path = _files(tmp_path)[name]
    problem = startup_problem(node, ['x', '--ros-args', '--params-file', str(path)],
                              STARTUP_CHECKS[node])
    assert problem is not None and text in problem and '\n' not in problem, problem


@pytest.mark.parametrize('node', sorted(NODES))
@pytest.mark.parametrize('args, text', [_case(c) for c in CASES])
def test_bad_configuration_at_start_exits_2_with_one_line(node, args, text, start_process,
                                                          tmp_path, request):
    paths = _files(tmp_path)
    args = [a.format(**paths) for a in args]
    timeout = 20.0
    status, lines, proc = run_to_exit(start_process, node, args, timeout=timeout)
    assert status == 2, (status, proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f'{node}: ') and text in lines[0], lines[0]
    assert 'Traceback' not in proc.stdout + proc.stderr


@pytest.mark.parametrize('node', ['ctr_model', 'ctr_rig_driver'])
def test_mixed_int_double_array_in_file_is_refused_in_one_line(node, start_process, tmp_path):
    """rcl's own YAML parser refuses `[-0.1, 0]` (a sequence of mixed types): the node must
    still exit 2 with one line, not a traceback from rclpy.init."""
    paths = _files(tmp_path)
    status, lines, proc = run_to_exit(start_process, node, ['--params-file',
                                                            str(paths['mixed_array'])])
    assert 'Traceback' not in proc.stderr, proc.stderr
    assert status == 2 and len(lines) == 1 and lines[0].startswith(f'{node}: '), proc.stderr


@pytest.mark.parametrize('args, text', [
    (['-p', 'plant.rotation_rate:=fast'], 'plant.rotation_rate: '),
    (['-p', 'publish_rate:=5000.0'], 'publish_rate: '),
    (['-p', 'plant.model:=elastic'], 'plant.model: '),
], ids=['string-rate', 'publish-rate-range', 'model'])
def test_rig_driver_bad_plant_parameters_exit_2(args, text, start_process):
    status, lines, proc = run_to_exit(start_process, 'ctr_rig_driver', args)
    assert status == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith('ctr_rig_driver: ') and text in lines[0], lines[0]


# --- integers for doubles are accepted ------------------------------------------------------

INT_FILE = ('/**:\n  ros__parameters:\n    tubes:\n      inner:\n        precurvature: 4\n'
            '        straight_length: 0\n        transmission_length: 0\n'
            '/ctr_model:\n  ros__parameters:\n    diagnostics_period: 1\n'
            '/ctr_rig_driver:\n  ros__parameters:\n    publish_rate: 100\n'
            '    diagnostics_period: 1\n    plant:\n      rotation_rate: 5\n')


def call(client, srv_type, name, request, timeout=10.0):
    cli = client.node.create_client(srv_type, name)
    try:
        assert client.wait_for(cli.service_is_ready, timeout), name
        future = cli.call_async(request)
        assert client.wait_for(future.done, timeout), f'{name} did not answer'
        return future.result()
    finally:
        client.node.destroy_client(cli)


def get_parameters(client, node, *names):
    values = call(client, GetParameters, f'/{node}/get_parameters',
                  GetParameters.Request(names=list(names))).values
    return {n: Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
            for n, v in zip(names, values)}


def set_parameters(client, node, **values):
    request = SetParameters.Request(
        parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    return call(client, SetParameters, f'/{node}/set_parameters', request).results


def test_integers_for_doubles_are_accepted_by_both_nodes(start_process, ros_client, tmp_path):
    path = tmp_path / 'ints.yaml'
    path.write_text(INT_FILE)
    model = start_process(*MODEL, '--ros-args', '--params-file', str(path),
                          '-p', 'initial_rotation:=1', '-p', 'samples:=21')
    rig = start_process(*RIG, '--ros-args', '--params-file', str(path),
                        '-p', 'plant.translation_rate:=1')
    m = ModelHarness(ros_client, model).wait_ready()
    got = get_parameters(ros_client, 'ctr_model', 'tubes.inner.precurvature',
                         'tubes.inner.straight_length', 'diagnostics_period', 'initial_rotation')
    assert got == {'tubes.inner.precurvature': 4.0, 'tubes.inner.straight_length': 0.0,
                   'diagnostics_period': 1.0, 'initial_rotation': 1.0}
    assert all(isinstance(v, float) for v in got.values())
    tubes = TUBES.with_changes(inner={'precurvature': 4.0})
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (0.5, 0.01))
    _, path_msg, frames = m.wait_prediction(0.5, 0.01, stamp)
    assert_matches(solve(tubes, 0.5, 0.01, samples=21), path_msg, frames)

    assert ros_client.wait_for(lambda: rig.alive() and ros_client.node.count_publishers(
        contract.RIG_JOINT_STATES) > 0, 20.0), rig.stderr
    got = get_parameters(ros_client, 'ctr_rig_driver', 'publish_rate', 'plant.rotation_rate',
                         'plant.translation_rate', 'tubes.inner.precurvature')
    assert got == {'publish_rate': 100.0, 'plant.rotation_rate': 5.0,
                   'plant.translation_rate': 1.0, 'tubes.inner.precurvature': 4.0}
    assert all(isinstance(v, float) for v in got.values())
    assert model.stop() == 0 and rig.stop() == 0, model.stderr + rig.stderr


# --- at runtime: refused, node unchanged ----------------------------------------------------

MODEL_REFUSED = {
    'tubes.inner.precurvature': 'abc',               # a string for a double
    'tubes.outer.youngs_modulus': True,              # a bool for a double
    'tubes.outer.curved_length': math.nan,
    'tubes.inner.outer_diameter': 3.0e-3,            # impossible tubes
    'translation_limits': ['a', 'b'],
    'samples': 'many',
    'diagnostics_period': 1000.0,                    # out of range
    'model': 3.0,
}


def test_model_node_runtime_bad_changes_refused_and_node_unchanged(start_process, ros_client):
    proc = start_process(*MODEL, '--ros-args', '--params-file', str(CONFIG),
                         '-p', 'diagnostics_period:=0.2')
    m = ModelHarness(ros_client, proc).wait_ready()
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (1.0, 0.02))
    m.wait_prediction(1.0, 0.02, stamp)
    names = list(MODEL_REFUSED) + ['tubes.inner.outer_diameter', 'translation_limits']
    before = get_parameters(ros_client, 'ctr_model', *names)
    for name, value in MODEL_REFUSED.items():
        (result,) = set_parameters(ros_client, 'ctr_model', **{name: value})
        assert not result.successful, (name, value)
        assert result.reason and '\n' not in result.reason, (name, result.reason)
    assert get_parameters(ros_client, 'ctr_model', *names) == before
    # behaviour unchanged: the next command is predicted with the original tubes
    m.mark()
    stamp = m.send_joint_state(contract.JOINT_NAMES, (-2.0, -0.03))
    _, path, frames = m.wait_prediction(-2.0, -0.03, stamp)
    assert_matches(solve(TUBES, -2.0, -0.03), path, frames)
    # and an integer for a double is accepted at runtime
    (ok,) = set_parameters(ros_client, 'ctr_model', **{'tubes.outer.precurvature': 4})
    assert ok.successful, ok.reason
    assert proc.alive() and 'Traceback' not in proc.stderr


def test_rig_driver_runtime_bad_changes_refused_and_node_unchanged(start_process, ros_client):
    proc = start_process(*RIG, '--ros-args', '--params-file', str(CONFIG))
    assert ros_client.wait_for(lambda: ros_client.node.count_publishers(
        contract.RIG_JOINT_STATES) > 0 or not proc.alive(), 20.0), proc.stderr
    refused = {
        'plant.rotation_rate': 'fast',
        'plant.hysteresis_width': math.inf,
        'plant.seed': -5,
        'plant.model': 'elastic',
        'publish_rate': 5000.0,
        'tubes.inner.outer_diameter': 3.0e-3,
        'tubes.outer.wall_thickness': 'thin',
        'translation_limits': [0.1, -0.1],
    }
    before = get_parameters(ros_client, 'ctr_rig_driver', *refused)
    for name, value in refused.items():
        (result,) = set_parameters(ros_client, 'ctr_rig_driver', **{name: value})
        assert not result.successful, (name, value)
        assert result.reason and '\n' not in result.reason, (name, result.reason)
    assert get_parameters(ros_client, 'ctr_rig_driver', *refused) == before
    (ok,) = set_parameters(ros_client, 'ctr_rig_driver', **{'plant.rotation_rate': 5})
    assert ok.successful, ok.reason
    assert get_parameters(ros_client, 'ctr_rig_driver', 'plant.rotation_rate') == {
        'plant.rotation_rate': 5.0}
    assert proc.alive() and 'Traceback' not in proc.stderr
