"""The ROS 1 wire format of the messages the offline tools read and write, without genpy
message objects (no rospy, no genpy, no message packages: these layers stand without ROS).

A bag of the course has tens of thousands of wheel messages; genpy spends most of the
offline tools' time creating and filling message objects field by field. Here a
sensor_msgs/JointState is read into the four values the pipeline takes, and the four
outputs (nav_msgs/Odometry, tf2_msgs/TFMessage, geometry_msgs/TwistStamped,
project1/WheelSpeed) are packed from prepared layouts, their constant parts (frames,
covariances) serialised once. The ground truth (geometry_msgs/PoseStamped) and a recorded
nav_msgs/Odometry's pose are read the same way, a TFMessage's frames too, and the course
format's two messages (JointState, PoseStamped) written, for the simulated bags. The
layouts are ROS 1's serialisation of those message definitions (little-endian, strings and
arrays behind a uint32 length; strings UTF-8, undecodable bytes replaced as genpy replaces
them); tests/unit/test_wire.py checks every byte against genpy's own serialisation and
deserialisation where genpy is installed, and the offline output against the live node's
messages. A reader accepts what genpy's deserialisation accepts (trailing bytes are
ignored, as genpy ignores them) and raises WireError where genpy would raise.
"""

import struct

from project1.core.frames import quaternion_from_yaw
from project1.core.odometry_noise import covariance_template, fill_covariances
from project1.core.stamps import NANOSECONDS

_UINT32 = struct.Struct('<I')
_HEADER = struct.Struct('<3I')        # seq, stamp secs, stamp nsecs
_DOUBLES = {}                          # count -> Struct of that many float64
_POSE = struct.Struct('<7d')          # position x y z, orientation x y z w
_TWIST = struct.Struct('<6d')         # linear x y z, angular x y z
_FOUR = struct.Struct('<4d')
_EMPTY_ARRAY = struct.pack('<I', 0)
# nav_msgs/Odometry after its pose: the pose covariance, the twist, the twist covariance
_ODOMETRY_TAIL = 8 * (36 + 6 + 36)


class WireError(ValueError):
    """Bytes that are not a serialised message of the expected type."""


def _string(text):
    data = text.encode('utf-8')
    return _UINT32.pack(len(data)) + data


def _text(data):
    """A string field's bytes as genpy decodes them (UTF-8, undecodable bytes replaced)."""
    return bytes(data).decode('utf-8', 'replace')


def _string_end(data, position):
    """The end of the string field at ``position`` (struct.error past the data's end)."""
    (length,) = _UINT32.unpack_from(data, position)
    end = position + 4 + length
    if end > len(data):
        raise struct.error('a string runs past the end of the message')
    return end


def stamp_from_seconds(seconds):
    """Float seconds as the integer nanoseconds of genpy's ``Time.from_sec(seconds)``
    (truncated to whole nanoseconds, as genpy truncates them)."""
    seconds = float(seconds)
    secs = int(seconds)
    nsecs = int((seconds - secs) * 1000000000)
    return secs * NANOSECONDS + nsecs  # (genpy's canonical form: the same sum)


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


class PoseStampedReader:
    """geometry_msgs/PoseStamped bytes -> (stamp in ns, frame_id, x, y, z, qx, qy, qz, qw).

    ``frame_id`` is decoded once while it repeats (as it does, message after message)."""

    def __init__(self):
        self._frame_bytes = None
        self._frame = None

    def read(self, data):
        try:
            _, secs, nsecs = _HEADER.unpack_from(data, 0)
            end = _string_end(data, 12)
            pose = _POSE.unpack_from(data, end)
        except struct.error as error:
            raise WireError('the message ends early (%s)' % error)
        frame = data[16:end]
        if frame != self._frame_bytes:
            self._frame = _text(frame)
            self._frame_bytes = bytes(frame)
        return (secs * NANOSECONDS + nsecs, self._frame) + pose


class OdometryReader:
    """nav_msgs/Odometry bytes -> (stamp in ns, frame_id, child_frame_id, x, y, z, qx, qy,
    qz, qw): the pose; the covariances and the twist must be there, but are not read."""

    def __init__(self):
        self._frames_bytes = None
        self._frames = None

    def read(self, data):
        try:
            _, secs, nsecs = _HEADER.unpack_from(data, 0)
            middle = _string_end(data, 12)
            end = _string_end(data, middle)
            pose = _POSE.unpack_from(data, end)
        except struct.error as error:
            raise WireError('the message ends early (%s)' % error)
        if end + _POSE.size + _ODOMETRY_TAIL > len(data):
            raise WireError('the message ends early (in its covariances or twist)')
        frames = data[12:end]
        if frames != self._frames_bytes:
            self._frames = (_text(data[16:middle]), _text(data[middle + 4:end]))
            self._frames_bytes = bytes(frames)
        return (secs * NANOSECONDS + nsecs,) + self._frames + pose


def transform_frames(data):
    """tf2_msgs/TFMessage bytes -> [(frame_id, child_frame_id)] of its transforms."""
    frames = []
    try:
        (count,) = _UINT32.unpack_from(data, 0)
        position = 4
        for _ in range(count):
            first = position + _HEADER.size     # the header's frame_id
            middle = _string_end(data, first)   # child_frame_id
            end = _string_end(data, middle)
            position = end + _POSE.size         # translation x y z, rotation x y z w
            if position > len(data):
                raise struct.error('a transform runs past the end of the message')
            frames.append((_text(data[first + 4:middle]), _text(data[middle + 4:end])))
    except struct.error as error:
        raise WireError('the message ends early (%s)' % error)
    return frames


class JointStateWriter:
    """sensor_msgs/JointState bytes of one frame and list of joint names, as genpy
    serialises them: ``write(seq, stamp, position, velocity, effort)``, stamp in ns."""

    def __init__(self, frame_id, names):
        self._frame = _string(frame_id)
        self._names = _UINT32.pack(len(names)) + b''.join(_string(name) for name in names)

    def write(self, seq, stamp, position, velocity=(), effort=()):
        secs, nsecs = divmod(stamp, NANOSECONDS)
        return b''.join((_HEADER.pack(seq, secs, nsecs), self._frame, self._names,
                         _array(position), _array(velocity), _array(effort)))


class PoseStampedWriter:
    """geometry_msgs/PoseStamped bytes of one frame, as genpy serialises them:
    ``write(seq, stamp, x, y, z, qx, qy, qz, qw)``, stamp in ns."""

    def __init__(self, frame_id):
        self._frame = _string(frame_id)

    def write(self, seq, stamp, x, y, z, qx, qy, qz, qw):
        secs, nsecs = divmod(stamp, NANOSECONDS)
        return b''.join((_HEADER.pack(seq, secs, nsecs), self._frame,
                         _POSE.pack(x, y, z, qx, qy, qz, qw)))


def _array(values):
    """A float64[] field: its length, then the values."""
    count = len(values)
    if count == 0:
        return _EMPTY_ARRAY
    return _UINT32.pack(count) + _doubles(count).pack(*values)
