"""calibrate on bags in which the robot moves without a pause (at rest only at the ends): the
held-out checks cut bags at standstills, and these have none to cut at. The command reports
the estimates, skips the checks that cannot be made and says why, never a traceback."""

import math
import re
from dataclasses import replace

import numpy as np
import pytest
from conftest import run_main, split_progress
from test_calibration_batch import TRUE_EXTRINSICS, TRUE_GEOMETRY

from project1.bags.course import read_course_bag, write_course_bag
from project1.core.params_file import load_params_file
from project1.sim.simulator import REST_AT_ENDS, SimulationConfig, simulate
from project1_calibration.fit import calibrate, course_piece, prepare_course
from project1_calibration.holdout import CutError, course_parts, recording_spread, rest_cuts
from project1_calibration.noise import (
    DEFAULT_NOISE,
    CheckError,
    ellipse_consistency,
    estimate_noise,
)
from project1_calibration.tools.calibrate import calibrate_main

SEEDS = (1, 2, 3)
DURATIONS = (12.0, 24.0)
RAMP = 1.0  # s of the speed ramps at the ends
# at rest for REST_AT_ENDS at both ends, or already moving at the first wheel message
STARTS = {'at rest': REST_AT_ENDS, 'moving': -RAMP}


class ContinuousMotion:
    """A simulator profile: forward, sideways and turning at once all the time, the speeds
    varying slowly (two sinusoids each) but never all near zero, from ``start`` until
    REST_AT_ENDS before the end, with half-cosine ramps of RAMP."""

    BASE = (0.15, 0.0, 0.45)         # vx m/s, vy m/s, omega rad/s
    AMPLITUDES = (0.06, 0.08, 0.25)  # of each of the two sinusoids

    def __init__(self, rng, duration, start):
        self.start, self.end = start, duration - REST_AT_ENDS
        self.waves = [(rng.uniform(0.5, 1.0, 2) * amplitude, rng.uniform(0.05, 0.2, 2),
                       rng.uniform(0.0, 2 * math.pi, 2)) for amplitude in self.AMPLITUDES]

    def twist(self, t):
        inside = np.clip(np.minimum(t - self.start, self.end - t) / RAMP, 0.0, 1.0)
        envelope = 0.5 * (1.0 - np.cos(np.pi * inside))
        return np.array([envelope * (base + sum(a * np.sin(2 * np.pi * f * t + p)
                                                for a, f, p in zip(*wave)))
                         for base, wave in zip(self.BASE, self.waves)])


def continuous_recording(seed, duration, start):
    return simulate(SimulationConfig(geometry=TRUE_GEOMETRY, extrinsics=TRUE_EXTRINSICS,
                                     trajectory='freestyle', seed=seed, duration=duration),
                    profile=lambda config, rng: ContinuousMotion(rng, config.duration, start))


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """{(start, seed, duration): path} of the continuous-motion bags."""
    directory = tmp_path_factory.mktemp('continuous')
    paths = {}
    for start, begin in STARTS.items():
        for seed in SEEDS:
            for duration in DURATIONS:
                path = directory / ('%s_%d_%g.bag' % (start.replace(' ', '_'), seed, duration))
                write_course_bag(path, continuous_recording(seed, duration, begin))
                paths[start, seed, duration] = path
    return paths


def standstills(course):
    """Wheel stamps after which no wheel turns until the next message."""
    return course.stamps[np.flatnonzero(np.all(np.diff(course.ticks, axis=0) == 0.0, axis=1))]


def cases():
    return [pytest.param(start, seed, duration, id='%s-%d-%gs' % (start, seed, duration))
            for start in STARTS for seed in SEEDS for duration in DURATIONS]


