"""The odometry state: wheel readings in, pose and body twist out (no ROS).

``WheelOdometry.update`` takes the fields of one sensor_msgs/JointState (stamp in seconds,
names, positions in encoder ticks, velocities in motor rad/min) and returns either an
``OdometryUpdate`` or a ``Skip`` naming why the message was not used. A skipped message
changes nothing: neither the pose nor the tick baseline.

The class is not thread-safe; the ROS node serialises calls with a lock.
"""

import enum
import math
from dataclasses import dataclass

from project1.core.integration import STEPS, IntegrationMethod
from project1.core.kinematics import WHEELS, MecanumKinematics

# Defaults of the limits below which a step is integrated (the node's ~max_dt,
# ~max_wheel_speed, ~time_jump_threshold; the evaluation's vectorised odometry uses them too).
DEFAULT_MAX_DT = 1.0                # s
DEFAULT_MAX_WHEEL_SPEED = 100.0     # rad/s at the wheel
DEFAULT_TIME_JUMP_THRESHOLD = 1.0   # s


class VelocitySource(enum.Enum):
    TICKS = 'ticks'  # differences of the cumulative encoder counts (the original's choice)
    RPM = 'rpm'      # the JointState velocity field, motor rad/min

    @classmethod
    def parse(cls, value):
        try:
            return cls(str(value).strip().lower())
        except ValueError:
            raise ValueError("velocity source must be 'ticks' or 'rpm', got %r" % (value,))


class Skip(enum.Enum):
    """Why a message was not used; the value is the sentence a warning says."""

    MISSING_WHEEL = 'a wheel joint is missing from name'
    LENGTH_MISMATCH = 'name, position and velocity have different lengths'
    NO_POSITION = 'position is empty but the velocity source is ticks'
    NO_VELOCITY = 'velocity is empty but the velocity source is rpm'
    NON_FINITE = 'a wheel reading is NaN or infinite'
    ZERO_STAMP = 'the header stamp is zero'
    NON_FINITE_STAMP = 'the header stamp is not finite'
    REPEATED_STAMP = 'the stamp repeats the previous one (dt = 0)'
    OLD_STAMP = 'the stamp is older than the previous one'


class Event(enum.Enum):
    """Why an update re-anchored instead of integrating; the value is the sentence a log says."""

    FIRST = 'first message: tick baseline anchored'
    TIME_JUMP = 'time jumped backwards: tick baseline re-anchored'
    TIME_JUMP_RESET = 'time jumped backwards: tick baseline re-anchored and pose reset'
    GAP = 'gap between messages over max_dt: not integrated, re-anchored'
    WHEEL_SPEED_LIMIT = ('wheel speed over max_wheel_speed (encoder jump?): not integrated, '
                         're-anchored')


@dataclass
class OdometryUpdate:
    __slots__ = ('stamp', 'x', 'y', 'theta', 'vx', 'vy', 'omega', 'event')
    stamp: float
    x: float
    y: float
    theta: float
    vx: float
    vy: float
    omega: float
    event: Event  # None for an ordinary integration step


