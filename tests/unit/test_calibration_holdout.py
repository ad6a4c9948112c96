"""project1_calibration.holdout: the 1-sigma between recordings covers how far the radius
moves from one recording to another, where the fit's own 1-sigma does not."""

from dataclasses import replace

import pytest
from test_calibration_batch import TRUE_EXTRINSICS, TRUE_GEOMETRY, course_data

from project1.sim.simulator import SimulationConfig, simulate
from project1_calibration.fit import calibrate, prepare_course
from project1_calibration.holdout import course_parts, recording_spread


def recording(geometry, seed):
    config = SimulationConfig(geometry=geometry, extrinsics=TRUE_EXTRINSICS,
                              trajectory='freestyle', seed=seed, duration=40.0)
    return prepare_course(course_data(simulate(config), 'freestyle-%d' % seed))


@pytest.fixture(scope='module')
def recordings():
    first = recording(TRUE_GEOMETRY, 1)
    same = recording(TRUE_GEOMETRY, 2)
    # the same robot on another day: its wheels 1 % larger (new tyres, another floor)
    other_day = recording(replace(TRUE_GEOMETRY, wheel_radius=1.01 * TRUE_GEOMETRY.wheel_radius),
                          2)
    return first, same, other_day


def test_parts_are_cut_where_the_robot_stands_still(recordings):
    first = recordings[0]
    parts = course_parts(first, 2)
    assert [p.name for p in parts] == ['freestyle-1 part 1/2', 'freestyle-1 part 2/2']
    assert parts[0].stamps[-1] == parts[1].stamps[0]
    cut = list(first.stamps).index(parts[0].stamps[-1])
    assert (first.ticks[cut + 1] == first.ticks[cut]).all()  # no wheel turns there


def test_the_recording_sigma_covers_another_days_radius_and_the_fits_does_not(recordings):
    first, _, other_day = recordings
    courses = [first, other_day]
    result = calibrate(courses)
    spread = recording_spread(courses, 2, result.estimated)
    assert (spread.calibrations, spread.bags) == (4, 2)
    sigma = spread.sigmas['wheel_radius']
    fit_sigma = result.estimates['wheel_radius'].sigma
    estimate = result.geometry.wheel_radius
    for course in courses:
        alone = calibrate([course]).geometry.wheel_radius
        assert abs(alone - estimate) < 2.0 * sigma
    moved = max(abs(calibrate([c]).geometry.wheel_radius - estimate) for c in courses)
    assert moved > 4.0 * fit_sigma
    # here the bags' own spread is the larger figure: the parts of a recording share its
    # radius, so leaving out one of them does not show it
    assert spread.bag_sigmas['wheel_radius'] > spread.part_sigmas['wheel_radius']
    assert sigma == spread.bag_sigmas['wheel_radius']


def test_recordings_of_the_same_robot_give_a_small_recording_sigma(recordings):
    first, same, _ = recordings
    result = calibrate([first, same])
    spread = recording_spread([first, same], 2, result.estimated)
    assert spread.sigmas['wheel_radius'] < 0.004 * TRUE_GEOMETRY.wheel_radius
    assert set(spread.sigmas) == set(result.estimated)
