"""Every per-wheel rule of WheelOdometry, pinned for each of the four wheels on its own: the
speed limit (both signs, both velocity sources, just under and just over it), a missing
joint, a NaN or infinite reading in either field, and each wheel's own contribution to the
body twist (docs/robot_and_data.md, Kinematics), computed here from the equations."""

import math

import pytest

from project1.core.kinematics import WHEELS, MecanumKinematics, RobotGeometry
from project1.core.odometry import Event, Skip, WheelOdometry

T0 = 1649348542.0
DT = 0.03125  # a power of two: stamps T0 + k DT and their differences are exact
NAMES = list(WHEELS)
BASE = [17313.0, 11359.0, 15421.0, 13209.0]
R, LW, N, T = 0.07, 0.369, 42.0, 5.0
RAD_PER_TICK = 2.0 * math.pi / (N * T)
WHEEL = pytest.mark.parametrize('wheel', range(4), ids=WHEELS)
SIGN = pytest.mark.parametrize('sign', [1.0, -1.0], ids=['forward', 'backward'])
# Column k of the forward kinematics: the twist per rad/s of wheel k alone.
COLUMNS = [(R / 4, -R / 4, -R / (4 * LW)), (R / 4, R / 4, R / (4 * LW)),
           (R / 4, R / 4, -R / (4 * LW)), (R / 4, -R / 4, R / (4 * LW))]


def only(wheel, value, rest=0.0):
    values = [rest] * 4
    values[wheel] = value
    return values


def started(source='ticks', **options):
    odometry = WheelOdometry(velocity_source=source, **options)
    first = odometry.update(T0, NAMES, list(BASE), [0.0] * 4)
    assert first.event is Event.FIRST
    return odometry


def ticks_plus(delta):
    return [b + d for b, d in zip(BASE, delta)]


@WHEEL
@SIGN
def test_one_wheel_over_the_speed_limit_re_anchors_from_ticks(wheel, sign):
    # 40 ticks in DT: 40 * 2 pi / 210 / 0.03125 = 38.3 rad/s, over a limit of 30 and
    # under ten times it (every wheel's limit is the same one)
    odometry = started(max_wheel_speed=30.0)
    spike = odometry.update(T0 + DT, NAMES, ticks_plus(only(wheel, sign * 40.0)), [0.0] * 4)
    assert spike.event is Event.WHEEL_SPEED_LIMIT
    assert (spike.x, spike.y, spike.theta, spike.vx, spike.vy, spike.omega) == (0.0,) * 6
    # re-anchored at the spike: the next step sees only the 3 ticks since
    after = odometry.update(T0 + 2 * DT, NAMES, ticks_plus(only(wheel, sign * 40.0 + 3.0)),
                            [0.0] * 4)
    assert after.event is None
    u = 3.0 * RAD_PER_TICK / DT
    assert (after.vx, after.vy, after.omega) == pytest.approx(
        tuple(c * u for c in COLUMNS[wheel]), abs=1e-12)


@WHEEL
@SIGN
def test_one_wheel_just_under_the_speed_limit_is_integrated(wheel, sign):
    odometry = started(max_wheel_speed=30.0)
    # 30 ticks in DT: 28.7 rad/s
    step = odometry.update(T0 + DT, NAMES, ticks_plus(only(wheel, sign * 30.0)), [0.0] * 4)
    assert step.event is None
    u = sign * 30.0 * RAD_PER_TICK / DT
    assert (step.vx, step.vy, step.omega) == pytest.approx(
        tuple(c * u for c in COLUMNS[wheel]), abs=1e-12)


