"""The batch calibrator on simulated recordings with known true parameters (it must find r,
l+w and N within 0.3 %, the marker offset within 5 mm, the yaw offset within 0.005 rad, the
time offset within 5 ms), and on input that leaves parameters unidentifiable."""

import math
import re
import types
from dataclasses import replace

import numpy as np
import pytest

from project1.bags.course import CourseData, PoseSeries, WheelSeries
from project1.core.frames import GroundTruthExtrinsics
from project1.core.kinematics import RobotGeometry
from project1.sim.simulator import SimulationConfig, simulate
from project1_calibration import fit as fit_module
from project1_calibration.fit import (
    CALIBRATED,
    NOMINAL,
    CalibrationError,
    calibrate,
    comparison,
    estimate_encoder_cpr,
    prepare_course,
)

TRUE_GEOMETRY = RobotGeometry(wheel_radius=0.0674, wheel_position_x=0.195,
                              wheel_position_y=0.165, encoder_cpr=37.5)
TRUE_EXTRINSICS = GroundTruthExtrinsics(marker_x=0.03, marker_y=-0.012, yaw_offset=-0.04,
                                        time_offset=0.025)


def course_data(recording, name='sim'):
    """bag_io.CourseData of a simulated recording, as read_course_bag returns it."""
    return CourseData(name, WheelSeries(recording.wheel_stamps, recording.wheel_position,
                                        recording.wheel_velocity),
                      PoseSeries(recording.gt_stamps, recording.gt_position[:, 0],
                                 recording.gt_position[:, 1], recording.gt_position[:, 2],
                                 recording.gt_yaw, 'world'), {})


def simulated_course(trajectory, seed, noise=1.0, geometry=TRUE_GEOMETRY,
                     extrinsics=TRUE_EXTRINSICS, duration=60.0, unseen_yaw=(0.0, 0.0)):
    """A prepared Course; ``noise`` scales the simulator's marker, yaw and rpm noise."""
    base = SimulationConfig()
    config = SimulationConfig(geometry=geometry, extrinsics=extrinsics, trajectory=trajectory,
                              seed=seed, duration=duration, unseen_yaw_per_metre=unseen_yaw,
                              position_noise=noise * base.position_noise,
                              yaw_noise=noise * base.yaw_noise, rpm_noise=noise * base.rpm_noise)
    return prepare_course(course_data(simulate(config), '%s-%d' % (trajectory, seed)))


def assert_recovered(result, geometry=TRUE_GEOMETRY, extrinsics=TRUE_EXTRINSICS):
    got = result.estimates
    assert not any(e.held for name, e in got.items() if name != 'gear_ratio'), \
        {name: e.source for name, e in got.items() if e.held}
    assert got['encoder_cpr'].value == pytest.approx(geometry.encoder_cpr, rel=0.003)
    assert got['wheel_radius'].value == pytest.approx(geometry.wheel_radius, rel=0.003)
    assert got['half_size_sum'].value == pytest.approx(geometry.half_size_sum, rel=0.003)
    assert got['marker_x'].value == pytest.approx(extrinsics.marker_x, abs=0.005)
    assert got['marker_y'].value == pytest.approx(extrinsics.marker_y, abs=0.005)
    assert got['yaw_offset'].value == pytest.approx(extrinsics.yaw_offset, abs=0.005)
    assert got['time_offset'].value == pytest.approx(extrinsics.time_offset, abs=0.005)
    # l and w follow l+w by the nominal ratio
    share = RobotGeometry().wheel_position_x / RobotGeometry().half_size_sum
    assert result.geometry.wheel_position_x == pytest.approx(
        share * got['half_size_sum'].value, rel=1e-12)
    for name, estimate in got.items():
        assert math.isfinite(estimate.sigma) and estimate.sigma >= 0.0, name
    assert result.warnings == []


@pytest.mark.parametrize('seed, noise', [(0, 1.0), (1, 2.0), (2, 1.0)])
def test_course_like_pair_is_recovered(seed, noise):
    """A line bag and a rotate bag, like bag1 and bag2, fitted jointly."""
    result = calibrate([simulated_course('line', seed, noise),
                        simulated_course('rotate', seed, noise)])
    assert_recovered(result)
    table = comparison(result)
    for rows in table.values():
        # what is left is the estimates' and the ticks' error, growing with the noise
        assert rows[CALIBRATED][min(rows[CALIBRATED])].rmse < 0.002 + 0.003 * noise
        assert rows[NOMINAL][min(rows[NOMINAL])].rmse > 0.02


@pytest.mark.parametrize('seed', [0, 2])
def test_yaw_the_wheels_miss_does_not_bend_the_estimates(seed):
    """A robot that turns as it moves, unseen by its wheels (2.5 times what the course bags
    show), which a fit over whole bags bends r and l+w to follow (docs/benchmarks.md,
    History)."""
    unseen = (0.01, -0.04)
    result = calibrate([simulated_course('line', seed, unseen_yaw=unseen),
                        simulated_course('rotate', seed, duration=100.0, unseen_yaw=unseen)])
    assert_recovered(result)


