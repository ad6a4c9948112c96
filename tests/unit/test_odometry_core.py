"""project1.core.odometry.WheelOdometry: the per-message state machine of the odometry node."""

import math

import pytest

from project1.core.integration import IntegrationMethod, euler_step, runge_kutta_step
from project1.core.kinematics import WHEELS, MecanumKinematics, RobotGeometry
from project1.core.odometry import (
    Event,
    OdometryUpdate,
    Pose2D,
    Skip,
    VelocitySource,
    WheelOdometry,
    WheelReader,
)

T0 = 1649348542.0
# Stamps are float seconds: at 1.6e9 s their resolution is 2.4e-7 s, so dt is computed from
# the stamps the odometry sees, not from the offsets (0.02 would be off by 1e-5 relative).


def dt_between(offset, earlier):
    return (T0 + offset) - (T0 + earlier)

NAMES = list(WHEELS)
BASE_TICKS = [17313.0, 11359.0, 15421.0, 13209.0]
# one tick of the nominal robot moves a wheel's rim by 2 pi r / (N T) = 2 pi 0.07 / 210
TICK_ARC = 2 * math.pi * 0.07 / 210


def ticks(*delta):
    return [base + d for base, d in zip(BASE_TICKS, delta)]


def feed(odometry, messages, names=NAMES):
    """Updates for (stamp offset, tick deltas, rpm) triples, joints in the order ``names``
    (names that are not wheels get unrelated values)."""
    results = []
    for offset, delta, rpm in messages:
        by_name = dict(zip(NAMES, zip(ticks(*delta), rpm)))
        position = [by_name[n][0] if n in by_name else 99.0 for n in names]
        velocity = [float(by_name[n][1]) if n in by_name else -5.0 for n in names]
        results.append(odometry.update(T0 + offset, list(names), position, velocity))
    return results


# A short drive: forward, then turning left while sliding left (varied wheel deltas)
DRIVE = [(0.0, (0, 0, 0, 0), (0, 0, 0, 0)),
         (0.02, (10, 10, 10, 10), (1500, 1500, 1500, 1500)),
         (0.041, (20, 21, 20, 19), (1400, 1600, 1450, 1300)),
         (0.060, (22, 30, 26, 28), (300, 900, 500, 800)),
         (0.081, (23, 41, 33, 37), (100, 1100, 700, 900))]


def test_first_message_anchors_with_zero_twist():
    odometry = WheelOdometry(initial_pose=Pose2D(1.0, -2.0, 0.5))
    first = odometry.update(T0, NAMES, ticks(0, 0, 0, 0), [100.0] * 4)
    assert first == OdometryUpdate(T0, 1.0, -2.0, 0.5, 0.0, 0.0, 0.0, Event.FIRST)
    assert odometry.last_stamp == T0


def test_tick_step_hand_computed():
    # All wheels +10 ticks in 20 ms: u = 10 * 2 pi / (210 * 0.02) = 14.96 rad/s,
    # vx = r u = 1.0472 m/s, and the robot moves 10 tick arcs forward.
    odometry = WheelOdometry()
    first, second = feed(odometry, DRIVE[:2])
    assert second.event is None
    assert (second.vx, second.vy, second.omega) == \
        pytest.approx((10 * TICK_ARC / dt_between(0.02, 0.0), 0.0, 0.0), abs=1e-12)
    assert (second.x, second.y, second.theta) == pytest.approx((10 * TICK_ARC, 0.0, 0.0),
                                                               abs=1e-12)


def test_steps_follow_the_equations():
    # Independent computation of the equations (docs/robot_and_data.md: Kinematics, Euler
    # integration), message by message.
    odometry = WheelOdometry(kinematics=MecanumKinematics(RobotGeometry(wheel_radius=0.065)))
    r, lw, k = 0.065, 0.369, 2 * math.pi / 210
    x = y = theta = 0.0
    for (t_prev, d_prev, _), (t, d, _), update in zip(DRIVE, DRIVE[1:], feed(odometry, DRIVE)[1:]):
        dt = dt_between(t, t_prev)
        fl, fr, rl, rr = ((a - b) * k / dt for a, b in zip(d, d_prev))
        vx = r / 4 * (fl + fr + rl + rr)
        vy = r / 4 * (-fl + fr + rl - rr)
        omega = r / (4 * lw) * (-fl + fr - rl + rr)
        x += vx * dt * math.cos(theta) - vy * dt * math.sin(theta)
        y += vx * dt * math.sin(theta) + vy * dt * math.cos(theta)
        theta += omega * dt
        assert (update.vx, update.vy, update.omega) == pytest.approx((vx, vy, omega), abs=1e-12)
        assert (update.x, update.y, update.theta) == pytest.approx((x, y, theta), abs=1e-12)


