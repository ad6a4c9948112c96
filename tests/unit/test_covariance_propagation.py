"""PoseCovariance (and the pipeline's use of it) against an independent computation: numpy's
F P F^T + Q with the Jacobian and the step noise written here from the model's definition
(project1.core.odometry_noise's text, README Covariances), cross terms included, for random
steps forward, backward, sideways, turning and standing; each rule for x, y and heading and
both signs of motion; and what cutting one path into steps in different ways does: nothing
to the heading variance, to a straight path without heading noise or to a turn in place,
and, for a straight path with heading noise, exactly the discrete sum of the heading errors
swung into position, which converges to the continuous D^3/3 as the steps get finer."""

import math

import numpy as np
import pytest

from project1.core.config import OdometryNodeConfig
from project1.core.kinematics import WHEELS
from project1.core.odometry_noise import TWIST_VARIANCE_FLOOR, OdometryNoise, PoseCovariance
from project1.core.pipeline import OdometryPipeline

# Five different rates, so that a term standing in for another shows.
NOISE = OdometryNoise(along_variance_per_metre=4e-4, across_variance_per_metre=2e-4,
                      heading_variance_per_metre=1e-3, heading_variance_per_radian=8e-4,
                      position_variance_per_radian=5e-5)
TERMS = OdometryNoise.keys()
TOLERANCE = dict(rtol=1e-12, atol=1e-12)


def jacobian(dx, dy):
    """d(new pose)/d(old pose) of a step that moves by (dx, dy) in odom: a heading error e
    rotates the displacement by e, moving its end by e (-dy, dx)."""
    return np.array([[1.0, 0.0, -dy], [0.0, 1.0, dx], [0.0, 0.0, 1.0]])


def rates(noise):
    return [getattr(noise, term) for term in TERMS]


def step_variances(noise, distance, turn):
    along_m, across_m, heading_m, heading_r, position_r = rates(noise)
    return (along_m * distance + position_r * turn, across_m * distance + position_r * turn,
            heading_m * distance + heading_r * turn)


def rotated(direction, along, across):
    """The 2x2 covariance of variances along and across a direction (x, y)."""
    length = math.hypot(*direction)
    if length == 0.0:
        return np.diag([along, across])
    c, s = direction[0] / length, direction[1] / length
    rotation = np.array([[c, -s], [s, c]])
    return rotation.dot(np.diag([along, across])).dot(rotation.T)


def step_noise(noise, dx, dy, dtheta):
    along, across, heading = step_variances(noise, math.hypot(dx, dy), abs(dtheta))
    q = np.zeros((3, 3))
    q[:2, :2] = rotated((dx, dy), along, across)
    q[2, 2] = heading
    return q


def propagate(noise, p, dx, dy, dtheta):
    f = jacobian(dx, dy)
    return f.dot(p).dot(f.T) + step_noise(noise, dx, dy, dtheta)


def twist_covariance(noise, dx, dy, dtheta, vx, vy, dt):
    """(xx, xy, yy, yaw yaw) of the body twist: the step's variances in the direction of the
    body velocity, over dt^2, at least the floor on the diagonal."""
    along, across, heading = step_variances(noise, math.hypot(dx, dy), abs(dtheta))
    q = rotated((vx, vy), along, across) / dt ** 2
    floor = TWIST_VARIANCE_FLOOR
    return q[0, 0] + floor, q[0, 1], q[1, 1] + floor, heading / dt ** 2 + floor


def matrix(snapshot):
    xx, xy, xt, yy, yt, tt = snapshot[:6]
    return np.array([[xx, xy, xt], [xy, yy, yt], [xt, yt, tt]])


def covariance_at(p, noise=NOISE):
    """A PoseCovariance holding the full matrix p (cross terms too)."""
    covariance = PoseCovariance(noise, (p[0, 0], p[1, 1], p[2, 2]))
    covariance.xy, covariance.xt, covariance.yt = p[0, 1], p[0, 2], p[1, 2]
    return covariance


