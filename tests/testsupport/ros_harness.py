"""Pieces the rostest nodes share: collecting a topic, waiting for a condition, feeding
JointStates like the robot does, and skipping when a course bag is absent.

Waits are on conditions (a message count, a connection), never fixed sleeps; timeouts are
generous because the machine is shared.
"""

import math
import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
import unittest
import xmlrpc.client

import rosgraph
import rospy
from sensor_msgs.msg import JointState

from .course_bags import CourseBagMissing, course_bag_path
from .reference_equations import WHEEL_JOINTS

TIMEOUT = 60.0
NODE = '/fw_omnidirectional_robot_node'


def wait_until(condition, what, timeout=TIMEOUT, period=0.005):
    """Polls ``condition`` every ``period`` s until true; AssertionError naming ``what``
    after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError('timed out after %.0f s waiting for %s' % (timeout, what))
        if rospy.is_shutdown():
            raise AssertionError('ROS shut down while waiting for %s' % what)
        time.sleep(period)


BUS_POLL = 0.05  # s between two questions to a node's XML-RPC API: it is the node under test


def publishers_of(topic):
    """Names of the nodes the master lists as publishing ``topic`` (a resolved name)."""
    publications, _, _ = rosgraph.Master(rospy.get_caller_id()).getSystemState()
    return [node for name, nodes in publications if name == topic for node in nodes]


def publisher_has_subscriber(publisher, topic, subscriber):
    """Whether node ``publisher`` has ``subscriber`` (a node name) among its own connections
    on ``topic`` (its getBusInfo), so that what it publishes from now on reaches it.

    The subscriber's side is no use for this: rospy counts a subscriber's connection
    (get_num_connections, and getBusInfo's 'i' rows) as soon as it asks the publisher for the
    topic, before the TCP handshake, and a publisher adds it only after the handshake; an
    unlatched message sent in between goes to nobody."""
    caller = rospy.get_caller_id()
    try:
        uri = rosgraph.Master(caller).lookupNode(publisher)
        _, _, connections = xmlrpc.client.ServerProxy(uri).getBusInfo(caller)
    except (rosgraph.MasterError, OSError, xmlrpc.client.Error):
        return False  # not registered or not answering yet: asked again
    return any(destination == subscriber and direction == 'o' and name == topic
               for _, destination, direction, _, name, *_ in connections)


class Inbox:
    """Every message of a topic, in arrival order (queue_size=None: none dropped).

    ``stamp_of`` gives a message's stamp (the header's by default; for tf2_msgs/TFMessage,
    pass ``transforms_stamp``)."""

    def __init__(self, topic, msg_type, stamp_of=None):
        self.topic = topic
        self.stamp_of = stamp_of or (lambda msg: msg.header.stamp)
        self.messages = []
        self._condition = threading.Condition()
        self.subscriber = rospy.Subscriber(topic, msg_type, self._receive, queue_size=None)

    def _receive(self, msg):
        with self._condition:
            self.messages.append(msg)
            self._condition.notify_all()

    def __len__(self):
        with self._condition:
            return len(self.messages)

    def wait_for_count(self, count, timeout=TIMEOUT):
        """The first ``count`` messages, once at least that many have arrived."""
        deadline = time.monotonic() + timeout
        with self._condition:
            while len(self.messages) < count:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or rospy.is_shutdown():
                    raise AssertionError('timed out after %.0f s waiting for %d messages on %s, '
                                         'got %d' % (timeout, count, self.topic,
                                                     len(self.messages)))
                self._condition.wait(min(remaining, 0.5))
            return list(self.messages[:count])

    def wait_for_stamps(self, stamps, timeout=TIMEOUT):
        """The messages stamped from stamps[0] to stamps[-1], once there are as many as
        ``stamps`` (one each is what a test then asserts); earlier or later ones are not
        counted, so a late message of a previous step cannot get in the way."""
        first, last = stamps[0], stamps[-1]

        def window():
            return [m for m in self.messages if first <= self.stamp_of(m) <= last]

        deadline = time.monotonic() + timeout
        with self._condition:
            while len(window()) < len(stamps):
                remaining = deadline - time.monotonic()
                if remaining <= 0 or rospy.is_shutdown():
                    raise AssertionError('timed out after %.0f s waiting for %d messages on %s '
                                         'stamped %s..%s, got %d' % (
                                             timeout, len(stamps), self.topic, first, last,
                                             len(window())))
                self._condition.wait(min(remaining, 0.5))
            return window()

    def wait_connected(self, publisher=None, timeout=TIMEOUT):
        """Until ``publisher`` (a node name; by default any node publishing the topic) has
        this subscription among its connections (see publisher_has_subscriber)."""
        topic, me = self.subscriber.resolved_name, rospy.get_caller_id()

        def connected():
            candidates = [publisher] if publisher else publishers_of(topic)
            return any(publisher_has_subscriber(node, topic, me) for node in candidates)

        wait_until(connected, '%s publishing %s to this node' % (publisher or 'a node', topic),
                   timeout, BUS_POLL)


def transforms_stamp(msg):
    """The stamp of a TFMessage holding transforms of one instant."""
    return msg.transforms[0].header.stamp


def yaw_of(quaternion):
    q = quaternion
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class WheelFeeder:
    """Publishes JointStates like the robot: cumulative ticks (integral floats, not starting
    at 0) and the motor speed in rad/min, stamped from an advancing clock.

    Stamps start on a grid of 1/512 s (1953125 ns): with steps on that grid too, every stamp
    in seconds is an exact binary fraction, so runs with the same steps give bit-identical
    time differences. They start ``lead`` seconds ahead of the clock, so that the newest
    input stamp stays the latest time (set_pose stamps its output with the later of now and
    the last input). ``send`` returns the reading in fl, fr, rl, rr order.
    """

    GRID_NSECS = 1953125

    def __init__(self, topic='wheel_states', lead=30.0,
                 ticks=(10231.0, -3350.0, 877.0, 40112.0)):
        self.publisher = rospy.Publisher(topic, JointState, queue_size=10000)
        start = rospy.Time.now() + rospy.Duration(lead)
        self._nsecs = start.to_nsec() // self.GRID_NSECS * self.GRID_NSECS
        self.ticks = tuple(float(t) for t in ticks)
        self.sent = 0

    @property
    def stamp(self):
        return rospy.Time(nsecs=self._nsecs)

    def wait_connected(self, subscribers=1, timeout=TIMEOUT):
        wait_until(lambda: self.publisher.get_num_connections() >= subscribers,
                   '%d subscriber(s) of %s' % (subscribers, self.publisher.name), timeout)

    def send(self, tick_deltas, dt, rpm=(0.0, 0.0, 0.0, 0.0), order=WHEEL_JOINTS,
             extra_joints=()):
        """One message: ticks advanced by ``tick_deltas``, the stamp by ``dt`` seconds.

        ``order`` lists the four wheel joints in the order they appear in the message;
        ``extra_joints`` are (name, ticks, rpm) of other joints, placed among the wheels.
        Returns (stamp_sec, ticks, rpm) in fl, fr, rl, rr order.
        """
        self._nsecs += int(round(dt * 1e9))
        self.ticks = tuple(t + float(d) for t, d in zip(self.ticks, tick_deltas))
        by_name = {joint: (tick, speed) for joint, tick, speed in
                   zip(WHEEL_JOINTS, self.ticks, rpm)}
        entries = [(joint,) + by_name[joint] for joint in order]
        for position, joint in enumerate(extra_joints):
            entries.insert(min(2 * position + 1, len(entries)), joint)
        msg = JointState()
        msg.header.stamp = self.stamp
        msg.header.frame_id = 'base_link'
        msg.name = [entry[0] for entry in entries]
        msg.position = [entry[1] for entry in entries]
        msg.velocity = [entry[2] for entry in entries]
        self.publisher.publish(msg)
        self.sent += 1
        return msg.header.stamp.to_sec(), self.ticks, tuple(rpm)


class Roslaunch:
    """``roslaunch`` run as a command against the test's master, its output kept in a file.

    ``namespace`` sets ROS_NAMESPACE, which roslaunch puts everything under."""

    def __init__(self, arguments, log_path, namespace=None):
        env = dict(os.environ)
        if namespace:
            env['ROS_NAMESPACE'] = namespace
        self.log_path = log_path
        self._log = open(log_path, 'w')
        self.process = subprocess.Popen(['roslaunch'] + list(arguments), env=env,
                                        stdout=self._log, stderr=subprocess.STDOUT)

    def output(self):
        with open(self.log_path) as log:
            return log.read()

    def wait(self, timeout=TIMEOUT):
        """The exit code once roslaunch has ended by itself."""
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError('roslaunch still running after %.0f s; its output:\n%s'
                                 % (timeout, self.output()))

    def stop(self):
        """Ctrl-C, as a user would; killed if it does not end in time."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(TIMEOUT)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._log.close()


