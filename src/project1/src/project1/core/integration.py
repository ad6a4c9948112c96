"""Integration of a body twist over one time step on a planar pose (no ROS).

Each step takes the pose (x, y, theta) in the odom frame, the body twist (vx, vy, omega)
held constant over ``dt``, and returns the new pose. Like the original node, the heading
is integrated without wrapping (the trigonometry does not care, and a continuous heading
is what an evaluation against ground truth wants); ``wrap_angle`` is for presentation.

The steps work on floats and, element-wise, on numpy arrays: ``integrate_twists`` runs a
whole sequence of steps at once with the same step function (calibration, evaluation).
"""

import enum
import math

from project1.core.lazy_numpy import np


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
    if isinstance(heading, (int, float)):  # a step of the node: math beats numpy on scalars
        c = math.cos(heading)
        s = math.sin(heading)
    else:                           # whole trajectories at once (project1.evaluation.metrics)
        c = np.cos(heading)
        s = np.sin(heading)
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


def _turn_series(a):
    a2 = a * a
    return 1.0 - a2 / 6.0 + a2 * a2 / 120.0, a / 2.0 - a * a2 / 24.0 + a * a2 * a2 / 720.0


def _turn_closed_form(a, sin=None, cos=None):
    sin, cos = sin or np.sin, cos or np.cos
    return sin(a) / a, (1.0 - cos(a)) / a


def _turn_factors(a):
    """sin(a)/a and (1 - cos a)/a, for a float or element-wise for an array."""
    if isinstance(a, (int, float)):  # the per-message path: a few scalar operations
        return _turn_series(a) if abs(a) < _SERIES_LIMIT else \
            _turn_closed_form(a, math.sin, math.cos)
    small = np.abs(a) < _SERIES_LIMIT
    series = _turn_series(a)
    closed = _turn_closed_form(np.where(small, 1.0, a))
    return np.where(small, series[0], closed[0]), np.where(small, series[1], closed[1])


def exact_step(x, y, theta, vx, vy, omega, dt):
    """Closed-form SE(2) integral of a constant body twist over dt."""
    a = omega * dt
    sin_a_over_a, one_minus_cos_over_a = _turn_factors(a)
    dx_body = (vx * sin_a_over_a - vy * one_minus_cos_over_a) * dt
    dy_body = (vx * one_minus_cos_over_a + vy * sin_a_over_a) * dt
    return _advance(x, y, theta, dx_body, dy_body, theta, a)


STEPS = {
    IntegrationMethod.EULER: euler_step,
    IntegrationMethod.RK: runge_kutta_step,
    IntegrationMethod.EXACT: exact_step,
}


def integrate_twists(method, start, vx, vy, omega, dt):
    """Poses after each of a sequence of steps: arrays x, y, theta of length n + 1 from
    ``start`` (x, y, theta), for n body twists (vx, vy, omega arrays) held over dt (array).

    The same as applying ``STEPS[method]`` step by step: every method turns the heading by
    omega * dt, so the headings are a cumulative sum, and the step function, given each
    step's start heading, yields each step's world displacement.
    """
    step = STEPS[IntegrationMethod.parse(method)]
    x0, y0, theta0 = start
    theta = theta0 + np.concatenate(([0.0], np.cumsum(omega * dt)))
    dx, dy, _ = step(0.0, 0.0, theta[:-1], vx, vy, omega, dt)
    return (x0 + np.concatenate(([0.0], np.cumsum(dx))),
            y0 + np.concatenate(([0.0], np.cumsum(dy))), theta)


def wrap_angle(angle):
    """Angle in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