@pytest.mark.parametrize('names', [
    ['rear_right', 'front_left', 'rear_left', 'front_right'],
    ['caster', 'front_right', 'rear_right', 'front_left', 'lidar_pan', 'rear_left'],
])
@pytest.mark.parametrize('source', ['ticks', 'rpm'])
def test_wheels_are_read_by_name(names, source):
    reference = feed(WheelOdometry(velocity_source=source), DRIVE)
    permuted = feed(WheelOdometry(velocity_source=source), DRIVE, names=names)
    assert permuted == reference


def test_rpm_source_uses_the_velocity_field():
    # u = rpm / (60 T) = rpm / 300; the ticks are ignored
    odometry = WheelOdometry(velocity_source=VelocitySource.RPM)
    updates = feed(odometry, [(0.0, (0, 0, 0, 0), (0, 0, 0, 0)),
                              (0.02, (500, 500, 500, 500), (-300, 300, 300, -300))])
    assert (updates[1].vx, updates[1].vy, updates[1].omega) == \
        pytest.approx((0.0, 0.07, 0.0), abs=1e-12)
    assert (updates[1].x, updates[1].y) == \
        pytest.approx((0.0, 0.07 * dt_between(0.02, 0.0)), abs=1e-12)


def good(odometry, offset, delta=(0, 0, 0, 0)):
    return odometry.update(T0 + offset, NAMES, ticks(*delta), [0.0] * 4)


@pytest.mark.parametrize('source, stamp, names, position, velocity, reason', [
    ('ticks', T0 + 0.02, ['front_left', 'front_right', 'rear_left'], [1.0] * 3, [0.0] * 3,
     Skip.MISSING_WHEEL),
    ('ticks', T0 + 0.02, NAMES, [1.0] * 3, [0.0] * 4, Skip.LENGTH_MISMATCH),
    ('ticks', T0 + 0.02, NAMES, ticks(1, 1, 1, 1), [0.0] * 5, Skip.LENGTH_MISMATCH),
    ('ticks', T0 + 0.02, NAMES, [], [0.0] * 4, Skip.NO_POSITION),
    ('rpm', T0 + 0.02, NAMES, ticks(1, 1, 1, 1), [], Skip.NO_VELOCITY),
    ('ticks', T0 + 0.02, NAMES, ticks(1, math.nan, 1, 1), [0.0] * 4, Skip.NON_FINITE),
    ('ticks', T0 + 0.02, NAMES, ticks(1, 1, 1, 1), [0.0, math.inf, 0.0, 0.0],
     Skip.NON_FINITE),
    ('ticks', 0.0, NAMES, ticks(1, 1, 1, 1), [0.0] * 4, Skip.ZERO_STAMP),
    ('ticks', math.nan, NAMES, ticks(1, 1, 1, 1), [0.0] * 4, Skip.NON_FINITE_STAMP),
    ('ticks', T0, NAMES, ticks(1, 1, 1, 1), [0.0] * 4, Skip.REPEATED_STAMP),
    ('ticks', T0 - 0.5, NAMES, ticks(1, 1, 1, 1), [0.0] * 4, Skip.OLD_STAMP),
])
def test_each_skip_reason_changes_nothing(source, stamp, names, position, velocity, reason):
    odometry = WheelOdometry(velocity_source=source)
    good(odometry, 0.0)
    assert odometry.update(stamp, names, position, velocity) is reason
    # the next good message integrates from the state before the skipped one
    after = good(odometry, 0.04, (8, 8, 8, 8))
    reference = WheelOdometry(velocity_source=source)
    good(reference, 0.0)
    assert after == good(reference, 0.04, (8, 8, 8, 8))
    assert after.event is None


def test_skip_before_the_first_message():
    odometry = WheelOdometry()
    assert odometry.update(T0, ['left', 'right'], [1.0, 2.0], []) is Skip.MISSING_WHEEL
    assert odometry.last_stamp is None
    assert good(odometry, 0.0).event is Event.FIRST


def test_gap_over_max_dt_re_anchors():
    odometry = WheelOdometry(max_dt=0.5)
    good(odometry, 0.0)
    moved = good(odometry, 0.02, (10, 10, 10, 10))
    gap = good(odometry, 0.62, (500, 500, 500, 500))
    assert gap.event is Event.GAP
    assert (gap.x, gap.y, gap.theta, gap.vx, gap.vy, gap.omega) == \
        (moved.x, moved.y, moved.theta, 0.0, 0.0, 0.0)
    # integration resumes from the new baseline: +2 ticks, not +492
    after = good(odometry, 0.64, (502, 502, 502, 502))
    assert after.x == pytest.approx(moved.x + 2 * TICK_ARC, abs=1e-12)


