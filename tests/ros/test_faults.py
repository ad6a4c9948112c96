#!/usr/bin/env python3
"""Bad input to the real node (project1.launch, defaults), by a live publisher: the rules
of the README's "Bad input" section.

For each case the test drives a clean run of readings from a pose, then the same readings
from the same pose again with the bad messages slipped in between, and checks, message by
message, that the valid readings came out bit for bit as in the clean run and as the
equations compute them (tests/testsupport/reference_equations.py); that the bad messages gave no
output; that the node's log (/rosout) has a warning naming the problem, and few for a
flood. At the end: no NaN or Inf in any output, quaternions normalised, covariances
realistic, never two transforms with the same stamp, and /diagnostics counting every
problem. Run by tests/ros/faults.test; the master's life cycle is test_faults_master.py.
"""

import collections
import math
import os
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import dynamic_reconfigure.client  # noqa: E402
import rosgraph  # noqa: E402
import rospy  # noqa: E402
import rostest  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from dynamic_reconfigure.msg import Config, DoubleParameter  # noqa: E402
from dynamic_reconfigure.srv import Reconfigure  # noqa: E402
from geometry_msgs.msg import TwistStamped  # noqa: E402
from rosgraph_msgs.msg import Log  # noqa: E402

from testsupport import reference_equations as equations  # noqa: E402
from testsupport.fault_case import (
    CMD_VEL_REJECTED,
    GAP,
    LENGTH_MISMATCH,
    MISSING_WHEEL,
    NO_POSITION,
    NON_FINITE,
    OLD_STAMP,
    REPEATED_STAMP,
    SET_POSE_REFUSED,
    START_POSE,
    TIME_JUMP_RESET,
    WHEEL_SPEED_LIMIT,
    ZERO_STAMP,
    FaultCase,
    finite,
    joint_state,  # noqa: E402
    pose_of,
    twist_of,
)
from testsupport.odometry_case import SET_POSE_TEXT, TOLERANCE  # noqa: E402
from testsupport.ros_harness import NODE, TIMEOUT, wait_until  # noqa: E402


