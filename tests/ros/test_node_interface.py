#!/usr/bin/env python3
"""The real node (project1.launch, defaults) through its ROS interface: topics, types,
frames, stamps, covariances, TF, cmd_vel -> wheels_rpm, set_pose, dynamic reconfigure
(dynparam and the client), and JointStates with permuted and extra joints.

Every expectation comes from tests/testsupport/spec_reference.py (SPEC section 2 written
independently of the node's core). Run by tests/ros/node_interface.test.
"""

import math
import os
import random
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import dynamic_reconfigure.client  # noqa: E402
import rospy  # noqa: E402
import rostest  # noqa: E402
import tf2_ros  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from project1.msg import WheelSpeed  # noqa: E402
from project1.srv import SetPose  # noqa: E402
from testsupport import spec_reference as spec  # noqa: E402
from testsupport.ros_harness import NODE, TIMEOUT, Inbox, WheelFeeder, \
    transforms_stamp, wait_until, yaw_of  # noqa: E402

TOLERANCE = 1e-9
SET_POSE_TEXT = 'a new pose has been set'


def consistent_tick_deltas(rng):
    """Integer tick steps a rigid body can make (u_fl + u_fr = u_rl + u_rr), all different,
    so that vx, vy and omega are all non-zero and a swapped wheel label shows."""
    while True:
        d_fl, d_fr, d_rl = rng.randint(-4, 16), rng.randint(-4, 16), rng.randint(-4, 16)
        deltas = (d_fl, d_fr, d_rl, d_fl + d_fr - d_rl)
        if len(set(deltas)) == 4:
            return deltas


def diagonal(values):
    matrix = [0.0] * 36
    for i, value in enumerate(values):
        matrix[7 * i] = float(value)
    return matrix


def angle_difference(a, b):
    return abs(spec.wrap(a - b))


