"""The ROS 1 wire format of the messages the offline tools handle per wheel message, in
and out, without building genpy message objects (no rospy, no genpy).

A bag of the course has tens of thousands of wheel messages; genpy spends most of the
offline tools' time creating and filling message objects field by field. Here a
sensor_msgs/JointState is read into the four values the pipeline takes, and the four
outputs (nav_msgs/Odometry, tf2_msgs/TFMessage, geometry_msgs/TwistStamped,
project1/WheelSpeed) are packed from prepared layouts, their constant parts (frames,
covariances) serialised once. The layouts are ROS 1's serialisation of those message
definitions (little-endian, strings and arrays behind a uint32 length); tests/unit/
test_wire.py checks every byte against genpy's own serialisation, and the offline output
against the live node's messages.
"""

import struct

from project1.core.frames import quaternion_from_yaw
from project1.core.stamps import NANOSECONDS
from project1.core.odometry_noise import covariance_template, fill_covariances

_UINT32 = struct.Struct('<I')
_HEADER = struct.Struct('<3I')        # seq, stamp secs, stamp nsecs
_DOUBLES = {}                          # count -> Struct of that many float64
_POSE = struct.Struct('<7d')          # position x y z, orientation x y z w
_TWIST = struct.Struct('<6d')         # linear x y z, angular x y z
_FOUR = struct.Struct('<4d')


class WireError(ValueError):
    """Bytes that are not a serialised message of the expected type."""


def _string(text):
    data = text.encode('utf-8')
    return _UINT32.pack(len(data)) + data


def _doubles(count):
    layout = _DOUBLES.get(count)
    if layout is None:
        layout = _DOUBLES[count] = struct.Struct('<%dd' % count)
    return layout


class JointStateReader:
    """sensor_msgs/JointState bytes -> (stamp in ns, name, position, velocity).

    ``name`` is a list, the same list object while the names repeat (as they do, message
    after message): callers must not change it. ``position`` and ``velocity`` are tuples."""

    def __init__(self):
        self._names_bytes = None
        self._names = None

    def read(self, data):
        try:
            _, secs, nsecs = _HEADER.unpack_from(data, 0)
            (length,) = _UINT32.unpack_from(data, 12)
            start = 16 + length                     # past frame_id
            (count,) = _UINT32.unpack_from(data, start)
            end = start + 4
            for _ in range(count):
                (length,) = _UINT32.unpack_from(data, end)
                end += 4 + length
            if end > len(data):
                raise WireError('a joint name runs past the end of the message')
            names_bytes = data[start:end]
            if names_bytes != self._names_bytes:
                self._names = self._parse_names(data, start + 4, count)
                self._names_bytes = bytes(names_bytes)
            (count,) = _UINT32.unpack_from(data, end)
            position = _doubles(count).unpack_from(data, end + 4)
            end += 4 + 8 * count
            (count,) = _UINT32.unpack_from(data, end)
            velocity = _doubles(count).unpack_from(data, end + 4)
            end += 4 + 8 * count
            (count,) = _UINT32.unpack_from(data, end)  # effort: not used, but must be whole
            if end + 4 + 8 * count > len(data):
                raise WireError('effort runs past the end of the message')
        except struct.error as error:
            raise WireError('the message ends early (%s)' % error)
        return secs * NANOSECONDS + nsecs, self._names, position, velocity

    @staticmethod
    def _parse_names(data, position, count):
        names = []
        for _ in range(count):
            (length,) = _UINT32.unpack_from(data, position)
            position += 4
            names.append(bytes(data[position:position + length]).decode('utf-8', 'replace'))
            position += length
        return names


def _covariance_bytes(diagonal):
    return _doubles(36).pack(*covariance_template(diagonal))


class OutputWriter:
    """The four outputs of one pipeline.OdometryOutput as bytes, as rospy serialises the
    node's messages (odometry_messages): ``seq`` is the topic's header seq."""

    def __init__(self, odom_frame, base_frame, pose_covariance, twist_covariance):
        odom, base = _string(odom_frame), _string(base_frame)
        self._odom_frames = odom + base
        self._base_frame = base
        self._pose_covariance = _covariance_bytes(pose_covariance)
        self._twist_covariance = _covariance_bytes(twist_covariance)
        # refilled per output that carries a noise model's covariance
        self._pose_matrix = covariance_template(pose_covariance)
        self._twist_matrix = covariance_template(twist_covariance)
        # TFMessage: one TransformStamped, whose own header seq stays 0
        self._tf_count = _UINT32.pack(1)
        self._tf_frames = odom + base
        self._qz = self._qw = None

    def odom(self, seq, output):
        secs, nsecs = divmod(output.stamp, NANOSECONDS)
        _, _, qz, qw = quaternion_from_yaw(output.theta)
        self._qz, self._qw = qz, qw
        if output.covariance is None:
            pose_covariance, twist_covariance = self._pose_covariance, self._twist_covariance
        else:
            pose, twist = self._pose_matrix, self._twist_matrix
            fill_covariances(pose, twist, output.covariance)
            matrix = _doubles(36)
            pose_covariance, twist_covariance = matrix.pack(*pose), matrix.pack(*twist)
        return b''.join((
            _HEADER.pack(seq, secs, nsecs), self._odom_frames,
            _POSE.pack(output.x, output.y, 0.0, 0.0, 0.0, qz, qw), pose_covariance,
            _TWIST.pack(output.vx, output.vy, 0.0, 0.0, 0.0, output.omega),
            twist_covariance))

    def tf(self, output):
        """The odom -> base_link transform of the output last passed to ``odom``."""
        secs, nsecs = divmod(output.stamp, NANOSECONDS)
        return b''.join((
            self._tf_count, _HEADER.pack(0, secs, nsecs), self._tf_frames,
            _POSE.pack(output.x, output.y, 0.0, 0.0, 0.0, self._qz, self._qw)))

    def cmd_vel(self, seq, output):
        secs, nsecs = divmod(output.stamp, NANOSECONDS)
        return b''.join((_HEADER.pack(seq, secs, nsecs), self._base_frame,
                         _TWIST.pack(output.vx, output.vy, 0.0, 0.0, 0.0, output.omega)))

    def wheels_rpm(self, seq, wheel_speed):
        secs, nsecs = divmod(wheel_speed.stamp, NANOSECONDS)
        # WheelSpeed.msg's field order: fl, fr, rr, rl
        return b''.join((_HEADER.pack(seq, secs, nsecs), self._base_frame,
                         _FOUR.pack(wheel_speed.rpm_fl, wheel_speed.rpm_fr,
                                    wheel_speed.rpm_rr, wheel_speed.rpm_rl)))
