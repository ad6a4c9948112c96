"""The live node's core: running N, r and l+w from synchronised pairs of simulated data."""

import math
import os

import numpy as np
import pytest

from project1.core.frames import GroundTruthExtrinsics
from project1.core.kinematics import WHEELS, RobotGeometry
from project1.sim.simulator import SimulationConfig, simulate
from project1_calibration.running import MIN_STEPS, Rejection, RunningCalibration, StepUse

GEOMETRY = RobotGeometry(wheel_radius=0.0674, wheel_position_x=0.195, wheel_position_y=0.165,
                         encoder_cpr=37.5)
MARKER = GroundTruthExtrinsics(marker_x=0.03, marker_y=-0.012, yaw_offset=-0.04)


def recording(trajectory, seed, **config):
    return simulate(SimulationConfig(geometry=GEOMETRY, extrinsics=MARKER,
                                     trajectory=trajectory, seed=seed, duration=40.0, **config))


def pairs(run, slop=0.01):
    """(wheel index, pose index) like an approximate-time pairing: each wheel message with
    the nearest unused pose within ``slop``."""
    used = set()
    for i, stamp in enumerate(run.wheel_stamps):
        j = int(np.searchsorted(run.gt_stamps, stamp))
        candidates = [k for k in (j - 1, j) if 0 <= k < len(run.gt_stamps) and k not in used
                      and abs(run.gt_stamps[k] - stamp) < slop]
        if candidates:
            best = min(candidates, key=lambda k: abs(run.gt_stamps[k] - stamp))
            used.add(best)
            yield i, best


def feed(calibration, run, pose=None):
    """Feeds a recording; ``pose(j)`` may replace the marker pose of sample j."""
    results = []
    for i, j in pairs(run):
        x, y, yaw = pose(j) if pose else (run.gt_position[j, 0], run.gt_position[j, 1],
                                          run.gt_yaw[j])
        results.append(calibration.update(run.wheel_stamps[i], list(WHEELS),
                                          list(run.wheel_position[i]),
                                          list(run.wheel_velocity[i]), run.gt_stamps[j],
                                          x, y, yaw))
    return results


def test_rotating_and_driving_recover_the_parameters():
    calibration = RunningCalibration(extrinsics=MARKER)
    feed(calibration, recording('rotate', 1))
    estimates = calibration.estimates()
    assert estimates.encoder_cpr == pytest.approx(GEOMETRY.encoder_cpr, rel=0.005)
    assert estimates.radius_over_cpr == pytest.approx(
        GEOMETRY.wheel_radius / GEOMETRY.encoder_cpr, rel=0.005)
    assert estimates.wheel_radius == pytest.approx(GEOMETRY.wheel_radius, rel=0.005)
    assert estimates.half_size_sum == pytest.approx(GEOMETRY.half_size_sum, rel=0.005)
    geometry = estimates.geometry(RobotGeometry())
    assert geometry.wheel_position_x + geometry.wheel_position_y == pytest.approx(
        estimates.half_size_sum)
    assert geometry.gear_ratio == RobotGeometry().gear_ratio
    assert min(estimates.cpr_steps, estimates.radius_steps, estimates.size_steps) > 100


def test_body_velocities_are_rotated_into_the_robot_frame():
    """Lateral and diagonal moves at a heading of 2.5 rad: world-frame differences would give
    a radius far off (the original's 0.021-0.044 m)."""
    calibration = RunningCalibration(extrinsics=MARKER)
    feed(calibration, recording('line', 2, initial_pose=(1.0, -2.0, 2.5)))
    estimates = calibration.estimates()
    assert estimates.wheel_radius == pytest.approx(GEOMETRY.wheel_radius, rel=0.005)
    # no turns: l+w keeps its nominal value
    assert estimates.size_steps == 0 and math.isnan(estimates.half_size_sum)
    assert estimates.geometry(RobotGeometry()).wheel_position_x == RobotGeometry().wheel_position_x


def test_a_robot_at_rest_informs_nothing():
    run = recording('line', 3)
    calibration = RunningCalibration(extrinsics=MARKER)
    still = run.wheel_position[0]
    for i, j in pairs(run):
        use = calibration.update(run.wheel_stamps[i], list(WHEELS), list(still), [0.0] * 4,
                                 run.gt_stamps[j], run.gt_position[0, 0] + 1e-3 * (j % 3),
                                 run.gt_position[0, 1], run.gt_yaw[0] + 0.005 * (j % 5))
        assert not isinstance(use, StepUse) or use == StepUse(False, False, False)
    estimates = calibration.estimates()
    assert estimates.steps > 100
    assert estimates.cpr_steps == estimates.radius_steps == estimates.size_steps == 0
    assert estimates.geometry(GEOMETRY) == GEOMETRY