def test_wheel_speed_limit_re_anchors():
    odometry = WheelOdometry(max_wheel_speed=50.0)
    good(odometry, 0.0)
    # 1000 ticks in 20 ms is 1496 rad/s: an encoder jump
    jump = good(odometry, 0.02, (1000, 0, 0, 0))
    assert jump.event is Event.WHEEL_SPEED_LIMIT
    assert (jump.x, jump.y, jump.theta, jump.vx) == (0.0, 0.0, 0.0, 0.0)
    after = good(odometry, 0.04, (1003, 3, 3, 3))
    assert after.event is None and after.x == pytest.approx(3 * TICK_ARC, abs=1e-12)


@pytest.mark.parametrize('reset, event', [(True, Event.TIME_JUMP_RESET),
                                          (False, Event.TIME_JUMP)])
def test_time_jump_backwards(reset, event):
    # A bag played again (rosbag play -l) jumps back by more than time_jump_threshold.
    initial = Pose2D(0.5, 0.25, 0.1)
    odometry = WheelOdometry(initial_pose=initial, time_jump_threshold=1.0,
                             reset_on_time_jump=reset)
    good(odometry, 10.0)
    moved = good(odometry, 10.02, (10, 10, 10, 10))
    jump = odometry.update(T0 + 5.0, NAMES, ticks(0, 0, 0, 0), [0.0] * 4)
    assert jump.event is event
    expected = (initial.x, initial.y, initial.theta) if reset else (moved.x, moved.y, moved.theta)
    assert (jump.x, jump.y, jump.theta) == expected
    assert odometry.last_stamp == T0 + 5.0
    after = good(odometry, 5.02, (4, 4, 4, 4))
    assert after.event is None
    assert after.x == pytest.approx(expected[0] + 4 * TICK_ARC * math.cos(expected[2]), abs=1e-12)


def test_reset_keeps_the_tick_baseline():
    odometry = WheelOdometry()
    good(odometry, 0.0)
    good(odometry, 0.02, (10, 10, 10, 10))
    odometry.reset(Pose2D(1.0, 2.0, math.pi / 2))
    assert odometry.pose() == Pose2D(1.0, 2.0, math.pi / 2)
    after = good(odometry, 0.04, (15, 15, 15, 15))
    # only the 5 ticks since the last message move the robot, along its new heading (+y)
    assert after.event is None
    assert (after.x, after.y, after.theta) == \
        pytest.approx((1.0, 2.0 + 5 * TICK_ARC, math.pi / 2), abs=1e-12)


def test_method_switch_mid_stream():
    odometry = WheelOdometry(method=IntegrationMethod.EULER)
    kinematics = MecanumKinematics()
    updates = feed(odometry, DRIVE[:3])
    odometry.method = 'rk'
    assert odometry.method is IntegrationMethod.RK
    updates += feed(odometry, DRIVE[3:])
    pose = (0.0, 0.0, 0.0)
    for (t_prev, d_prev, _), (t, d, _), update in zip(DRIVE, DRIVE[1:], updates[1:]):
        dt = dt_between(t, t_prev)
        u = [kinematics.wheel_speed_from_ticks(a - b, dt) for a, b in zip(d, d_prev)]
        step = euler_step if t <= DRIVE[2][0] else runge_kutta_step
        pose = step(*pose, *kinematics.twist_from_wheels(*u), dt)
        assert (update.x, update.y, update.theta) == pytest.approx(pose, abs=1e-12)
    # the RK steps really differ from Euler ones here (the robot turns)
    euler = feed(WheelOdometry(), DRIVE)[-1]
    assert abs(euler.x - updates[-1].x) + abs(euler.y - updates[-1].y) > 1e-9


def test_switching_to_ticks_without_a_tick_baseline_re_anchors():
    odometry = WheelOdometry(velocity_source='rpm')
    odometry.update(T0, NAMES, [], [0.0] * 4)
    odometry.velocity_source = VelocitySource.TICKS
    update = good(odometry, 0.02, (5, 5, 5, 5))
    assert update.event is Event.FIRST and update.x == 0.0


@pytest.mark.parametrize('option', ['max_dt', 'max_wheel_speed', 'time_jump_threshold'])
@pytest.mark.parametrize('value', [0, -1.0, math.nan, math.inf])
def test_constructor_rejects_bad_limits(option, value):
    with pytest.raises(ValueError, match=option):
        WheelOdometry(**{option: value})


def test_bad_velocity_source_and_pose():
    with pytest.raises(ValueError, match="'ticks' or 'rpm'"):
        WheelOdometry(velocity_source='encoder')
    with pytest.raises(ValueError, match='theta'):
        Pose2D(0.0, 0.0, math.nan)


def test_wheel_reader():
    reader = WheelReader()
    assert reader.indices(['rear_right', 'x', 'front_left', 'rear_left', 'front_right']) == \
        (2, 4, 3, 0)
    assert reader.indices(['front_left']) is None
    assert WheelReader(('a', 'b', 'c', 'd')).indices(['d', 'c', 'b', 'a']) == (3, 2, 1, 0)
    with pytest.raises(ValueError, match='four distinct'):
        WheelReader(('a', 'a', 'b', 'c'))
