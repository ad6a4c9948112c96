"""The odometry equations (docs/robot_and_data.md, Kinematics and Integration) written out a
second time, independently of project1, to check the node against.

Nothing here imports project1: the tests compare the node's outputs with these formulas as
the equations state them (wheel order fl, fr, rl, rr everywhere; physical labels). The exact
step is written in the world frame, unlike the core's body-frame series form, so the two
agree only if both are right.
"""

import math
from dataclasses import dataclass

WHEEL_JOINTS = ('front_left', 'front_right', 'rear_left', 'rear_right')
EULER, RK, EXACT = 0, 1, 2


@dataclass(frozen=True)
class Robot:
    r: float = 0.07    # wheel radius, m
    l: float = 0.200   # half wheel base along x, m  # noqa: E741 (the course's name)
    w: float = 0.169   # half track along y, m
    N: float = 42.0    # encoder counts per motor revolution
    T: float = 5.0     # gear ratio motor : wheel


NOMINAL = Robot()


def wheel_speeds_from_ticks(robot, ticks_prev, ticks_now, dt):
    """u (rad/s at the wheel) per wheel: (ticks_now - ticks_prev) * 2*pi / (dt * N * T)."""
    return tuple((now - prev) * 2.0 * math.pi / (dt * robot.N * robot.T)
                 for prev, now in zip(ticks_prev, ticks_now))


def wheel_speeds_from_rpm(robot, rpm):
    """u from the motor speed in rad/min: rpm / (60 * T)."""
    return tuple(value / (60.0 * robot.T) for value in rpm)


def twist_from_wheels(robot, u):
    u_fl, u_fr, u_rl, u_rr = u
    vx = robot.r / 4.0 * (u_fl + u_fr + u_rl + u_rr)
    vy = robot.r / 4.0 * (-u_fl + u_fr + u_rl - u_rr)
    omega = robot.r / (4.0 * (robot.l + robot.w)) * (-u_fl + u_fr - u_rl + u_rr)
    return vx, vy, omega


def wheels_from_twist(robot, vx, vy, omega):
    k = robot.l + robot.w
    return ((vx - vy - k * omega) / robot.r, (vx + vy + k * omega) / robot.r,
            (vx + vy - k * omega) / robot.r, (vx - vy + k * omega) / robot.r)


def motor_rpm(robot, u):
    """The published wheel speed: u * 60 * T (motor rad/min, the bags' unit)."""
    return tuple(value * 60.0 * robot.T for value in u)


def step(method, pose, twist, dt):
    """One integration step (Euler, RK or exact) from pose (x, y, theta)."""
    x, y, theta = pose
    vx, vy, omega = twist
    if method == EXACT and omega != 0.0:
        # World-frame integral of the body velocity rotated by theta + omega*t.
        end = theta + omega * dt
        return (x + (vx * (math.sin(end) - math.sin(theta))
                     + vy * (math.cos(end) - math.cos(theta))) / omega,
                y + (vx * (math.cos(theta) - math.cos(end))
                     + vy * (math.sin(end) - math.sin(theta))) / omega,
                end)
    heading = theta + omega * dt / 2.0 if method == RK else theta
    return (x + vx * dt * math.cos(heading) - vy * dt * math.sin(heading),
            y + vx * dt * math.sin(heading) + vy * dt * math.cos(heading),
            theta + omega * dt)


class ReferenceOdometry:
    """Pose through a sequence of wheel readings, as the equations give it.

    The first reading only anchors the ticks (zero twist, pose unchanged); every later one
    integrates the twist over the stamp difference. ``source`` is 'ticks' or 'rpm'.
    """

    def __init__(self, robot=NOMINAL, method=EULER, pose=(0.0, 0.0, 0.0), source='ticks'):
        self.robot, self.method, self.pose, self.source = robot, method, tuple(pose), source
        self.last_stamp = None
        self.last_ticks = None

    def update(self, stamp, ticks, rpm):
        """(pose, twist) after one reading (ticks and rpm in fl, fr, rl, rr order)."""
        if self.last_stamp is None:
            twist = (0.0, 0.0, 0.0)
        else:
            dt = stamp - self.last_stamp
            u = (wheel_speeds_from_rpm(self.robot, rpm) if self.source == 'rpm' else
                 wheel_speeds_from_ticks(self.robot, self.last_ticks, ticks, dt))
            twist = twist_from_wheels(self.robot, u)
            self.pose = step(self.method, self.pose, twist, dt)
        self.last_stamp, self.last_ticks = stamp, ticks
        return self.pose, twist


def wrap(angle):
    """Angle in (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))
