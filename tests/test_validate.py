"""Command validation: exact user-facing messages, and random messages never slip through."""
from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from ctr_msgs_py.validate import MAX_COMMAND_ROTATION
from hypothesis import given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from ctr_msgs_py import contract
from ctr_msgs_py.validate import (CommandRejected, JointCommand, Joints, RejectionCounter, TipWrench,
                                  from_joint_state, from_rotation, from_translation, joint_value,
                                  joint_values, quote_name, tip_wrench)

LIMITS = (-0.1, 0.1)
ROT, TRA = contract.INNER_ROTATION, contract.INNER_TRANSLATION


def js(names, positions, velocities=(), efforts=()) -> JointState:
    msg = JointState()
    msg.name = list(names)
    msg.position = list(positions)
    msg.velocity = list(velocities)
    msg.effort = list(efforts)
    return msg


# --- accepted ---------------------------------------------------------------------------

@pytest.mark.parametrize('names, positions, expected', [
    ([ROT, TRA], [1.5, 0.02], JointCommand(1.5, 0.02)),
    ([TRA, ROT], [0.02, 1.5], JointCommand(1.5, 0.02)),
    ([ROT], [-7.0], JointCommand(rotation=-7.0)),
    ([TRA], [-0.1], JointCommand(translation=-0.1)),  # limits are inclusive
    ([TRA], [0.1], JointCommand(translation=0.1)),
    ([ROT], [1e5], JointCommand(rotation=1e5)),  # rotation is not wrapped
])
def test_joint_state_accepted(names, positions, expected):
    assert from_joint_state(js(names, positions), LIMITS) == expected


def test_velocity_and_effort_ignored():
    msg = js([ROT], [1.0], velocities=[math.nan, 2.0], efforts=[math.inf])
    assert from_joint_state(msg, LIMITS) == JointCommand(rotation=1.0)


def test_negative_zero_is_zero():
    command = from_joint_state(js([ROT, TRA], [-0.0, -0.0]), LIMITS)
    assert command == JointCommand(0.0, 0.0)
    assert math.copysign(1.0, command.rotation) == 1.0
    assert math.copysign(1.0, command.translation) == 1.0
    assert math.copysign(1.0, from_rotation(Float64(data=-0.0)).rotation) == 1.0
    assert math.copysign(1.0, from_translation(-0.0, LIMITS).translation) == 1.0


def test_float64_commands():
    assert from_rotation(Float64(data=3.0)) == JointCommand(rotation=3.0)
    assert from_rotation(2) == JointCommand(rotation=2.0)
    assert isinstance(from_rotation(2).rotation, float)
    assert from_translation(Float64(data=0.05), LIMITS) == JointCommand(translation=0.05)
    assert from_translation(0.0, (0.0, 0.0)) == JointCommand(translation=0.0)


def test_joint_command_is_frozen():
    with pytest.raises(AttributeError):
        JointCommand(1.0).rotation = 2.0
    assert JointCommand() == JointCommand(None, None)


# --- rejected: the exact message, and nothing returned -----------------------------------

LONG = 'x' * 10000

