"""The node's ~align_to_ground_truth transform (project1.core.alignment.FirstPoseAlignment):
world -> odom puts the odometry pose at the first ground-truth stamp on that pose."""

import math

import pytest

from project1.core.alignment import FirstPoseAlignment
from project1.core.frames import GroundTruthExtrinsics, compose

PERIOD = 0.02  # s between odometry poses (the wheels' ~49 Hz)
MARKER = GroundTruthExtrinsics(marker_x=0.03, marker_y=-0.012, yaw_offset=-0.04,
                               time_offset=0.25)


def odometry(stamp):
    """A robot driving an arc from (0, 0, 0) at t = 0: 0.5 m/s, turning 0.3 rad/s."""
    theta = 0.3 * stamp
    return (0.5 / 0.3 * math.sin(theta), 0.5 / 0.3 * (1.0 - math.cos(theta)), theta)


def stamps(start, end):
    return [round(start + k * PERIOD, 9) for k in range(int(round((end - start) / PERIOD)) + 1)]


def feed(alignment, start, end, pose=odometry):
    """Odometry poses from ``start`` to ``end`` s: what the calls returned, not None."""
    return [world for world in (alignment.add_odometry(t, pose(t)) for t in stamps(start, end))
            if world is not None]


def assert_pose(actual, expected):
    assert actual == pytest.approx(expected, abs=1e-12)


def test_a_hand_computed_alignment_of_a_robot_that_moved():
    """At the first ground truth the odometry is at (1, 0, 0) and the robot at (3, 2, pi/2):
    odom's origin is 1 m behind the robot, at (3, 1). The old node composed with the initial
    pose (0, 0, 0) instead and put the origin on the robot, (3, 2)."""
    alignment = FirstPoseAlignment(GroundTruthExtrinsics())
    assert alignment.add_odometry(0.0, (0.0, 0.0, 0.0)) is None
    assert alignment.add_odometry(1.0, (1.0, 0.0, 0.0)) is None
    assert_pose(alignment.add_ground_truth(1.0, (3.0, 2.0, math.pi / 2)), (3.0, 1.0, math.pi / 2))


def test_a_late_ground_truth_is_put_on_the_odometry_pose_at_its_stamp():
    alignment = FirstPoseAlignment(MARKER)
    assert feed(alignment, 0.0, 4.0) == []
    marker = (2.0, -1.0, 0.7)
    world = alignment.add_ground_truth(2.0 + MARKER.time_offset, marker)
    # the odometry pose at wheel time 2.0, carried into the world, has the marker on it
    assert_pose(MARKER.marker_from_base(compose(world, odometry(2.0))), marker)
    assert_pose(alignment.odom_pose, odometry(2.0))
    assert alignment.world_from_odom == world
    assert feed(alignment, 4.02, 5.0) == []  # sent once: later poses change nothing
    assert alignment.add_ground_truth(5.0, (0.0, 0.0, 0.0)) is None


def test_an_early_ground_truth_waits_for_the_odometry_and_takes_the_pose_before_its_stamp():
    alignment = FirstPoseAlignment(MARKER)
    feed(alignment, 0.0, 0.5)
    marker = (1.0, 1.0, -0.2)
    # wheel time 1.01: between two odometry poses, which the node has not integrated yet
    assert alignment.add_ground_truth(1.01 + MARKER.time_offset, marker) is None
    assert feed(alignment, 0.52, 1.0) == []
    world = alignment.add_odometry(1.02, odometry(1.02))
    assert_pose(alignment.odom_pose, odometry(1.0))
    assert_pose(MARKER.marker_from_base(compose(world, odometry(1.0))), marker)


def test_a_ground_truth_stamp_on_an_odometry_stamp_takes_that_pose():
    alignment = FirstPoseAlignment(GroundTruthExtrinsics())
    feed(alignment, 0.0, 0.5)
    assert alignment.add_ground_truth(1.0, (0.0, 0.0, 0.0)) is None
    feed(alignment, 0.52, 0.98)
    assert alignment.add_odometry(1.0, odometry(1.0)) is not None
    assert_pose(alignment.odom_pose, odometry(1.0))