def test_held_poses_and_dropouts_are_rejected():
    run = recording('rotate', 4)
    paired = [j for _, j in pairs(run)]
    # Each hold starts right after a paired pose: the calibration sees only paired poses, so
    # a pose it never saw (a hold after an unpaired one) is not a repeat to it. Which poses
    # get paired depends on the simulated stamps, which differ between numpy versions.
    holds = {}  # held sample -> the sample whose pose it repeats
    for start, length in ((2000, 150), (5000, 50)):
        last_seen = max(j for j in paired if j < start)
        holds.update((j, last_seen) for j in range(last_seen + 1, last_seen + 1 + length))
    held = set(holds)

    def pose(j):  # OptiTrack repeating the pose it had before it lost the marker
        k = holds.get(j, j)
        return run.gt_position[k, 0], run.gt_position[k, 1], run.gt_yaw[k]

    calibration = RunningCalibration(extrinsics=MARKER, max_interval=0.5)
    results = feed(calibration, run, pose)
    estimates = calibration.estimates()
    repeated = sum(1 for i, j in pairs(run) if j in held)
    assert estimates.rejected[Rejection.HELD_POSE] == repeated
    # the 150-sample hold (~0.9 s) spans more than max_interval: no step across it
    assert estimates.rejected[Rejection.DROPOUT] == 1
    assert results.count(Rejection.DROPOUT) == 1
    assert estimates.half_size_sum == pytest.approx(GEOMETRY.half_size_sum, rel=0.005)


def test_malformed_messages_and_poses_are_rejected():
    calibration = RunningCalibration()
    good = ([1.0, 2.0, 3.0, 4.0], [0.0] * 4)
    assert calibration.update(1.0, list(WHEELS), *good, 1.0, 0.0, 0.0, 0.0) is Rejection.FIRST
    cases = [
        (list(WHEELS[:3]), [1.0, 2.0, 3.0], [0.0] * 3, (0.0, 0.0, 0.0)),  # a joint missing
        (list(WHEELS), [1.0, 2.0], [0.0] * 4, (0.0, 0.0, 0.0)),           # lengths differ
        (list(WHEELS), [1.0, math.nan, 3.0, 4.0], [0.0] * 4, (0.0, 0.0, 0.0)),
        (list(WHEELS), [], [], (0.0, 0.0, 0.0)),                           # empty fields
    ]
    for names, position, velocity, marker in cases:
        assert calibration.update(1.2, names, position, velocity, 1.2, *marker) \
            is Rejection.MALFORMED
    assert calibration.update(1.2, list(WHEELS), *good, 1.2, math.nan, 0.0, 0.0) \
        is Rejection.NON_FINITE_POSE
    assert calibration.update(0.5, list(WHEELS), *good, 0.5, 0.1, 0.0, 0.0) \
        is Rejection.OLD_STAMP
    assert calibration.estimates().rejected[Rejection.MALFORMED] == 4


def test_estimates_need_enough_steps():
    calibration = RunningCalibration(extrinsics=MARKER)
    run = recording('rotate', 5)
    count = 0
    for i, j in pairs(run):
        use = calibration.update(run.wheel_stamps[i], list(WHEELS), list(run.wheel_position[i]),
                                 list(run.wheel_velocity[i]), run.gt_stamps[j],
                                 run.gt_position[j, 0], run.gt_position[j, 1], run.gt_yaw[j])
        if isinstance(use, StepUse) and use.radius:
            count += 1
            estimates = calibration.estimates()
            assert (estimates.radius_steps > 0) == (count >= MIN_STEPS)
            if count > MIN_STEPS:
                break


@pytest.mark.parametrize('option, value', [('min_interval', 0.0), ('max_interval', math.inf),
                                           ('min_rpm', -1.0), ('min_speed', True)])
def test_invalid_settings(option, value):
    with pytest.raises(ValueError, match=option):
        RunningCalibration(**{option: value})
    with pytest.raises(ValueError, match='longer than min_interval'):
        RunningCalibration(min_interval=0.5, max_interval=0.2)


# The node's check of ~output at start-up (project1_calibration.parameters, no rospy: a plain
# function of the value).

def test_output_path_that_can_be_written(tmp_path, monkeypatch):
    from project1_calibration.parameters import writable_output
    new = tmp_path / 'new.yaml'
    assert writable_output('~output', str(new)) == str(new)
    assert not new.exists()  # checking writes nothing
    new.write_text('old estimates\n')
    assert writable_output('~output', str(new)) == str(new)  # an existing file is overwritten
    monkeypatch.setenv('HOME', str(tmp_path))
    assert writable_output('~output', '~/later.yaml') == str(tmp_path / 'later.yaml')
    monkeypatch.chdir(tmp_path)
    assert writable_output('~output', 'relative.yaml') == str(tmp_path / 'relative.yaml')


def test_output_path_that_cannot_be_written(tmp_path):
    from project1.ros1.ros_params import ConfigError
    from project1_calibration.parameters import writable_output
    missing = str(tmp_path / 'nonexistent_dir' / 'x.yaml')
    for value, message in ((missing, "a file in an existing directory, got '%s'" % missing),
                           (str(tmp_path), "a file path, not a directory, got '%s'" % tmp_path),
                           ('', "a file path, got ''"), (5, 'a file path, got 5')):
        with pytest.raises(ConfigError) as error:
            writable_output('~output', value)
        assert str(error.value) == '~output must be ' + message


@pytest.mark.skipif(os.geteuid() == 0, reason='root may write into a read-only directory')
def test_output_in_a_read_only_directory(tmp_path):
    from project1.ros1.ros_params import ConfigError
    from project1_calibration.parameters import writable_output
    locked = tmp_path / 'locked'
    locked.mkdir()
    (locked / 'old.yaml').write_text('old estimates\n')
    (locked / 'old.yaml').chmod(0o444)
    locked.chmod(0o555)
    try:
        with pytest.raises(ConfigError, match='~output must be a file in a writable directory'):
            writable_output('~output', str(locked / 'x.yaml'))
        with pytest.raises(ConfigError, match='~output must be a writable file'):
            writable_output('~output', str(locked / 'old.yaml'))
    finally:
        locked.chmod(0o755)