class LaunchingTestCase(unittest.TestCase):
    """A test class that runs roslaunch itself: ``scratch`` makes the class's temporary
    directory (for params files, bags, logs), ``launch`` starts roslaunch and waits for
    ``ready``; tearDownClass (also when ``ready`` fails) stops it and removes the directory."""

    launched = None

    @classmethod
    def scratch(cls):
        cls.directory = tempfile.mkdtemp(prefix='project1_%s_' % cls.__name__)
        return cls.directory

    @classmethod
    def launch(cls, arguments, ready):
        cls.launched = Roslaunch(arguments, os.path.join(cls.directory, 'roslaunch.log'))
        try:
            ready()
        except BaseException:
            cls.tearDownClass()
            raise

    @classmethod
    def tearDownClass(cls):
        if cls.launched is not None:
            cls.launched.stop()
        shutil.rmtree(cls.directory)


def course_bag_or_skip(test, name):
    """Path of course bag ``name``; otherwise the test skips saying why (fails under CI=true).

    The "SKIPPED:" line lands in the rostest results file, where scripts/run_tests.sh lists it.
    """
    try:
        return str(course_bag_path(name))
    except CourseBagMissing as missing:
        if missing.must_fail:
            test.fail('%s (CI=true: nothing may skip)' % missing)
        print('SKIPPED: %s' % missing)
        raise unittest.SkipTest(str(missing))