REJECTIONS = [
    (js([], []), 'JointState',
     'empty name list (expected inner_rotation and/or inner_translation)'),
    (js([], [1.0]), 'JointState',
     'empty name list (expected inner_rotation and/or inner_translation)'),
    (js([ROT, TRA], [1.0]), 'JointState', '2 names but 1 position'),
    (js([ROT], []), 'JointState', '1 name but 0 positions'),
    (js([ROT], [1.0, 2.0]), 'JointState', '1 name but 2 positions'),
    (js(['foo'], [1.0]), 'JointState',
     "unknown joint name 'foo' (expected inner_rotation, inner_translation)"),
    (js([ROT, 'Inner_Translation'], [1.0, 0.0]), 'JointState',
     "unknown joint name 'Inner_Translation' (expected inner_rotation, inner_translation)"),
    (js([''], [1.0]), 'JointState',
     "unknown joint name '' (expected inner_rotation, inner_translation)"),
    (js([LONG], [1.0]), 'JointState',
     "unknown joint name 'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx'... (10000 characters) "
     "(expected inner_rotation, inner_translation)"),
    (js(['a\nb'], [1.0]), 'JointState',
     "unknown joint name 'a\\nb' (expected inner_rotation, inner_translation)"),
    (js([ROT, ROT], [1.0, 2.0]), 'JointState', "duplicate joint name 'inner_rotation'"),
    (js([TRA, ROT, TRA], [0.0, 1.0, 0.0]), 'JointState',
     "duplicate joint name 'inner_translation'"),
    (js([ROT], [math.nan]), ROT, 'position is NaN'),
    (js([ROT], [math.inf]), ROT, 'position is inf'),
    (js([ROT], [-math.inf]), ROT, 'position is -inf'),
    (js([TRA], [math.nan]), TRA, 'position is NaN'),
    (js([TRA, ROT], [0.0, math.nan]), ROT, 'position is NaN'),
    (js([TRA], [0.25]), TRA, '0.25 m is outside the limits [-0.1, 0.1] m'),
    (js([ROT, TRA], [0.0, -0.1000001]), TRA, '-0.1000001 m is outside the limits [-0.1, 0.1] m'),
    (js([TRA], [1e308]), TRA, '1e+308 m is outside the limits [-0.1, 0.1] m'),
]


@pytest.mark.parametrize('msg, subject, reason', REJECTIONS)
def test_joint_state_rejected(msg, subject, reason):
    result = None
    with pytest.raises(CommandRejected) as info:
        result = from_joint_state(msg, LIMITS)
    assert result is None
    assert str(info.value) == f'{subject}: {reason}'
    assert (info.value.subject, info.value.reason) == (subject, reason)
    assert isinstance(info.value, ValueError)


def test_joint_state_message_shape_for_examples():
    with pytest.raises(CommandRejected) as info:
        from_joint_state(js([TRA], [0.25]), LIMITS)
    assert str(info.value) == 'inner_translation: 0.25 m is outside the limits [-0.1, 0.1] m'


@pytest.mark.parametrize('call, message', [
    (lambda: from_rotation(Float64(data=math.nan)), 'inner_rotation: position is NaN'),
    (lambda: from_rotation(math.inf), 'inner_rotation: position is inf'),
    (lambda: from_translation(Float64(data=-math.inf), LIMITS),
     'inner_translation: position is -inf'),
    (lambda: from_translation(0.2, LIMITS),
     'inner_translation: 0.2 m is outside the limits [-0.1, 0.1] m'),
    (lambda: from_translation(Float64(data=-0.5), (0.0, 0.05)),
     'inner_translation: -0.5 m is outside the limits [0.0, 0.05] m'),
])
def test_float64_rejected(call, message):
    result = None
    with pytest.raises(CommandRejected) as info:
        result = call()
    assert result is None
    assert str(info.value) == message


@pytest.mark.parametrize('limits, message', [
    ((0.1, -0.1), 'translation_limits: [0.1, -0.1] m is not a finite interval'),
    ((0.0, math.inf), 'translation_limits: [0.0, inf] m is not a finite interval'),
    ((0.0,), 'translation_limits: expected (low, high) in m, got (0.0,)'),
])
def test_bad_limits_are_a_programming_error(limits, message):
    with pytest.raises(ValueError) as info:
        from_translation(0.0, limits)
    assert not isinstance(info.value, CommandRejected)
    assert str(info.value) == message


def test_rotation_only_message_ignores_limits():
    assert from_joint_state(js([ROT], [1.0]), (1.0, -1.0)) == JointCommand(rotation=1.0)


@pytest.mark.parametrize('value', ['1.0', None, True, [1.0]])
def test_non_numbers_are_type_errors(value):
    with pytest.raises(TypeError):
        from_rotation(value)


def test_quote_name():
    assert quote_name('abc') == "'abc'"
    assert quote_name('a' * 40) == "'" + 'a' * 40 + "'"
    assert quote_name('a' * 41) == "'" + 'a' * 40 + "'... (41 characters)"
    # escapes (non-printable characters) cannot blow the line up either
    assert len(quote_name('\U000e0001' * 40)) < 60
    assert '\n' not in quote_name('\n' * 1000) and '\r' not in quote_name('\r\u2028')