@pytest.mark.parametrize('start, seed, duration', cases())
def test_calibrate_reports_the_estimates_and_the_checks_it_cannot_make(
        bags, tmp_path, capsys, start, seed, duration):
    bag = bags[start, seed, duration]
    # what these bags are: standstills in the first and the last seconds only
    still = standstills(prepare_course(read_course_bag(bag)))
    head = still[still < 0.5 * duration]
    assert still.max() > duration - REST_AT_ENDS - RAMP
    assert (head.max() if len(head) else 0.0) < (REST_AT_ENDS + RAMP if start == 'at rest'
                                                 else 0.0) + 0.1
    assert np.all((still < REST_AT_ENDS + RAMP) | (still > duration - REST_AT_ENDS - RAMP))

    output = tmp_path / 'params.yaml'
    status = run_main(calibrate_main, [bag, '--output', output])
    out, err = capsys.readouterr()
    lines, _ = split_progress(err, ('reading ', 'calibrating again'))
    assert status == 0 and lines == [] and 'Traceback' not in err, err

    # Close to the true values, if not as close as on the line and rotate bags (fit 1-sigma
    # and all: one short bag; r, l+w off by up to 0.75 %, the time offset by up to 16 ms)
    geometry, extrinsics = load_params_file(output)
    assert geometry.encoder_cpr == pytest.approx(TRUE_GEOMETRY.encoder_cpr, rel=0.003)
    assert geometry.wheel_radius == pytest.approx(TRUE_GEOMETRY.wheel_radius, rel=0.01)
    assert geometry.half_size_sum == pytest.approx(TRUE_GEOMETRY.half_size_sum, rel=0.01)
    assert extrinsics.marker_x == pytest.approx(TRUE_EXTRINSICS.marker_x, abs=0.005)
    assert extrinsics.marker_y == pytest.approx(TRUE_EXTRINSICS.marker_y, abs=0.005)
    assert extrinsics.yaw_offset == pytest.approx(TRUE_EXTRINSICS.yaw_offset, abs=0.01)
    assert extrinsics.time_offset == pytest.approx(TRUE_EXTRINSICS.time_offset, abs=0.025)
    # the report prints what the params file holds
    row = next(line for line in out.splitlines() if line.startswith('r  wheel_radius (m)'))
    assert float(row[30:].split()[1]) == pytest.approx(geometry.wheel_radius, abs=1e-6)
    assert 'odometry noise (variance growth' in out and 'wrote %s' % output in out

    # every check that needs a cut says it was not made, and why: no part would move
    name = bag.name

    def why(parts):
        return (re.escape(name) + r': cannot be cut at standstills into %d parts that each move: '
                r'part \d/%d \(([\d.]+)-([\d.]+) s\) would hold 0 %% of the wheel motion '
                r'\(need \d+ %%\); the robot moves without a pause from ([\d.]+) s to ([\d.]+) s$'
                % (parts, parts))

    reports = {
        'rec. 1-sigma': [r'rec\. 1-sigma \(between recordings\): not computed: ' + why(2)],
        'held out': [r'held out: each bag cut at standstills into %d: not checked: ' % parts
                     + why(parts) for parts in (2, 3)]}
    for check, patterns in reports.items():
        for pattern in patterns:
            found = [re.match(pattern, line) for line in out.splitlines()]
            found = [match for match in found if match]
            assert len(found) == 1, (check, pattern, out)
            begin, end = (float(found[0].group(k)) for k in (3, 4))
            assert end - begin > duration - 2 * (REST_AT_ENDS + RAMP) - 0.5, found[0].group(0)
    assert 'normalised RMS' not in out  # no table of a check that was not made
    rows = {line[:30].strip(): line[30:].split() for line in out.splitlines()
            if line.startswith(('r  wheel_radius', 'l+w (m)'))}
    assert rows['r  wheel_radius (m)'][3] == '-' and rows['l+w (m)'][3] == '-'
    assert '1-sigma between recordings' not in output.read_text()


@pytest.fixture(scope='module')
def course(bags):
    return prepare_course(read_course_bag(bags['moving', 1, 12.0]), 'continuous')


def test_a_course_that_never_pauses_cannot_be_cut(course):
    for parts in (2, 3):
        with pytest.raises(CutError, match='continuous: cannot be cut at standstills into %d '
                                           'parts that each move' % parts):
            rest_cuts(course, parts)
    with pytest.raises(CutError, match='the robot moves without a pause'):
        course_parts(course, 2)
    with pytest.raises(CutError, match='cannot be cut'):
        recording_spread([course], 2, ['wheel_radius'])


def test_the_noise_estimate_says_which_checks_it_could_not_make(course):
    result = calibrate([course])
    estimate = estimate_noise([course], result.geometry, result.extrinsics)
    assert estimate.holdout == {} and sorted(estimate.skipped) == [2, 3]
    for parts, why in estimate.skipped.items():
        assert why.startswith('continuous: cannot be cut at standstills into %d parts' % parts)
    assert estimate.fit.updates > 0  # the model itself is made


def test_an_ellipse_check_that_cannot_be_made_says_why(course):
    result = calibrate([course])
    one = course_piece(course, course.stamps[5], course.stamps[5], name='one message')
    with pytest.raises(CheckError, match='one message: no ellipse check: 1 wheel message'):
        ellipse_consistency(one, result.geometry, result.extrinsics)
    two = course_piece(course, course.stamps[5], course.stamps[6], name='two messages')
    check = ellipse_consistency(two, result.geometry, replace(result.extrinsics, time_offset=0.0),
                                noise=DEFAULT_NOISE)  # (on the wheel clock: truth in between)
    assert check.samples == len(two.ground_truth.stamps) > 0
    late = course_piece(course, course.stamps[-1] + 0.1, course.stamps[-1] + 0.2,
                        margin=1.0, name='no truth')  # wheel messages, no truth between
    with pytest.raises(CheckError, match='no truth: no ellipse check: no ground-truth sample'):
        ellipse_consistency(late, result.geometry, result.extrinsics)
