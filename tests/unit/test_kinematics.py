"""project1.core.kinematics against hand-computed cases (docs/robot_and_data.md, Kinematics) and
as exact inverses."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from project1.core.kinematics import WHEELS, MecanumKinematics, RobotGeometry

NOMINAL = MecanumKinematics()  # r = 0.07, l + w = 0.369, N = 42, T = 5

speeds = st.floats(-20.0, 20.0, allow_nan=False)
twists = st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(-5.0, 5.0))
geometries = st.builds(RobotGeometry, st.floats(0.02, 0.2), st.floats(0.05, 0.5),
                       st.floats(0.05, 0.5), st.floats(10.0, 100.0), st.floats(1.0, 50.0))


def test_wheel_order_is_the_physical_one():
    assert WHEELS == ('front_left', 'front_right', 'rear_left', 'rear_right')


@pytest.mark.parametrize('wheels, twist', [
    # all wheels forward at 1 rad/s: vx = r * 1 = 0.07
    ((1.0, 1.0, 1.0, 1.0), (0.07, 0.0, 0.0)),
    # -fl + fr + rl - rr: pure left translation, vy = r/4 * 4 = 0.07
    ((-1.0, 1.0, 1.0, -1.0), (0.0, 0.07, 0.0)),
    # left wheels back, right wheels forward: omega = r/(4 (l+w)) * 4 = 0.07 / 0.369
    ((-1.0, 1.0, -1.0, 1.0), (0.0, 0.0, 0.07 / 0.369)),
    # vx = 0.0175 * (2 + 0 + 1 + 5) = 0.14, vy = 0.0175 * (-2 + 0 + 1 - 5) = -0.105,
    # omega = 0.07 / 1.476 * (-2 + 0 - 1 + 5) = 0.0948509485...
    ((2.0, 0.0, 1.0, 5.0), (0.14, -0.105, 0.0948509485094851)),
])
def test_forward_kinematics_hand_computed(wheels, twist):
    assert NOMINAL.twist_from_wheels(*wheels) == pytest.approx(twist, abs=1e-15)


def test_inverse_kinematics_hand_computed():
    # vx = 0.2, vy = 0.1, omega = 0.5: (l + w) omega = 0.1845
    # u_fl = (0.2 - 0.1 - 0.1845) / 0.07, u_fr = (0.2 + 0.1 + 0.1845) / 0.07,
    # u_rl = (0.2 + 0.1 - 0.1845) / 0.07, u_rr = (0.2 - 0.1 + 0.1845) / 0.07
    expected = (-1.207142857142857, 6.921428571428571, 1.65, 4.064285714285714)
    assert NOMINAL.wheels_from_twist(0.2, 0.1, 0.5) == pytest.approx(expected, abs=1e-14)


def test_rear_right_is_index_3():
    # A pure rotation to the left turns the right wheels forward: rear_right is the
    # 4th element and positive (the seed document's labels had rl and rr swapped).
    u_fl, u_fr, u_rl, u_rr = NOMINAL.wheels_from_twist(0.0, 0.0, 1.0)
    assert u_rr > 0 and u_fr > 0 and u_rl < 0 and u_fl < 0
    # Pure translation to the left: the rear-left wheel turns forward, rear-right back.
    u_fl, u_fr, u_rl, u_rr = NOMINAL.wheels_from_twist(0.0, 1.0, 0.0)
    assert u_rl > 0 and u_rr < 0


@given(geometries, twists)
def test_forward_undoes_inverse_on_the_twist_space(geometry, twist):
    kinematics = MecanumKinematics(geometry)
    back = kinematics.twist_from_wheels(*kinematics.wheels_from_twist(*twist))
    assert back == pytest.approx(twist, rel=1e-12, abs=1e-12)


@given(geometries, speeds, speeds, speeds, speeds)
def test_inverse_projects_wheel_speeds_onto_consistent_ones(geometry, u_fl, u_fr, u_rl, u_rr):
    # 4 wheels, 3 twist components: the inverse reaches only wheel speeds with
    # u_fl + u_fr = u_rl + u_rr, and forward kinematics ignores the inconsistent part.
    kinematics = MecanumKinematics(geometry)
    twist = kinematics.twist_from_wheels(u_fl, u_fr, u_rl, u_rr)
    consistent = kinematics.wheels_from_twist(*twist)
    assert consistent[0] + consistent[1] == pytest.approx(consistent[2] + consistent[3],
                                                          abs=1e-9)
    assert kinematics.twist_from_wheels(*consistent) == pytest.approx(twist, abs=1e-12)
    mismatch = (u_fl + u_fr - u_rl - u_rr) / 4.0
    assert consistent == pytest.approx((u_fl - mismatch, u_fr - mismatch,
                                        u_rl + mismatch, u_rr + mismatch), abs=1e-9)


def test_kinematics_work_element_wise_on_arrays():
    rng = np.random.default_rng(1)
    u = rng.normal(size=(4, 5))
    twist = NOMINAL.twist_from_wheels(*u)
    for column in range(5):
        assert np.array(twist)[:, column] == pytest.approx(
            NOMINAL.twist_from_wheels(*u[:, column].tolist()), abs=1e-15)


def test_tick_conversions():
    # N * T = 210 counts per wheel revolution
    assert NOMINAL.wheel_speed_from_ticks(210, 1.0) == pytest.approx(2 * math.pi)
    assert NOMINAL.wheel_speed_from_ticks(21, 0.02) == pytest.approx(2 * math.pi / 10 / 0.02)
    assert NOMINAL.wheel_speed_from_ticks(-105, 0.5) == pytest.approx(-2 * math.pi)
    assert NOMINAL.wheel_angle_from_ticks(420) == pytest.approx(4 * math.pi)
    assert NOMINAL.ticks_from_wheel_angle(math.pi) == pytest.approx(105.0)
    other = MecanumKinematics(RobotGeometry(encoder_cpr=38.0, gear_ratio=4.0))
    assert other.ticks_from_wheel_angle(2 * math.pi) == pytest.approx(152.0)


def test_rpm_conversions():
    # the velocity field is motor rad/min: u = rpm / (60 T) = rpm / 300 for T = 5
    assert NOMINAL.wheel_speed_from_rpm(300.0) == pytest.approx(1.0)
    assert NOMINAL.rpm_from_wheel_speed(-2.0) == pytest.approx(-600.0)
    assert MecanumKinematics(RobotGeometry(gear_ratio=2.0)).rpm_from_wheel_speed(1.0) == \
        pytest.approx(120.0)


@given(geometries, st.floats(-1e5, 1e5), st.floats(0.001, 1.0))
def test_conversions_are_mutual_inverses(geometry, value, dt):
    kinematics = MecanumKinematics(geometry)
    assert kinematics.ticks_from_wheel_angle(kinematics.wheel_angle_from_ticks(value)) == \
        pytest.approx(value, rel=1e-12, abs=1e-9)
    assert kinematics.wheel_speed_from_rpm(kinematics.rpm_from_wheel_speed(value)) == \
        pytest.approx(value, rel=1e-12, abs=1e-9)
    # the speed from ticks is the angle they stand for over dt
    assert kinematics.wheel_speed_from_ticks(value, dt) == \
        pytest.approx(kinematics.wheel_angle_from_ticks(value) / dt, rel=1e-12, abs=1e-9)


def test_geometry_defaults_are_nominal():
    geometry = RobotGeometry()
    assert geometry.as_dict() == {'wheel_radius': 0.07, 'wheel_position_x': 0.2,
                                  'wheel_position_y': 0.169, 'encoder_cpr': 42.0,
                                  'gear_ratio': 5.0}
    assert geometry.half_size_sum == pytest.approx(0.369)


@pytest.mark.parametrize('value', [0.0, -0.07, math.nan, math.inf, '0.07', True, None])
@pytest.mark.parametrize('name', ['wheel_radius', 'wheel_position_x', 'wheel_position_y',
                                  'encoder_cpr', 'gear_ratio'])
def test_geometry_rejects_bad_values_naming_the_field(name, value):
    with pytest.raises(ValueError, match=name):
        RobotGeometry(**{name: value})


def test_geometry_from_mapping_keeps_the_base_for_missing_keys():
    base = RobotGeometry(wheel_radius=0.08)
    geometry = RobotGeometry.from_mapping({'encoder_cpr': 38, 'unrelated': 'x'}, base=base)
    assert geometry == RobotGeometry(wheel_radius=0.08, encoder_cpr=38.0)
    with pytest.raises(ValueError, match='gear_ratio'):
        RobotGeometry.from_mapping({'gear_ratio': 'five'})
    with pytest.raises(ValueError, match='wheel_radius'):
        RobotGeometry.from_mapping({'wheel_radius': -1})


def test_with_half_size_sum_keeps_the_ratio_and_the_other_parameters():
    nominal = RobotGeometry()
    scaled = nominal.with_half_size_sum(0.35)
    assert scaled.half_size_sum == pytest.approx(0.35)
    assert scaled.wheel_position_x / scaled.wheel_position_y == pytest.approx(0.200 / 0.169)
    assert scaled.length_share == pytest.approx(0.200 / 0.369)
    assert (scaled.wheel_radius, scaled.encoder_cpr, scaled.gear_ratio) == (0.07, 42.0, 5.0)