class FaultsTest(FaultCase):
    # Problems this test caused, by the node's word for them: /diagnostics must count them.
    caused = collections.Counter()

    @classmethod
    def setUpClass(cls):
        cls.cmd_vel_pub = rospy.Publisher('cmd_vel', TwistStamped, queue_size=100)
        super().setUpClass()
        wait_until(lambda: cls.cmd_vel_pub.get_num_connections() >= 2,
                   'the node subscribing to cmd_vel')

    # --- diagnostics, first: the node is clean until the faults start -------------------

    def test_a_diagnostics_ok_on_clean_input(self):
        self.drive(5)
        mark = len(self.diagnostics)
        ok = self.wait_for_status(mark, lambda s: s.level == DiagnosticStatus.OK)
        values = {kv.key: kv.value for kv in ok.values}
        self.assertIn('all input messages integrated', ok.message)
        self.assertGreaterEqual(float(values['input rate (Hz)']), 0.0)
        for key in ('input messages', 'odometry published', 'input backlog',
                    'skipped: ' + NON_FINITE, 're-anchored: ' + GAP, 'cmd_vel rejected'):
            self.assertIn(key, values)

    # --- the fault cases, numbered so that unittest (sorting by name) runs them in order --

    def test_case01_wheels_by_name_in_any_order_with_extra_joints(self):
        mark = self.log_mark()
        order = ('rear_left', 'rear_right', 'front_right', 'front_left')
        # An extra joint reading NaN is not a wheel reading: it changes nothing.
        extra = (('lidar_tilt', math.nan, math.inf), ('arm', 3.0, -1.0))
        self.set_pose_and_wait(*START_POSE)
        script = self.random_script(10)
        _, clean, _ = self.drive(script=script)
        self.set_pose_and_wait(*START_POSE)
        expected, other, _ = self.drive(script=script, order=order, extra_joints=extra)
        for e, (odom_a, _, _), (odom_b, cmd_b, rpm_b) in zip(expected, clean, other):
            self.assert_odometry(e, odom_b)
            self.assert_twist_and_rpm(e, cmd_b, rpm_b)
            self.assertEqual(odom_a.pose.pose, odom_b.pose.pose)
        self.assertEqual([m for m in list(self.log.messages)[mark:]
                          if m.name == NODE and m.level >= Log.WARN], [],
                         'wheels in another order or extra joints are not a problem')

    def test_case02_missing_wheel_or_lengths_that_differ(self):
        mark = self.log_mark()
        wheels = equations.WHEEL_JOINTS

        def faults():
            stamp, ticks = self.between(), self.next_ticks()
            return [self.publish(m) for m in (
                joint_state(stamp, wheels[:3], ticks[:3]),                        # no rear_right
                joint_state(stamp, ('front_left', 'front_right', 'rear_left', 'rear_leftt'),
                            ticks),                                              # misspelt
                joint_state(stamp, wheels, ticks[:3]),                           # 4 names, 3 ticks
                joint_state(stamp, wheels, ticks, (1.0, 2.0, 3.0)),              # 3 velocities
                joint_state(stamp, wheels + ('arm',), ticks),                    # 5 names, 4 ticks
                joint_state(stamp, [], []),                                      # empty
            )]
        bad = self.clean_then_faulty(8, (2, 5), faults)
        self.caused[MISSING_WHEEL] += 6
        self.caused[LENGTH_MISMATCH] += len(bad) - 6
        self.assert_warned(mark, MISSING_WHEEL)
        self.assert_warned(mark, LENGTH_MISMATCH)

    def test_case02_another_message_type_on_wheel_states(self):
        """A publisher of another type is refused by rospy at the handshake (the
        subscription is typed): nothing of it reaches the odometry, which carries on."""
        topic_types = dict(rosgraph.Master('/test_faults').getTopicTypes())
        self.assertEqual(topic_types.get('/wheel_states'), 'sensor_msgs/JointState')
        self.check_outputs(3)
        subprocess.run(['rostopic', 'pub', '-1', '/wheel_states', 'std_msgs/String',
                        'data: not wheels'], check=True, timeout=TIMEOUT,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.check_outputs(3)

    def test_case03_empty_position_with_ticks_source_said_once(self):
        mark = self.log_mark()
        started = time.monotonic()

        self.clean_then_faulty(6, (3,), lambda: self.flood(40, lambda stamp: joint_state(
            stamp, equations.WHEEL_JOINTS, [], (120.0, 130.0, 140.0, 150.0))))
        self.caused[NO_POSITION] += 40
        self.assert_warned(mark, NO_POSITION, flood_started=started)

    def test_case04_non_finite_readings_do_not_poison_the_baseline(self):
        mark = self.log_mark()
        started = time.monotonic()

        def faults():
            return self.one_wheel_non_finite(10.0) + self.flood(
                50, lambda stamp: joint_state(stamp, equations.WHEEL_JOINTS, [math.nan] * 4))
        bad = self.clean_then_faulty(7, (1, 4), faults)
        self.caused[NON_FINITE] += len(bad)
        self.assert_warned(mark, NON_FINITE, flood_started=started)

    def test_case05_repeated_and_older_stamps(self):
        mark = self.log_mark()

        def faults():
            last = self.feeder.stamp
            ticks = self.next_ticks()
            return [self.publish(m) for m in (
                joint_state(last, equations.WHEEL_JOINTS, self.feeder.ticks),   # a duplicate
                joint_state(last, equations.WHEEL_JOINTS, ticks),               # dt = 0, moved
                joint_state(last - rospy.Duration(0, 10 ** 7), equations.WHEEL_JOINTS, ticks),
                joint_state(last - rospy.Duration(0, 9 * 10 ** 8), equations.WHEEL_JOINTS, ticks),
            )]
        self.clean_then_faulty(6, (2, 4), faults)
        self.caused[REPEATED_STAMP] += 4
        self.caused[OLD_STAMP] += 4
        self.assert_warned(mark, REPEATED_STAMP)
        self.assert_warned(mark, OLD_STAMP)

    def test_case06_bag_loop_jumps_back_in_time_and_resets(self):
        """rosbag play -l: each pass starts from the initial pose, re-anchored
        (~reset_on_time_jump, on by default); the second gives what the first gave."""
        mark = self.log_mark()
        passes = self.play_looped(80, reset=True)
        for first, second in zip(*passes):
            self.assertEqual(first.header.stamp, second.header.stamp)
            self.assertEqual(first.pose.pose, second.pose.pose)
            self.assertEqual(first.twist.twist, second.twist.twist)
        self.assertEqual(pose_of(passes[1][0])[:2], self.INITIAL_POSE[:2])
        self.caused['re-anchored: ' + TIME_JUMP_RESET] += 2
        self.assert_warned(mark, TIME_JUMP_RESET)

    def test_case07_gap_and_encoder_jump_are_not_motion(self):
        mark = self.log_mark()
        self.set_pose_and_wait(*START_POSE)
        expected = [self.drive_once(*step) for step in self.random_script(3)]
        # A gap of 1.5 s (> max_dt 1.0) with the wheels turning meanwhile.
        stamp, ticks, _ = self.feeder.send((900, 950, 880, 970), 768 / 512.0)
        expected.append(self.reference_anchor(self.feeder.stamp, ticks))
        expected += [self.drive_once(*step) for step in self.random_script(3)]
        # An encoder counter reset on every wheel, then a glitch on one.
        for jump in ((-10231, 3350, -877, -40112), (0, 0, 60000, 0)):
            stamp, ticks, _ = self.feeder.send(jump, 12 / 512.0)
            expected.append(self.reference_anchor(self.feeder.stamp, ticks))
            expected += [self.drive_once(*step) for step in self.random_script(3)]
        outputs = self.wait_outputs(expected)
        for e, (odom, cmd_vel, rpm) in zip(expected, outputs):
            self.assert_odometry(e, odom)
            self.assert_twist_and_rpm(e, cmd_vel, rpm)
        self.caused['re-anchored: ' + GAP] += 1
        self.caused['re-anchored: ' + WHEEL_SPEED_LIMIT] += 2
        self.assert_warned(mark, GAP)
        self.assert_warned(mark, WHEEL_SPEED_LIMIT)

    def test_case08_zero_stamp_is_skipped(self):
        mark = self.log_mark()

        self.clean_then_faulty(5, (2,), lambda: [self.publish(joint_state(
            rospy.Time(0), equations.WHEEL_JOINTS, self.next_ticks()))])
        self.caused[ZERO_STAMP] += 1
        self.assert_warned(mark, ZERO_STAMP)

    def test_case09_non_finite_cmd_vel_gives_no_wheels_rpm(self):
        mark = self.log_mark()
        commands = [(0.2, 0.1, 0.3), (math.nan, 0.0, 0.0), (0.0, math.inf, 0.0),
                    (0.0, 0.0, -math.inf), (math.nan, math.nan, math.nan), (-0.3, 0.25, -0.5)]
        stamps = []
        for i, (vx, vy, omega) in enumerate(commands):
            msg = TwistStamped()
            msg.header.stamp = rospy.Time(2000 + i, 125)  # apart from the wheel stamps
            msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = vx, vy, omega
            self.cmd_vel_pub.publish(msg)
            stamps.append(msg.header.stamp)
        valid = [stamps[0], stamps[-1]]
        received = self.rpm.wait_for_stamps(valid)
        self.assertEqual([m.header.stamp for m in received], valid,
                         'wheels_rpm for the finite commands only')
        self.cmd_vel.wait_for_stamps(stamps)  # our own, looped back
        self.assert_wheel_speeds(commands[0], received[0])
        self.assert_wheel_speeds(commands[-1], received[1])
        self.caused['cmd_vel rejected'] += 4
        self.assert_warned(mark, CMD_VEL_REJECTED)

    def test_case10_set_pose_refuses_non_finite(self):
        mark = self.log_mark()

        def faults():
            for request in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0),
                            (0.0, 0.0, -math.inf), (math.inf, math.nan, math.inf)):
                response = self.set_pose(*request).response
                self.assertIn('refused', response)
                self.assertNotEqual(response, SET_POSE_TEXT)
            return []
        self.clean_then_faulty(5, (2,), faults)
        self.assert_warned(mark, SET_POSE_REFUSED)

    def test_case10_set_pose_hammered_while_readings_stream(self):
        """set_pose from another thread, as fast as the service goes, while readings stream:
        every odom pose is either a pose that was set or one step of the equations' integration
        from the odom pose before it; never a mix."""
        self.set_pose_and_wait(*START_POSE)
        count = len(self.odom)
        last_reading = self.feeder.stamp
        requested, errors = set(), []
        streaming = threading.Event()
        streaming.set()

        def hammer():
            k = 0
            while streaming.is_set():
                k += 1
                pose = (1.0 + k, -2.0 * k, 0.01 * k)
                requested.add((pose[0], pose[1], round(equations.wrap(pose[2]), 9)))
                response = self.set_pose(*pose).response
                if response != SET_POSE_TEXT:
                    errors.append(response)

        expected = []
        thread = threading.Thread(target=hammer)
        thread.start()
        try:
            for step in self.random_script(600):
                expected.append(self.drive_once(*step))
                if len(expected) % 20 == 0:
                    time.sleep(0.002)  # a service call gets a chance between readings
        finally:
            streaming.clear()
            thread.join(TIMEOUT)
        self.assertEqual(errors, [])
        # Readings wait in the node's input queue, and a set_pose takes effect between two
        # of them as they are processed: wait for all of them to be out, then a last
        # set_pose; once its output is in, every earlier one is (outputs keep order).
        stamps = {e['stamp'] for e in expected}
        wait_until(lambda: stamps <= {m.header.stamp for m in list(self.odom.messages)},
                   'odom for every reading')
        final_pose = (-5.0, 7.0, 1.0)
        self.assertEqual(self.set_pose(*final_pose).response, SET_POSE_TEXT)
        self.reference.pose = final_pose

        def final_index():
            for index, odom in enumerate(list(self.odom.messages)[count:]):
                if pose_of(odom)[:2] == final_pose[:2]:
                    return count + index
            return None
        wait_until(lambda: final_index() is not None, 'the last set_pose on odom')
        by_stamp = {e['stamp']: e for e in expected}
        previous_pose = START_POSE
        resets = readings = 0
        for odom in list(self.odom.messages)[count:final_index()]:
            pose = pose_of(odom)
            e = by_stamp.get(odom.header.stamp)
            if e is not None:
                for got, want in zip(twist_of(odom), e['twist']):
                    self.assertAlmostEqual(got, want, delta=TOLERANCE)
                want = equations.step(self.METHOD, previous_pose, e['twist'],
                                 (odom.header.stamp - last_reading).to_sec())
                for got, value in zip(pose, want):
                    self.assertLess(abs(equations.wrap(got - value)), TOLERANCE,
                                    'odom at %s is not one step from the pose before it'
                                    % odom.header.stamp)
                last_reading = odom.header.stamp
                readings += 1
            else:
                self.assertEqual(twist_of(odom), (0.0, 0.0, 0.0))
                self.assertIn((pose[0], pose[1], round(equations.wrap(pose[2]), 9)), requested,
                              'a set_pose output that is not a pose that was set')
                resets += 1
            previous_pose = pose
        self.assertEqual(readings, len(expected))
        self.assertGreater(resets, 3, 'set_pose calls landed among the readings')

    def test_case11_dynamic_reconfigure_limits_hold(self):
        client = dynamic_reconfigure.client.Client(NODE, timeout=TIMEOUT)
        set_parameters = rospy.ServiceProxy(NODE + '/set_parameters', Reconfigure)
        mark = self.log_mark()

        def method_in_use():
            return client.get_configuration(TIMEOUT)['odometry_integration_type']
        try:
            # Out of range: the server clamps to the cfg's limits (0 Euler .. 2 Exact).
            subprocess.run(['rosrun', 'dynamic_reconfigure', 'dynparam', 'set', NODE,
                            'odometry_integration_type', '7'], check=True, timeout=TIMEOUT)
            self.assertEqual(method_in_use(), 2)
            self.reference.method = equations.EXACT
            self.check_outputs(8)
            self.assertEqual(client.update_configuration(
                {'odometry_integration_type': -4})['odometry_integration_type'], 0)
            self.reference.method = equations.EULER
            self.check_outputs(8)
            # Not a name or number of the enum: dynparam refuses it (saying so; its exit
            # status is 0 regardless), nothing changes.
            result = subprocess.run(['rosrun', 'dynamic_reconfigure', 'dynparam', 'set', NODE,
                                     'odometry_integration_type', 'Bogus'],
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    universal_newlines=True, timeout=TIMEOUT)
            self.assertIn("can't set parameter", result.stdout)
            self.assertEqual(method_in_use(), 0)
            # Within the range but not a value of the enum, sent past the client's checks:
            # the node refuses it and keeps the method in use.
            request = Config(doubles=[DoubleParameter('odometry_integration_type', 1.5)])
            answer = set_parameters(request).config
            self.assertEqual([p.value for p in answer.ints
                              if p.name == 'odometry_integration_type'], [0])
            self.assert_warned(mark, 'dynamic reconfigure refused')
            self.check_outputs(8)
            self.assertIn(rospy.get_param(NODE + '/odometry_integration_type'), (0, 1, 2))
        finally:
            client.update_configuration({'odometry_integration_type': 0})
            self.reference.method = equations.EULER

    # --- conformance over everything the node published --------------------------------

    def test_y_conformance_odom_continuous(self):
        """Without set_pose or a time jump, each odom pose is one integration step from the
        one before (positions move at most |v| * dt)."""
        self.drive(3)
        expected, outputs, _ = self.drive(80)
        previous = pose_of(outputs[0][0])
        for e, (odom, _, _) in zip(expected[1:], outputs[1:]):
            pose = pose_of(odom)
            speed = math.hypot(*twist_of(odom)[:2])
            self.assertLessEqual(math.dist(pose[:2], previous[:2]), speed * e['dt'] + 1e-12)
            want = equations.step(self.METHOD, previous, twist_of(odom), e['dt'])
            self.assertLess(math.dist(pose[:2], want[:2]), TOLERANCE)
            previous = pose

    def test_z_conformance_of_every_output(self):
        self.drive(3)
        odoms = list(self.odom.messages)
        self.assertGreater(len(odoms), 500)
        for odom in odoms:
            x, y, theta = pose_of(odom)
            q = odom.pose.pose.orientation
            self.assertTrue(finite(x, y, theta, *twist_of(odom), *odom.pose.covariance,
                                   *odom.twist.covariance), odom)
            self.assertAlmostEqual(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, delta=1e-12)
        for msg in self.cmd_vel.messages:
            if msg.header.stamp.secs > 3000:  # the node's own (the test's were 2000 + i)
                t = msg.twist
                self.assertTrue(finite(t.linear.x, t.linear.y, t.angular.z))
        for msg in self.rpm.messages:
            self.assertTrue(finite(msg.rpm_fl, msg.rpm_fr, msg.rpm_rl, msg.rpm_rr), msg)
        # Covariances: the defaults of the launch file, realistic: small for x, y and yaw,
        # large (unknown, not 1e308) for z, roll and pitch, nothing off the diagonal.
        for matrix in (odoms[-1].pose.covariance, odoms[-1].twist.covariance):
            diagonal = [matrix[7 * i] for i in range(6)]
            self.assertEqual(sum(abs(v) for v in matrix) - sum(diagonal), 0.0)
            for i in (0, 1, 5):
                self.assertTrue(0.0 < diagonal[i] <= 1.0, diagonal)
            for i in (2, 3, 4):
                self.assertTrue(1e3 <= diagonal[i] <= 1e9, diagonal)
        # TF: one odom -> base_link per message, finite, normalised, and never a stamp
        # twice in a row of time; time goes back only where the test made it (test_case06).
        backwards = 0
        seen = set()
        last = None
        for msg in list(self.tf_messages.messages):
            for t in msg.transforms:
                if t.child_frame_id != 'base_link':
                    continue
                r, p = t.transform.rotation, t.transform.translation
                self.assertTrue(finite(p.x, p.y, r.z, r.w))
                self.assertAlmostEqual(r.x ** 2 + r.y ** 2 + r.z ** 2 + r.w ** 2, 1.0,
                                       delta=1e-12)
                if last is not None and t.header.stamp < last:
                    backwards += 1
                    seen = set()
                self.assertNotIn(t.header.stamp, seen, 'two transforms at %s' % t.header.stamp)
                seen.add(t.header.stamp)
                last = t.header.stamp
        self.assertGreaterEqual(backwards, 2, 'time went back in test_case06')

    def test_zz_diagnostics_count_every_problem(self):
        """After the faults: WARN while they came, the counts of each, then OK again."""
        self.drive(2)
        mark = len(self.diagnostics)

        def counts_match(status):
            values = {kv.key: kv.value for kv in status.values}
            for what, count in self.caused.items():
                key = what if what.startswith(('re-anchored', 'cmd_vel')) else 'skipped: ' + what
                if values.get(key) != str(count):
                    return False
            return True
        status = self.wait_for_status(mark, counts_match, 'diagnostics counting %s'
                                      % dict(self.caused))
        values = {kv.key: kv.value for kv in status.values}
        self.assertEqual(int(values['input messages']),
                         self.feeder.sent + sum(n for what, n in self.caused.items()
                                                if not what.startswith(('re-anchored',
                                                                        'cmd_vel'))))
        # A fault now: WARN naming it; then clean readings only: OK again.
        mark = len(self.diagnostics)
        self.publish(joint_state(rospy.Time(0), equations.WHEEL_JOINTS, self.next_ticks()))
        warn = self.wait_for_status(mark, lambda s: s.level == DiagnosticStatus.WARN)
        self.assertIn('skipped, re-anchored or dropped', warn.message)
        mark = len(self.diagnostics)
        self.drive(3)
        self.wait_for_status(mark, lambda s: s.level == DiagnosticStatus.OK)


if __name__ == '__main__':
    rospy.init_node('test_faults')
    rostest.rosrun('project1', 'faults', FaultsTest)
