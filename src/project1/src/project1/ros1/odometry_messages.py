"""The pipeline's output records as the rospy node's ROS messages
(message types only, no rospy).

``OdometryMessages`` holds one odom, cmd_vel and /tf message, prepared once, and refills them
from each ``pipeline.OdometryOutput``; ``WheelSpeedMessage`` does the same for wheels_rpm.
The live node publishes them (rospy serialises on publish), so refilling them is safe.
"""

from geometry_msgs.msg import TransformStamped, TwistStamped
from nav_msgs.msg import Odometry
from tf2_msgs.msg import TFMessage

from project1.core.config import DEFAULT_POSE_COVARIANCE, DEFAULT_TWIST_COVARIANCE
from project1.core.frames import quaternion_from_yaw
from project1.core.odometry_noise import covariance_template, fill_covariances
from project1.core.stamps import NANOSECONDS
from project1.msg import WheelSpeed

ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'


def stamp_ns(time):
    """A ROS time (genpy/rospy Time) as integer nanoseconds."""
    return time.secs * NANOSECONDS + time.nsecs


def set_stamp(time, stamp):
    """Sets a message's ROS time in place to ``stamp`` (ns)."""
    time.secs, time.nsecs = divmod(stamp, NANOSECONDS)


class OdometryMessages:
    """odom (pose and body twist), cmd_vel (the body twist) and the odom -> base_link TF.

    The covariances are the fixed diagonals, or, for an output that carries a noise
    model's ``covariance``, that one's x, y, yaw terms over the diagonals' z, roll, pitch."""

    def __init__(self, odom_frame=ODOM_FRAME, base_frame=BASE_FRAME,
                 pose_covariance=DEFAULT_POSE_COVARIANCE,
                 twist_covariance=DEFAULT_TWIST_COVARIANCE):
        self.odom = Odometry()
        self.odom.header.frame_id = odom_frame
        self.odom.child_frame_id = base_frame
        self.odom.pose.covariance = covariance_template(pose_covariance)
        self.odom.twist.covariance = covariance_template(twist_covariance)
        self.twist = TwistStamped()
        self.twist.header.frame_id = base_frame
        self.twist.twist = self.odom.twist.twist  # one twist object, filled once
        self.transform = TransformStamped()
        self.transform.header.frame_id = odom_frame
        self.transform.child_frame_id = base_frame
        self.tf = TFMessage([self.transform])
        self._stamp = None

    def fill(self, output):
        """Refills odom and cmd_vel with an OdometryOutput (the TF only on ``fill_tf``)."""
        stamp = output.stamp
        self._stamp = stamp
        _, _, self._qz, self._qw = quaternion_from_yaw(output.theta)
        odom = self.odom
        set_stamp(odom.header.stamp, stamp)
        position = odom.pose.pose.position
        position.x, position.y = output.x, output.y
        orientation = odom.pose.pose.orientation
        orientation.z, orientation.w = self._qz, self._qw
        twist = odom.twist.twist
        twist.linear.x, twist.linear.y, twist.angular.z = output.vx, output.vy, output.omega
        if output.covariance is not None:
            fill_covariances(odom.pose.covariance, odom.twist.covariance, output.covariance)
        set_stamp(self.twist.header.stamp, stamp)

    def fill_tf(self):
        """Refills the TF with the pose of the last ``fill``."""
        transform = self.transform
        set_stamp(transform.header.stamp, self._stamp)
        translation = transform.transform.translation
        position = self.odom.pose.pose.position
        translation.x, translation.y = position.x, position.y
        rotation = transform.transform.rotation
        rotation.z, rotation.w = self._qz, self._qw


class WheelSpeedMessage:
    """wheels_rpm from a ``pipeline.WheelSpeedOutput``."""

    def __init__(self, base_frame=BASE_FRAME):
        self.msg = WheelSpeed()
        self.msg.header.frame_id = base_frame

    def fill(self, output):
        msg = self.msg
        set_stamp(msg.header.stamp, output.stamp)
        msg.rpm_fl, msg.rpm_fr = output.rpm_fl, output.rpm_fr
        msg.rpm_rl, msg.rpm_rr = output.rpm_rl, output.rpm_rr
        return msg


def world_transform(world):
    """The static world -> odom TransformStamped of a ``pipeline.WorldFromOdom``."""
    transform = TransformStamped()
    set_stamp(transform.header.stamp, world.stamp)
    transform.header.frame_id = world.frame_id
    transform.child_frame_id = world.child_frame_id
    transform.transform.translation.x = world.x
    transform.transform.translation.y = world.y
    _, _, qz, qw = quaternion_from_yaw(world.theta)
    transform.transform.rotation.z, transform.transform.rotation.w = qz, qw
    return transform