class NodeInterfaceTest(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        cls.odom = Inbox('odom', Odometry)
        cls.cmd_vel = Inbox('cmd_vel', TwistStamped)
        cls.rpm = Inbox('wheels_rpm', WheelSpeed)
        cls.tf_messages = Inbox('/tf', TFMessage, transforms_stamp)
        cls.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(60.0))
        cls.tf_listener = tf2_ros.TransformListener(cls.tf_buffer)
        cls.cmd_vel_pub = rospy.Publisher('cmd_vel', TwistStamped, queue_size=100)
        cls.feeder = WheelFeeder()
        rospy.wait_for_service('set_pose', timeout=TIMEOUT)
        cls.set_pose = rospy.ServiceProxy('set_pose', SetPose)
        cls.feeder.wait_connected()
        for inbox in (cls.odom, cls.cmd_vel, cls.rpm, cls.tf_messages):
            inbox.wait_connected()
        wait_until(lambda: cls.cmd_vel_pub.get_num_connections() >= 2,
                   'the node subscribing to cmd_vel')
        cls.reference = spec.ReferenceOdometry(spec.NOMINAL, spec.EULER)
        cls.pose_covariance = diagonal(rospy.get_param(NODE + '/pose_covariance_diagonal'))
        cls.twist_covariance = diagonal(rospy.get_param(NODE + '/twist_covariance_diagonal'))
        cls.rng = random.Random(2022)
        # The very first message anchors the tick baseline: zero twist, pose unchanged.
        cls.anchor = cls.drive_once((0, 0, 0, 0), 10 / 512.0)
        cls.odom.wait_for_count(1)

    @classmethod
    def drive_once(cls, deltas, dt, order=spec.WHEEL_JOINTS, extra_joints=()):
        """Sends one reading; returns what SPEC section 2 expects for it."""
        rpm = (0.0,) * 4
        if cls.reference.last_stamp is not None:
            u = spec.wheel_speeds_from_ticks(spec.NOMINAL, (0,) * 4, deltas, dt)
            rpm = spec.motor_rpm(spec.NOMINAL, u)
        stamp, ticks, rpm = cls.feeder.send(deltas, dt, rpm, order, extra_joints)
        pose, twist = cls.reference.update(stamp, ticks, rpm)
        return {'stamp': cls.feeder.stamp, 'pose': pose, 'twist': twist, 'ticks': ticks,
                'deltas': deltas, 'dt': dt}

    def drive(self, steps, order=spec.WHEEL_JOINTS, extra_joints=(), script=None):
        """Sends ``steps`` readings (or the (deltas, dt) of ``script``) and checks that each
        one gave exactly one odom, one cmd_vel and one wheels_rpm, stamped like the input.

        Steps are on the feeder's 1/512 s grid (17.6 to 41 ms, the bags' jitter)."""
        if script is None:
            script = [(consistent_tick_deltas(self.rng), self.rng.randint(9, 21) / 512.0)
                      for _ in range(steps)]
        expected = [self.drive_once(deltas, dt, order, extra_joints) for deltas, dt in script]
        stamps = [e['stamp'] for e in expected]
        outputs = []
        for inbox in (self.odom, self.cmd_vel, self.rpm):
            messages = inbox.wait_for_stamps(stamps)
            self.assertEqual([m.header.stamp for m in messages], stamps,
                             '%s: one message per input, stamped with the input stamp'
                             % inbox.topic)
            outputs.append(messages)
        return expected, list(zip(*outputs)), script

    def set_pose_and_wait(self, x, y, theta):
        """Calls set_pose; the node publishes the new pose on odom, cmd_vel (zero twist) and
        wheels_rpm at once: waits for one more message on each and returns them."""
        counts = [len(inbox) for inbox in (self.odom, self.cmd_vel, self.rpm)]
        response = self.set_pose(x, y, theta)
        self.assertEqual(response.response, SET_POSE_TEXT)
        published = [inbox.wait_for_count(count + 1)[count] for inbox, count in
                     zip((self.odom, self.cmd_vel, self.rpm), counts)]
        self.assertEqual(len({m.header.stamp for m in published}), 1)
        self.reference.pose = (x, y, theta)
        return published

    def assert_odometry(self, expected, odom):
        self.assertEqual(odom.header.frame_id, 'odom')
        self.assertEqual(odom.child_frame_id, 'base_link')
        x, y, theta = expected['pose']
        position, q = odom.pose.pose.position, odom.pose.pose.orientation
        self.assertAlmostEqual(position.x, x, delta=TOLERANCE)
        self.assertAlmostEqual(position.y, y, delta=TOLERANCE)
        self.assertEqual(position.z, 0.0)
        self.assertAlmostEqual(math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2), 1.0,
                               delta=1e-12)
        self.assertEqual((q.x, q.y), (0.0, 0.0))
        self.assertLess(angle_difference(yaw_of(q), theta), TOLERANCE,
                        'quaternion yaw %r, integrated heading %r' % (yaw_of(q), theta))
        vx, vy, omega = expected['twist']
        twist = odom.twist.twist
        self.assertAlmostEqual(twist.linear.x, vx, delta=TOLERANCE)
        self.assertAlmostEqual(twist.linear.y, vy, delta=TOLERANCE)
        self.assertAlmostEqual(twist.angular.z, omega, delta=TOLERANCE)
        self.assertEqual((twist.linear.z, twist.angular.x, twist.angular.y), (0.0, 0.0, 0.0))
        self.assertEqual(list(odom.pose.covariance), self.pose_covariance)
        self.assertEqual(list(odom.twist.covariance), self.twist_covariance)

    def assert_twist_and_rpm(self, expected, cmd_vel, rpm):
        vx, vy, omega = expected['twist']
        self.assertEqual(cmd_vel.header.frame_id, 'base_link')
        self.assertAlmostEqual(cmd_vel.twist.linear.x, vx, delta=TOLERANCE)
        self.assertAlmostEqual(cmd_vel.twist.linear.y, vy, delta=TOLERANCE)
        self.assertAlmostEqual(cmd_vel.twist.angular.z, omega, delta=TOLERANCE)
        wanted = spec.motor_rpm(spec.NOMINAL, spec.wheels_from_twist(spec.NOMINAL, vx, vy, omega))
        got = (rpm.rpm_fl, rpm.rpm_fr, rpm.rpm_rl, rpm.rpm_rr)
        for label, value, want in zip(('fl', 'fr', 'rl', 'rr'), got, wanted):
            self.assertAlmostEqual(value, want, delta=1e-9 * max(1.0, abs(want)),
                                   msg='rpm_%s' % label)

    # --- the tests ----------------------------------------------------------------------------

    def test_anchor_message(self):
        """The first reading publishes the initial pose (0, 0, 0) with zero twist."""
        first = self.odom.messages[0]
        self.assertEqual(first.header.stamp, self.anchor['stamp'])
        self.assert_odometry(self.anchor, first)

    def test_outputs_follow_each_wheel_message(self):
        expected, outputs, _ = self.drive(40)
        for e, (odom, cmd_vel, rpm) in zip(expected, outputs):
            self.assert_odometry(e, odom)
            self.assert_twist_and_rpm(e, cmd_vel, rpm)
            # Physical labels: rigid-body ticks give back each wheel's own speed, so rpm_rr
            # is the rear_right joint's motor speed (ticks/s * 60 * 2 pi / N at the motor).
            rear_left, rear_right = (d * 2 * math.pi * 60 / (spec.NOMINAL.N * e['dt'])
                                     for d in e['deltas'][2:])
            self.assertAlmostEqual(rpm.rpm_rr, rear_right, delta=1e-6 * abs(rear_right) + 1e-9)
            self.assertAlmostEqual(rpm.rpm_rl, rear_left, delta=1e-6 * abs(rear_left) + 1e-9)

    def test_tf_at_the_input_stamps(self):
        expected, _, _ = self.drive(15)
        for e in expected:
            transform = self.tf_buffer.lookup_transform('odom', 'base_link', e['stamp'],
                                                        rospy.Duration(TIMEOUT))
            self.assertEqual(transform.header.stamp, e['stamp'])
            t, q = transform.transform.translation, transform.transform.rotation
            x, y, theta = e['pose']
            self.assertAlmostEqual(t.x, x, delta=TOLERANCE)
            self.assertAlmostEqual(t.y, y, delta=TOLERANCE)
            self.assertEqual(t.z, 0.0)
            self.assertLess(angle_difference(yaw_of(q), theta), TOLERANCE)
        # One odom -> base_link transform per update, none else.
        stamps = [e['stamp'] for e in expected]
        sent = [t for m in self.tf_messages.wait_for_stamps(stamps)
                for t in m.transforms]
        self.assertEqual([(t.header.frame_id, t.child_frame_id, t.header.stamp) for t in sent],
                         [('odom', 'base_link', stamp) for stamp in stamps])

    def test_external_cmd_vel_gives_wheels_rpm(self):
        commands = [(0.31, -0.2, 0.5), (-0.1, 0.45, -1.2), (0.0, 0.0, 0.8)]
        stamps = []
        for i, (vx, vy, omega) in enumerate(commands):
            msg = TwistStamped()
            msg.header.stamp = rospy.Time(1000 + i, 250)  # apart from the wheel stamps
            msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = vx, vy, omega
            self.cmd_vel_pub.publish(msg)
            stamps.append(msg.header.stamp)
        received = self.rpm.wait_for_stamps(stamps)
        self.assertEqual([m.header.stamp for m in received], stamps)
        self.cmd_vel.wait_for_stamps(stamps)  # our own, looped back: not to confuse later steps
        for (vx, vy, omega), rpm in zip(commands, received):
            wanted = spec.motor_rpm(spec.NOMINAL, spec.wheels_from_twist(spec.NOMINAL, vx, vy, omega))
            got = (rpm.rpm_fl, rpm.rpm_fr, rpm.rpm_rl, rpm.rpm_rr)
            for label, value, want in zip(('fl', 'fr', 'rl', 'rr'), got, wanted):
                self.assertAlmostEqual(value, want, delta=1e-9 * max(1.0, abs(want)),
                                       msg='rpm_%s for %r' % (label, (vx, vy, omega)))

    def test_set_pose(self):
        self.drive(5)
        last_input = self.feeder.stamp
        odom, cmd_vel, rpm = self.set_pose_and_wait(1.25, -2.5, 3.0)
        # Published at once, before any new wheel message.
        self.assert_odometry({'pose': (1.25, -2.5, 3.0), 'twist': (0.0, 0.0, 0.0)}, odom)
        self.assertGreaterEqual(odom.header.stamp, last_input)
        self.assertEqual((rpm.rpm_fl, rpm.rpm_fr, rpm.rpm_rl, rpm.rpm_rr), (0.0,) * 4)
        # The next integration continues from it (the tick baseline is kept).
        expected, outputs, _ = self.drive(5)
        for e, (odom, _, _) in zip(expected, outputs):
            self.assert_odometry(e, odom)

    def test_set_pose_refuses_non_finite(self):
        self.drive(3)
        count = len(self.odom)
        for request in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, -math.inf)):
            response = self.set_pose(*request).response
            self.assertNotEqual(response, SET_POSE_TEXT)
            for word in ('refused', 'finite', 'unchanged'):
                self.assertIn(word, response)
        # Nothing published for a refusal, and the pose goes on from where it was.
        expected, outputs, _ = self.drive(3)
        self.assertEqual(len(self.odom), count + 3)
        for e, (odom, _, _) in zip(expected, outputs):
            self.assert_odometry(e, odom)

    def test_integration_method_switching(self):
        """dynparam (a real subprocess) and the dynamic_reconfigure client; each switch
        takes effect on the next message."""
        client = dynamic_reconfigure.client.Client(NODE, timeout=TIMEOUT)
        try:
            subprocess.run(['rosrun', 'dynamic_reconfigure', 'dynparam', 'set', NODE,
                            'odometry_integration_type', '1'], check=True, timeout=TIMEOUT)
            self.assertEqual(client.get_configuration(TIMEOUT)['odometry_integration_type'], 1)
            self.check_method(spec.RK)
            client.update_configuration({'odometry_integration_type': 2})
            self.check_method(spec.EXACT)
            client.update_configuration({'odometry_integration_type': 0})
            self.check_method(spec.EULER)
        finally:
            client.update_configuration({'odometry_integration_type': 0})
            self.reference.method = spec.EULER

    def check_method(self, method):
        """The node's steps equal ``method``'s, and measurably not the other two's."""
        self.reference.method = method
        before = self.reference.pose, self.reference.last_stamp, self.reference.last_ticks
        expected, outputs, _ = self.drive(6)
        for e, (odom, _, _) in zip(expected, outputs):
            self.assert_odometry(e, odom)
        for other in {spec.EULER, spec.RK, spec.EXACT} - {method}:
            alternative = spec.ReferenceOdometry(spec.NOMINAL, other, before[0])
            alternative.last_stamp, alternative.last_ticks = before[1:]
            for e in expected:
                pose, _ = alternative.update(e['stamp'].to_sec(), e['ticks'], None)
            self.assertGreater(math.dist(pose[:2], expected[-1]['pose'][:2]), 1e-6,
                               'method %d cannot be told from method %d' % (method, other))

    def test_permuted_and_extra_joints_give_the_same_outputs(self):
        start_pose = (0.5, 0.25, -0.75)
        self.set_pose_and_wait(*start_pose)
        canonical, canonical_out, script = self.drive(12)
        self.set_pose_and_wait(*start_pose)
        order = ('rear_right', 'front_left', 'rear_left', 'front_right')
        extra = (('arm_joint', 5.0, 1.5), ('caster', -7.0, 0.25))
        permuted, permuted_out, _ = self.drive(0, order, extra, script)
        for e, (odom_a, cmd_a, rpm_a), (odom_b, cmd_b, rpm_b) in zip(
                permuted, canonical_out, permuted_out):
            self.assert_odometry(e, odom_b)
            # Bit for bit: the same steps from the same pose on the same time grid.
            self.assertEqual(odom_a.pose.pose, odom_b.pose.pose)
            self.assertEqual(odom_a.twist.twist, odom_b.twist.twist)
            self.assertEqual(cmd_a.twist, cmd_b.twist)
            self.assertEqual((rpm_a.rpm_fl, rpm_a.rpm_fr, rpm_a.rpm_rl, rpm_a.rpm_rr),
                             (rpm_b.rpm_fl, rpm_b.rpm_fr, rpm_b.rpm_rl, rpm_b.rpm_rr))


if __name__ == '__main__':
    rospy.init_node('test_node_interface')
    rostest.rosrun('project1', 'node_interface', NodeInterfaceTest)