def test_rejection_counter():
    counter = RejectionCounter()
    for msg in (js([], []), js([ROT], [math.nan]), js(['a'], [0.0])):
        try:
            from_joint_state(msg, LIMITS)
        except CommandRejected as exc:
            counter.record(exc)
    assert counter.total == 3
    assert counter.by_subject == {'JointState': 2, ROT: 1}
    assert counter.last.startswith("JointState: unknown joint name 'a'")


# --- random messages --------------------------------------------------------------------

names = st.one_of(st.sampled_from([ROT, TRA]), st.sampled_from([ROT, TRA]),
                  st.text(max_size=20), st.text(min_size=2000, max_size=3000),
                  st.sampled_from(['inner_rotation ', 'INNER_ROTATION', 'disk_reading']))
values = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(min_value=-0.2, max_value=0.2),
                   st.sampled_from([-0.0, 0.0, 0.1, -0.1, math.nan, math.inf, -math.inf,
                                    1e308, -1e308, 5e-324]))


@st.composite
def joint_states(draw):
    n = draw(st.integers(0, 4))
    name_list = draw(st.lists(names, min_size=n, max_size=n))
    # mostly matching lengths, sometimes shorter or longer
    m = draw(st.one_of(st.just(n), st.integers(0, 5)))
    positions = draw(st.lists(values, min_size=m, max_size=m))
    return js(name_list, positions, draw(st.lists(values, max_size=3)))


@settings(max_examples=400, deadline=None)
@given(joint_states())
def test_random_joint_states(msg):
    try:
        command = from_joint_state(msg, LIMITS)
    except CommandRejected as exc:
        text = str(exc)
        assert '\n' not in text and '\r' not in text and len(text) < 300
        assert text == f'{exc.subject}: {exc.reason}'
        return
    # accepted: exactly the named joints, each named once, finite, within limits
    names_ = list(msg.name)
    assert names_ and len(names_) == len(set(names_)) == len(msg.position)
    assert set(names_) <= set(contract.JOINT_NAMES)
    given_ = dict(zip(names_, msg.position))
    assert isinstance(command, JointCommand)
    if ROT in given_:
        assert math.isfinite(command.rotation) and command.rotation == given_[ROT]
        assert abs(command.rotation) <= MAX_COMMAND_ROTATION
        assert math.copysign(1.0, command.rotation) == 1.0 or command.rotation != 0.0
    else:
        assert command.rotation is None
    if TRA in given_:
        assert math.isfinite(command.translation)
        assert LIMITS[0] <= command.translation <= LIMITS[1]
        assert command.translation == given_[TRA]
    else:
        assert command.translation is None


@settings(max_examples=200, deadline=None)
@given(values)
def test_random_float64_commands(value):
    for call, attr in ((lambda: from_rotation(Float64(data=value)), 'rotation'),
                       (lambda: from_translation(Float64(data=value), LIMITS), 'translation')):
        try:
            command = call()
        except CommandRejected as exc:
            assert '\n' not in str(exc) and len(str(exc)) < 300
            continue
        result = getattr(command, attr)
        assert math.isfinite(result) and result == value
        if attr == 'translation':
            assert LIMITS[0] <= result <= LIMITS[1]


@pytest.mark.parametrize('names, positions, kind', [
    ([], [], 'no_names'),
    (['inner_rotation'], [], 'length_mismatch'),
    (['foo'], [1.0], 'unknown_joint'),
    (['inner_rotation', 'inner_rotation'], [1.0, 2.0], 'duplicate_joint'),
    (['inner_rotation'], [float('nan')], 'nan'),
    (['inner_rotation'], [float('inf')], 'infinite'),
    (['inner_translation'], [0.5], 'out_of_limits'),
])
def test_every_rejection_has_a_kind(names, positions, kind):
    from sensor_msgs.msg import JointState
    from ctr_msgs_py.validate import CommandRejected, from_joint_state
    msg = JointState(name=names, position=positions)
    with pytest.raises(CommandRejected) as err:
        from_joint_state(msg, (-0.1, 0.1))
    assert err.value.kind == kind


