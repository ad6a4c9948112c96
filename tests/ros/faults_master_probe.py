#!/usr/bin/env python3
"""A short-lived ROS node for test_faults_master.py: sends wheel readings to the odometry
node and writes what came back on odom.

Usage: faults_master_probe.py READINGS.json OUTPUTS.json
READINGS.json holds [[stamp_nsecs, [t_fl, t_fr, t_rl, t_rr]], ...]; OUTPUTS.json gets one
[stamp_nsecs, x, y, theta, vx, vy, omega] per odom message stamped like a reading.
Exits 1 with a one-line reason when the node does not answer in time.
"""

import json
import math
import sys
import threading
import time

import rospy
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

WHEELS = ('front_left', 'front_right', 'rear_left', 'rear_right')
TIMEOUT = 60.0


def _wait(condition, what):
    deadline = time.monotonic() + TIMEOUT
    while not condition():
        if time.monotonic() > deadline or rospy.is_shutdown():
            sys.exit('faults_master_probe: timed out waiting for %s' % what)
        time.sleep(0.02)


def main():
    readings_path, outputs_path = sys.argv[1:3]
    with open(readings_path) as f:
        readings = json.load(f)
    wanted = {stamp for stamp, _ in readings}
    received = []
    lock = threading.Lock()

    def on_odom(msg):
        stamp = msg.header.stamp.to_nsec()
        if stamp in wanted:
            q, p, t = msg.pose.pose.orientation, msg.pose.pose.position, msg.twist.twist
            with lock:
                received.append([stamp, p.x, p.y, 2.0 * math.atan2(q.z, q.w),
                                 t.linear.x, t.linear.y, t.angular.z])

    rospy.init_node('faults_master_probe', anonymous=True, disable_signals=True)
    odom = rospy.Subscriber('odom', Odometry, on_odom, queue_size=None)
    wheels = rospy.Publisher('wheel_states', JointState, queue_size=1000)
    _wait(lambda: wheels.get_num_connections() > 0, 'the odometry node on wheel_states')
    _wait(lambda: odom.get_num_connections() > 0, 'the odometry node on odom')
    for stamp, ticks in readings:
        msg = JointState()
        msg.header.stamp = rospy.Time(nsecs=stamp)
        msg.header.frame_id = 'base_link'
        msg.name = list(WHEELS)
        msg.position = [float(t) for t in ticks]
        msg.velocity = [0.0] * 4
        wheels.publish(msg)
        time.sleep(0.005)
    _wait(lambda: len(received) >= len(readings), '%d odom messages' % len(readings))
    with open(outputs_path, 'w') as f:
        json.dump(received, f)
    rospy.signal_shutdown('done')


if __name__ == '__main__':
    main()