@WHEEL
@SIGN
def test_the_speed_limit_of_each_wheel_from_the_rpm_field(wheel, sign):
    # u = rpm / (60 T): 3000 rad/min is exactly 10 rad/s, the limit itself (not over it)
    at_limit = started('rpm', max_wheel_speed=10.0)
    step = at_limit.update(T0 + DT, NAMES, list(BASE), only(wheel, sign * 3000.0))
    assert step.event is None
    assert (step.vx, step.vy, step.omega) == pytest.approx(
        tuple(c * sign * 10.0 for c in COLUMNS[wheel]), abs=1e-12)
    over = started('rpm', max_wheel_speed=10.0)
    spike = over.update(T0 + DT, NAMES, list(BASE), only(wheel, sign * 3000.3))
    assert spike.event is Event.WHEEL_SPEED_LIMIT
    assert (spike.x, spike.y, spike.theta, spike.vx) == (0.0, 0.0, 0.0, 0.0)
    assert over.last_stamp == T0 + DT


@WHEEL
def test_a_missing_wheel_joint_is_skipped(wheel):
    odometry = started()
    names = [n for k, n in enumerate(NAMES) if k != wheel] + ['caster']
    assert odometry.update(T0 + DT, names, [1.0] * 4, [0.0] * 4) is Skip.MISSING_WHEEL
    assert odometry.last_stamp == T0


@WHEEL
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf], ids=['nan', 'inf', '-inf'])
@pytest.mark.parametrize('source', ['ticks', 'rpm'])
@pytest.mark.parametrize('field', ['position', 'velocity'])
def test_a_non_finite_reading_of_any_wheel_is_skipped(wheel, bad, source, field):
    odometry = started(source)
    position, velocity = ticks_plus([5.0] * 4), [300.0] * 4
    (position if field == 'position' else velocity)[wheel] = bad
    assert odometry.update(T0 + DT, NAMES, position, velocity) is Skip.NON_FINITE
    # nothing changed: the next reading integrates from the first one
    after = odometry.update(T0 + 2 * DT, NAMES, ticks_plus([8.0] * 4), [300.0] * 4)
    assert after.event is None
    u = 8.0 * RAD_PER_TICK / (2 * DT) if source == 'ticks' else 1.0
    assert after.vx == pytest.approx(R * u, abs=1e-12)


@WHEEL
def test_each_wheel_is_found_by_its_name_wherever_it_is(wheel):
    # wheel k at index 4 of six joints; its neighbours shuffled around it
    order = [n for k, n in enumerate(NAMES) if k != wheel]
    names = [order[2], 'lidar', order[0], order[1], NAMES[wheel], 'caster']
    by_name = dict(zip(NAMES, ticks_plus(only(wheel, 7.0))))
    odometry = started()
    step = odometry.update(T0 + DT, names, [by_name.get(n, -1e9) for n in names],
                           [0.0] * 6)
    u = 7.0 * RAD_PER_TICK / DT
    assert (step.vx, step.vy, step.omega) == pytest.approx(
        tuple(c * u for c in COLUMNS[wheel]), abs=1e-12)


@WHEEL
def test_each_wheels_contribution_with_another_geometry(wheel):
    # r, l, w, N, T all off nominal: each enters each wheel's column once
    geometry = RobotGeometry(wheel_radius=0.0673, wheel_position_x=0.21,
                             wheel_position_y=0.15, encoder_cpr=37.5, gear_ratio=4.0)
    r, lw = 0.0673, 0.36
    odometry = WheelOdometry(MecanumKinematics(geometry))
    odometry.update(T0, NAMES, list(BASE), [])
    step = odometry.update(T0 + DT, NAMES, ticks_plus(only(wheel, -11.0)), [])
    u = -11.0 * 2.0 * math.pi / (37.5 * 4.0) / DT
    signs = [(1, -1, -1), (1, 1, 1), (1, 1, -1), (1, -1, 1)][wheel]
    expected = (signs[0] * r / 4 * u, signs[1] * r / 4 * u, signs[2] * r / (4 * lw) * u)
    assert (step.vx, step.vy, step.omega) == pytest.approx(expected, abs=1e-12)
    assert (step.x, step.y, step.theta) == pytest.approx(
        (expected[0] * DT, expected[1] * DT, expected[2] * DT), abs=1e-12)
