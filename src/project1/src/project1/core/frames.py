"""Planar rigid transforms and the ground-truth marker extrinsics (no ROS).

A planar pose is (x, y, theta). Functions accept floats or numpy arrays element-wise.
"""

import math
from dataclasses import dataclass, fields

from project1.core.lazy_numpy import np


def yaw_from_quaternion(x, y, z, w):
    """Heading (rotation about z) of a quaternion, ignoring roll and pitch."""
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(theta):
    """(x, y, z, w) of a rotation by theta about z; unit norm by construction."""
    half = 0.5 * theta
    return 0.0, 0.0, math.sin(half), math.cos(half)


def compose(a, b):
    """a * b: pose b given in frame a, expressed in a's parent frame."""
    ax, ay, at = a
    bx, by, bt = b
    c, s = np.cos(at), np.sin(at)
    return ax + c * bx - s * by, ay + s * bx + c * by, at + bt


def inverse(a):
    ax, ay, at = a
    c, s = np.cos(at), np.sin(at)
    return -c * ax - s * ay, s * ax - c * ay, -at


@dataclass(frozen=True)
class GroundTruthExtrinsics:
    """Where the OptiTrack marker sits on the robot, and how its clock relates to the wheels'.

    marker_x, marker_y: the marker's position in base_link (m); yaw_offset: marker yaw minus
    robot heading (rad); time_offset: ground-truth time = wheel time + time_offset (s).
    """

    marker_x: float = 0.0
    marker_y: float = 0.0
    yaw_offset: float = 0.0
    time_offset: float = 0.0

    def __post_init__(self):
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ValueError('ground_truth/%s must be a finite number, got %r'
                                 % (field.name, value))

    def as_dict(self):
        return {field.name: float(getattr(self, field.name)) for field in fields(self)}

    @classmethod
    def from_mapping(cls, mapping):
        known = {field.name for field in fields(cls)}
        return cls(**{key: value for key, value in mapping.items() if key in known})

    def base_from_marker(self, marker_pose):
        """Robot (base_link) pose in the world from the marker pose in the world."""
        mx, my, myaw = marker_pose
        theta = myaw - self.yaw_offset
        c, s = np.cos(theta), np.sin(theta)
        return mx - c * self.marker_x + s * self.marker_y, \
            my - s * self.marker_x - c * self.marker_y, theta

    def marker_from_base(self, base_pose):
        """Marker pose in the world from the robot (base_link) pose in the world."""
        bx, by, theta = base_pose
        c, s = np.cos(theta), np.sin(theta)
        return bx + c * self.marker_x - s * self.marker_y, \
            by + s * self.marker_x + c * self.marker_y, theta + self.yaw_offset
