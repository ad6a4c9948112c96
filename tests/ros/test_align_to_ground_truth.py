#!/usr/bin/env python3
"""The real node with ~align_to_ground_truth: the robot drives, then the first ground-truth
pose comes, stamped within the drive; the static world -> odom on /tf_static must put the
odometry pose the node had at that stamp (wheel clock: ground-truth stamp - time_offset)
on the robot pose under that marker pose. (The node once used the initial pose instead,
which is right only when the robot has not moved yet.) Run by
tests/ros/align_to_ground_truth.test."""

import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rospy  # noqa: E402
import rostest  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from testsupport import reference_equations as equations  # noqa: E402
from testsupport.odometry_case import OdometryNodeCase  # noqa: E402
from testsupport.ros_harness import Inbox, wait_until, yaw_of  # noqa: E402

# as in align_to_ground_truth.test
MARKER_X, MARKER_Y, YAW_OFFSET, TIME_OFFSET = 0.05, -0.02, 0.1, 0.25
TOLERANCE = 1e-6  # the transform travels as float64, the heading as a quaternion


def in_parent(frame, pose):
    """``pose`` given in ``frame`` (x, y, theta in its parent), expressed in the parent."""
    fx, fy, ft = frame
    x, y, theta = pose
    return (fx + math.cos(ft) * x - math.sin(ft) * y, fy + math.sin(ft) * x + math.cos(ft) * y,
            ft + theta)


class AlignToGroundTruthTest(OdometryNodeCase):
    INITIAL_POSE = (1.0, -0.5, 0.4)

    @classmethod
    def setUpClass(cls):
        cls.static_tf = Inbox('/tf_static', TFMessage, lambda msg: msg.transforms[0].header.stamp)
        cls.ground_truth = rospy.Publisher('robot/pose', PoseStamped, queue_size=1, latch=True)
        cls.connect()
        wait_until(lambda: cls.ground_truth.get_num_connections() >= 1,
                   'the node subscribing to robot/pose')

    def test_the_odometry_pose_at_the_first_ground_truth_stamp_goes_on_it(self):
        expected, _, _ = self.drive(40)  # every output checked against the equations
        # wheel time between readings 25 and 26: the pose after reading 25 is the node's then
        reading = expected[25]
        odom_pose = reading['pose']
        self.assertGreater(math.hypot(odom_pose[0] - self.INITIAL_POSE[0],
                                      odom_pose[1] - self.INITIAL_POSE[1]), 0.05,
                           'the robot has moved by then')
        wheel_time = reading['stamp'] + rospy.Duration.from_sec(0.5 * expected[26]['dt'])
        marker = (2.5, 3.0, -1.1)
        msg = PoseStamped()
        msg.header.stamp = wheel_time + rospy.Duration.from_sec(TIME_OFFSET)
        msg.header.frame_id = 'world'
        msg.pose.position.x, msg.pose.position.y = marker[:2]
        msg.pose.orientation.z, msg.pose.orientation.w = math.sin(marker[2] / 2), \
            math.cos(marker[2] / 2)
        self.ground_truth.publish(msg)

        transform = self.static_tf.wait_for_count(1)[0].transforms[0]
        self.assertEqual((transform.header.frame_id, transform.child_frame_id), ('world', 'odom'))
        self.assertEqual(transform.header.stamp, msg.header.stamp)
        t = transform.transform
        world_from_odom = (t.translation.x, t.translation.y, yaw_of(t.rotation))
        # the marker on the odometry pose, carried into the world, is where it was measured
        base = in_parent(world_from_odom, odom_pose)
        measured = in_parent(base, (MARKER_X, MARKER_Y, YAW_OFFSET))
        self.assertAlmostEqual(measured[0], marker[0], delta=TOLERANCE)
        self.assertAlmostEqual(measured[1], marker[1], delta=TOLERANCE)
        self.assertAlmostEqual(equations.wrap(measured[2] - marker[2]), 0.0, delta=TOLERANCE)


if __name__ == '__main__':
    rospy.init_node('test_align_to_ground_truth')
    rostest.rosrun('project1', 'align_to_ground_truth', AlignToGroundTruthTest)
