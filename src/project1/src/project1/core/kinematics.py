"""Mecanum kinematics of the four-wheeled robot (no ROS).

Body frame: x forward, y left, z up (REP-103). Wheels by their physical position:
front_left, front_right, rear_left, rear_right. Wheel speeds ``u`` are angular speeds of
the wheel in rad/s; the bags' "RPM" field is the motor speed in rad/min.

Every function works on Python floats and, element-wise, on numpy arrays, so the odometry
node, the simulator and the calibration share this one implementation.
"""

import math
from dataclasses import dataclass, fields, replace

WHEELS = ('front_left', 'front_right', 'rear_left', 'rear_right')

TWO_PI = 2.0 * math.pi
SECONDS_PER_MINUTE = 60.0


@dataclass(frozen=True)
class RobotGeometry:
    """The robot's parameters, with the course's nominal values as defaults."""

    wheel_radius: float = 0.07       # r, metres
    wheel_position_x: float = 0.200  # l, half wheel base along x, metres
    wheel_position_y: float = 0.169  # w, half track along y, metres
    encoder_cpr: float = 42.0        # N, counts per motor revolution
    gear_ratio: float = 5.0          # T, motor revolutions per wheel revolution

    def __post_init__(self):
        for field in fields(self):
            value = getattr(self, field.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise ValueError('%s must be a number, got %r' % (field.name, value))
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError('%s must be finite and positive, got %r' % (field.name, value))

    @property
    def half_size_sum(self):
        """l + w, the lever arm of the wheels' rollers about the centre."""
        return self.wheel_position_x + self.wheel_position_y

    @property
    def length_share(self):
        """l / (l + w): the ratio a calibrated l + w is split by (docs/robot_and_data.md,
        What the data determine)."""
        return self.wheel_position_x / self.half_size_sum

    def with_half_size_sum(self, half_size_sum):
        """This geometry with l + w set to ``half_size_sum``, split by this one's ratio
        (only l + w shows in the kinematics, so a calibration cannot tell l from w)."""
        share = self.length_share
        return replace(self, wheel_position_x=share * half_size_sum,
                       wheel_position_y=(1.0 - share) * half_size_sum)

    def as_dict(self):
        return {field.name: float(getattr(self, field.name)) for field in fields(self)}

    @classmethod
    def from_mapping(cls, mapping, base=None):
        """Geometry from a dict with some of the field names (others from ``base``)."""
        base = base or cls()
        known = {field.name for field in fields(cls)}
        values = {key: mapping[key] for key in known if key in mapping}
        for key, value in values.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError('%s must be a number, got %r' % (key, value))
        return replace(base, **{key: float(value) for key, value in values.items()})


class MecanumKinematics:
    """Wheel speeds <-> body twist, and encoder readings -> wheel speeds.

    The coefficients are computed once, so the per-message path is a few multiplications.
    """

    def __init__(self, geometry=None):
        self.geometry = geometry or RobotGeometry()
        g = self.geometry
        self._linear = g.wheel_radius / 4.0
        self._angular = g.wheel_radius / (4.0 * g.half_size_sum)
        self._lever = g.half_size_sum
        self._inverse_radius = 1.0 / g.wheel_radius
        self._radians_per_tick = TWO_PI / (g.encoder_cpr * g.gear_ratio)
        self._rpm_per_wheel_speed = SECONDS_PER_MINUTE * g.gear_ratio

    def twist_from_wheels(self, u_fl, u_fr, u_rl, u_rr):
        """Forward kinematics: wheel speeds (rad/s) -> body twist (vx, vy, omega)."""
        vx = self._linear * (u_fl + u_fr + u_rl + u_rr)
        vy = self._linear * (-u_fl + u_fr + u_rl - u_rr)
        omega = self._angular * (-u_fl + u_fr - u_rl + u_rr)
        return vx, vy, omega

    def wheels_from_twist(self, vx, vy, omega):
        """Inverse kinematics: body twist -> wheel speeds (u_fl, u_fr, u_rl, u_rr), rad/s."""
        turn = self._lever * omega
        k = self._inverse_radius
        return ((vx - vy - turn) * k, (vx + vy + turn) * k,
                (vx + vy - turn) * k, (vx - vy + turn) * k)

    def wheel_speed_from_ticks(self, tick_delta, dt):
        """Wheel angular speed (rad/s) from an encoder count difference over dt seconds."""
        return tick_delta * self._radians_per_tick / dt

    def wheel_angle_from_ticks(self, ticks):
        """Wheel rotation (rad) that an encoder count stands for."""
        return ticks * self._radians_per_tick

    def ticks_from_wheel_angle(self, angle):
        """Encoder counts (not rounded) for a wheel rotation in radians."""
        return angle / self._radians_per_tick

    def wheel_speed_from_rpm(self, rpm):
        """Wheel angular speed (rad/s) from the motor speed in rad/min (the bags' unit)."""
        return rpm / self._rpm_per_wheel_speed

    def rpm_from_wheel_speed(self, wheel_speed):
        """Motor speed in rad/min (the bags' unit) from a wheel speed in rad/s."""
        return wheel_speed * self._rpm_per_wheel_speed
