"""project1.core.integration against the analytic pose of constant-twist motion."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from project1.core.integration import (
    STEPS,
    IntegrationMethod,
    euler_step,
    exact_step,
    runge_kutta_step,
    wrap_angle,
)

START = (0.3, -0.2, 0.7)
DURATION = 2.0

MOTIONS = {
    'straight': (0.4, 0.0, 0.0),
    'straight diagonal': (0.3, -0.2, 0.0),
    'pure rotation': (0.0, 0.0, 1.3),
    'arc': (0.5, 0.0, 0.8),
    'arc with lateral velocity': (0.3, 0.25, -1.1),
    'tight arc': (0.1, -0.3, 3.0),
}
MOVING_ARCS = ('arc', 'arc with lateral velocity', 'tight arc')


def analytic_pose(start, twist, t):
    """Integral of the world velocity R(theta0 + omega t) (vx, vy), written out directly.

    The integral of cos/sin over the turn is (sin/cos differences)/omega; the sum-to-product
    form 2 sin(omega t / 2) / omega keeps all digits for tiny omega too.
    """
    x0, y0, theta0 = start
    vx, vy, omega = twist
    chord = t if omega == 0.0 else 2.0 * math.sin(0.5 * omega * t) / omega
    mid = theta0 + 0.5 * omega * t
    c, s = math.cos(mid), math.sin(mid)
    return x0 + chord * (vx * c - vy * s), y0 + chord * (vx * s + vy * c), theta0 + omega * t


def integrate(step, twist, steps, start=START, duration=DURATION):
    pose = start
    for _ in range(steps):
        pose = step(*pose, *twist, duration / steps)
    return pose


def position_error(pose, reference):
    return math.hypot(pose[0] - reference[0], pose[1] - reference[1])


def test_analytic_reference_has_the_right_velocity():
    # Guards the reference itself: its numerical derivative is R(theta) (vx, vy).
    twist, t, h = MOTIONS['arc with lateral velocity'], 0.9, 1e-6
    ahead, behind = analytic_pose(START, twist, t + h), analytic_pose(START, twist, t - h)
    theta = START[2] + twist[2] * t
    vx, vy = twist[0], twist[1]
    assert ((ahead[0] - behind[0]) / (2 * h), (ahead[1] - behind[1]) / (2 * h)) == \
        pytest.approx((vx * math.cos(theta) - vy * math.sin(theta),
                       vx * math.sin(theta) + vy * math.cos(theta)), abs=1e-8)


@pytest.mark.parametrize('steps', [1, 2, 7, 100, 1000])
@pytest.mark.parametrize('motion', sorted(MOTIONS))
def test_exact_step_is_exact_for_any_dt(motion, steps):
    twist = MOTIONS[motion]
    expected = analytic_pose(START, twist, DURATION)
    assert integrate(exact_step, twist, steps) == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize('omega', [1e-9, 1e-6, 4e-4, -9e-4, 1.1e-3, 2e-3])
def test_exact_step_near_zero_rotation(omega):
    # |omega dt| around the series/closed-form switch (1e-3) with dt = 1 s
    twist = (0.5, -0.4, omega)
    assert exact_step(*START, *twist, 1.0) == \
        pytest.approx(analytic_pose(START, twist, 1.0), abs=1e-12)


@pytest.mark.parametrize('step', [euler_step, runge_kutta_step])
@pytest.mark.parametrize('motion', ['straight', 'straight diagonal', 'pure rotation'])
def test_every_method_is_exact_without_curvature(step, motion):
    # Translation without rotation, or rotation in place: nothing for the order to lose.
    twist = MOTIONS[motion]
    assert integrate(step, twist, 3) == \
        pytest.approx(analytic_pose(START, twist, DURATION), abs=1e-12)


@pytest.mark.parametrize('step, order', [(euler_step, 1), (runge_kutta_step, 2)])
@pytest.mark.parametrize('motion', MOVING_ARCS)
def test_approximate_methods_converge_at_their_order(step, order, motion):
    twist = MOTIONS[motion]
    expected = analytic_pose(START, twist, DURATION)
    errors = [position_error(integrate(step, twist, steps), expected)
              for steps in (200, 400, 800)]
    for coarse, fine in zip(errors, errors[1:]):
        # halving dt divides the global error by 2**order
        assert coarse / fine == pytest.approx(2 ** order, rel=0.05)
    # the heading is integrated exactly by all methods (omega is constant)
    assert integrate(step, twist, 200)[2] == pytest.approx(expected[2], abs=1e-12)


def test_runge_kutta_beats_euler_on_arcs():
    for motion in MOVING_ARCS:
        twist = MOTIONS[motion]
        expected = analytic_pose(START, twist, DURATION)
        euler = position_error(integrate(euler_step, twist, 50), expected)
        rk = position_error(integrate(runge_kutta_step, twist, 50), expected)
        assert rk < euler / 10


def test_steps_table_maps_each_method():
    assert STEPS == {IntegrationMethod.EULER: euler_step, IntegrationMethod.RK: runge_kutta_step,
                     IntegrationMethod.EXACT: exact_step}


poses = st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10))
twists = st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-5, 5))
dts = st.floats(0.0, 0.5)


@given(poses, twists, dts)
def test_exact_steps_compose(pose, twist, dt):
    halves = exact_step(*exact_step(*pose, *twist, dt / 2), *twist, dt / 2)
    assert halves == pytest.approx(exact_step(*pose, *twist, dt), abs=1e-9)


@given(poses, twists, dts)
def test_exact_step_backwards_returns_to_the_start(pose, twist, dt):
    assert exact_step(*exact_step(*pose, *twist, dt), *twist, -dt) == \
        pytest.approx(pose, abs=1e-9)


@given(poses, st.floats(-2, 2), st.floats(-2, 2), dts)
def test_without_rotation_all_methods_agree(pose, vx, vy, dt):
    euler = euler_step(*pose, vx, vy, 0.0, dt)
    assert runge_kutta_step(*pose, vx, vy, 0.0, dt) == pytest.approx(euler, abs=1e-12)
    assert exact_step(*pose, vx, vy, 0.0, dt) == pytest.approx(euler, abs=1e-12)


@given(poses, twists, dts)
def test_step_length_is_preserved_by_every_method(pose, twist, dt):
    # Euler and RK move by |v| dt along a chord direction; the exact arc is shorter.
    vx, vy, omega = twist
    length = math.hypot(vx, vy) * dt
    for method, step in STEPS.items():
        moved = position_error(step(*pose, *twist, dt), pose)
        if method is IntegrationMethod.EXACT:
            assert moved <= length + 1e-12
        else:
            assert moved == pytest.approx(length, abs=1e-12)
        assert step(*pose, *twist, dt)[2] == pytest.approx(pose[2] + omega * dt, abs=1e-12)


@given(st.floats(-100, 100))
def test_wrap_angle_range_and_equivalence(angle):
    wrapped = wrap_angle(angle)
    assert -math.pi <= wrapped < math.pi
    assert math.cos(wrapped) == pytest.approx(math.cos(angle), abs=1e-9)
    assert math.sin(wrapped) == pytest.approx(math.sin(angle), abs=1e-9)


@pytest.mark.parametrize('value, method', [
    (0, IntegrationMethod.EULER), (1, IntegrationMethod.RK), (2, IntegrationMethod.EXACT),
    ('euler', IntegrationMethod.EULER), (' RK ', IntegrationMethod.RK),
    ('Exact', IntegrationMethod.EXACT), ('2', IntegrationMethod.EXACT)])
def test_method_parse(value, method):
    assert IntegrationMethod.parse(value) is method


@pytest.mark.parametrize('value', [3, -1, 'midpoint', '7'])
def test_method_parse_rejects_unknown(value):
    with pytest.raises(ValueError, match='unknown integration method'):
        IntegrationMethod.parse(value)
