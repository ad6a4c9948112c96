#!/usr/bin/env python3
"""Bad input (README), the master: the odometry node and the ROS master's life cycle.

The rule tested: the node may start before the master (rospy waits for it and says so);
when the master restarts under the running node, the node notices within its
``~master_check_period``, registers its topics and services with the new master and goes on
with its state (the pose continues; nothing is re-anchored). Without that, rospy leaves the
node running but unknown to the new master: no publisher would reach it again.

This test runs its own master on a port of its own (a free one, or one from
$PROJECT1_TEST_MASTER_PORTS, e.g. "11451-11459"), so it can stop and restart it; the
master rostest started is not used. Readings go in and odom comes out through short-lived
probe nodes (faults_master_probe.py), since a probe, like any rospy node, would not survive
the restart itself. Run by tests/ros/faults_master.test.
"""

import json
import math
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import unittest
import xmlrpc.client

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import genpy  # noqa: E402
import rostest  # noqa: E402

from testsupport import reference_equations as equations  # noqa: E402
from testsupport.odometry_case import consistent_tick_deltas  # noqa: E402

NODE = '/fw_omnidirectional_robot_node'
PROBE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'faults_master_probe.py')
TIMEOUT = 60.0
TOLERANCE = 1e-9
CHECK_PERIOD = 0.5  # the node's ~master_check_period here
WAITING_TEXT = 'waiting for the ROS master'


def _port_is_free(port):
    with socket.socket() as s:
        try:
            s.bind(('127.0.0.1', port))
        except OSError:
            return False
        return True


def master_port():
    allowed = os.environ.get('PROJECT1_TEST_MASTER_PORTS')
    if not allowed:
        with socket.socket() as s:
            s.bind(('127.0.0.1', 0))
            return s.getsockname()[1]
    first, _, last = allowed.partition('-')
    for port in range(int(first), int(last or first) + 1):
        if _port_is_free(port):
            return port
    raise AssertionError('no free port in PROJECT1_TEST_MASTER_PORTS=%s' % allowed)


def wait_until(condition, what, timeout=TIMEOUT):
    deadline = time.monotonic() + timeout
    while True:
        try:
            if condition():
                return
        except (OSError, xmlrpc.client.Error):
            pass
        if time.monotonic() > deadline:
            raise AssertionError('timed out after %.0f s waiting for %s' % (timeout, what))
        time.sleep(0.05)


