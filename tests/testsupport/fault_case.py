"""A unittest base class for the fault-injection rostest nodes (README, Bad input): bad
messages slipped in among valid readings, the outputs compared with a clean run and the
reference equations (tests/testsupport/reference_equations.py), and the node's warnings
read from /rosout.

The node's words for each problem are written out here (from project1.core.odometry's Skip and
Event and the node's warnings), not imported: the tests check that the log says them.
"""

import math
import time

import rospy
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from . import reference_equations as equations
from .odometry_case import OdometryNodeCase, consistent_tick_deltas
from .ros_harness import NODE, Inbox, WheelFeeder, transforms_stamp, wait_until

GRID = rospy.Duration(0, WheelFeeder.GRID_NSECS)  # 1/512 s: below any step of random_script
WARNING_PERIOD = 5.0  # the node's default ~warning_period
START_POSE = (0.3, -0.2, 0.4)

MISSING_WHEEL = 'a wheel joint is missing from name'
LENGTH_MISMATCH = 'name, position and velocity have different lengths'
NO_POSITION = 'position is empty but the velocity source is ticks'
NO_VELOCITY = 'velocity is empty but the velocity source is rpm'
NON_FINITE = 'a wheel reading is NaN or infinite'
NOT_A_JOINT_STATE = 'not a sensor_msgs/JointState'
ZERO_STAMP = 'the header stamp is zero'
REPEATED_STAMP = 'the stamp repeats the previous one (dt = 0)'
OLD_STAMP = 'the stamp is older than the previous one'
TIME_JUMP = 'time jumped backwards: tick baseline re-anchored'
TIME_JUMP_RESET = 'time jumped backwards: tick baseline re-anchored and pose reset'
GAP = 'gap between messages over max_dt: not integrated, re-anchored'
WHEEL_SPEED_LIMIT = 'wheel speed over max_wheel_speed (encoder jump?): not integrated, ' \
    're-anchored'
CMD_VEL_REJECTED = 'cmd_vel ignored: a velocity is NaN or infinite'
SET_POSE_REFUSED = 'set_pose refused'


def joint_state(stamp, names, position, velocity=()):
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = 'base_link'
    msg.name, msg.position, msg.velocity = list(names), list(position), list(velocity)
    return msg


def pose_of(odom):
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    return p.x, p.y, 2.0 * math.atan2(q.z, q.w)


def twist_of(odom):
    t = odom.twist.twist
    return t.linear.x, t.linear.y, t.angular.z


def finite(*values):
    return all(math.isfinite(v) for v in values)


