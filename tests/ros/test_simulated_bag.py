#!/usr/bin/env python3
"""A bag made by the project's simulator, played by `rosbag play --clock` under
use_sim_time through the node launched with the bag's TRUE parameters (params_file:= the
simulator's OUT.true.yaml): exactly one odom per wheel message, and the odometry tracks
the bag's own ground truth within the bound explained in ``test_tracks_the_ground_truth``.
Run by tests/ros/simulated_bag.test (which sets /use_sim_time)."""

import math
import os
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import numpy as np  # noqa: E402
import rosbag  # noqa: E402
import rospy  # noqa: E402
import rostest  # noqa: E402
import yaml  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402

from testsupport import reference_equations as equations  # noqa: E402
from testsupport.ros_harness import TIMEOUT, Inbox, LaunchingTestCase, yaw_of  # noqa: E402

# True parameters off the nominal ones by about what the course's calibration finds.
TRUE_ROBOT = equations.Robot(r=0.0724, N=40.0)
SIMULATION = ['--trajectory', 'freestyle', '--seed', '11', '--duration', '24',
              '--wheel-radius', repr(TRUE_ROBOT.r), '--encoder-cpr', repr(TRUE_ROBOT.N)]
PLAY_RATE = 4  # 24 s of bag in 6 s
WINDOW = 42  # ground-truth samples (0.25 s) averaged per error sample


def read_bag(path):
    """(wheel stamps, wheel ticks in fl, fr, rl, rr order) and ground truth (stamps, x, y,
    yaw) from the bag file itself."""
    wheels, ticks, truth = [], [], []
    with rosbag.Bag(path) as bag:
        for topic, msg, _ in bag.read_messages(topics=['/wheel_states', '/robot/pose']):
            if topic == '/wheel_states':
                index = {name: i for i, name in enumerate(msg.name)}
                wheels.append(msg.header.stamp)
                ticks.append(tuple(msg.position[index[joint]] for joint in equations.WHEEL_JOINTS))
            else:
                p = msg.pose.position
                truth.append((msg.header.stamp.to_sec(), p.x, p.y, yaw_of(msg.pose.orientation)))
    return wheels, ticks, np.array(truth)


def tracking_errors(stamps, x, y, theta, truth):
    """Position and heading errors of a trajectory (at ``stamps``) against the ground truth,
    each the mean over WINDOW consecutive ground-truth samples: the odometry is interpolated
    at every ground-truth stamp inside its span."""
    t, gx, gy, gyaw = truth[(truth[:, 0] >= stamps[0]) & (truth[:, 0] <= stamps[-1])].T
    ex = np.interp(t, stamps, x) - gx
    ey = np.interp(t, stamps, y) - gy
    eyaw = np.angle(np.exp(1j * (np.interp(t, stamps, theta) - gyaw)))
    windows = len(t) // WINDOW
    mean = [e[:windows * WINDOW].reshape(windows, WINDOW).mean(axis=1) for e in (ex, ey, eyaw)]
    return np.hypot(mean[0], mean[1]), np.abs(mean[2])