def test_huge_rotation_is_rejected_with_its_reason():
    from ctr_msgs_py.validate import CommandRejected, from_rotation
    assert from_rotation(1e6).rotation == 1e6
    with pytest.raises(CommandRejected) as err:
        from_rotation(1.7e308)
    assert str(err.value) == 'inner_rotation: 1.7e+308 rad is beyond +-1e+06 rad (159155 turns)'
    assert err.value.kind == 'out_of_limits'


# --- N tubes: joints named for their tubes; the tip wrench ------------------------------------


THREE = Joints.of_tubes(('outer', 'middle', 'inner'), ((0.0, 0.0), (-0.05, 0.05), (-0.1, 0.1)))


def test_joints_of_three_tubes_are_named_for_the_tubes():
    assert THREE.names == ('outer_rotation', 'middle_rotation', 'inner_rotation', 'outer_translation',
                           'middle_translation', 'inner_translation')
    msg = SimpleNamespace(name=['inner_translation', 'middle_rotation'], position=[0.02, 1.5])
    assert joint_values(msg, THREE) == {'inner_translation': 0.02, 'middle_rotation': 1.5}
    assert joint_value('middle_translation', SimpleNamespace(data=-0.05), THREE) == {
        'middle_translation': -0.05}


@pytest.mark.parametrize('names, positions, message', [
    ([], [], 'JointState: empty name list (expected outer_rotation and/or middle_rotation'),
    (['middle_rotation'], [1.0, 2.0], 'JointState: 1 name but 2 positions'),
    (['tip_rotation'], [1.0], "JointState: unknown joint name 'tip_rotation' (expected outer_rotation, "
                              'middle_rotation, inner_rotation, outer_translation'),
    (['inner_rotation', 'inner_rotation'], [1.0, 2.0], "JointState: duplicate joint name 'inner_rotation'"),
    (['middle_rotation'], [math.nan], 'middle_rotation: position is NaN'),
    (['middle_rotation'], [2e6], 'middle_rotation: 2e+06 rad is beyond +-1e+06 rad'),
    (['middle_translation'], [0.06], 'middle_translation: 0.06 m is outside the limits [-0.05, 0.05] m'),
    (['outer_translation'], [0.001], 'outer_translation: 0.001 m is outside the limits [0.0, 0.0] m'),
])
def test_bad_n_tube_commands_are_rejected_with_one_line(names, positions, message):
    with pytest.raises(CommandRejected) as err:
        joint_values(SimpleNamespace(name=names, position=positions), THREE)
    assert str(err.value).startswith(message)
    assert '\n' not in str(err.value)


def test_a_tip_wrench_in_the_base_frame_is_accepted():
    w = tip_wrench('', (0.1, 0.0, -0.2), (0.0, 0.01, 0.0))
    assert w == TipWrench((0.1, 0.0, -0.2), (0.0, 0.01, 0.0)) and w.values == (0.1, 0.0, -0.2, 0.0, 0.01, 0.0)
    assert tip_wrench('ctr_base', (0, 0, 0), (0, 0, 0)).zero
    assert tip_wrench('base', (1, 0, 0), (0, 0, 0), expected_frame='base').force == (1.0, 0.0, 0.0)


@pytest.mark.parametrize('frame, force, moment, message', [
    ('world', (0, 0, 0), (0, 0, 0), "WrenchStamped: frame 'world' is not 'ctr_base'"),
    ('', (math.nan, 0, 0), (0, 0, 0), 'WrenchStamped: force.x is NaN'),
    ('', (0, 0, 0), (0, math.inf, 0), 'WrenchStamped: torque.y is inf'),
    ('', (0, 0, 11.0), (0, 0, 0), 'WrenchStamped: force 11 N is above max_tip_force 10 N'),
    ('', (0, 0, 0), (0.8, 0.8, 0.0), 'WrenchStamped: torque 1.13137 N m is above max_tip_moment 1 N m'),
])
def test_bad_tip_wrenches_are_rejected_with_one_line(frame, force, moment, message):
    with pytest.raises(CommandRejected) as err:
        tip_wrench(frame, force, moment)
    assert str(err.value).startswith(message)
    assert '\n' not in str(err.value)