@dataclass(frozen=True)
class Pose2D:
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def __post_init__(self):
        for name in ('x', 'y', 'theta'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ValueError('%s must be a finite number, got %r' % (name, value))


class WheelReader:
    """Finds the four wheels in a JointState by name, remembering the last name order."""

    def __init__(self, wheel_names=WHEELS):
        # the one check of the names' count (the nodes' ~wheel_names end here too)
        if len(wheel_names) != 4 or len(set(wheel_names)) != 4:
            raise ValueError('wheel_names must be four distinct joint names (of %s, in that '
                             'order), got %r' % (', '.join(WHEELS), list(wheel_names)))
        self.wheel_names = tuple(wheel_names)
        self._names = None
        self._indices = None

    def indices(self, names):
        """Indices of front_left, front_right, rear_left, rear_right in ``names``, or None."""
        if names != self._names:
            try:
                indices = tuple(names.index(wheel) for wheel in self.wheel_names)
            except (ValueError, AttributeError):
                return None
            self._names, self._indices = list(names), indices
        return self._indices

    def read(self, names, position, velocity, require_position=False,
             require_velocity=False):
        """The one check of a JointState's wheel fields, shared by the odometry, the bag
        reader and the running calibration: ``(ticks, rpm)`` of the four wheels in
        ``wheel_names`` order (None for an empty field), or the ``Skip`` saying why the
        message cannot be used."""
        indices = self.indices(names)
        if indices is None:
            return Skip.MISSING_WHEEL
        count = len(names)
        if (position and len(position) != count) or (velocity and len(velocity) != count):
            return Skip.LENGTH_MISMATCH
        if require_position and not position:
            return Skip.NO_POSITION
        if require_velocity and not velocity:
            return Skip.NO_VELOCITY
        ticks = _pick(position, indices) if position else None
        rpm = _pick(velocity, indices) if velocity else None
        if (ticks is not None and not _all_finite(ticks)) or \
                (rpm is not None and not _all_finite(rpm)):
            return Skip.NON_FINITE
        return ticks, rpm


def _pick(values, indices):
    a, b, c, d = indices
    return values[a], values[b], values[c], values[d]


def _all_finite(values, isfinite=math.isfinite):
    a, b, c, d = values  # four wheels: unrolled, it is on every message's path
    return isfinite(a) and isfinite(b) and isfinite(c) and isfinite(d)


class WheelOdometry:
    """Dead reckoning of the mecanum robot from its wheel encoders."""

    def __init__(self, kinematics=None, method=IntegrationMethod.EULER,
                 velocity_source=VelocitySource.TICKS, initial_pose=Pose2D(),
                 wheel_names=WHEELS, max_dt=DEFAULT_MAX_DT,
                 max_wheel_speed=DEFAULT_MAX_WHEEL_SPEED,
                 time_jump_threshold=DEFAULT_TIME_JUMP_THRESHOLD, reset_on_time_jump=True):
        for name, value in (('max_dt', max_dt), ('max_wheel_speed', max_wheel_speed),
                            ('time_jump_threshold', time_jump_threshold)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError('%s must be a finite positive number, got %r' % (name, value))
        self.kinematics = kinematics or MecanumKinematics()
        self.method = method
        self.velocity_source = VelocitySource.parse(
            velocity_source.value if isinstance(velocity_source, VelocitySource)
            else velocity_source)
        self.initial_pose = initial_pose
        self.reader = WheelReader(wheel_names)
        self.max_dt = float(max_dt)
        self.max_wheel_speed = float(max_wheel_speed)
        self.time_jump_threshold = float(time_jump_threshold)
        self.reset_on_time_jump = bool(reset_on_time_jump)
        self.x, self.y, self.theta = initial_pose.x, initial_pose.y, initial_pose.theta
        self._step = STEPS[self.method]
        self._last_stamp = None
        self._last_ticks = None

    @property
    def method(self):
        return self._method

    @method.setter
    def method(self, value):
        self._method = IntegrationMethod.parse(value)
        self._step = STEPS[self._method]

    @property
    def last_stamp(self):
        return self._last_stamp

    def reset(self, pose):
        """Moves the pose; the tick baseline and last stamp stay, so motion goes on smoothly."""
        self.x, self.y, self.theta = pose.x, pose.y, pose.theta

    def pose(self):
        return Pose2D(self.x, self.y, self.theta)

    def update(self, stamp, names, position, velocity):
        """One JointState: an ``OdometryUpdate``, or a ``Skip`` that changed nothing."""
        skip = self._check_stamp(stamp)
        if skip is not None:
            return skip
        wheels = self.reader.read(names, position, velocity,
                                  self.velocity_source is VelocitySource.TICKS,
                                  self.velocity_source is VelocitySource.RPM)
        if wheels.__class__ is Skip:
            return wheels
        return self._integrate(stamp, wheels[0], wheels[1])

    def _check_stamp(self, stamp):
        if not math.isfinite(stamp):
            return Skip.NON_FINITE_STAMP
        if stamp == 0.0:
            return Skip.ZERO_STAMP
        last = self._last_stamp
        if last is not None and stamp <= last and last - stamp <= self.time_jump_threshold:
            return Skip.REPEATED_STAMP if stamp == last else Skip.OLD_STAMP
        return None

    def _anchor(self, stamp, ticks, event):
        self._last_stamp = stamp
        self._last_ticks = ticks
        return OdometryUpdate(stamp, self.x, self.y, self.theta, 0.0, 0.0, 0.0, event)

    def _integrate(self, stamp, ticks, rpm):
        last = self._last_stamp
        if last is None:
            return self._anchor(stamp, ticks, Event.FIRST)
        dt = stamp - last
        if dt < 0.0:
            if self.reset_on_time_jump:
                self.reset(self.initial_pose)
                return self._anchor(stamp, ticks, Event.TIME_JUMP_RESET)
            return self._anchor(stamp, ticks, Event.TIME_JUMP)
        if dt > self.max_dt:
            return self._anchor(stamp, ticks, Event.GAP)
        kin = self.kinematics
        if self.velocity_source is VelocitySource.TICKS:
            if self._last_ticks is None:  # the baseline was anchored without ticks
                return self._anchor(stamp, ticks, Event.FIRST)
            p = self._last_ticks
            u = (kin.wheel_speed_from_ticks(ticks[0] - p[0], dt),
                 kin.wheel_speed_from_ticks(ticks[1] - p[1], dt),
                 kin.wheel_speed_from_ticks(ticks[2] - p[2], dt),
                 kin.wheel_speed_from_ticks(ticks[3] - p[3], dt))
        else:
            u = (kin.wheel_speed_from_rpm(rpm[0]), kin.wheel_speed_from_rpm(rpm[1]),
                 kin.wheel_speed_from_rpm(rpm[2]), kin.wheel_speed_from_rpm(rpm[3]))
        limit = self.max_wheel_speed
        if abs(u[0]) > limit or abs(u[1]) > limit or abs(u[2]) > limit or abs(u[3]) > limit:
            return self._anchor(stamp, ticks, Event.WHEEL_SPEED_LIMIT)
        vx, vy, omega = kin.twist_from_wheels(u[0], u[1], u[2], u[3])
        self.x, self.y, self.theta = self._step(self.x, self.y, self.theta, vx, vy, omega, dt)
        self._last_stamp = stamp
        if ticks is not None:
            self._last_ticks = ticks
        return OdometryUpdate(stamp, self.x, self.y, self.theta, vx, vy, omega, None)
