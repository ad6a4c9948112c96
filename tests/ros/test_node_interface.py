#!/usr/bin/env python3
"""The real node (project1.launch, defaults) through its ROS interface: topics, types,
frames, stamps, covariances, TF, cmd_vel -> wheels_rpm, set_pose, dynamic reconfigure
(dynparam and the client), and JointStates with permuted and extra joints.

Every expectation comes from tests/testsupport/reference_equations.py (the odometry
equations written independently of the node's core). Run by tests/ros/node_interface.test.
"""

import math
import os
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import dynamic_reconfigure.client  # noqa: E402
import rosgraph  # noqa: E402
import rospy  # noqa: E402
import rostest  # noqa: E402
import tf2_ros  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from testsupport import reference_equations as equations  # noqa: E402
from testsupport.odometry_case import (
    SET_POSE_TEXT,
    TOLERANCE,
    OdometryNodeCase,
    angle_difference,  # noqa: E402
    consistent_tick_deltas,
)
from testsupport.ros_harness import (
    NODE,
    TIMEOUT,
    Inbox,
    WheelFeeder,
    publisher_has_subscriber,  # noqa: E402
    transforms_stamp,
    wait_until,
    yaw_of,
)


class NodeInterfaceTest(OdometryNodeCase):

    @classmethod
    def setUpClass(cls):
        cls.tf_messages = Inbox('/tf', TFMessage, transforms_stamp)
        cls.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(60.0))
        cls.tf_listener = tf2_ros.TransformListener(cls.tf_buffer)
        cls.cmd_vel_pub = rospy.Publisher('cmd_vel', TwistStamped, queue_size=100)
        cls.tf_messages.wait_connected()
        cls.connect()
        wait_until(lambda: cls.cmd_vel_pub.get_num_connections() >= 1,
                   'the node subscribing to cmd_vel')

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
            # Physical labels (docs/robot_and_data.md, Wheel labels): for rigid-body wheel
            # steps, rpm_rr equals the rear_right joint's velocity in the input (motor
            # rad/min), rpm_rl rear_left's.
            for label, value, joint in (('rl', rpm.rpm_rl, 2), ('rr', rpm.rpm_rr, 3)):
                self.assertAlmostEqual(
                    value, e['rpm'][joint], delta=1e-9 * abs(value) + 1e-9,
                    msg='rpm_%s against %s' % (label, equations.WHEEL_JOINTS[joint]))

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
        # this test's own cmd_vel reach its cmd_vel inbox too: let them, not to confuse later steps
        self.cmd_vel.wait_for_stamps(stamps)
        for command, rpm in zip(commands, received):
            self.assert_wheel_speeds(command, rpm)

    def test_subscriptions_are_typed_and_the_node_does_not_connect_to_itself(self):
        """rostopic info and rqt_graph show the subscriptions' types; the node's own
        cmd_vel is not carried back to it (its wheels_rpm go out with it)."""
        master = rosgraph.Master('/test_node_interface')
        _, subscriptions, _ = master.getSystemState()
        subscribers = dict(subscriptions)
        for topic in ('/wheel_states', '/cmd_vel'):
            self.assertIn(NODE, subscribers.get(topic, []), topic)
        types = dict(master.getTopicTypes())
        self.assertEqual(types['/wheel_states'], 'sensor_msgs/JointState')
        self.assertEqual(types['/cmd_vel'], 'geometry_msgs/TwistStamped')
        self.assertFalse(publisher_has_subscriber(NODE, '/cmd_vel', NODE),
                         'the node connected its cmd_vel subscription to itself')

    def test_set_pose(self):
        self.drive(5)
        # The last input off the 1/512 s grid by a few ns, such that the stamp in float
        # seconds (spaced 238 ns here) falls short of it; the step right after set_pose goes
        # back onto the grid.
        off_grid = self.step_whose_stamp_float_seconds_fall_short()
        self.drive(script=[(consistent_tick_deltas(self.rng), off_grid)])
        last_input = self.feeder.stamp
        odom, cmd_vel, rpm = self.set_pose_and_wait(1.25, -2.5, 3.0)
        back_on_grid = (consistent_tick_deltas(self.rng), 20 / 512.0 - off_grid)
        expected, outputs, _ = self.drive(script=[back_on_grid] + self.random_script(4))
        # Published at once, before any new wheel message, on odom and TF, at an instant
        # after the last input.
        self.assert_odometry({'pose': (1.25, -2.5, 3.0), 'twist': (0.0, 0.0, 0.0)}, odom)
        self.assertGreater(odom.header.stamp, last_input)
        self.assertEqual((rpm.rpm_fl, rpm.rpm_fr, rpm.rpm_rl, rpm.rpm_rr), (0.0,) * 4)
        tf_message, = self.tf_messages.wait_for_stamps([odom.header.stamp], timeout=10.0)
        transform, = tf_message.transforms
        t, q = transform.transform.translation, transform.transform.rotation
        self.assertEqual((t.x, t.y), (1.25, -2.5))
        self.assertLess(angle_difference(yaw_of(q), 3.0), TOLERANCE)
        # The next integration continues from it (the tick baseline is kept).
        for e, (odom, _, _) in zip(expected, outputs):
            self.assert_odometry(e, odom)

    def step_whose_stamp_float_seconds_fall_short(self):
        grid = WheelFeeder.GRID_NSECS
        for offset in range(1, grid):
            nsecs = self.feeder.stamp.to_nsec() + 10 * grid + offset
            stamp = rospy.Time(nsecs=nsecs)
            if rospy.Time.from_sec(stamp.to_sec()) < stamp:
                return (10 * grid + offset) / 1e9
        raise AssertionError('no stamp near %s falls short in float seconds' % self.feeder.stamp)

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
            self.check_method(equations.RK)
            client.update_configuration({'odometry_integration_type': 2})
            self.check_method(equations.EXACT)
            client.update_configuration({'odometry_integration_type': 0})
            self.check_method(equations.EULER)
        finally:
            client.update_configuration({'odometry_integration_type': 0})
            self.reference.method = equations.EULER

    def check_method(self, method):
        """The node's steps equal ``method``'s, and measurably not the other two's."""
        self.reference.method = method
        state = self.state()
        expected, outputs, _ = self.drive(6)
        for e, (odom, _, _) in zip(expected, outputs):
            self.assert_odometry(e, odom)
        for other in {equations.EULER, equations.RK, equations.EXACT} - {method}:
            self.assert_distinguishable(state, expected, 'method %d from %d' % (method, other),
                                        method=other)

    def test_permuted_and_extra_joints_give_the_same_outputs(self):
        start_pose = (0.5, 0.25, -0.75)
        self.set_pose_and_wait(*start_pose)
        canonical, canonical_out, script = self.drive(12)
        self.set_pose_and_wait(*start_pose)
        order = ('rear_right', 'front_left', 'rear_left', 'front_right')
        extra = (('arm_joint', 5.0, 1.5), ('caster', -7.0, 0.25))
        permuted, permuted_out, _ = self.drive(script=script, order=order, extra_joints=extra)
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