def test_other_truth_and_free_motion_are_recovered():
    geometry = RobotGeometry(wheel_radius=0.072, wheel_position_x=0.21, wheel_position_y=0.17,
                             encoder_cpr=44.0)
    extrinsics = GroundTruthExtrinsics(marker_x=-0.08, marker_y=0.05, yaw_offset=0.12,
                                       time_offset=-0.06)
    courses = [simulated_course('freestyle', 4, geometry=geometry, extrinsics=extrinsics,
                                duration=100.0),
               simulated_course('rotate', 4, geometry=geometry, extrinsics=extrinsics)]
    assert_recovered(calibrate(courses), geometry, extrinsics)


def test_encoder_cpr_from_the_rpm_field_despite_its_lag():
    courses = [simulated_course(name, 5, noise=1.5) for name in ('line', 'rotate')]
    estimate, reason = estimate_encoder_cpr(courses)
    assert reason is None
    assert estimate.value == pytest.approx(TRUE_GEOMETRY.encoder_cpr, rel=0.003)
    lag = float(re.search(r'\((\d+) ms late\)', estimate.source).group(1))
    assert lag == pytest.approx(1000 * SimulationConfig().rpm_lag, abs=5)


def test_line_motion_holds_what_needs_rotation():
    result = calibrate([simulated_course('line', 3)])
    got = result.estimates
    turns = 'held: too little rotation (%.2f rad turned, need 1 rad)' % result.rotation
    assert result.rotation < 1.0
    assert got['half_size_sum'].held and got['marker_x'].held and got['marker_y'].held
    assert got['half_size_sum'].source == turns + ': l+w shows only in turns'
    assert got['marker_x'].source == got['marker_y'].source == \
        turns + ': the lever arm shows only in turns'
    assert result.geometry.half_size_sum == RobotGeometry().half_size_sum
    assert result.extrinsics.marker_x == 0.0
    # what translation determines is still estimated; the marker offset is not separable
    # here, so the tolerance is the lever arm's share of the position error
    assert got['wheel_radius'].value == pytest.approx(TRUE_GEOMETRY.wheel_radius, rel=0.005)
    assert got['yaw_offset'].value == pytest.approx(TRUE_EXTRINSICS.yaw_offset, abs=0.005)
    assert not got['time_offset'].held


def test_without_ground_truth_only_n_is_estimated():
    course = simulated_course('rotate', 6)
    course.ground_truth = None
    result = calibrate([course])
    assert result.estimated == ['encoder_cpr']
    assert result.estimates['encoder_cpr'].value == pytest.approx(37.5, rel=0.003)
    assert 'no bag has usable ground truth' in result.estimates['wheel_radius'].source
    assert result.geometry.wheel_radius == RobotGeometry().wheel_radius
    assert comparison(result) == {}


def test_without_rpm_field_n_is_held_and_r_stands_for_r_over_n():
    course = simulated_course('rotate', 7)
    course.rpm = np.full_like(course.rpm, np.nan)
    result = calibrate([course])
    cpr = result.estimates['encoder_cpr']
    assert cpr.held and 'no velocity (rad/min) field' in cpr.source
    radius = result.estimates['wheel_radius']
    assert 'r/N' in radius.source
    assert radius.value / RobotGeometry().encoder_cpr == pytest.approx(
        TRUE_GEOMETRY.wheel_radius / TRUE_GEOMETRY.encoder_cpr, rel=0.003)


def test_a_robot_at_rest_gives_a_clear_error():
    recording = simulate(SimulationConfig(trajectory='line', seed=8, duration=10.0))
    data = course_data(recording)
    data.wheels.position[:] = data.wheels.position[0]
    data.wheels.velocity[:] = 0.0
    truth = data.ground_truth  # the marker at rest, with its 1 mm noise
    rng = np.random.default_rng(8)
    for field in ('x', 'y'):
        values = getattr(truth, field)
        setattr(truth, field, values[0] + rng.normal(0.0, 0.001, len(values)))
    with pytest.raises(CalibrationError) as error:
        calibrate([prepare_course(data)])
    text = str(error.value)
    assert text.startswith('nothing could be estimated')
    assert 'too little wheel motion' in text and 'hardly moved' in text


def test_non_monotonic_stamps_are_left_out_and_named():
    data = course_data(simulate(SimulationConfig(geometry=TRUE_GEOMETRY,
                                                 extrinsics=TRUE_EXTRINSICS,
                                                 trajectory='rotate', seed=9)))
    stamps = data.wheels.stamps
    stamps[100], stamps[101] = stamps[101], stamps[100]  # two swapped messages
    stamps[500] = stamps[499]                            # a repeated stamp
    course = prepare_course(data)
    assert any('2 wheel message(s) left out' in note and 'non-monotonic' in note
               for note in course.notes), course.notes
    assert np.all(np.diff(course.stamps) > 0)
    result = calibrate([course])
    assert result.estimates['half_size_sum'].value == pytest.approx(
        TRUE_GEOMETRY.half_size_sum, rel=0.003)