def random_covariance(rng):
    a = rng.normal(scale=0.05, size=(3, 3))
    return a.dot(a.T) + np.diag([1e-4, 2e-4, 3e-4])


KINDS = ['forward', 'backward', 'left', 'right', 'turn left', 'turn right', 'arc', 'standing',
         'general']


def random_twist(rng, kind):
    speed, rate = rng.uniform(0.05, 1.5), rng.uniform(0.1, 3.0)
    return {'forward': (speed, 0.0, 0.0), 'backward': (-speed, 0.0, 0.0),
            'left': (0.0, speed, 0.0), 'right': (0.0, -speed, 0.0),
            'turn left': (0.0, 0.0, rate), 'turn right': (0.0, 0.0, -rate),
            'arc': (speed, 0.0, rng.choice([-1.0, 1.0]) * rate), 'standing': (0.0, 0.0, 0.0),
            'general': (rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5),
                        rng.uniform(-3.0, 3.0))}[kind]


def euler_displacement(theta, vx, vy, omega, dt):
    """The odom displacement of an Euler step (docs/robot_and_data.md, Integration)."""
    return ((vx * math.cos(theta) - vy * math.sin(theta)) * dt,
            (vx * math.sin(theta) + vy * math.cos(theta)) * dt, omega * dt)


def test_the_jacobian_is_that_of_the_euler_step():
    # central differences of the documented Euler equation in the start pose
    rng = np.random.RandomState(3)
    for _ in range(20):
        pose, (vx, vy, omega), dt = rng.uniform(-3, 3, 3), rng.uniform(-1, 1, 3), 0.05

        def end(p):
            d = euler_displacement(p[2], vx, vy, omega, dt)
            return np.array([p[0] + d[0], p[1] + d[1], p[2] + d[2]])
        h = 1e-6
        numeric = np.column_stack([(end(pose + h * e) - end(pose - h * e)) / (2 * h)
                                   for e in np.eye(3)])
        dx, dy, _ = euler_displacement(pose[2], vx, vy, omega, dt)
        assert np.allclose(numeric, jacobian(dx, dy), atol=1e-8)


@pytest.mark.parametrize('kind', KINDS)
def test_random_steps_match_f_p_ft_plus_q(kind):
    rng = np.random.RandomState(KINDS.index(kind))
    for _ in range(40):
        p = random_covariance(rng)
        covariance = covariance_at(p)
        theta = rng.uniform(-math.pi, math.pi)
        vx, vy, omega = random_twist(rng, kind)
        dt = rng.uniform(0.005, 0.2)
        dx, dy, dtheta = euler_displacement(theta, vx, vy, omega, dt)
        covariance.step(dx, dy, dtheta, vx, vy, dt)
        snapshot = covariance.snapshot()
        assert np.allclose(matrix(snapshot), propagate(NOISE, p, dx, dy, dtheta), **TOLERANCE)
        assert np.allclose(snapshot[6:], twist_covariance(NOISE, dx, dy, dtheta, vx, vy, dt),
                           **TOLERANCE)


def test_a_long_random_drive_matches_step_by_step():
    rng = np.random.RandomState(11)
    p = np.diag([1e-4, 2e-4, 3e-4])
    covariance = PoseCovariance(NOISE, (1e-4, 2e-4, 3e-4))
    theta = 0.3
    for _ in range(200):
        vx, vy, omega = random_twist(rng, KINDS[rng.randint(len(KINDS))])
        dt = rng.uniform(0.01, 0.05)
        dx, dy, dtheta = euler_displacement(theta, vx, vy, omega, dt)
        theta += dtheta
        covariance.step(dx, dy, dtheta, vx, vy, dt)
        p = propagate(NOISE, p, dx, dy, dtheta)
        assert np.allclose(matrix(covariance.snapshot()), p, **TOLERANCE)
    assert np.all(np.linalg.eigvalsh(p) > 0)


