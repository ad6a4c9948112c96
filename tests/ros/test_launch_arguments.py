#!/usr/bin/env python3
"""`roslaunch project1 project1.launch` with the initial pose arguments and a params_file
(a YAML written here with non-nominal robot parameters): the first odom is the initial pose,
and the odometry and wheels_rpm follow the README's equations with the file's parameters;
a later launch without them on the same master is back to the defaults. A params file with
a bad value stops the launch with a message naming the parameter.
Run by tests/ros/launch_arguments.test (which starts only this test node)."""

import os
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rospy  # noqa: E402
import rostest  # noqa: E402
import yaml  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402

from testsupport import reference_equations as equations  # noqa: E402
from testsupport.odometry_case import NODE_NAME, OdometryNodeCase  # noqa: E402
from testsupport.ros_harness import (
    Inbox,
    LaunchingTestCase,
    Roslaunch,
    WheelFeeder,
    yaw_of,  # noqa: E402
)

CALIBRATED = equations.Robot(r=0.0712, l=0.214, w=0.158, N=38.4, T=4.5)
INITIAL_POSE = (1.5, -0.75, 2.5)


def write_params_file(directory, name, values):
    path = os.path.join(directory, name)
    with open(path, 'w') as stream:
        yaml.safe_dump(values, stream)
    return path


