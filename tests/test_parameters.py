"""Parameters as data (ctr_msgs_py.parameters) and the start-up checks built on them.

One ParameterSpec per parameter holds its type, bounds and choices; the descriptor
``ros2 param describe`` shows and every check (start-up, ``-p``, runtime) read them.
"""
from __future__ import annotations

import array
import math

import pytest

from ctr_msgs_py.node import descriptor, startup_problem
from ctr_msgs_py.param_file import ros_arguments
from ctr_msgs_py.parameters import ConfigError, ParameterSpec, check_all

RATE = ParameterSpec(100.0, 'rate of the steps', 'Hz', (1.0, 1000.0))
COUNT = ParameterSpec(8, 'play operators', bounds=(1, 1000))
MODE = ParameterSpec('receive', 'log time', one_of=('receive', 'source'))
LIMITS = ParameterSpec([-0.1, 0.1], 'limits', 'm')
TOPICS = ParameterSpec([], 'topics', list_of=str)


@pytest.mark.parametrize('spec, value, expected', [
    (RATE, 5, 5.0),                      # an integer for a double
    (RATE, 1000.0, 1000.0),
    (COUNT, 2.0, 2),                     # an integral double for an integer
    (MODE, 'source', 'source'),
    (LIMITS, (-0.05, 0), [-0.05, 0.0]),
    (LIMITS, array.array('d', [-0.05, 0.05]), [-0.05, 0.05]),   # as rclpy hands a double array
    (TOPICS, ['/a'], ['/a']),
])
def test_accepted_values_come_back_in_the_parameters_type(spec, value, expected):
    checked = spec.check('x', value)
    assert checked == expected and type(checked) is type(expected)


@pytest.mark.parametrize('spec, value, message', [
    (RATE, 5000.0, 'publish_rate: 5000.0 Hz is outside the range [1, 1000] Hz'),
    (RATE, 'fast', "publish_rate: expected a number, got 'fast'"),
    (RATE, True, 'publish_rate: expected a number, got True'),
    (RATE, math.nan, 'publish_rate: must be finite, got nan'),
    (COUNT, 2.5, 'publish_rate: expected an integer, got 2.5'),
    (COUNT, 0, 'publish_rate: 0 is outside the range [1, 1000]'),
    (MODE, 'wall', "publish_rate: 'wall' is not one of receive, source"),
    (LIMITS, 'a', "publish_rate: expected a list, got 'a'"),
    (LIMITS, ['a', 0.1], "publish_rate: expected a number, got 'a'"),
    (TOPICS, [3], 'publish_rate: expected a string, got 3'),
])
def test_refused_values_name_the_parameter_and_the_reason(spec, value, message):
    with pytest.raises(ConfigError) as err:
        spec.check('publish_rate', value)
    assert str(err.value) == message and err.value.parameter == 'publish_rate'


def test_the_descriptor_shows_what_the_check_enforces():
    d = descriptor('publish_rate', RATE)
    assert d.description == 'rate of the steps' and d.additional_constraints == 'units: Hz'
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (1.0, 1000.0)
    d = descriptor('hysteresis_elements', COUNT)
    assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (1, 1000)
    assert descriptor('log_time', MODE).additional_constraints == 'one of: receive, source'


def test_check_all_checks_only_the_named_parameters():
    specs = {'rate': RATE, 'count': COUNT}
    assert check_all(specs, {'plant.rate': 3, 'other': 'x'}, prefix='plant.') == {'plant.rate': 3.0}
    with pytest.raises(ConfigError, match=r'^plant\.count: '):
        check_all(specs, {'plant.count': -1}, prefix='plant.')


def test_ros_arguments_reads_files_overrides_and_remaps():
    args = ros_arguments(['node', '--ros-args', '--params-file', 'a.yaml', '-p', 'rate:=5',
                          '-p', 'ctr_model:samples:=3', '-r', '__node:=other', '--',
                          '-p', 'ignored:=1'])
    assert args.params_files == ('a.yaml',) and args.node_name == 'other'
    assert args.overrides == {'rate': 5, 'samples': 3} and args.problem is None
    assert ros_arguments(['n', '--ros-args', '--params-file']).problem == (
        '--params-file: expected a file name after it')


def test_startup_problem_names_where_the_bad_value_came_from(tmp_path):
    path = tmp_path / 'rig.yaml'
    path.write_text('/**:\n  ros__parameters:\n    rate: 5000.0\n')

    def check(values):
        check_all({'rate': RATE}, values)

    assert startup_problem('n', ['n', '--ros-args', '--params-file', str(path)], check) == (
        f'rate: 5000.0 Hz is outside the range [1, 1000] Hz (params-file {path})')
    assert startup_problem('n', ['n', '--ros-args', '-p', 'rate:=0.5'], check) == (
        'rate: 0.5 Hz is outside the range [1, 1000] Hz (-p rate)')
    assert startup_problem('n', ['n', '--ros-args', '-p', 'rate:=50'], check) is None
    assert startup_problem('n', ['n'], check) is None
