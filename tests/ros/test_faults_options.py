#!/usr/bin/env python3
"""Bad input (README) with the node's fault parameters away from their defaults (tests/ros/
faults_options.test), by a live publisher:

- ``limits``: ~reset_on_time_jump false, ~max_dt 0.5 s, ~max_wheel_speed 50 rad/s: a
  looped bag re-anchors and the pose goes on; gaps and wheel speeds are judged by those
  values, not the defaults (1 s, 100 rad/s).
- ``rpm``: ~velocity_source rpm (in namespace /rpm): an empty or non-finite velocity field
  is skipped as the empty position is for ticks.

Usage (by rostest): test_faults_options.py limits|rpm
"""

import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rospy  # noqa: E402
import rostest  # noqa: E402

from testsupport import reference_equations as equations  # noqa: E402
from testsupport.fault_case import (
    GAP,
    NO_VELOCITY,
    NON_FINITE,
    START_POSE,
    TIME_JUMP,
    WHEEL_SPEED_LIMIT,  # noqa: E402
    FaultCase,
    joint_state,
    pose_of,
)


class FaultLimitsTest(FaultCase):

    def test_case06_looped_bag_without_reset_goes_on_from_the_pose(self):
        mark = self.log_mark()
        self.set_pose_and_wait(*START_POSE)
        first, second = self.play_looped(80, reset=False)
        # Re-anchored at the jump back, the pose kept; then the same steps again.
        self.assertEqual(second[0].pose.pose, first[-1].pose.pose)
        for a, b in zip(first, second):
            self.assertEqual(a.twist.twist, b.twist.twist)
        self.assertGreater(math.dist(pose_of(second[-1])[:2], pose_of(first[-1])[:2]), 1e-3)
        self.assert_warned(mark, TIME_JUMP)
        self.assertNotIn('pose reset', self.warnings(mark, TIME_JUMP)[0].msg)

    def test_case07_gap_and_wheel_speed_limits_are_parameters(self):
        mark = self.log_mark()
        self.set_pose_and_wait(*START_POSE)
        grid = 1 / 512.0
        expected = [self.drive_once(*step) for step in self.random_script(3)]
        # A gap of 0.45 s: under max_dt 0.5, integrated; 0.7 s: over it, not.
        expected.append(self.drive_once((20, 20, 20, 20), 230 * grid))
        _, ticks, _ = self.feeder.send((30, 30, 30, 30), 358 * grid)
        expected.append(self.reference_anchor(self.feeder.stamp, ticks))
        expected += [self.drive_once(*step) for step in self.random_script(2)]
        # 52 ticks in 20/512 s are 39.8 rad/s at the wheel: integrated; 91 are 69.7 rad/s,
        # over max_wheel_speed 50 (and under the default 100): not.
        expected.append(self.drive_once((52, 52, 52, 52), 20 * grid))
        _, ticks, _ = self.feeder.send((91, 91, 91, 91), 20 * grid)
        expected.append(self.reference_anchor(self.feeder.stamp, ticks))
        expected += [self.drive_once(*step) for step in self.random_script(2)]
        for e, (odom, cmd_vel, rpm) in zip(expected, self.wait_outputs(expected)):
            self.assert_odometry(e, odom)
            self.assert_twist_and_rpm(e, cmd_vel, rpm)
        self.assert_warned(mark, GAP)
        self.assert_warned(mark, WHEEL_SPEED_LIMIT)


class FaultRpmSourceTest(FaultCase):
    NAMESPACE = '/rpm'
    SOURCE = 'rpm'

    def test_case03_empty_velocity_with_rpm_source_said_once(self):
        mark = self.log_mark()
        started = time.monotonic()

        self.clean_then_faulty(6, (2,), lambda: self.flood(40, lambda stamp: joint_state(
            stamp, equations.WHEEL_JOINTS, self.next_ticks())))
        self.assert_warned(mark, NO_VELOCITY, flood_started=started)

    def test_case04_non_finite_velocity_or_ticks(self):
        mark = self.log_mark()

        self.clean_then_faulty(6, (1, 3), lambda: self.one_wheel_non_finite(300.0))
        self.assert_warned(mark, NON_FINITE)


CASES = {'limits': FaultLimitsTest, 'rpm': FaultRpmSourceTest}

if __name__ == '__main__':
    case = next((arg for arg in sys.argv[1:] if arg in CASES), None)
    if case is None:
        sys.exit('usage: test_faults_options.py %s' % '|'.join(CASES))
    rospy.init_node('test_faults_options_%s' % case)
    rostest.rosrun('project1', 'faults_options_%s' % case, CASES[case])
