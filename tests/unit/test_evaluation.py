"""project1.evaluation.metrics: vectorised odometry against WheelOdometry, and the errors against
ground truth on cases whose errors are known in closed form."""

import math
from dataclasses import replace

import numpy as np
import pytest

from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import STEPS, IntegrationMethod, integrate_twists
from project1.core.kinematics import WHEELS, MecanumKinematics, RobotGeometry
from project1.core.odometry import Event, WheelOdometry
from project1.evaluation.metrics import (
    HELD_POSE,
    OUTSIDE_SPAN,
    REPEATED_STAMP,
    EvaluationError,
    GroundTruthSamples,
    Trajectory,
    WheelSteps,
    evaluate,
    ground_truth_samples,
    increasing_stamps,
    odometry_trajectory,
    travelled_distance,
)
from project1.sim.simulator import SimulationConfig, simulate

GEOMETRY = RobotGeometry(wheel_radius=0.0674, wheel_position_x=0.195, wheel_position_y=0.165,
                         encoder_cpr=37.5)
EXTRINSICS = GroundTruthExtrinsics(marker_x=0.04, marker_y=-0.015, yaw_offset=-0.05,
                                   time_offset=0.03)


@pytest.fixture(scope='module')
def recording():
    return simulate(SimulationConfig(geometry=GEOMETRY, extrinsics=EXTRINSICS,
                                     trajectory='freestyle', duration=30.0, seed=11))


def samples_of(recording):
    return ground_truth_samples(_Poses(recording.gt_stamps, recording.gt_position[:, 0],
                                       recording.gt_position[:, 1], recording.gt_yaw))


class _Poses:
    """The fields of a bag_io.PoseSeries that ground_truth_samples reads."""

    def __init__(self, stamps, x, y, yaw, frame_id='world'):
        self.stamps, self.x, self.y, self.yaw, self.frame_id = stamps, x, y, yaw, frame_id


# --- vectorised odometry ------------------------------------------------------------------

@pytest.mark.parametrize('method', list(IntegrationMethod))
def test_integrate_twists_is_the_step_function_applied_in_turn(method):
    rng = np.random.default_rng(3)
    vx, vy, omega = rng.normal(0.0, 1.0, (3, 300))
    omega[::4] *= 1e-6  # both branches of the exact step's series switch
    dt = rng.uniform(0.01, 0.05, 300)
    x, y, theta = integrate_twists(method, (0.4, -1.2, 2.9), vx, vy, omega, dt)
    pose = (0.4, -1.2, 2.9)
    for k in range(300):
        pose = STEPS[method](*pose, vx[k], vy[k], omega[k], dt[k])
        assert (x[k + 1], y[k + 1], theta[k + 1]) == pytest.approx(pose, abs=1e-12)


@pytest.mark.parametrize('method', list(IntegrationMethod))
def test_odometry_trajectory_matches_wheel_odometry(recording, method):
    stamps = recording.wheel_stamps.copy()
    ticks = recording.wheel_position.copy()
    stamps[200:] += 2.0            # a gap over max_dt: WheelOdometry re-anchors
    ticks[400:, 1] += 5000.0       # an encoder jump: over max_wheel_speed, re-anchored
    odometry = WheelOdometry(MecanumKinematics(GEOMETRY), method=method)
    poses, events = [], set()
    for stamp, row, rpm in zip(stamps, ticks, recording.wheel_velocity):
        update = odometry.update(stamp, list(WHEELS), list(row), list(rpm))
        poses.append((update.x, update.y, update.theta))
        events.add(update.event)
    assert {Event.FIRST, Event.GAP, Event.WHEEL_SPEED_LIMIT} <= events
    trajectory = odometry_trajectory(stamps, ticks, GEOMETRY, method)
    np.testing.assert_allclose(np.stack([trajectory.x, trajectory.y, trajectory.theta], 1),
                               np.array(poses), atol=1e-9)


def test_odometry_trajectory_refuses_unordered_stamps():
    with pytest.raises(EvaluationError, match='strictly increasing'):
        odometry_trajectory([0.0, 0.02, 0.02], np.zeros((3, 4)), GEOMETRY)