def test_a_ground_truth_before_the_odometry_starts_takes_its_first_pose():
    start = (0.4, -0.3, 1.2)  # ~initial_x, _y, _theta
    for odometry_first in (True, False):
        alignment = FirstPoseAlignment(GroundTruthExtrinsics())
        if odometry_first:
            alignment.add_odometry(3.0, start)
        world = alignment.add_ground_truth(2.0, (5.0, 6.0, 0.5))
        if not odometry_first:
            assert world is None
            world = alignment.add_odometry(3.0, start)
        assert_pose(compose(world, start), (5.0, 6.0, 0.5))
        assert alignment.warning is None  # no pose was forgotten: the odometry starts here


def test_after_a_time_jump_back_the_poses_of_the_earlier_run_are_forgotten():
    alignment = FirstPoseAlignment(GroundTruthExtrinsics())
    feed(alignment, 0.0, 3.0, pose=lambda t: (100.0 + t, 0.0, 0.0))  # the bag's first loop
    feed(alignment, 0.0, 1.5)
    world = alignment.add_ground_truth(1.0, (0.0, 0.0, 0.0))
    assert_pose(alignment.odom_pose, odometry(1.0))
    assert_pose(compose(world, odometry(1.0)), (0.0, 0.0, 0.0))


def test_the_history_keeps_the_last_pose_at_or_before_its_start():
    alignment = FirstPoseAlignment(GroundTruthExtrinsics(), history=10.0)
    feed(alignment, 0.0, 30.0)
    alignment.add_odometry(30.01, odometry(30.01))
    # 10 s of history from 30.01 start at 20.01: the pose at 20.0 is the odometry's then
    alignment.add_ground_truth(20.005, (0.0, 0.0, 0.0))
    assert_pose(alignment.odom_pose, odometry(20.0))
    assert alignment.warning is None

    alignment = FirstPoseAlignment(GroundTruthExtrinsics(), history=10.0)
    feed(alignment, 0.0, 30.0)
    alignment.add_odometry(30.01, odometry(30.01))
    alignment.add_ground_truth(19.995, (0.0, 0.0, 0.0))  # before it: forgotten
    assert_pose(alignment.odom_pose, odometry(20.0))
    assert alignment.warning.startswith('the first ground-truth pose is 0.005 s (wheel clock) '
                                        'older than the oldest odometry pose kept')


def test_a_ground_truth_older_than_the_history_gets_the_oldest_pose_and_a_warning():
    alignment = FirstPoseAlignment(MARKER, history=10.0)
    feed(alignment, 0.0, 30.0)
    marker = (4.0, 2.0, 0.3)
    # wheel time 5.0: 15 s before the oldest pose kept (20.0), whose pose is the one used
    world = alignment.add_ground_truth(5.0 + MARKER.time_offset, marker)
    assert_pose(alignment.odom_pose, odometry(20.0))
    assert_pose(MARKER.marker_from_base(compose(world, odometry(20.0))), marker)
    assert alignment.warning == (
        'the first ground-truth pose is 15.000 s (wheel clock) older than the oldest odometry '
        'pose kept (10 s of history): that pose is put on it, so world -> odom is off by what '
        'the robot moved in between')


def test_after_set_pose_an_older_ground_truth_gets_the_next_pose():
    """set_pose before the first ground truth: the poses before it are not on odom's new
    path, so a ground truth stamped before it gets the first pose after it (as when the
    odometry starts after the ground truth), without a warning; one after it, its own."""
    def moved(t):
        return (odometry(t)[0] + 7.0, odometry(t)[1] - 3.0, odometry(t)[2] + 1.0)

    for ground_truth, odom_pose in ((1.0, moved(2.02)), (2.5, moved(2.5))):
        alignment = FirstPoseAlignment(GroundTruthExtrinsics())
        feed(alignment, 0.0, 2.0)
        alignment.clear_history()
        feed(alignment, 2.02, 3.0, pose=moved)
        world = alignment.add_ground_truth(ground_truth, (1.0, 1.0, 0.0))
        assert_pose(alignment.odom_pose, odom_pose)
        assert_pose(compose(world, odom_pose), (1.0, 1.0, 0.0))
        assert alignment.warning is None


def test_set_pose_while_the_ground_truth_waits_for_the_odometry():
    alignment = FirstPoseAlignment(GroundTruthExtrinsics())
    feed(alignment, 0.0, 1.0)
    assert alignment.add_ground_truth(1.5, (0.0, 0.0, 0.0)) is None
    alignment.clear_history()  # the poses up to 1.0 are forgotten
    assert alignment.add_odometry(1.6, (5.0, 5.0, 0.0)) is not None
    assert alignment.odom_pose == (5.0, 5.0, 0.0)
