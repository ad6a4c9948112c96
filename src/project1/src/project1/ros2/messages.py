"""ROS 2's serialised form (CDR, as rmw_fastrtps and rmw_cyclonedds send it) of the messages
the node handles per wheel message, without rclpy message objects (no rclpy here).

rclpy converts every message between Python objects and C structures field by field, which
costs more than the odometry itself; the node takes its input as bytes (a raw subscription)
and publishes bytes. ``JointStateCdr`` and ``read_twist_stamped`` read the values the
pipeline takes, ``OutputCdr`` packs the four outputs of a pipeline.OdometryOutput from
layouts whose constant parts (encapsulation, frames, padding, fixed covariances) are
serialised once. CDR aligns each value to its size, counted from after the 4-byte
encapsulation header; strings carry their terminating NUL in their length.
tests/ros2/test_messages.py checks every byte against rclpy's own serialisation.
"""

import struct

from project1.bags.wire import WireError
from project1.core.frames import quaternion_from_yaw
from project1.core.odometry_noise import covariance_template, fill_covariances
from project1.core.stamps import NANOSECONDS

# Encapsulation header: representation identifier (CDR big or little endian), then options.
LITTLE_ENDIAN = b'\x00\x01\x00\x00'
BYTE_ORDERS = {b'\x00\x00': '>', b'\x00\x01': '<'}
_STAMP = struct.Struct('<iI')  # builtin_interfaces/Time: int32 sec, uint32 nanosec


def _align(offset, size):
    return offset + (-offset % size)


def stamp_ns(sec, nanosec):
    return sec * NANOSECONDS + nanosec


class _Reader:
    """Aligned reads from one message's payload in its byte order; struct.error past the
    end."""

    __slots__ = ('data', 'order', 'structs')
    _STRUCTS = {'<': {}, '>': {}}

    def __init__(self, data):
        order = BYTE_ORDERS.get(bytes(data[:2]))
        if order is None:
            raise WireError('not a CDR encapsulation (%r)' % bytes(data[:4]))
        self.data = memoryview(data)[4:]
        self.order = order
        self.structs = self._STRUCTS[order]

    def unpack(self, offset, code, count=1):
        """(values, offset after) of ``count`` times the fields ``code``, aligned to the
        first one's size (no alignment for none)."""
        layout = self.structs.get((code, count))
        if layout is None:
            layout = self.structs[code, count] = struct.Struct(self.order + code * count)
        if count:
            offset = _align(offset, struct.calcsize(code[0]))
        return layout.unpack_from(self.data, offset), offset + layout.size

    def uint32(self, offset):
        (value,), offset = self.unpack(offset, 'I')
        return value, offset

    def string_end(self, offset):
        """(the offset of a string's characters, the offset after it)."""
        length, start = self.uint32(offset)
        if start + length > len(self.data):
            raise struct.error('a string runs past the end of the message')
        return start, start + length

    def doubles(self, offset):
        """(a float64 sequence as a tuple, the offset after it)."""
        count, offset = self.uint32(offset)
        if count > len(self.data):  # before building a Struct for it
            raise struct.error('a sequence runs past the end of the message')
        return self.unpack(offset, 'd', count)


def _text(data):
    return bytes(data).rstrip(b'\0').decode('utf-8', 'replace')


class JointStateCdr:
    """sensor_msgs/msg/JointState bytes -> (stamp in ns, name, position, velocity); WireError
    for bytes that are not one.

    ``name`` is the same list object while the names repeat (as they do, message after
    message): callers must not change it. ``position`` and ``velocity`` are tuples."""

    def __init__(self):
        self._names_key = None
        self._names = None

    def read(self, data):
        try:
            reader = _Reader(data)
            (sec, nanosec), offset = reader.unpack(0, 'iI')
            _, offset = reader.string_end(offset)  # frame_id
            count, start = reader.uint32(offset)
            end = start
            for _ in range(count):
                _, end = reader.string_end(end)
            key = (reader.order, start % 4, bytes(reader.data[start:end]))
            if key != self._names_key:
                self._names = self._parse_names(reader, start, count)
                self._names_key = key
            position, offset = reader.doubles(end)
            velocity, offset = reader.doubles(offset)
            reader.doubles(offset)  # effort: not used, but must be whole
        except struct.error as error:
            raise WireError('the message ends early (%s)' % error)
        return stamp_ns(sec, nanosec), self._names, position, velocity

    @staticmethod
    def _parse_names(reader, offset, count):
        names = []
        for _ in range(count):
            start, offset = reader.string_end(offset)
            names.append(_text(reader.data[start:offset]))
        return names


