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
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

import rospy  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from testsupport.reference_equations import WHEEL_JOINTS  # noqa: E402
from testsupport.ros_harness import Inbox, wait_until  # noqa: E402


def main():
    readings_path, outputs_path = sys.argv[1:3]
    with open(readings_path) as f:
        readings = json.load(f)
    rospy.init_node('faults_master_probe', anonymous=True, disable_signals=True)
    try:
        odom = Inbox('odom', Odometry)
        wheels = rospy.Publisher('wheel_states', JointState, queue_size=1000)
        wait_until(lambda: wheels.get_num_connections() > 0, 'the odometry node on wheel_states')
        # The odometry node's side of the odom connection: this probe's own count comes
        # before the handshake, and an odom published in between would be lost.
        odom.wait_connected()
        for stamp, ticks in readings:
            msg = JointState()
            msg.header.stamp = rospy.Time(nsecs=stamp)
            msg.header.frame_id = 'base_link'
            msg.name = list(WHEEL_JOINTS)
            msg.position = [float(t) for t in ticks]
            msg.velocity = [0.0] * 4
            wheels.publish(msg)
            time.sleep(0.005)
        received = odom.wait_for_stamps([rospy.Time(nsecs=stamp) for stamp, _ in readings])
    except AssertionError as error:
        sys.exit('faults_master_probe: %s' % error)
    outputs = []
    for msg in received:
        q, p, t = msg.pose.pose.orientation, msg.pose.pose.position, msg.twist.twist
        outputs.append([msg.header.stamp.to_nsec(), p.x, p.y, 2.0 * math.atan2(q.z, q.w),
                        t.linear.x, t.linear.y, t.angular.z])
    with open(outputs_path, 'w') as f:
        json.dump(outputs, f)
    rospy.signal_shutdown('done')


if __name__ == '__main__':
    main()
