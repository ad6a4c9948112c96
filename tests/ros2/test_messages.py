"""project1.ros2.messages against rclpy's own serialisation: the node's CDR bytes decode to
the messages they stand for and are rclpy's bytes but for padding; what the node reads from
rclpy's bytes is the message's fields; truncated or foreign bytes are a WireError, never
another exception. And the tests' field-by-field comparison finds a difference."""

import math

import pytest
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from tf2_msgs.msg import TFMessage

from project1.bags import message_types
from project1.bags.wire import WireError
from project1.core.pipeline import OdometryOutput, WheelSpeedOutput
from project1.msg import WheelSpeed
from project1.ros2.messages import JointStateCdr, OutputCdr, read_twist_stamped
from testsupport import ros1_messages
from testsupport.ros2_harness import differences, joint_state

STAMP = 1666000000 * 1000000000 + 123456789
POSE_DIAGONAL = (1e-3, 2e-3, 1e6, 1e6, 1e6, 3e-2)
TWIST_DIAGONAL = (4e-3, 5e-3, 1e6, 1e6, 1e6, 6e-2)
# frames of lengths that move the doubles' alignment through every case
FRAMES = [('odom', 'base_link'), ('o', 'b'), ('od', 'bas'), ('odo', 'base'), ('', '')]


def output(covariance=None):
    return OdometryOutput(STAMP, 1.25, -2.5, 0.75, 0.5, -0.25, 0.125, True,
                          WheelSpeedOutput(STAMP, 1.5, 2.5, 3.5, 4.5), covariance)


def same_but_padding(ours, theirs):
    """rclpy leaves padding bytes as they were in its buffer; ours are zero."""
    return len(ours) == len(theirs) and all(
        a == b or a == 0 for a, b in zip(ours, theirs))


def diagonal_matrix(diagonal):
    matrix = [0.0] * 36
    for i, value in enumerate(diagonal):
        matrix[7 * i] = value
    return matrix


@pytest.mark.parametrize('odom_frame, base_frame', FRAMES)
def test_the_outputs_are_rclpy_messages(odom_frame, base_frame):
    cdr = OutputCdr(odom_frame, base_frame, POSE_DIAGONAL, TWIST_DIAGONAL)
    out = output()
    qz, qw = math.sin(out.theta / 2), math.cos(out.theta / 2)
    sec, nanosec = divmod(STAMP, 1000000000)

    odom = deserialize_message(cdr.odom(out), Odometry)
    assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == (sec, nanosec)
    assert (odom.header.frame_id, odom.child_frame_id) == (odom_frame, base_frame)
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    assert (p.x, p.y, p.z, q.x, q.y) == (1.25, -2.5, 0.0, 0.0, 0.0)
    assert (q.z, q.w) == pytest.approx((qz, qw), rel=1e-15)
    assert list(odom.pose.covariance) == diagonal_matrix(POSE_DIAGONAL)
    t = odom.twist.twist
    assert (t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z) == \
        (0.5, -0.25, 0.0, 0.0, 0.0, 0.125)
    assert list(odom.twist.covariance) == diagonal_matrix(TWIST_DIAGONAL)

    tf = deserialize_message(cdr.tf(out), TFMessage)
    assert len(tf.transforms) == 1
    transform = tf.transforms[0]
    assert (transform.header.frame_id, transform.child_frame_id) == (odom_frame, base_frame)
    assert transform.header.stamp == odom.header.stamp
    assert (transform.transform.translation.x, transform.transform.translation.y) == (p.x, p.y)
    assert transform.transform.rotation == q

    twist = deserialize_message(cdr.cmd_vel(out), TwistStamped)
    assert twist.header == type(twist.header)(stamp=odom.header.stamp, frame_id=base_frame)
    assert twist.twist == odom.twist.twist

    rpm = deserialize_message(cdr.wheels_rpm(out.wheel_speed), WheelSpeed)
    assert (rpm.rpm_fl, rpm.rpm_fr, rpm.rpm_rl, rpm.rpm_rr) == (1.5, 2.5, 3.5, 4.5)
    assert rpm.header == twist.header

    for data, msg in ((cdr.odom(out), odom), (cdr.tf(out), tf), (cdr.cmd_vel(out), twist),
                      (cdr.wheels_rpm(out.wheel_speed), rpm)):
        assert same_but_padding(data, serialize_message(msg))