def test_increasing_stamps_keeps_each_message_later_than_all_before():
    stamps = np.array([1.0, 2.0, 1.5, 2.0, 3.0, 2.5, 4.0])
    assert increasing_stamps(stamps).tolist() == [True, True, False, False, True, False, True]


# --- ground-truth samples -----------------------------------------------------------------

def test_held_poses_repeated_stamps_and_order():
    stamps = np.array([0.0, 0.1, 0.2, 0.3, 0.25, 0.25, 0.4])
    x = np.array([0.0, 1.0, 1.0, 1.0, 2.0, 3.0, 4.0])   # 0.2 and 0.3 repeat 0.1's pose
    y = np.zeros(7)
    yaw = np.array([3.1, -3.1, -3.1, -3.1, -3.0, -2.9, -2.8])  # wraps through pi
    samples = ground_truth_samples(_Poses(stamps, x, y, yaw))
    assert samples.excluded == {HELD_POSE: 2, REPEATED_STAMP: 1}
    assert samples.stamps.tolist() == [0.0, 0.1, 0.25, 0.4]
    assert samples.x.tolist() == [0.0, 1.0, 2.0, 4.0]
    assert samples.yaw == pytest.approx([3.1, 2 * math.pi - 3.1, 2 * math.pi - 3.0,
                                         2 * math.pi - 2.8])


def test_travelled_distance_does_not_add_up_noise():
    stamps = np.arange(0.0, 10.0, 0.005)
    rng = np.random.default_rng(0)
    x = 0.1 * stamps + rng.normal(0.0, 0.001, len(stamps))  # 1 m in 10 s, 1 mm noise
    assert travelled_distance(stamps, x, np.zeros(len(stamps))) == pytest.approx(1.0, abs=0.02)


# --- errors -------------------------------------------------------------------------------

def straight_case(scale=1.0, extrinsics=GroundTruthExtrinsics(), rest=1.0):
    """Odometry driving x at 0.5 m/s after ``rest`` s at rest (lengths times ``scale``), and
    ground truth of the true motion seen through ``extrinsics``, starting at (2, 1, 0.3)."""
    stamps = np.arange(0.0, 11.0, 0.02)
    along = 0.5 * np.clip(stamps - rest, 0.0, None)
    trajectory = Trajectory(stamps, scale * along, np.zeros_like(along), np.zeros_like(along))
    gt_times = np.arange(0.0, 11.0, 0.006)
    base = (2.0 + math.cos(0.3) * 0.5 * np.clip(gt_times - rest, 0, None),
            1.0 + math.sin(0.3) * 0.5 * np.clip(gt_times - rest, 0, None),
            np.full(len(gt_times), 0.3))
    mx, my, myaw = extrinsics.marker_from_base(base)
    truth = GroundTruthSamples(gt_times + extrinsics.time_offset, np.asarray(mx),
                               np.asarray(my), np.asarray(myaw), 'world', {})
    return trajectory, truth, gt_times


def test_true_parameters_give_no_error():
    trajectory, truth, gt_times = straight_case(extrinsics=EXTRINSICS)
    result = evaluate(trajectory, truth, EXTRINSICS)
    assert result.max < 1e-9 and result.heading_rmse < 1e-12
    last = gt_times[gt_times <= trajectory.stamps[-1]][-1]
    assert result.distance == pytest.approx(0.5 * (last - 1.0), abs=1e-6)
    assert result.excluded == {OUTSIDE_SPAN: np.count_nonzero(truth.stamps - 0.03 > 11.0 - 0.02)}


def test_scale_error_grows_with_distance():
    trajectory, truth, gt_times = straight_case(scale=1.1)
    result = evaluate(trajectory, truth)
    expected = 0.1 * 0.5 * np.clip(gt_times[gt_times <= trajectory.stamps[-1]] - 1.0, 0, None)
    np.testing.assert_allclose(result.position_error, expected, atol=1e-9)
    assert result.rmse == pytest.approx(math.sqrt(np.mean(expected ** 2)))
    assert result.final == pytest.approx(expected[-1])
    assert result.max == pytest.approx(expected.max())
    assert result.median == pytest.approx(np.median(expected))
    assert result.final_per_metre == pytest.approx(expected[-1] / result.distance)


