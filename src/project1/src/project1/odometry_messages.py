"""The odometry's output messages, built the same way live and offline (message types, no rospy).

``OdometryMessages`` holds one odom, cmd_vel and /tf message, prepared once, and refills them
for each pose; ``WheelSpeedMessage`` does the same for wheels_rpm from a body twist. The live
node publishes them (rospy serialises on publish) and ``project1.offline`` writes them to a
bag (rosbag serialises on write), so refilling is safe in both.
"""

import math

from geometry_msgs.msg import TransformStamped, TwistStamped
from nav_msgs.msg import Odometry
from tf2_msgs.msg import TFMessage

from project1.msg import WheelSpeed

from .frames import quaternion_from_yaw

ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'
# Planar odometry: x, y and yaw are estimated; z, roll and pitch are not (large variance).
DEFAULT_POSE_COVARIANCE = [1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-2]
DEFAULT_TWIST_COVARIANCE = [1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-2]


def covariance_matrix(diagonal, name='covariance'):
    """The row-major 6x6 matrix with ``diagonal``; ValueError unless six finite positives."""
    try:
        values = [float(v) for v in diagonal]
    except (TypeError, ValueError):
        raise ValueError('%s must be a list of six numbers' % name)
    if len(values) != 6 or not all(math.isfinite(v) and v > 0.0 for v in values):
        raise ValueError('%s must be six finite positive variances, got %r' % (name, values))
    matrix = [0.0] * 36
    for i, value in enumerate(values):
        matrix[7 * i] = value
    return matrix


class OdometryMessages:
    """odom (pose and body twist), cmd_vel (the body twist) and the odom -> base_link TF."""

    def __init__(self, odom_frame=ODOM_FRAME, base_frame=BASE_FRAME,
                 pose_covariance=None, twist_covariance=None):
        self.odom = Odometry()
        self.odom.header.frame_id = odom_frame
        self.odom.child_frame_id = base_frame
        self.odom.pose.covariance = pose_covariance or covariance_matrix(DEFAULT_POSE_COVARIANCE)
        self.odom.twist.covariance = twist_covariance or covariance_matrix(
            DEFAULT_TWIST_COVARIANCE)
        self.twist = TwistStamped()
        self.twist.header.frame_id = base_frame
        self.twist.twist = self.odom.twist.twist  # one twist object, filled once
        self.transform = TransformStamped()
        self.transform.header.frame_id = odom_frame
        self.transform.child_frame_id = base_frame
        self.tf = TFMessage([self.transform])

    def fill(self, stamp, x, y, theta, vx, vy, omega):
        """Refills odom and cmd_vel with the pose and twist (the TF only on ``fill_tf``)."""
        _, _, self._qz, self._qw = quaternion_from_yaw(theta)
        odom = self.odom
        odom.header.stamp = stamp
        position = odom.pose.pose.position
        position.x, position.y = x, y
        orientation = odom.pose.pose.orientation
        orientation.z, orientation.w = self._qz, self._qw
        twist = odom.twist.twist
        twist.linear.x, twist.linear.y, twist.angular.z = vx, vy, omega
        self.twist.header.stamp = stamp

    def fill_tf(self):
        """Refills the TF with the pose of the last ``fill``."""
        transform = self.transform
        transform.header.stamp = self.odom.header.stamp
        translation = transform.transform.translation
        position = self.odom.pose.pose.position
        translation.x, translation.y = position.x, position.y
        rotation = transform.transform.rotation
        rotation.z, rotation.w = self._qz, self._qw


class WheelSpeedMessage:
    """wheels_rpm: the motor speeds (the bags' rad/min) that a body twist asks of each wheel."""

    def __init__(self, kinematics, base_frame=BASE_FRAME):
        self.kinematics = kinematics
        self.msg = WheelSpeed()
        self.msg.header.frame_id = base_frame

    def fill(self, stamp, vx, vy, omega):
        kin = self.kinematics
        u_fl, u_fr, u_rl, u_rr = kin.wheels_from_twist(vx, vy, omega)
        msg = self.msg
        msg.header.stamp = stamp
        msg.rpm_fl = kin.rpm_from_wheel_speed(u_fl)
        msg.rpm_fr = kin.rpm_from_wheel_speed(u_fr)
        msg.rpm_rl = kin.rpm_from_wheel_speed(u_rl)
        msg.rpm_rr = kin.rpm_from_wheel_speed(u_rr)
        return msg