def test_a_noise_models_covariance():
    cdr = OutputCdr('odom', 'base_link', POSE_DIAGONAL, TWIST_DIAGONAL)
    snapshot = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0)
    odom = deserialize_message(cdr.odom(output(snapshot)), Odometry)
    pose, twist = list(odom.pose.covariance), list(odom.twist.covariance)
    assert (pose[0], pose[1], pose[6], pose[5], pose[30], pose[7], pose[11], pose[31],
            pose[35]) == (1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 5.0, 5.0, 6.0)
    assert (pose[14], pose[21], pose[28]) == POSE_DIAGONAL[2:5]
    assert (twist[0], twist[1], twist[6], twist[7], twist[35]) == (7.0, 8.0, 8.0, 9.0, 10.0)
    # the next output without a model has the fixed diagonals again
    fixed = deserialize_message(cdr.odom(output()), Odometry)
    assert list(fixed.pose.covariance) == diagonal_matrix(POSE_DIAGONAL)


@pytest.mark.parametrize('frame', ['', 'b', 'ba', 'bas', 'base_link'])
@pytest.mark.parametrize('names, position, velocity', [
    (['front_left', 'front_right', 'rear_left', 'rear_right'], [1.0, 2.0, 3.0, 4.0],
     [5.0, 6.0, 7.0, 8.0]),
    (['a', 'bc', 'def', 'ghij', 'k'], [1.5], []),
    ([], [], [0.5, math.inf]),
    (['\u00e9t\u00e9'], [math.nan], []),
])
def test_joint_states_read_from_rclpys_bytes(frame, names, position, velocity):
    msg = joint_state(STAMP, names, position, velocity, frame_id=frame)
    msg.effort = [9.0] * len(names)
    reader = JointStateCdr()
    for _ in range(2):  # the names parsed, then reused
        stamp, read_names, read_position, read_velocity = reader.read(serialize_message(msg))
        assert (stamp, read_names) == (STAMP, names)
        assert [repr(v) for v in read_position + read_velocity] == \
            [repr(v) for v in position + velocity]


def test_the_names_follow_the_message():
    reader = JointStateCdr()
    for names in (['a', 'b'], ['a', 'c'], ['a', 'b']):
        assert reader.read(serialize_message(joint_state(STAMP, names, [0.0, 0.0])))[1] == names


def test_twist_stamped_read_from_rclpys_bytes():
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(STAMP, 1000000000)
    msg.header.frame_id = 'abc'
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = 0.5, -1.5, 2.5
    msg.twist.linear.z, msg.twist.angular.x = 7.0, 8.0
    assert read_twist_stamped(serialize_message(msg)) == (STAMP, 0.5, -1.5, 2.5)


def truncated(read, data):
    """Whether every cut of ``data`` is a WireError, but for cuts of only its trailing
    padding (rmw pads a message's end to 8 bytes), which read as the whole."""
    whole = read(data)
    for end in range(len(data)):
        try:
            if read(data[:end]) != whole or end < len(data) - 7:
                return False
        except WireError:
            pass
    return True


def test_bytes_that_are_not_the_message_are_a_wire_error():
    good = serialize_message(joint_state(STAMP, ['front_left', 'x'], [1.0, 2.0], [3.0, 4.0]))
    assert truncated(JointStateCdr().read, good)
    with pytest.raises(WireError):
        JointStateCdr().read(b'\x00\x07\x00\x00' + good[4:])  # another encapsulation
    huge = bytearray(good)
    huge[92:96] = b'\xff\xff\xff\x7f'  # effort's count
    with pytest.raises(WireError):
        JointStateCdr().read(bytes(huge))
    assert truncated(read_twist_stamped, serialize_message(TwistStamped()))


def test_the_comparison_finds_a_difference():
    cdr = OutputCdr('odom', 'base_link', POSE_DIAGONAL, TWIST_DIAGONAL)
    ros2 = deserialize_message(cdr.odom(output()), Odometry)
    ros1 = ros1_messages.message_class(message_types.ODOMETRY)()
    ros1.header.stamp = ros1_messages.Time(*divmod(STAMP, 1000000000))
    ros1.header.frame_id, ros1.child_frame_id = 'odom', 'base_link'
    ros1.header.seq = 7  # ROS 2 has none: not compared
    ros1.pose.pose.position.x, ros1.pose.pose.position.y = 1.25, -2.5
    ros1.pose.pose.orientation.z = ros2.pose.pose.orientation.z
    ros1.pose.pose.orientation.w = ros2.pose.pose.orientation.w
    ros1.pose.covariance = diagonal_matrix(POSE_DIAGONAL)
    ros1.twist.covariance = diagonal_matrix(TWIST_DIAGONAL)
    ros1.twist.twist.linear.x, ros1.twist.twist.linear.y = 0.5, -0.25
    ros1.twist.twist.angular.z = 0.125
    assert differences(ros1, ros2) == []
    ros1.pose.covariance[35] = 0.5
    ros1.header.stamp = ros1_messages.Time(1, 2)
    assert [d.split(':')[0] for d in differences(ros1, ros2)] == [
        '.header.stamp', '.pose.covariance[35]']
