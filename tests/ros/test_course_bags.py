#!/usr/bin/env python3
"""The real node fed the recorded course bags (bag1, bag2), Euler and RK.

tests/ros/course_bags.test starts four nodes from project1.launch, one per (bag, method),
each bag's pair listening to one wheel_states topic. Every /wheel_states message of a bag
is published (read with the rosbag API, in bursts, waiting for the outputs to catch up), and
the test asserts: exactly one odom per wheel message, stamped like it; each pose and body
twist equal to the equations computed independently (tests/testsupport/reference_equations.py)
to 1e-9 m / rad, message by message; the final poses equal the original node's to 1e-9
(docs/robot_and_data.md, Final poses on the course bags).
The bags are found in ../shared/bags or $PROJECT1_BAGS_DIR; absent, the test skips (under
CI=true it fails).
"""

import os
import sys
import time
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rosbag  # noqa: E402
import rospy  # noqa: E402
import rostest  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from testsupport import reference_equations as equations  # noqa: E402
from testsupport.ros_harness import (
    Inbox,
    course_bag_or_skip,
    wait_until,
    yaw_of,  # noqa: E402
)

TOLERANCE = 1e-9
BURST = 250  # messages published before waiting for the nodes to catch up

# The original node's final poses, nominal parameters, from (0, 0, 0).
ORIGINAL_FINAL_POSES = {
    ('bag1', equations.EULER): (-0.002273724, 0.086357377, 0.011351735),
    ('bag1', equations.RK): (-0.002332132, 0.086394690, 0.011351735),
    ('bag2', equations.EULER): (0.639877189, 1.672805951, -0.131963919),
    ('bag2', equations.RK): (0.639789122, 1.672837061, -0.131963919),
}
WHEEL_MESSAGES = {'bag1': 2871, 'bag2': 5054}  # /wheel_states messages in each bag
METHOD_NAMES = {equations.EULER: 'euler', equations.RK: 'rk'}


def wheel_messages(path):
    """The bag's /wheel_states as fresh sensor_msgs/JointState messages, in bag order."""
    messages = []
    with rosbag.Bag(path) as bag:
        for _, recorded, _ in bag.read_messages(topics=['/wheel_states']):
            msg = JointState()
            msg.header = recorded.header
            msg.name = list(recorded.name)
            msg.position = list(recorded.position)
            msg.velocity = list(recorded.velocity)
            msg.effort = list(recorded.effort)
            messages.append(msg)
    return messages


def in_wheel_order(msg, values):
    index = {name: i for i, name in enumerate(msg.name)}
    return tuple(values[index[joint]] for joint in equations.WHEEL_JOINTS)


class CourseBagsTest(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        cls.odom = {(bag, method): Inbox('/%s_%s/odom' % (bag, METHOD_NAMES[method]), Odometry)
                    for bag, method in ORIGINAL_FINAL_POSES}
        cls.publishers = {bag: rospy.Publisher('/%s/wheel_states' % bag, JointState,
                                               queue_size=10000) for bag in WHEEL_MESSAGES}
        for bag, publisher in cls.publishers.items():
            wait_until(lambda: publisher.get_num_connections() >= 2,
                       'the Euler and RK nodes of %s subscribing' % bag)
        for inbox in cls.odom.values():
            inbox.wait_connected()

    def feed(self, bag, messages):
        """Publishes every message, in bursts; waits until both nodes have answered each."""
        inboxes = [self.odom[bag, method] for method in METHOD_NAMES]
        started = time.monotonic()
        for start in range(0, len(messages), BURST):
            for msg in messages[start:start + BURST]:
                self.publishers[bag].publish(msg)
            sent = min(start + BURST, len(messages))
            for inbox in inboxes:
                inbox.wait_for_count(sent)
        return time.monotonic() - started

    def check_bag(self, bag):
        messages = wheel_messages(course_bag_or_skip(self, bag))
        self.assertEqual(len(messages), WHEEL_MESSAGES[bag])
        seconds = self.feed(bag, messages)
        print('%s: %d wheel messages through two nodes in %.1f s'
              % (bag, len(messages), seconds))
        stamps = [msg.header.stamp for msg in messages]
        for method in METHOD_NAMES:
            outputs = self.odom[bag, method].messages
            self.assertEqual(len(outputs), len(messages),
                             '%s %s: one odom per wheel message' % (bag, METHOD_NAMES[method]))
            self.assertEqual([odom.header.stamp for odom in outputs], stamps)
            reference = equations.ReferenceOdometry(equations.NOMINAL, method)
            worst = 0.0
            for i, (msg, odom) in enumerate(zip(messages, outputs)):
                (x, y, theta), (vx, vy, omega) = reference.update(
                    msg.header.stamp.to_sec(), in_wheel_order(msg, msg.position), None)
                p, twist = odom.pose.pose, odom.twist.twist
                errors = (abs(p.position.x - x), abs(p.position.y - y),
                          abs(equations.wrap(yaw_of(p.orientation) - theta)),
                          abs(twist.linear.x - vx), abs(twist.linear.y - vy),
                          abs(twist.angular.z - omega))
                worst = max(worst, max(errors))
                self.assertLess(max(errors), TOLERANCE,
                                '%s %s message %d: node pose %r twist %r, equations: pose %r '
                                'twist %r'
                                % (bag, METHOD_NAMES[method], i,
                                   (p.position.x, p.position.y, yaw_of(p.orientation)),
                                   (twist.linear.x, twist.linear.y, twist.angular.z),
                                   (x, y, theta), (vx, vy, omega)))
            final = outputs[-1].pose.pose
            got = (final.position.x, final.position.y, yaw_of(final.orientation))
            for value, want in zip(got, ORIGINAL_FINAL_POSES[bag, method]):
                self.assertAlmostEqual(value, want, delta=TOLERANCE,
                                       msg='%s %s final pose %r, the original node\'s %r' % (
                                           bag, METHOD_NAMES[method], got,
                                           ORIGINAL_FINAL_POSES[bag, method]))
            print('%s %s: largest difference from the equations over %d messages: %.1e; '
                  'final pose (%.9f, %.9f, %.9f)'
                  % (bag, METHOD_NAMES[method], len(messages), worst, *got))

    def test_bag1(self):
        self.check_bag('bag1')

    def test_bag2(self):
        self.check_bag('bag2')


if __name__ == '__main__':
    rospy.init_node('test_course_bags')
    rostest.rosrun('project1', 'course_bags', CourseBagsTest)
