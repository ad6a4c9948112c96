#!/usr/bin/env python3
"""Latency of the live node: from a JointState's publication to its odom's arrival.

Starts a ROS master (on --port, default 11461) and `roslaunch project1 project1.launch`,
then, in this process, publishes a course bag's /wheel_states messages at the course rate
(the bag's own timing) and at 20x, and subscribes /odom: each odom is matched to its input
by the header stamp, and the latency is its arrival time minus the moment just before the
input's publish() call (one process, one monotonic clock). Prints p50, p99 and the maximum
per rate. The latency includes rospy's serialisation and TCP on both sides; the publisher
and the subscriber share this process's interpreter (its GIL), which adds up to a few
tenths of a millisecond.

    scripts/with_ros.sh /usr/bin/python3 bench/latency.py [--rates 1 20] [--seconds 20]
"""

import argparse
import copy
import os
import pathlib
import shutil
import sys
import tempfile
import threading
import time
import warnings

import numpy as np
import rosbag

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros_processes import BenchError, Processes, start_master, start_odometry_node, wait_for  # noqa: E402

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_BAG = REPO_ROOT.parent / 'shared' / 'bags' / 'bag2.bag'
CALLER = '/latency_bench'


def wheel_messages(path, seconds):
    """(offset from the first, msg) of the bag's wheel messages within ``seconds`` of bag time."""
    result = []
    with rosbag.Bag(str(path)) as bag:
        for _, msg, t in bag.read_messages(topics=['/wheel_states']):
            if not result:
                start = t.to_sec()
            offset = t.to_sec() - start
            if offset > seconds:
                break
            result.append((offset, msg))
    return result


class LatencyProbe:
    """Publishes wheel messages on schedule and times each matching /odom's arrival."""

    def __init__(self):
        import rospy
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState
        self.rospy = rospy
        self.sent = {}      # stamp (ns) -> perf_counter before publish
        self.latency = {}   # stamp (ns) -> seconds
        self.arrivals = 0
        self._lock = threading.Lock()
        # queue_size=None: publish() sends before it returns (no queue thread in between);
        # rospy warns about that choice, which is deliberate here.
        warnings.filterwarnings('ignore', 'The publisher should be created')
        self.publisher = rospy.Publisher('/wheel_states', JointState, queue_size=None,
                                         tcp_nodelay=True)
        self.subscriber = rospy.Subscriber('/odom', Odometry, self._arrived, queue_size=None,
                                           tcp_nodelay=True)

    def _arrived(self, msg):
        now = time.perf_counter()
        key = msg.header.stamp.to_nsec()
        with self._lock:
            self.arrivals += 1
            sent = self.sent.get(key)
            if sent is not None:
                self.latency[key] = now - sent

    def warm_up(self, msg, timeout=30.0):
        """Publishes copies of ``msg``, stamped from 10 s before it on, until an odom arrives.

        The subscriber's own connection count comes before the TCP handshake, so only an
        arrival shows that the node's odom reaches the probe."""
        deadline = time.monotonic() + timeout
        stamp = msg.header.stamp - self.rospy.Duration(10.0)
        while self.arrivals == 0:
            if time.monotonic() > deadline:
                raise BenchError('no /odom from the node within %g s' % timeout)
            warm = copy.deepcopy(msg)
            warm.header.stamp = stamp
            self.publisher.publish(warm)
            stamp += self.rospy.Duration(0.1)
            time.sleep(0.1)

    def run(self, messages, rate, stamp_offset):
        """Publishes ``messages`` at ``rate`` x their bag timing; latencies in seconds."""
        with self._lock:
            self.sent.clear()
            self.latency.clear()
        started = time.perf_counter()
        keys = []
        for offset, msg in messages:
            due = started + offset / rate
            delay = due - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            # Shifted stamps: each run continues the node's clock instead of jumping back.
            msg.header.stamp = msg.header.stamp + stamp_offset
            key = msg.header.stamp.to_nsec()
            keys.append(key)
            with self._lock:
                self.sent[key] = time.perf_counter()
            self.publisher.publish(msg)
        deadline = time.monotonic() + 30.0
        while len(self.latency) < len(keys) and time.monotonic() < deadline:
            time.sleep(0.05)
        with self._lock:
            return np.array([self.latency[k] for k in keys if k in self.latency]), len(keys)


def measure(bag=DEFAULT_BAG, rates=(1.0, 20.0), seconds=20.0, port=11461, work_dir=None):
    work_dir = work_dir or tempfile.mkdtemp(prefix='latency_bench_')
    processes = Processes(work_dir)
    results = []
    try:
        env, master = start_master(processes, port, work_dir, CALLER)
        start_odometry_node(processes, env, master)
        # this process's rospy talks to that master too
        os.environ.update(ROS_MASTER_URI=env['ROS_MASTER_URI'], ROS_LOG_DIR=env['ROS_LOG_DIR'])
        import rospy
        rospy.init_node(CALLER.lstrip('/'), disable_signals=True)
        probe = LatencyProbe()
        wait_for(lambda: probe.publisher.get_num_connections() >= 1, 30,
                 'the node subscribing wheel_states')
        probe.warm_up(wheel_messages(bag, 0.0)[0][1])
        shift = rospy.Duration(0)
        for rate in rates:
            # at most ``seconds`` of wall time per rate
            messages = wheel_messages(bag, seconds * rate)
            latency, sent = probe.run(messages, rate, shift)
            shift = shift + rospy.Duration.from_sec(messages[-1][0] + 1.0)
            results.append({'rate': rate, 'sent': sent, 'received': len(latency),
                            'p50': float(np.percentile(latency, 50)) if len(latency) else None,
                            'p99': float(np.percentile(latency, 99)) if len(latency) else None,
                            'max': float(np.max(latency)) if len(latency) else None,
                            'input_rate': sent / (messages[-1][0] / rate)})
        rospy.signal_shutdown('done')
    finally:
        processes.stop_all()
    return results


def report_lines(results):
    lines = ['%-8s %8s %8s %10s %9s %9s %9s' % ('rate', 'inputs', 'odom', 'input Hz',
                                                'p50 (ms)', 'p99 (ms)', 'max (ms)')]
    for r in results:
        lines.append('%-8s %8d %8d %10.0f %9.2f %9.2f %9.2f' % (
            '%gx' % r['rate'], r['sent'], r['received'], r['input_rate'], 1e3 * r['p50'],
            1e3 * r['p99'], 1e3 * r['max']))
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--bag', default=str(DEFAULT_BAG))
    parser.add_argument('--rates', type=float, nargs='+', default=[1.0, 20.0],
                        help='multiples of the course rate (default: 1 20)')
    parser.add_argument('--seconds', type=float, default=20.0,
                        help='wall-clock seconds of publishing per rate (default 20)')
    parser.add_argument('--port', type=int, default=11461, help='ROS master port')
    args = parser.parse_args(argv)
    if shutil.which('roscore') is None:
        sys.exit('latency: roscore not found: run through scripts/with_ros.sh')
    try:
        results = measure(args.bag, args.rates, args.seconds, args.port)
    except BenchError as error:
        sys.exit('latency: %s' % error)
    print('\n'.join(report_lines(results)))


if __name__ == '__main__':
    main()
