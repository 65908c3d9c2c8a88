"""The twist controller's settle rule (ctr_rig_driver.control.settle), without ROS."""
from __future__ import annotations

import math

import worktree  # noqa: F401  (the working tree's packages first)
from ctr_rig_driver.control.settle import FAILED, IDLE, MOVING, SETTLED, SettleWatch

STEP = math.radians(0.25)    # an indexer step
COMMAND = math.radians(30.0)


def moving(now: float = 0.0) -> SettleWatch:
    watch = SettleWatch()
    assert watch.state == IDLE
    watch.commanded(now)
    assert watch.state == MOVING
    return watch


def at_command(watch: SettleWatch, stamp: int, samples: int = 3, rotation: float = COMMAND,
               speeds=(0.0, 0.0)) -> bool:
    return watch.joint_state(rotation, speeds, COMMAND, STEP, stamp, samples)


def test_settles_after_the_samples_and_two_disk_readings_at_rest():
    watch = moving()
    assert not at_command(watch, 100)
    watch.disk_reading(150)
    assert not at_command(watch, 200)
    watch.disk_reading(250)
    assert at_command(watch, 300)          # three states at rest, two readings since the first
    watch.settle()
    assert watch.state == SETTLED


def test_readings_stamped_before_the_rig_came_to_rest_do_not_count():
    watch = moving()
    at_command(watch, 1000)
    watch.disk_reading(999)                # read while still moving
    watch.disk_reading(500)
    for stamp in (1100, 1200, 1300):
        assert not at_command(watch, stamp)
    watch.disk_reading(None)               # unstamped: counted as it arrives
    watch.disk_reading(1400)
    assert at_command(watch, 1500)


def test_a_state_off_the_command_or_moving_starts_the_count_again():
    watch = moving()
    at_command(watch, 100)
    watch.disk_reading(110)
    watch.disk_reading(120)
    assert not at_command(watch, 200, rotation=COMMAND + STEP)      # a whole step off
    assert watch.rest_count == 0 and watch.rest_stamp is None
    assert not at_command(watch, 300, speeds=(0.0, 1e-3))           # still turning
    assert not at_command(watch, 350, rotation=None)                # no rotation in the message
    assert at_command(watch, 400, rotation=COMMAND + 0.4 * STEP) is False
    assert watch.disk_at_rest == 0 and watch.rest_stamp == 400      # readings counted afresh


def test_times_out_only_while_moving():
    watch = moving(now=10.0)
    assert not watch.timed_out(14.0, 5.0)
    assert watch.timed_out(15.5, 5.0) and watch.state == FAILED
    assert not watch.timed_out(100.0, 5.0)            # once failed, no second report
    watch.commanded(200.0)
    watch.settle()
    assert not watch.timed_out(1000.0, 5.0) and watch.state == SETTLED