class FaultCase(OdometryNodeCase):

    @classmethod
    def setUpClass(cls):
        cls.tf_messages = Inbox('/tf', TFMessage, transforms_stamp)
        cls.log = Inbox('/rosout', Log)
        cls.diagnostics = Inbox('/diagnostics', DiagnosticArray)
        cls.tf_messages.wait_connected()
        cls.diagnostics.wait_connected()
        cls.connect()
        # set_pose logs a line: once it is here, the node's log reaches the test.
        cls.set_pose(*cls.INITIAL_POSE)
        wait_until(lambda: any(m.name == cls.node_name() for m in cls.log.messages),
                   "the node's log on /rosout")

    @classmethod
    def node_name(cls):
        return cls.name(NODE.lstrip('/'))

    # --- bad messages ---------------------------------------------------------------------

    def next_ticks(self):
        """Ticks a plausible next reading would have: a bad message carrying them would show
        in the outputs if the node took it."""
        return tuple(t + d for t, d in zip(self.feeder.ticks, (37, 41, 29, 49)))

    def between(self):
        """A stamp after the last reading and before the next one."""
        return self.feeder.stamp + GRID

    def publish(self, msg):
        self.feeder.publisher.publish(msg)
        return msg

    def one_wheel_non_finite(self, speed):
        """Readings after the last one with one wheel's ticks or velocity NaN, Inf or -Inf
        and the rest plausible (velocities ``speed``): a partial update of the tick
        baseline would show in the next step."""
        stamp, ticks = self.between(), self.next_ticks()
        messages = []
        for wheel in range(4):
            for value in (math.nan, math.inf, -math.inf):
                position, velocity = list(ticks), [speed] * 4
                position[wheel] = value
                messages.append(joint_state(stamp, equations.WHEEL_JOINTS, position, [speed] * 4))
                velocity[wheel] = value
                messages.append(joint_state(stamp, equations.WHEEL_JOINTS, ticks, velocity))
        return [self.publish(m) for m in messages]

    def flood(self, count, build):
        """``count`` messages ``build(stamp)``, 1 ns apart just after the last reading."""
        start = self.between()
        return [self.publish(build(start + rospy.Duration(0, i))) for i in range(count)]

    # --- outputs ----------------------------------------------------------------------------

    def clean_then_faulty(self, steps, before, faults):
        """Drives ``steps`` random readings from START_POSE, then the same ones from
        START_POSE again with the messages ``faults()`` publishes before each reading whose
        index is in ``before``. Asserts the faulty run's outputs equal the clean run's bit
        for bit and the reference equations', and that the bad messages gave no output.
        Returns the bad messages."""
        self.set_pose_and_wait(*START_POSE)
        script = self.random_script(steps)
        _, clean, _ = self.drive(script=script)
        self.set_pose_and_wait(*START_POSE)
        bad, expected = [], []
        for index, step in enumerate(script):
            if index in before:
                bad += faults()
            expected.append(self.drive_once(*step))
        faulty = self.wait_outputs(expected)
        for e, (odom_a, cmd_a, rpm_a), (odom_b, cmd_b, rpm_b) in zip(expected, clean, faulty):
            self.assert_odometry(e, odom_b)
            self.assert_twist_and_rpm(e, cmd_b, rpm_b)
            self.assertEqual(odom_a.pose.pose, odom_b.pose.pose)
            self.assertEqual(odom_a.twist.twist, odom_b.twist.twist)
            self.assertEqual(cmd_a.twist, cmd_b.twist)
        valid = {e['stamp'] for e in expected}
        self.assert_no_output_at([m.header.stamp for m in bad if m.header.stamp not in valid])
        return bad

    def wait_outputs(self, expected):
        """As OdometryNodeCase's (a bad message at a valid stamp would make two outputs
        there), and the transforms too, for assert_no_output_at."""
        outputs = super().wait_outputs(expected)
        self.tf_messages.wait_for_stamps([e['stamp'] for e in expected])
        return outputs

    def assert_no_output_at(self, stamps):
        """No odom, cmd_vel, TF or wheels_rpm at these stamps. Outputs keep the input order,
        so once the readings after them are out, an output for them would be out too."""
        stamps = set(stamps)
        for inbox in (self.odom, self.cmd_vel, self.rpm, self.tf_messages):
            found = [m for m in list(inbox.messages) if inbox.stamp_of(m) in stamps]
            self.assertEqual(found, [], '%s has outputs for bad messages' % inbox.topic)

    def check_outputs(self, steps):
        expected, outputs, _ = self.drive(steps)
        for e, (odom, cmd_vel, rpm) in zip(expected, outputs):
            self.assert_odometry(e, odom)
            self.assert_twist_and_rpm(e, cmd_vel, rpm)

    def reference_anchor(self, stamp, ticks):
        """What the node does on a gap or an encoder jump: pose kept, zero twist, the new
        reading as the tick baseline."""
        self.reference.last_stamp, self.reference.last_ticks = stamp.to_sec(), ticks
        return {'stamp': stamp, 'pose': self.reference.pose, 'twist': (0.0, 0.0, 0.0)}

    def play_looped(self, steps, reset):
        """A bag played twice, as ``rosbag play -l`` does: after a first jump back of 2 s,
        ``steps`` readings, then the very same readings again, stamps and ticks included.
        At each jump the node re-anchors; ``reset`` says whether it also goes back to the
        initial pose. Checks every output against the reference equations; returns each
        pass's odom messages."""
        script = self.random_script(steps)
        span = sum(dt for _, dt in script)
        self.assertGreater(span, 1.2, 'a jump back over ~time_jump_threshold (1 s)')
        passes = []
        for back in (-2.0, -span):
            # The second pass starts on the first pass's ticks, as a looped bag does.
            deltas = tuple(-sum(d[k] for d, _ in script) for k in range(4)) if passes \
                else consistent_tick_deltas(self.rng)
            count = len(self.odom)
            if reset:
                type(self).reference = equations.ReferenceOdometry(self.ROBOT, self.METHOD,
                                                              self.INITIAL_POSE, self.SOURCE)
                expected = [self.drive_once(deltas, back)]
            else:
                _, ticks, _ = self.feeder.send(deltas, back)
                expected = [self.reference_anchor(self.feeder.stamp, ticks)]
            expected += [self.drive_once(*step) for step in script]
            received = [inbox.wait_for_count(count + len(expected))[count:]
                        for inbox in (self.odom, self.cmd_vel, self.rpm)]
            self.assertEqual([m.header.stamp for m in received[0]],
                             [e['stamp'] for e in expected])
            for e, odom, cmd_vel, rpm in zip(expected, *received):
                self.assert_odometry(e, odom)
                self.assert_twist_and_rpm(e, cmd_vel, rpm)
            passes.append(received[0])
        return passes

    # --- the node's log and diagnostics ------------------------------------------------------

    def log_mark(self):
        return len(self.log)

    def warnings(self, mark, text):
        return [m for m in list(self.log.messages)[mark:]
                if m.name == self.node_name() and m.level == Log.WARN and text in m.msg]

    def assert_warned(self, mark, text, flood_started=None):
        """The node warned naming the problem; for a flood, at most one warning per
        WARNING_PERIOD since it started (plus the first, plus one for the test's pace)."""
        wait_until(lambda: self.warnings(mark, text), 'a warning saying "%s"' % text)
        if flood_started is not None:
            allowed = 2 + int((time.monotonic() - flood_started) / WARNING_PERIOD)
            self.assertLessEqual(len(self.warnings(mark, text)), allowed,
                                 'a flood of bad messages flooded the log')

    def wait_for_status(self, mark, condition, what='a diagnostics status'):
        """The first of the node's statuses on /diagnostics since ``mark`` that satisfies
        ``condition``."""
        name = '%s: odometry' % self.node_name().lstrip('/')

        def found():
            for array in list(self.diagnostics.messages)[mark:]:
                for status in array.status:
                    if status.name == name and condition(status):
                        return status
            return None
        wait_until(lambda: found() is not None, what)
        return found()