def test_held_ground_truth_poses_are_left_out():
    recording = simulate(SimulationConfig(geometry=TRUE_GEOMETRY, extrinsics=TRUE_EXTRINSICS,
                                          trajectory='rotate', seed=10))
    data = course_data(recording)
    truth = data.ground_truth
    held = np.zeros(len(truth.stamps), bool)
    for start in range(1000, len(held) - 200, 1500):  # OptiTrack repeating its last pose
        held[start:start + 80] = True
    source = np.maximum.accumulate(np.where(held, 0, np.arange(len(held))))
    for field in ('x', 'y', 'z', 'yaw'):
        setattr(truth, field, getattr(truth, field)[source])
    course = prepare_course(data)
    assert any('%d ground-truth sample(s) left out: held poses' % held.sum() in note
               for note in course.notes), course.notes
    assert_recovered(calibrate([course, simulated_course('line', 10)]))


def test_hold_keeps_a_parameter_and_rejects_unknown_names():
    nominal = replace(RobotGeometry(), encoder_cpr=37.5)
    result = calibrate([simulated_course('rotate', 12)], nominal=nominal,
                       hold=('encoder_cpr', 'time_offset'))
    assert result.estimates['encoder_cpr'].held and result.geometry.encoder_cpr == 37.5
    assert result.estimates['time_offset'].held and result.extrinsics.time_offset == 0.0
    with pytest.raises(CalibrationError, match='cannot hold'):
        calibrate([simulated_course('rotate', 12)], hold=('wheel_base',))


@pytest.mark.parametrize('yaw_offset, bound', [(0.7, 0.5), (-0.7, -0.5)])
def test_an_estimate_that_ends_at_its_bound_is_warned_of_naming_the_bound(yaw_offset, bound):
    """A marker frame turned 0.7 rad from the body, beyond the fit's +-0.5 rad: the estimate
    stops at the bound it crossed, and the result says so."""
    extrinsics = replace(TRUE_EXTRINSICS, yaw_offset=yaw_offset)
    result = calibrate([simulated_course('rotate', 12, extrinsics=extrinsics, duration=30.0)])
    assert result.extrinsics.yaw_offset == pytest.approx(bound, abs=1e-5)
    assert result.warnings == ['yaw offset ended at its bound %g rad: the fit is not '
                               'trustworthy' % bound]


def test_each_fits_windows_are_counted_in_its_source():
    """Windows start every step from 0.5 s after the first wheel message while their middle
    is 0.5 s before the last: the extrinsics' of 2 s every 2 s, r's and l+w's of 16 s
    every 2 s (on a course that moves throughout)."""
    course = simulated_course('rotate', 12, duration=30.0)
    span = course.stamps[-1] - course.stamps[0] - 1.0
    local, scale = math.ceil((span - 1.0) / 2.0), math.ceil((span - 8.0) / 2.0)
    assert (local, scale) == (14, 11)
    got = calibrate([course]).estimates
    for name in ('marker_x', 'marker_y', 'yaw_offset', 'time_offset'):
        assert got[name].source == ('fit to the ground truth over %d windows of 2 s (no drift '
                                    'to absorb)' % local)
    for name in ('wheel_radius', 'half_size_sum'):
        assert got[name].source == ('fit to the ground truth over %d windows of 16 s every 2 s'
                                    ' (the yaw the wheels miss has no time to bend the path)'
                                    % scale)


def test_the_fit_time_iterations_and_evaluations_are_those_of_both_fits(monkeypatch):
    """What calibrate's summary line reports: the two fits' (extrinsics, then r and l+w)
    least-squares time, iterations and residual evaluations, summed."""
    ticks = iter(range(1000))
    monkeypatch.setattr(fit_module, 'time',
                        types.SimpleNamespace(monotonic=lambda: float(next(ticks))))
    iterations, evaluations = [], []
    least_squares, residuals = fit_module.least_squares, fit_module._TrajectoryFit.residuals

    def counted_least_squares(*args, **kwargs):
        solution = least_squares(*args, **kwargs)
        iterations.append(solution.nfev)
        return solution

    def counted_residuals(self, q):
        evaluations.append(q)
        return residuals(self, q)

    monkeypatch.setattr(fit_module, 'least_squares', counted_least_squares)
    monkeypatch.setattr(fit_module._TrajectoryFit, 'residuals', counted_residuals)
    result = calibrate([simulated_course('rotate', 12, duration=30.0)])
    assert len(iterations) == 2 and min(iterations) > 0
    assert result.fit_seconds == 2.0  # each fit: one tick of the clock
    assert result.fit_iterations == sum(iterations)
    assert result.fit_evaluations == len(evaluations) > sum(iterations)