class SimulatedBagTest(LaunchingTestCase):

    @classmethod
    def setUpClass(cls):
        cls.bag = os.path.join(cls.scratch(), 'simulated.bag')
        true_params = os.path.join(cls.directory, 'simulated.true.yaml')
        subprocess.run(['rosrun', 'project1', 'simulate_bag', cls.bag] + SIMULATION,
                       check=True, timeout=TIMEOUT, stdout=subprocess.DEVNULL)
        with open(true_params) as stream:
            cls.true_params = yaml.safe_load(stream)
        cls.wheel_stamps, cls.ticks, cls.truth = read_bag(cls.bag)
        cls.odom = Inbox('odom', Odometry)
        cls.ground_truth = Inbox('robot/pose', PoseStamped)
        cls.launch(['project1', 'project1.launch', 'params_file:=' + true_params], cls.play)

    @classmethod
    def play(cls):
        cls.odom.wait_connected()
        # Waits for the node (and this test) to subscribe before it starts the clock.
        subprocess.run(['rosbag', 'play', '--clock', '--quiet', '--wait-for-subscribers',
                        '--rate', str(PLAY_RATE), cls.bag],
                       check=True, timeout=TIMEOUT + 24 / PLAY_RATE)
        cls.odom.wait_for_count(len(cls.wheel_stamps))

    def test_true_parameters_as_simulated(self):
        self.assertEqual(self.true_params['wheel_radius'], TRUE_ROBOT.r)
        self.assertEqual(self.true_params['encoder_cpr'], TRUE_ROBOT.N)
        # No marker lever arm, yaw offset or lag: the ground truth is the base pose itself.
        self.assertEqual(set(self.true_params['ground_truth'].values()), {0.0})

    def test_one_odom_per_wheel_message(self):
        self.assertEqual([m.header.stamp for m in self.odom.messages], self.wheel_stamps)
        self.assertEqual(len(self.ground_truth), len(self.truth), 'rosbag play published all')

    def test_tracks_the_ground_truth(self):
        """The bound. The encoders count whole ticks: each wheel's counted angle lags the true
        one by less than one tick, 2 pi / (N T), and that does not accumulate (the counts are
        cumulative), so through the forward kinematics the pose is off by at most one tick
        arc r 2 pi / (N T) = 2.3 mm in position and that over 2 (l + w), 3.1 mrad, in
        heading. Holding the twist over a ~20 ms interval costs Euler O(dt) on a curve,
        allowed 1.5 mm. The ground truth's noise (the simulator's 1 mm per axis and 5 mrad
        per sample) is averaged over windows of 42 samples: 6 standard deviations of such a
        mean (times sqrt 2 for the 2-D position) are 1.3 mm and 4.6 mrad. Bounds: 5.1 mm and
        7.7 mrad (their margin: docs/benchmarks.md, History). The nominal parameters on the
        same wheel data miss by 34 mm, so the bound also tells the true parameters from the
        nominal ones (asserted: over 5 bounds)."""
        messages = self.odom.messages
        stamps = np.array([m.header.stamp.to_sec() for m in messages])
        x = np.array([m.pose.pose.position.x for m in messages])
        y = np.array([m.pose.pose.position.y for m in messages])
        theta = np.unwrap([yaw_of(m.pose.pose.orientation) for m in messages])
        position, heading = tracking_errors(stamps, x, y, theta, self.truth)

        tick_arc = TRUE_ROBOT.r * 2 * math.pi / (TRUE_ROBOT.N * TRUE_ROBOT.T)
        noise_position = 6 * 0.001 * math.sqrt(2 / 42)
        noise_heading = 6 * 0.005 / math.sqrt(42)
        position_bound = tick_arc + 0.0015 + noise_position
        heading_bound = tick_arc / (2 * (TRUE_ROBOT.l + TRUE_ROBOT.w)) + noise_heading
        path = np.sum(np.hypot(np.diff(x), np.diff(y)))
        print('simulated bag: %d wheel messages, path %.2f m; worst window error %.2f mm '
              '(bound %.2f), %.2f mrad (bound %.2f)' % (
                  len(messages), path, 1e3 * position.max(), 1e3 * position_bound,
                  1e3 * heading.max(), 1e3 * heading_bound))
        self.assertGreater(path, 1.0, 'the robot went somewhere')
        self.assertLess(position.max(), position_bound)
        self.assertLess(heading.max(), heading_bound)

        nominal = equations.ReferenceOdometry(equations.NOMINAL, equations.EULER)
        poses = np.array([nominal.update(stamp.to_sec(), ticks, None)[0]
                          for stamp, ticks in zip(self.wheel_stamps, self.ticks)])
        nominal_position, _ = tracking_errors(stamps, *poses.T, self.truth)
        print('the nominal parameters on the same wheel data: worst window error %.1f mm'
              % (1e3 * nominal_position.max()))
        self.assertGreater(nominal_position.max(), 5 * position_bound)


if __name__ == '__main__':
    rospy.init_node('test_simulated_bag')
    rostest.rosrun('project1', 'simulated_bag', SimulatedBagTest)