class MasterLifeCycleTest(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        cls.directory = tempfile.mkdtemp(prefix='project1_faults_master_')
        cls.port = master_port()
        cls.env = dict(os.environ, ROS_MASTER_URI='http://127.0.0.1:%d' % cls.port,
                       ROS_LOG_DIR=os.path.join(cls.directory, 'log'),
                       PYTHONUNBUFFERED='1')  # the node's output is read while it runs
        cls.master = None
        cls.node_log_path = os.path.join(cls.directory, 'node.log')
        cls.node_log = open(cls.node_log_path, 'w')
        cls.node = subprocess.Popen(
            ['rosrun', 'project1', 'fw_omnidirectional_robot_node',
             '_master_check_period:=%g' % CHECK_PERIOD],
            env=cls.env, stdout=cls.node_log, stderr=subprocess.STDOUT,
            start_new_session=True)
        rng = random.Random(12)
        stamp, ticks = 1_700_000_000 * 10 ** 9, (5120.0, -880.0, 31.0, 77001.0)
        cls.readings = []
        for _ in range(60):
            stamp += rng.randint(9, 21) * 1953125  # 17.6-41 ms on a 1/512 s grid
            ticks = tuple(t + d for t, d in zip(ticks, consistent_tick_deltas(rng)))
            cls.readings.append((stamp, ticks))
        reference = equations.ReferenceOdometry()
        cls.expected = [reference.update(genpy.Time(nsecs=stamp).to_sec(), ticks, None)
                        for stamp, ticks in cls.readings]

    @classmethod
    def tearDownClass(cls):
        for process, sig in ((cls.node, signal.SIGINT), (cls.master, signal.SIGTERM)):
            if process is not None and process.poll() is None:
                os.killpg(process.pid, sig)
                try:
                    process.wait(15)
                except subprocess.TimeoutExpired:
                    os.killpg(process.pid, signal.SIGKILL)
                    process.wait()
        cls.node_log.close()
        shutil.rmtree(cls.directory)

    # --- helpers --------------------------------------------------------------------------

    @classmethod
    def node_output(cls):
        with open(cls.node_log_path) as f:
            return f.read()

    @classmethod
    def start_master(cls):
        cls.master = subprocess.Popen(['rosmaster', '--core', '-p', str(cls.port)], env=cls.env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      start_new_session=True)
        wait_until(lambda: cls.master_api().getPid('/test')[0] == 1, 'the ROS master')

    @classmethod
    def stop_master(cls):
        os.killpg(cls.master.pid, signal.SIGTERM)
        cls.master.wait(TIMEOUT)
        cls.master = None

    @classmethod
    def master_api(cls):
        return xmlrpc.client.ServerProxy(cls.env['ROS_MASTER_URI'])

    def node_is_registered(self):
        """The master knows the node, its wheel_states subscription and its set_pose."""
        master = self.master_api()
        if master.lookupNode('/test', NODE)[0] != 1:
            return False
        _, _, (_, subscribers, services) = master.getSystemState('/test')
        return [NODE] in [nodes for topic, nodes in subscribers if topic == '/wheel_states'] \
            and any(name == '/set_pose' and NODE in nodes for name, nodes in services)

    def assert_node_alive(self):
        self.assertIsNone(self.node.poll(), 'the node exited; its output:\n%s'
                          % self.node_output())

    def probe(self, first, last):
        """Readings first..last-1 through the node; their odom outputs, checked against the
        reference (which has seen every reading before, so a reset would show)."""
        readings_path = os.path.join(self.directory, 'readings_%d.json' % first)
        outputs_path = os.path.join(self.directory, 'outputs_%d.json' % first)
        with open(readings_path, 'w') as f:
            json.dump(self.readings[first:last], f)
        result = subprocess.run([sys.executable, PROBE, readings_path, outputs_path],
                                env=self.env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, universal_newlines=True,
                                timeout=2 * TIMEOUT)
        self.assertEqual(result.returncode, 0, 'probe failed:\n%s' % result.stdout)
        with open(outputs_path) as f:
            outputs = json.load(f)
        self.assertEqual([o[0] for o in outputs], [r[0] for r in self.readings[first:last]],
                         'one odom per reading, in order')
        for output, (pose, twist) in zip(outputs, self.expected[first:last]):
            _, x, y, theta, vx, vy, omega = output
            self.assertAlmostEqual(x, pose[0], delta=TOLERANCE)
            self.assertAlmostEqual(y, pose[1], delta=TOLERANCE)
            self.assertLess(abs(equations.wrap(theta - pose[2])), TOLERANCE)
            for got, want in zip((vx, vy, omega), twist):
                self.assertAlmostEqual(got, want, delta=TOLERANCE)
        return outputs

    # --- the tests (in this order: unittest sorts them by name) --------------------------

    def test_1_node_started_before_the_master_waits_for_it(self):
        wait_until(lambda: WAITING_TEXT in self.node_output(),
                   'the node saying it waits for the master; its output:\n%s'
                   % self.node_output())
        self.assert_node_alive()
        self.start_master()
        wait_until(self.node_is_registered, 'the node registered with the master')
        self.probe(0, 30)

    def test_2_master_restart_the_node_registers_again_and_keeps_its_state(self):
        self.assertIsNotNone(self.master, 'test_1 did not leave a master running')
        self.stop_master()
        wait_until(lambda: 'unreachable' in self.node_output(),
                   'the node saying the master is unreachable')
        self.assert_node_alive()
        self.start_master()
        wait_until(self.node_is_registered, 'the node registered with the new master')
        self.assertIn('registering its topics and services again', self.node_output())
        # The pose goes on from where the first probe left it: no reset, no re-anchoring.
        outputs = self.probe(30, 60)
        self.assertGreater(math.hypot(outputs[0][1], outputs[0][2]), 1e-3,
                           'the readings before the restart moved the robot')
        self.assert_node_alive()


if __name__ == '__main__':
    rostest.rosrun('project1', 'faults_master', MasterLifeCycleTest)