def one_term(term, value=1e-3):
    return OdometryNoise(**{t: (value if t == term else 0.0) for t in TERMS})


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['forward', 'backward'])
@pytest.mark.parametrize('axis', ['x', 'y'])
def test_a_heading_error_swings_the_motion_into_the_other_axis(axis, sign):
    # no step noise: only F P F^T; heading variance 0.01, a step of 0.5 m along +-x or +-y
    covariance = PoseCovariance(OdometryNoise(0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.01))
    dx, dy = (sign * 0.5, 0.0) if axis == 'x' else (0.0, sign * 0.5)
    covariance.step(dx, dy, 0.0, dx / 0.1, dy / 0.1, 0.1)
    xx, xy, xt, yy, yt, tt = covariance.snapshot()[:6]
    # x, y moved by the heading error e: (-dy e, dx e)
    assert (xx, yy, tt) == pytest.approx((dy * dy * 0.01, dx * dx * 0.01, 0.01), abs=1e-15)
    assert (xt, yt) == pytest.approx((-dy * 0.01, dx * 0.01), abs=1e-15)
    assert xy == 0.0


@pytest.mark.parametrize('dx, dy', [(0.3, 0.4), (-0.3, 0.4), (-0.3, -0.4), (0.3, -0.4)],
                         ids=['q1', 'q2', 'q3', 'q4'])
def test_the_cross_terms_of_a_diagonal_step_in_each_quadrant(dx, dy):
    covariance = PoseCovariance(OdometryNoise(0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.01))
    covariance.step(dx, dy, 0.0, 1.0, 0.0, 0.5)
    xx, xy, xt, yy, yt, tt = covariance.snapshot()[:6]
    # the heading error moves the end by e (-dy, dx): x and y errors of opposite sign
    # when dx dy > 0
    assert xy == pytest.approx(-dx * dy * 0.01, abs=1e-15)
    assert (xx, yy, xt, yt) == pytest.approx((dy * dy * 0.01, dx * dx * 0.01, -dy * 0.01,
                                              dx * 0.01), abs=1e-15)
    # the along/across step noise: along the step's direction in odom, whatever its sign
    along = PoseCovariance(one_term('along_variance_per_metre'))
    along.step(dx, dy, 0.0, 1.0, 0.0, 0.5)
    c, s = dx / 0.5, dy / 0.5
    assert matrix(along.snapshot())[:2, :2] == pytest.approx(
        1e-3 * 0.5 * np.array([[c * c, c * s], [c * s, s * s]]), abs=1e-15)
    across = PoseCovariance(one_term('across_variance_per_metre'))
    across.step(dx, dy, 0.0, 1.0, 0.0, 0.5)
    assert matrix(across.snapshot())[:2, :2] == pytest.approx(
        1e-3 * 0.5 * np.array([[s * s, -c * s], [-c * s, c * c]]), abs=1e-15)


@pytest.mark.parametrize('dtheta', [0.25, -0.25], ids=['left', 'right'])
@pytest.mark.parametrize('term', TERMS)
def test_each_term_adds_to_its_variance_for_either_turn(term, dtheta):
    # a step of 0.2 m along x turning by +-0.25 rad: each term alone, its variance only
    covariance = PoseCovariance(one_term(term))
    covariance.step(0.2, 0.0, dtheta, 2.0, 0.0, 0.1)
    xx, xy, xt, yy, yt, tt = covariance.snapshot()[:6]
    expected = {'along_variance_per_metre': (0.2e-3, 0.0, 0.0),
                'across_variance_per_metre': (0.0, 0.2e-3, 0.0),
                'heading_variance_per_metre': (0.0, 0.0, 0.2e-3),
                'heading_variance_per_radian': (0.0, 0.0, 0.25e-3),
                'position_variance_per_radian': (0.25e-3, 0.25e-3, 0.0)}[term]
    assert (xx, yy, tt) == pytest.approx(expected, abs=1e-15)
    assert (xy, xt, yt) == (0.0, 0.0, 0.0)
    # the twist: the same over dt^2, along vx, plus the floor
    txx, txy, tyy, ttt = covariance.snapshot()[6:]
    floor = TWIST_VARIANCE_FLOOR
    assert (txx, txy, tyy, ttt) == pytest.approx(
        (expected[0] / 0.01 + floor, 0.0, expected[1] / 0.01 + floor,
         expected[2] / 0.01 + floor), abs=1e-13)


