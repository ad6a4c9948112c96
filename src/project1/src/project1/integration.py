"""Integration of a body twist over one time step on a planar pose (no ROS).

Each step takes the pose (x, y, theta) in the odom frame, the body twist (vx, vy, omega)
held constant over ``dt``, and returns the new pose. Like the original node, the heading
is integrated without wrapping (the trigonometry does not care, and a continuous heading
is what an evaluation against ground truth wants); ``wrap_angle`` is for presentation.
"""

import enum
import math


class IntegrationMethod(enum.IntEnum):
    """Values of the dynamic reconfigure enum ``odometry_integration_type``."""

    EULER = 0
    RK = 1
    EXACT = 2

    @classmethod
    def parse(cls, value):
        """Method from its number or (case-insensitive) name; ValueError otherwise."""
        if isinstance(value, str):
            key = value.strip().upper()
            if key in cls.__members__:
                return cls[key]
            if key.isdigit():
                value = int(key)
            else:
                raise ValueError('unknown integration method %r (euler, rk or exact)' % value)
        try:
            return cls(value)
        except ValueError:
            raise ValueError('unknown integration method %r (0 Euler, 1 RK, 2 Exact)' % (value,))


def _advance(x, y, theta, dx_body, dy_body, heading, dtheta):
    """Moves by a body-frame displacement expressed at ``heading``."""
    c = math.cos(heading)
    s = math.sin(heading)
    return x + dx_body * c - dy_body * s, y + dx_body * s + dy_body * c, theta + dtheta


def euler_step(x, y, theta, vx, vy, omega, dt):
    """First order: the displacement is taken along the heading at the start of the step."""
    return _advance(x, y, theta, vx * dt, vy * dt, theta, omega * dt)


def runge_kutta_step(x, y, theta, vx, vy, omega, dt):
    """Second order: the displacement is taken along the heading at mid-step."""
    dtheta = omega * dt
    return _advance(x, y, theta, vx * dt, vy * dt, theta + 0.5 * dtheta, dtheta)


# Below this |omega*dt| the closed form loses digits to cancellation; the series of
# sin(a)/a and (1 - cos a)/a to a^4 is then exact to double precision.
_SERIES_LIMIT = 1e-3


def exact_step(x, y, theta, vx, vy, omega, dt):
    """Closed-form SE(2) integral of a constant body twist over dt."""
    a = omega * dt
    if abs(a) < _SERIES_LIMIT:
        a2 = a * a
        sin_a_over_a = 1.0 - a2 / 6.0 + a2 * a2 / 120.0
        one_minus_cos_over_a = a / 2.0 - a * a2 / 24.0 + a * a2 * a2 / 720.0
    else:
        sin_a_over_a = math.sin(a) / a
        one_minus_cos_over_a = (1.0 - math.cos(a)) / a
    dx_body = (vx * sin_a_over_a - vy * one_minus_cos_over_a) * dt
    dy_body = (vx * one_minus_cos_over_a + vy * sin_a_over_a) * dt
    return _advance(x, y, theta, dx_body, dy_body, theta, a)


STEPS = {
    IntegrationMethod.EULER: euler_step,
    IntegrationMethod.RK: runge_kutta_step,
    IntegrationMethod.EXACT: exact_step,
}


def wrap_angle(angle):
    """Angle in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
