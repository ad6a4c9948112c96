"""A unittest base class for rostest nodes that drive a running odometry node and check
every output against the odometry equations (tests/testsupport/reference_equations.py).

A subclass says where the node is (NAMESPACE) and what it should compute (ROBOT, METHOD,
SOURCE, INITIAL_POSE); ``connect`` (called by setUpClass) waits for the node and sends the
first, anchoring, reading.
"""

import math
import random
import time
import unittest

import rospy
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry

from project1.core.interface import NODE_NAME
from project1.msg import WheelSpeed
from project1.srv import SetPose

from . import reference_equations as equations
from .ros_harness import TIMEOUT, Inbox, WheelFeeder, wait_until, yaw_of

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
    return abs(equations.wrap(a - b))


QUIET = 0.2  # s without new outputs before set_pose_and_wait calls the service


class OdometryNodeCase(unittest.TestCase):
    NAMESPACE = '/'
    ROBOT = equations.NOMINAL
    METHOD = equations.EULER
    SOURCE = 'ticks'
    INITIAL_POSE = (0.0, 0.0, 0.0)
    SEED = 2022

    @classmethod
    def setUpClass(cls):
        cls.connect()

    @classmethod
    def name(cls, relative):
        return cls.NAMESPACE.rstrip('/') + '/' + relative

    @classmethod
    def connect(cls):
        cls.odom = Inbox(cls.name('odom'), Odometry)
        cls.cmd_vel = Inbox(cls.name('cmd_vel'), TwistStamped)
        cls.rpm = Inbox(cls.name('wheels_rpm'), WheelSpeed)
        cls.feeder = WheelFeeder(cls.name('wheel_states'))
        rospy.wait_for_service(cls.name('set_pose'), timeout=TIMEOUT)
        cls.set_pose = rospy.ServiceProxy(cls.name('set_pose'), SetPose)
        cls.feeder.wait_connected()
        node = cls.name(NODE_NAME)
        for inbox in (cls.odom, cls.cmd_vel, cls.rpm):
            inbox.wait_connected(node)
        cls.reference = equations.ReferenceOdometry(cls.ROBOT, cls.METHOD, cls.INITIAL_POSE,
                                               cls.SOURCE)
        cls.pose_covariance, cls.twist_covariance = (
            diagonal(rospy.get_param(node + '/' + name)) if rospy.has_param(node + '/' + name)
            else None for name in ('pose_covariance_diagonal', 'twist_covariance_diagonal'))
        cls.rng = random.Random(cls.SEED)
        # The very first message anchors the tick baseline: zero twist, pose unchanged.
        cls.anchor = cls.drive_once((0, 0, 0, 0), 10 / 512.0, rpm=(0.0,) * 4)
        cls.odom.wait_for_count(1)

    @classmethod
    def drive_once(cls, deltas, dt, rpm=None, order=equations.WHEEL_JOINTS, extra_joints=()):
        """Sends one reading (``rpm`` by default the motor speeds the tick steps mean);
        returns what the reference equations expect for it."""
        if rpm is None:
            u = equations.wheel_speeds_from_ticks(cls.ROBOT, (0,) * 4, deltas, dt)
            rpm = equations.motor_rpm(cls.ROBOT, u)
        stamp, ticks, rpm = cls.feeder.send(deltas, dt, rpm, order, extra_joints)
        pose, twist = cls.reference.update(stamp, ticks, rpm)
        return {'stamp': cls.feeder.stamp, 'pose': pose, 'twist': twist, 'ticks': ticks,
                'rpm': rpm, 'deltas': deltas, 'dt': dt}

    def random_script(self, steps):
        """(tick steps, dt) on the feeder's 1/512 s grid, 17.6 to 41 ms like the bags."""
        return [(consistent_tick_deltas(self.rng), self.rng.randint(9, 21) / 512.0)
                for _ in range(steps)]

    def drive(self, steps=0, script=None, order=equations.WHEEL_JOINTS, extra_joints=()):
        """Sends ``steps`` random readings (or ``script``: (deltas, dt[, rpm]) each) and checks
        that each gave exactly one odom, cmd_vel and wheels_rpm, stamped like the input.
        Returns (expected, [(odom, cmd_vel, wheels_rpm)], script)."""
        script = script if script is not None else self.random_script(steps)
        expected = [self.drive_once(*step, order=order, extra_joints=extra_joints)
                    for step in script]
        return expected, self.wait_outputs(expected), script

    def wait_outputs(self, expected):
        """[(odom, cmd_vel, wheels_rpm)] of the readings ``expected`` (drive_once's), once
        each has exactly one of each, stamped with its stamp."""
        stamps = [e['stamp'] for e in expected]
        outputs = []
        for inbox in (self.odom, self.cmd_vel, self.rpm):
            messages = inbox.wait_for_stamps(stamps)
            self.assertEqual([m.header.stamp for m in messages], stamps,
                             '%s: one message per input, stamped with the input stamp'
                             % inbox.topic)
            outputs.append(messages)
        return list(zip(*outputs))

    def state(self):
        """The reference's state, to replay the next readings from with ``replay``."""
        return self.reference.pose, self.reference.last_stamp, self.reference.last_ticks

    def replay(self, state, expected, robot=None, method=None, source='ticks'):
        """The final pose that other parameters, method or source would give for the readings
        of ``expected`` from ``state``: a test checks it differs, i.e. that it can tell."""
        pose, last_stamp, last_ticks = state
        other = equations.ReferenceOdometry(robot or self.ROBOT, self.METHOD if method is None
                                       else method, pose, source)
        other.last_stamp, other.last_ticks = last_stamp, last_ticks
        for e in expected:
            pose, _ = other.update(e['stamp'].to_sec(), e['ticks'], e['rpm'])
        return pose

    def assert_distinguishable(self, state, expected, what, **other):
        final = self.replay(state, expected, **other)
        self.assertGreater(math.dist(final[:2], expected[-1]['pose'][:2]), 1e-6,
                           'the test cannot tell %s' % what)

    def set_pose_and_wait(self, x, y, theta):
        """Calls set_pose; the node publishes the new pose on odom, cmd_vel (zero twist) and
        wheels_rpm at once: waits for one more message on each and returns them.

        First waits until the outputs of earlier readings have all arrived (no new message
        for QUIET s): each topic has its own connection, and a late message of an earlier
        reading would be taken for set_pose's."""
        inboxes = (self.odom, self.cmd_vel, self.rpm)
        settled = {'counts': None, 'since': 0.0}

        def quiet():
            counts = tuple(len(inbox) for inbox in inboxes)
            now = time.monotonic()
            if counts != settled['counts']:
                settled['counts'], settled['since'] = counts, now
            return now - settled['since'] >= QUIET

        wait_until(quiet, 'the outputs of earlier readings')
        counts = [len(inbox) for inbox in inboxes]
        response = self.set_pose(x, y, theta)
        self.assertEqual(response.response, SET_POSE_TEXT)
        published = [inbox.wait_for_count(count + 1)[count] for inbox, count in
                     zip((self.odom, self.cmd_vel, self.rpm), counts)]
        self.assertEqual(len({m.header.stamp for m in published}), 1)
        self.reference.pose = (x, y, theta)
        return published

    def assert_odometry(self, expected, odom):
        """Frames, pose (normalised quaternion of the integrated heading), body twist and
        covariances of one odom message."""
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
        if self.pose_covariance is not None:
            self.assertEqual(list(odom.pose.covariance), self.pose_covariance)
        if self.twist_covariance is not None:
            self.assertEqual(list(odom.twist.covariance), self.twist_covariance)

    def assert_wheel_speeds(self, twist, rpm):
        """wheels_rpm = inverse kinematics of ``twist`` * 60 * T, physical labels."""
        wanted = equations.motor_rpm(self.ROBOT, equations.wheels_from_twist(self.ROBOT, *twist))
        got = (rpm.rpm_fl, rpm.rpm_fr, rpm.rpm_rl, rpm.rpm_rr)
        for label, value, want in zip(('fl', 'fr', 'rl', 'rr'), got, wanted):
            self.assertAlmostEqual(value, want, delta=1e-9 * max(1.0, abs(want)),
                                   msg='rpm_%s for twist %r' % (label, twist))

    def assert_twist_and_rpm(self, expected, cmd_vel, rpm):
        vx, vy, omega = expected['twist']
        self.assertEqual(cmd_vel.header.frame_id, 'base_link')
        self.assertAlmostEqual(cmd_vel.twist.linear.x, vx, delta=TOLERANCE)
        self.assertAlmostEqual(cmd_vel.twist.linear.y, vy, delta=TOLERANCE)
        self.assertAlmostEqual(cmd_vel.twist.angular.z, omega, delta=TOLERANCE)
        self.assert_wheel_speeds(expected['twist'], rpm)