def read_twist_stamped(data):
    """geometry_msgs/msg/TwistStamped bytes -> (stamp in ns, vx, vy, omega); WireError."""
    try:
        reader = _Reader(data)
        (sec, nanosec), offset = reader.unpack(0, 'iI')
        _, offset = reader.string_end(offset)
        twist, _ = reader.unpack(offset, 'd', 6)
    except struct.error as error:
        raise WireError('the message ends early (%s)' % error)
    return stamp_ns(sec, nanosec), twist[0], twist[1], twist[5]


class _Layout:
    """One message type whose fields are: [a uint32 count,] a header (stamp, frame_id),
    more strings, then only float64s. Bytes = head + stamp + strings + doubles."""

    def __init__(self, strings, doubles, head=b''):
        self.head = LITTLE_ENDIAN + head
        offset = len(head) + _STAMP.size
        parts = []
        for text in strings:
            data = text.encode('utf-8') + b'\0'
            start = _align(offset, 4)
            parts.append(b'\0' * (start - offset) + struct.pack('<I', len(data)) + data)
            offset = start + 4 + len(data)
        parts.append(b'\0' * (_align(offset, 8) - offset))
        self.strings = b''.join(parts)
        self.doubles = struct.Struct('<%dd' % doubles)

    def pack(self, stamp, *values):
        sec, nanosec = divmod(stamp, NANOSECONDS)
        return b''.join((self.head, _STAMP.pack(sec, nanosec), self.strings,
                         self.doubles.pack(*values)))


def _tf_layout(frame_id, child_frame_id):
    """tf2_msgs/msg/TFMessage of one transform: translation, rotation."""
    return _Layout((frame_id, child_frame_id), 7, head=struct.pack('<I', 1))


def _transform(layout, stamp, x, y, theta):
    _, _, qz, qw = quaternion_from_yaw(theta)
    return layout.pack(stamp, x, y, 0.0, 0.0, 0.0, qz, qw)


def transform_cdr(stamp, frame_id, child_frame_id, x, y, theta):
    """A TFMessage of one planar transform (the static world -> odom)."""
    return _transform(_tf_layout(frame_id, child_frame_id), stamp, x, y, theta)


class OutputCdr:
    """The four outputs of one pipeline.OdometryOutput as CDR bytes: nav_msgs/msg/Odometry,
    tf2_msgs/msg/TFMessage (one transform), geometry_msgs/msg/TwistStamped and
    project1/msg/WheelSpeed. The covariances are the fixed diagonals, or, for an output
    that carries a noise model's ``covariance``, that one's x, y, yaw terms over the
    diagonals' z, roll, pitch."""

    def __init__(self, odom_frame, base_frame, pose_covariance, twist_covariance):
        # Odometry: pose (7), its covariance (36), twist (6), its covariance (36)
        self._odom = _Layout((odom_frame, base_frame), 7 + 36 + 6 + 36)
        self._tf = _tf_layout(odom_frame, base_frame)
        self._twist = _Layout((base_frame,), 6)
        self._rpm = _Layout((base_frame,), 4)
        self._pose_matrix = covariance_template(pose_covariance)
        self._twist_matrix = covariance_template(twist_covariance)
        self._pose_fixed = tuple(self._pose_matrix)
        self._twist_fixed = tuple(self._twist_matrix)

    def odom(self, output):
        _, _, qz, qw = quaternion_from_yaw(output.theta)
        if output.covariance is None:
            pose, twist = self._pose_fixed, self._twist_fixed
        else:
            pose, twist = self._pose_matrix, self._twist_matrix
            fill_covariances(pose, twist, output.covariance)
        return self._odom.pack(output.stamp, output.x, output.y, 0.0, 0.0, 0.0, qz, qw, *pose,
                               output.vx, output.vy, 0.0, 0.0, 0.0, output.omega, *twist)

    def tf(self, output):
        return _transform(self._tf, output.stamp, output.x, output.y, output.theta)

    def cmd_vel(self, output):
        return self._twist.pack(output.stamp, output.vx, output.vy, 0.0, 0.0, 0.0,
                                output.omega)

    def wheels_rpm(self, wheel_speed):
        # WheelSpeed.msg's field order: fl, fr, rr, rl
        return self._rpm.pack(wheel_speed.stamp, wheel_speed.rpm_fl, wheel_speed.rpm_fr,
                              wheel_speed.rpm_rr, wheel_speed.rpm_rl)