def test_a_standing_robot_keeps_its_covariance_and_claims_the_floor():
    rng = np.random.RandomState(5)
    p = random_covariance(rng)
    covariance = covariance_at(p)
    covariance.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.02)
    snapshot = covariance.snapshot()
    assert np.allclose(matrix(snapshot), p, rtol=0.0, atol=1e-18)
    floor = TWIST_VARIANCE_FLOOR
    assert snapshot[6:] == (floor, 0.0, floor, floor)


def straight_path(noise, pieces, heading=0.0, initial=(0.0, 0.0, 0.0)):
    """Covariance after a straight path cut into ``pieces`` (metres, signed: < 0 drives
    backwards) along ``heading``."""
    covariance = PoseCovariance(noise, initial)
    c, s = math.cos(heading), math.sin(heading)
    for piece in pieces:
        covariance.step(piece * c, piece * s, 0.0, piece / 0.02, 0.0, 0.02)
    return matrix(covariance.snapshot())


CUTS = [[1.2], [0.6, 0.6], [0.1] * 12, [0.05, 0.7, 0.25, 0.2], [0.3, 0.01, 0.89]]


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['forward', 'backward'])
@pytest.mark.parametrize('heading', [0.0, 0.7, 2.0, -2.5])
def test_without_heading_noise_a_straight_path_does_not_depend_on_its_cut(heading, sign):
    noise = OdometryNoise(4e-4, 2e-4, 0.0, 8e-4, 5e-5)
    results = [straight_path(noise, [sign * piece for piece in cut], heading) for cut in CUTS]
    expected = np.zeros((3, 3))
    expected[:2, :2] = rotated((math.cos(heading), math.sin(heading)), 4e-4 * 1.2, 2e-4 * 1.2)
    for result in results:
        assert np.allclose(result, expected, rtol=1e-12, atol=1e-17)


@pytest.mark.parametrize('turns', [[1.5], [0.5, 0.5, 0.5], [0.1, 1.2, 0.2], [-0.75, -0.75],
                                   [1.0, -0.5]])
def test_a_turn_in_place_adds_the_angle_turned_however_cut(turns):
    rng = np.random.RandomState(8)
    p = random_covariance(rng)
    covariance = covariance_at(p)
    for turn in turns:
        covariance.step(0.0, 0.0, turn, 0.0, 0.0, 0.05)
    turned = sum(abs(turn) for turn in turns)  # turning back adds too: 1.0 - 0.5 is 1.5 rad
    expected = p + np.diag([5e-5 * turned, 5e-5 * turned, 8e-4 * turned])
    assert np.allclose(matrix(covariance.snapshot()), expected, **TOLERANCE)


@pytest.mark.parametrize('cut', CUTS)
def test_the_heading_variance_of_a_path_is_its_length_and_turn_however_cut(cut):
    covariance = PoseCovariance(NOISE, (0.0, 0.0, 2e-4))
    theta = 0.4
    for piece in cut:
        covariance.step(piece * math.cos(theta), piece * math.sin(theta), -0.1, piece, 0.0, 1.0)
        theta -= 0.1
    assert covariance.snapshot()[5] == pytest.approx(2e-4 + 1e-3 * 1.2 + 8e-4 * 0.1 * len(cut),
                                                     rel=1e-12)


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['forward', 'backward'])
@pytest.mark.parametrize('n', [1, 2, 3, 10, 50])
def test_a_straight_path_with_heading_noise_is_the_discrete_sum_of_its_steps(n, sign):
    # The model adds a step's heading error at its end: it swings the later steps only.
    # n equal steps of d = D/n along x: the heading error before step k has variance
    # tt0 + qhd k d, so the y variance is qc D + d^2 sum_{j,k} (tt0 + qhd d min(j, k))
    # = qc D + tt0 D^2 + qhd D^3 (n - 1)(2n - 1) / (6 n^2): the cut matters, and a finer
    # one converges to the continuous qc D + tt0 D^2 + qhd D^3 / 3.
    length, tt0 = 2.0, 3e-4
    qa, qc, qhd = 4e-4, 2e-4, 1e-3
    noise = OdometryNoise(qa, qc, qhd, 0.0, 0.0)
    result = straight_path(noise, [sign * length / n] * n, initial=(0.0, 0.0, tt0))
    yy = qc * length + tt0 * length ** 2 + qhd * length ** 3 * (n - 1) * (2 * n - 1) / (6 * n * n)
    yt = sign * (tt0 * length + qhd * length ** 2 * (n - 1) / (2 * n))
    expected = np.array([[qa * length, 0.0, 0.0], [0.0, yy, yt],
                         [0.0, yt, tt0 + qhd * length]])
    assert np.allclose(result, expected, rtol=1e-12, atol=1e-18)