class LaunchArgumentsTest(LaunchingTestCase, OdometryNodeCase):
    ROBOT = CALIBRATED
    INITIAL_POSE = INITIAL_POSE

    @classmethod
    def setUpClass(cls):
        params_file = write_params_file(cls.scratch(), 'calibrated.yaml', {
            'wheel_radius': CALIBRATED.r, 'wheel_position_x': CALIBRATED.l,
            'wheel_position_y': CALIBRATED.w, 'encoder_cpr': CALIBRATED.N,
            'gear_ratio': CALIBRATED.T})
        x, y, theta = INITIAL_POSE
        cls.launch(['project1', 'project1.launch', 'params_file:=' + params_file,
                    'initial_x:=%r' % x, 'initial_y:=%r' % y, 'initial_theta:=%r' % theta],
                   cls.connect)

    def test_initial_pose(self):
        self.assertEqual([rospy.get_param(name) for name in
                          ('/initial_x', '/initial_y', '/initial_theta')], list(INITIAL_POSE))
        first = self.odom.messages[0]
        self.assertEqual(first.header.stamp, self.anchor['stamp'])
        self.assert_odometry(self.anchor, first)
        self.assertEqual(self.anchor['pose'], INITIAL_POSE)

    def test_params_file_parameters_are_used(self):
        state = self.state()
        expected, outputs, _ = self.drive(25)
        for e, (odom, cmd_vel, rpm) in zip(expected, outputs):
            self.assert_odometry(e, odom)
            self.assert_twist_and_rpm(e, cmd_vel, rpm)
        self.assert_distinguishable(state, expected, 'the file parameters from the nominal',
                                    robot=equations.NOMINAL)

    def test_initial_pose_in_a_namespace(self):
        """Launched under a namespace (ROS_NAMESPACE), the initial pose arguments still hold:
        the launch file sets them beside the node, where the node looks first."""
        pose = (-2.0, 0.5, -1.0)
        launch = Roslaunch(['project1', 'project1.launch'] + [
            '%s:=%r' % (name, value) for name, value in zip(
                ('initial_x', 'initial_y', 'initial_theta'), pose)],
            os.path.join(self.directory, 'namespaced_roslaunch.log'), namespace='/robot2')
        try:
            odom = Inbox('/robot2/odom', Odometry)
            feeder = WheelFeeder('/robot2/wheel_states')
            feeder.wait_connected()
            odom.wait_connected('/robot2/' + NODE_NAME)
            feeder.send((0, 0, 0, 0), 10 / 512.0)
            first = odom.wait_for_count(1)[0]
        finally:
            launch.stop()
        got = (first.pose.pose.position.x, first.pose.pose.position.y,
               yaw_of(first.pose.pose.orientation))
        for value, want in zip(got, pose):
            self.assertAlmostEqual(value, want, delta=1e-12, msg='first pose %r' % (got,))

    def launch_and_drive(self, namespace, arguments, log_name, steps):
        """project1.launch with ``arguments`` under ``namespace`` (so that the node under
        test above keeps running): an anchoring reading and ``steps`` ((tick deltas, dt)
        each) in, then stopped. Returns [(sent (stamp, ticks, rpm), odom received)]."""
        launch = Roslaunch(['project1', 'project1.launch'] + arguments,
                           os.path.join(self.directory, log_name), namespace=namespace)
        odom = Inbox(namespace + '/odom', Odometry)
        feeder = WheelFeeder(namespace + '/wheel_states')
        try:
            feeder.wait_connected()
            odom.wait_connected(namespace + '/' + NODE_NAME)
            sent = [feeder.send((0, 0, 0, 0), 10 / 512.0)] + [
                feeder.send(deltas, dt) for deltas, dt in steps]
            received = odom.wait_for_count(len(sent))
        finally:
            launch.stop()
            odom.subscriber.unregister()
            feeder.publisher.unregister()
        return list(zip(sent, received))

    def assert_follows(self, outputs, robot, initial_pose):
        reference = equations.ReferenceOdometry(robot, equations.EULER, initial_pose)
        for (stamp, ticks, rpm), odom in outputs:
            pose, twist = reference.update(stamp, ticks, rpm)
            p, v = odom.pose.pose, odom.twist.twist
            got = (p.position.x, p.position.y, yaw_of(p.orientation),
                   v.linear.x, v.linear.y, v.angular.z)
            for value, want in zip(got, pose + twist):
                self.assertAlmostEqual(value, want, delta=1e-9,
                                       msg='odom %r, expected %r' % (got, pose + twist))
        return reference.pose

    def test_a_plain_launch_after_a_params_file_launch_gets_the_defaults(self):
        """On one master, the robot parameters of one launch's params_file and its initial
        pose do not carry over into a later launch without them."""
        namespace = '/relaunched'
        params_file = write_params_file(self.directory, 'relaunched.yaml', {
            'wheel_radius': CALIBRATED.r, 'wheel_position_x': CALIBRATED.l,
            'wheel_position_y': CALIBRATED.w, 'encoder_cpr': CALIBRATED.N,
            'gear_ratio': CALIBRATED.T})
        steps = [((12, 3, -2, 17), 13 / 512.0), ((5, 9, 9, 5), 11 / 512.0),
                 ((-3, 8, 1, 4), 15 / 512.0)]
        first = self.launch_and_drive(namespace, ['params_file:=' + params_file,
                                                  'initial_x:=1.5', 'initial_theta:=2.5'],
                                      'first_roslaunch.log', steps)
        self.assert_follows(first, CALIBRATED, (1.5, 0.0, 2.5))
        # what the first launch set is still on the master when the second one starts
        self.assertEqual(rospy.get_param(namespace + '/' + NODE_NAME + '/wheel_radius'),
                         CALIBRATED.r)
        again = self.launch_and_drive(namespace, [], 'again_roslaunch.log', steps)
        self.assert_follows(again, equations.NOMINAL, (0.0, 0.0, 0.0))
        self.assertEqual(rospy.get_param(namespace + '/initial_x'), 0.0)
        # the two robots' twists differ by far more than the tolerance
        deltas, dt = steps[0]
        vx = [equations.twist_from_wheels(robot, equations.wheel_speeds_from_ticks(
            robot, (0,) * 4, deltas, dt))[0] for robot in (CALIBRATED, equations.NOMINAL)]
        self.assertGreater(abs(vx[0] - vx[1]), 0.01)

    def test_bad_params_file_stops_the_launch_with_a_clear_message(self):
        params_file = write_params_file(self.directory, 'bad.yaml', {'wheel_radius': -0.07})
        # Its own namespace, so that the node under test above keeps running.
        bad = Roslaunch(['project1', 'project1.launch', 'params_file:=' + params_file],
                        os.path.join(self.directory, 'bad_roslaunch.log'), namespace='/bad')
        try:
            bad.wait()
            output = bad.output()
        finally:
            bad.stop()
        fatal = [line for line in output.splitlines() if 'FATAL' in line]
        self.assertEqual(len(fatal), 1, output)
        self.assertRegex(fatal[0], r'wheel_radius must be .*positive.*, got -0\.07')
        self.assertNotIn('Traceback', output)

    def test_a_bad_parameter_stops_the_node_with_one_line_naming_it(self):
        """Each refusal is one fatal line '~name must be ..., got X' and exit status 2."""
        cases = [
            ("_publish_tf:='false'", "~publish_tf must be true or false, got 'false'"),
            ('_publish_tf:=maybe', "~publish_tf must be true or false, got 'maybe'"),
            ('_align_to_ground_truth:=1', '~align_to_ground_truth must be true or false, got 1'),
            ('_reset_on_time_jump:=yes_please',
             "~reset_on_time_jump must be true or false, got 'yes_please'"),
            ('_odometry_integration_type:=7', '~odometry_integration_type must be 0 (euler) or '
                                              '1 (rk) or 2 (exact), by number or name, got 7'),
            ('_velocity_source:=rmp', "~velocity_source must be 'ticks' or 'rpm', got 'rmp'"),
            ('_wheel_radius:=-0.07', '~wheel_radius must be a finite positive number, '
                                     'got -0.07'),
            ('_max_dt:=0', '~max_dt must be a finite positive number, got 0'),
        ]
        for k, (argument, message) in enumerate(cases):
            result = subprocess.run(
                ['rosrun', 'project1', NODE_NAME, '__ns:=/bad_parameter_%d' % k, argument],
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, universal_newlines=True,
                timeout=60)
            fatal = [line for line in result.stdout.splitlines() if 'FATAL' in line]
            self.assertEqual(result.returncode, 2, result.stdout)
            self.assertEqual(len(fatal), 1, result.stdout)
            self.assertTrue(fatal[0].endswith('%s: %s' % (NODE_NAME, message)), fatal[0])
            self.assertNotIn('Traceback', result.stdout)


if __name__ == '__main__':
    rospy.init_node('test_launch_arguments')
    rostest.rosrun('project1', 'launch_arguments', LaunchArgumentsTest)
