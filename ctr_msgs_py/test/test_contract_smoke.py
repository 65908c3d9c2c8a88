"""Colcon smoke test of the contract (full suite: tests/ at the root)."""
from ctr_msgs_py import contract
from ctr_msgs_py.validate import CommandRejected, from_translation


def test_names_and_validation():
    assert contract.JOINT_NAMES == ('inner_rotation', 'inner_translation')
    assert contract.MODEL_CENTERLINE == '/ctr/model/centerline'
    try:
        from_translation(0.5, (-0.1, 0.1))
    except CommandRejected as err:
        assert 'outside the limits' in str(err)
    else:
        raise AssertionError('an out-of-range translation was accepted')