def test_a_wrong_time_offset_costs_speed_times_offset():
    offset = GroundTruthExtrinsics(time_offset=0.08)
    trajectory, truth, _ = straight_case(extrinsics=offset)
    result = evaluate(trajectory, truth)  # offset ignored: 0.5 m/s * 0.08 s while moving
    moving = (result.times > 1.2) & (result.times < 10.5)
    np.testing.assert_allclose(result.position_error[moving], 0.04, atol=1e-9)


def test_alignment_averages_the_initial_standstill():
    trajectory, truth, _ = straight_case(rest=3.0)
    rng = np.random.default_rng(5)
    noisy = GroundTruthSamples(truth.stamps, truth.x.copy(), truth.y.copy(),
                               truth.yaw + rng.normal(0.0, 0.01, len(truth.yaw)), 'world', {})
    result = evaluate(trajectory, noisy)
    window = noisy.stamps <= 1.0 + 1e-9  # ANCHOR_WINDOW after the first sample, at rest
    assert result.anchor_samples == np.count_nonzero(window)
    # the heading the whole run is aligned to is the window's mean yaw, not the first sample's
    expected = np.mean(noisy.yaw[window])
    heading = math.atan2(result.path_y[-1] - result.path_y[0],
                         result.path_x[-1] - result.path_x[0])
    assert heading == pytest.approx(expected, abs=1e-9)


def test_no_sample_in_the_odometry_span():
    trajectory, truth, _ = straight_case()
    late = GroundTruthSamples(truth.stamps + 100.0, truth.x, truth.y, truth.yaw, 'world', {})
    with pytest.raises(EvaluationError, match='no ground-truth sample lies inside'):
        evaluate(trajectory, late)


def test_simulated_run_with_its_true_parameters(recording):
    truth = samples_of(recording)
    for method in IntegrationMethod:
        result = evaluate(odometry_trajectory(recording.wheel_stamps, recording.wheel_position,
                                              GEOMETRY, method), truth, EXTRINSICS)
        # 1 mm marker noise and tick quantisation only
        assert result.rmse < 0.004 and result.heading_rmse < 0.008
    nominal = evaluate(odometry_trajectory(recording.wheel_stamps, recording.wheel_position,
                                           RobotGeometry()), truth)
    assert nominal.rmse > 5 * result.rmse


def test_prepared_wheel_steps_give_the_same_trajectory_for_another_radius_and_size():
    rng = np.random.default_rng(3)
    stamps = np.cumsum(rng.uniform(0.017, 0.041, 300))
    ticks = np.cumsum(rng.integers(-3, 9, (300, 4)), axis=0).astype(float)
    nominal = RobotGeometry()
    other = replace(nominal, wheel_radius=0.0674).with_half_size_sum(0.361)
    steps = WheelSteps(stamps, ticks, nominal)
    for method in IntegrationMethod:
        expected = odometry_trajectory(stamps, ticks, other, method)
        got = steps.trajectory(other, method)
        for name in ('x', 'y', 'theta'):
            np.testing.assert_array_equal(getattr(got, name), getattr(expected, name))
    with pytest.raises(ValueError, match='N, T'):
        steps.trajectory(replace(nominal, encoder_cpr=37.5))


def test_samples_where_keeps_the_chosen_poses_whole_and_what_was_left_out():
    samples = GroundTruthSamples(np.arange(5.0), np.arange(5.0) + 10, np.arange(5.0) + 20,
                                 np.arange(5.0) + 30, 'world', {HELD_POSE: 2})
    kept = samples.where(np.array([True, False, True, True, False]))
    assert kept.stamps.tolist() == [0.0, 2.0, 3.0]
    assert kept.x.tolist() == [10.0, 12.0, 13.0]
    assert kept.y.tolist() == [20.0, 22.0, 23.0]
    assert kept.yaw.tolist() == [30.0, 32.0, 33.0]
    assert (kept.frame_id, kept.excluded) == ('world', {HELD_POSE: 2})
    assert samples.stamps.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]  # a copy, not a view changed