def test_finer_cuts_of_a_straight_path_converge_to_the_continuous_limit():
    noise = OdometryNoise(0.0, 0.0, 1e-3, 0.0, 0.0)
    limit = 1e-3 * 2.0 ** 3 / 3.0
    gaps = [limit - straight_path(noise, [2.0 / n] * n)[1, 1] for n in (1, 10, 100, 1000)]
    assert all(a > b > 0.0 for a, b in zip(gaps, gaps[1:]))
    assert gaps[-1] / limit == pytest.approx(1.5 / 1000, rel=1e-3)  # 3/(2n) to first order


# --- through the pipeline ---------------------------------------------------------------

S = 1000000000
T0 = 1649348542 * S
# (ns since T0, tick deltas since the previous reading): forward, backward, sideways both
# ways, turning both ways, an arc, standing, mixed
DRIVE = [(20000000, (10, 10, 10, 10)), (20000000, (-8, -8, -8, -8)),
         (21000000, (-6, 6, 6, -6)), (19000000, (7, -7, -7, 7)),
         (20000000, (-5, 5, -5, 5)), (20000000, (4, -4, 4, -4)),
         (20500000, (9, 13, 9, 13)), (20000000, (0, 0, 0, 0)), (20000000, (3, -2, 11, 5))]


def as_seconds(stamp):
    # as the odometry sees a stamp: genpy's to_sec (float secs + nsecs / 1e9)
    return float(stamp // S) + float(stamp % S) / 1e9


def test_the_pipelines_outputs_carry_the_propagation_of_their_own_steps():
    initial = (1e-4, 2e-4, 3e-4)
    pipeline = OdometryPipeline(OdometryNodeConfig(noise=NOISE,
                                                   initial_pose_covariance=initial))
    stamp, ticks = T0, [1000.0, 2000.0, 3000.0, 4000.0]
    outputs = [pipeline.wheel_states(stamp, list(WHEELS), list(ticks), [])]
    for _ in range(3):
        for delay, delta in DRIVE:
            stamp += delay
            ticks = [t + d for t, d in zip(ticks, delta)]
            outputs.append(pipeline.wheel_states(stamp, list(WHEELS), list(ticks), []))
    p = np.diag(initial)
    assert np.allclose(matrix(outputs[0].covariance), p, rtol=0.0, atol=0.0)
    for before, after in zip(outputs, outputs[1:]):
        dx, dy, dtheta = after.x - before.x, after.y - before.y, after.theta - before.theta
        dt = as_seconds(after.stamp) - as_seconds(before.stamp)
        p = propagate(NOISE, p, dx, dy, dtheta)
        assert np.allclose(matrix(after.covariance), p, **TOLERANCE)
        assert np.allclose(after.covariance[6:], twist_covariance(
            NOISE, dx, dy, dtheta, after.vx, after.vy, dt), **TOLERANCE)
    # the drive went every way: the covariance has all its cross terms
    assert min(abs(p[0, 1]), abs(p[0, 2]), abs(p[1, 2])) > 1e-7
