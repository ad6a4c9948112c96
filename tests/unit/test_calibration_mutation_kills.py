"""The calibration's rules that mutation testing (docs/mutation.md) found no test for.

The running calibration, on synthetic pairs made here from the documented equations (wheel
angles from the inverse kinematics, ticks and the rpm field from them, the ground truth
the exact pose): its estimates against their closed forms, the sentences it logs, its
defaults, where each threshold lies (every one inclusive), the MIN_STEPS rule for each
estimate, and what a robot whose ground truth never moves or turns gives. The held-out
cuts: where they start and end and what a course that cannot be cut is told; the 1-sigma
between recordings: which figures it takes and when it has none."""

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from project1.core.kinematics import WHEELS, RobotGeometry
from project1_calibration.running import (
    MIN_STEPS,
    Rejection,
    RunningCalibration,
    RunningEstimates,
    StepUse,
)

R, L, W, N, T = 0.0674, 0.195, 0.165, 37.5, 5.0  # the robot the pairs come from
LW = L + W
TRUE = RobotGeometry(wheel_radius=R, wheel_position_x=L, wheel_position_y=W, encoder_cpr=N)
NOMINAL_RATIO = 0.07 / 42.0  # the nominal r / N the thresholds are taken at


class Robot:
    """A robot moving by constant twists; ``pair`` hands the calibration its readings."""

    def __init__(self, calibration, stamp=100.0, pose=(0.3, -0.2, 0.4), field=1.0):
        self.calibration = calibration
        self.stamp = stamp
        self.pose = list(pose)
        self.angles = [0.0] * 4
        self.rpm = [0.0] * 4
        self.field = field  # the rpm field's scale (1: motor rad/min)
        self.jitter = 1e-6

    def pair(self, pose=None, stamp=None, pose_stamp=None, position=None, velocity=None):
        ticks = [a * N * T / (2.0 * math.pi) for a in self.angles]
        x, y, yaw = pose if pose is not None else self.pose
        stamp = self.stamp if stamp is None else stamp
        return self.calibration.update(stamp, list(WHEELS),
                                       ticks if position is None else position,
                                       list(self.rpm) if velocity is None else velocity,
                                       stamp if pose_stamp is None else pose_stamp, x, y, yaw)

    def move(self, vx, vy, omega, dt, still_truth=False):
        """Constant body twist over dt: the wheels turn by the inverse kinematics, the pose
        by the exact integral; ``still_truth``: the ground truth sees no motion, its y
        shaking by a micrometre (not a held pose)."""
        u = ((vx - vy - LW * omega) / R, (vx + vy + LW * omega) / R,
             (vx + vy - LW * omega) / R, (vx - vy + LW * omega) / R)
        self.angles = [a + s * dt for a, s in zip(self.angles, u)]
        self.rpm = [s * 60.0 * T * self.field for s in u]
        x, y, theta = self.pose
        if still_truth:
            self.jitter = -self.jitter
            self.pose = [x, y + self.jitter, theta]
        else:
            if omega == 0.0:
                c, s = math.cos(theta), math.sin(theta)
                x, y = x + (vx * c - vy * s) * dt, y + (vx * s + vy * c) * dt
            else:
                end = theta + omega * dt
                x += (vx * (math.sin(end) - math.sin(theta))
                      + vy * (math.cos(end) - math.cos(theta))) / omega
                y += (vx * (math.cos(theta) - math.cos(end))
                      + vy * (math.sin(end) - math.sin(theta))) / omega
                theta = end
            self.pose = [x, y, theta]
        self.stamp += dt

    def steps(self, count, vx, vy, omega, dt=0.125, **options):
        return [self.move(vx, vy, omega, dt, **options) or self.pair() for _ in range(count)]


def started(calibration=None, twist=(0.0, 0.0, 0.0), pose=(0.3, -0.2, 0.4), field=1.0,
            **options):
    calibration = calibration or RunningCalibration(**options)
    robot = Robot(calibration, pose=pose, field=field)
    u = ((twist[0] - twist[1] - LW * twist[2]) / R, (twist[0] + twist[1] + LW * twist[2]) / R,
         (twist[0] + twist[1] - LW * twist[2]) / R, (twist[0] - twist[1] + LW * twist[2]) / R)
    robot.rpm = [s * 60.0 * T * field for s in u]  # already moving at the first pair
    assert robot.pair() is Rejection.FIRST
    return robot


def test_each_rejection_says_its_own_sentence():
    assert {reason: reason.value for reason in Rejection} == {
        Rejection.FIRST: 'first pair: baseline set',
        Rejection.MALFORMED: 'malformed JointState',
        Rejection.NON_FINITE_POSE: 'ground-truth pose is NaN or infinite',
        Rejection.HELD_POSE: 'ground truth repeats its last pose (marker lost)',
        Rejection.OLD_STAMP: 'a stamp is not later than the previous pair (baseline reset)',
        Rejection.DROPOUT: 'gap between pairs longer than max_interval (baseline reset)',
        Rejection.SHORT: 'shorter than min_interval: pending'}


def test_forward_and_sideways_moves_give_r_over_n_and_n_exactly():
    robot = started(twist=(0.4, 0.0, 0.0))
    uses = robot.steps(MIN_STEPS, 0.4, 0.0, 0.0)
    assert all(use == StepUse(True, True, False) for use in uses)
    estimates = robot.calibration.estimates()
    # N: 2 pi 60 sum |ticks| / sum |rpm dt|; r/N: the slope of the ground truth's speed
    # against a unit robot's
    assert estimates.encoder_cpr == pytest.approx(N, rel=1e-9)
    assert estimates.radius_over_cpr == pytest.approx(R / N, rel=1e-9)
    assert estimates.wheel_radius == pytest.approx(R, rel=1e-9)
    assert (estimates.cpr_steps, estimates.radius_steps, estimates.size_steps) == \
        (MIN_STEPS, MIN_STEPS, 0)
    assert estimates.steps == MIN_STEPS and math.isnan(estimates.half_size_sum)
    geometry = estimates.geometry(RobotGeometry())
    assert (geometry.encoder_cpr, geometry.wheel_radius) == (
        pytest.approx(N, rel=1e-9), pytest.approx(R, rel=1e-9))
    assert geometry.wheel_position_x == 0.2
    # sideways too: the lateral speed against the unit robot's lateral twist
    robot = started()
    robot.steps(MIN_STEPS, 0.0, -0.3, 0.0)
    assert robot.calibration.estimates().radius_over_cpr == pytest.approx(R / N, rel=1e-9)


def test_turns_give_the_half_size_sum_and_arcs_the_chord_at_the_mid_heading():
    # turning in place after moving: l + w = (r/N) / ((r/N) / (l+w)) exactly
    robot = started()
    robot.steps(MIN_STEPS, 0.4, 0.1, 0.0)
    uses = robot.steps(MIN_STEPS, 0.0, 0.0, 1.2)
    assert all(use.size and not use.radius for use in uses)
    estimates = robot.calibration.estimates()
    assert estimates.half_size_sum == pytest.approx(LW, rel=1e-9)
    assert estimates.size_steps == MIN_STEPS
    assert estimates.geometry(RobotGeometry()).wheel_position_x == pytest.approx(
        LW * 0.2 / 0.369, rel=1e-9)
    # an arc: the pose difference is a chord of 2 sin(a/2)/a of the arc, which the body
    # frame at the mid heading sees straight ahead
    robot = started()
    dt, omega = 0.25, 1.6
    robot.steps(MIN_STEPS, 0.5, 0.0, omega, dt=dt)
    chord = 2.0 * math.sin(omega * dt / 2.0) / (omega * dt)
    estimates = robot.calibration.estimates()
    assert estimates.radius_over_cpr == pytest.approx(R / N * chord, rel=1e-9)
    assert estimates.half_size_sum == pytest.approx(LW * chord, rel=1e-9)


@pytest.mark.parametrize('estimate', ['cpr', 'radius', 'size'])
def test_each_estimate_needs_min_steps_informative_steps(estimate):
    assert MIN_STEPS == 20
    for count in (MIN_STEPS - 1, MIN_STEPS):
        robot = started(twist=(0.4, 0.0, 0.0))
        if estimate == 'size':
            robot.steps(MIN_STEPS, 0.4, 0.0, 0.0)
            robot.steps(count, 0.0, 0.0, 1.2)
        else:
            robot.steps(count, 0.4, 0.0, 0.0)
        estimates = robot.calibration.estimates()
        value, steps = {'cpr': (estimates.encoder_cpr, estimates.cpr_steps),
                        'radius': (estimates.wheel_radius, estimates.radius_steps),
                        'size': (estimates.half_size_sum, estimates.size_steps)}[estimate]
        assert math.isfinite(value) == (count == MIN_STEPS), count
        assert steps == (count if count == MIN_STEPS else 0)


def test_no_half_size_sum_before_the_radius():
    # l + w is (r/N) over the turn's slope: no r/N yet (5 moving steps), no l + w
    robot = started()
    robot.steps(5, 0.4, 0.0, 0.0)
    robot.steps(MIN_STEPS + 5, 0.0, 0.0, 1.2)
    estimates = robot.calibration.estimates()
    assert estimates.size_steps == 0 and math.isnan(estimates.half_size_sum)


def test_a_robot_whose_ground_truth_never_moves_gives_no_radius_and_no_size():
    # on a stand, heading 0: the wheels drive forward, the marker only shakes sideways
    robot = started(twist=(0.4, 0.0, 0.0), pose=(1.0, 2.0, 0.0))
    robot.steps(MIN_STEPS + 5, 0.4, 0.0, 0.0, still_truth=True)
    estimates = robot.calibration.estimates()
    assert estimates.radius_over_cpr == 0.0
    assert math.isnan(estimates.wheel_radius) and estimates.radius_steps == 0
    assert estimates.encoder_cpr == pytest.approx(N, rel=1e-9)  # N needs no ground truth
    assert estimates.geometry(RobotGeometry()).wheel_radius == 0.07
    # driving seen, turning not (the marker's yaw stays): r, but no l + w
    robot = started(twist=(0.4, 0.0, 0.0))
    robot.steps(MIN_STEPS, 0.4, 0.0, 0.0)
    robot.steps(MIN_STEPS + 5, 0.0, 0.0, 1.2, still_truth=True)
    estimates = robot.calibration.estimates()
    assert estimates.radius_steps == MIN_STEPS
    assert math.isnan(estimates.half_size_sum) and estimates.size_steps == 0


def test_a_slow_robot_still_gets_a_slope():
    # 0.1 mm/s over a min_speed below it: the least squares have little in them, but some
    robot = started(min_speed=1e-6)
    robot.steps(MIN_STEPS, 1e-4, 0.0, 0.0)
    assert robot.calibration.estimates().radius_over_cpr == pytest.approx(R / N, rel=1e-6)


def test_n_is_the_ratio_of_the_sums_whatever_the_field_says():
    # a velocity field 1e5 times too small (its sum of |rpm dt| 0.18) still gives a (wrong,
    # 1e5 times larger) N
    robot = started(twist=(0.4, 0.0, 0.0), field=1e-5)
    robot.steps(MIN_STEPS, 0.4, 0.0, 0.0)
    assert robot.calibration.estimates().encoder_cpr == pytest.approx(1e5 * N, rel=1e-9)
    # a field stuck at zero: no N (and no division by zero)
    robot = started(field=0.0)
    robot.steps(MIN_STEPS, 0.4, 0.0, 0.0)
    estimates = robot.calibration.estimates()
    assert estimates.cpr_steps == MIN_STEPS and math.isnan(estimates.encoder_cpr)


def test_the_defaults():
    calibration = RunningCalibration()
    assert (calibration.min_interval, calibration.max_interval, calibration.min_speed,
            calibration.min_turn_rate, calibration.min_rpm) == (0.1, 0.5, 0.03, 0.1, 100.0)
    # a gap of 0.75 s is a dropout by default
    robot = started()
    robot.move(0.4, 0.0, 0.0, 0.75)
    assert robot.pair() is Rejection.DROPOUT


def ticks_per_second_at(rpm):
    """The tick rate of the nominal robot's motor at ``rpm`` rad/min."""
    return rpm * 42.0 / (2.0 * math.pi * 60.0)


@pytest.mark.parametrize('rpm, informs', [(99.5, False), (100.5, True)])
def test_n_is_informed_by_a_wheel_over_min_rpm(rpm, informs):
    calibration = RunningCalibration()
    calibration.update(10.0, list(WHEELS), [0.0] * 4, [0.0] * 4, 10.0, 0.0, 0.0, 0.0)
    delta = ticks_per_second_at(rpm) * 0.125  # one wheel only
    use = calibration.update(10.125, list(WHEELS), [0.0, 0.0, delta, 0.0], [0.0] * 4,
                             10.125, 0.001, 0.0, 0.0)
    assert use.cpr is informs


def test_each_threshold_is_inclusive():
    # a wheel exactly at min_rpm's tick rate counts for N
    calibration = RunningCalibration()
    per_second = 100.0 * 42.0 / (2.0 * math.pi * 60.0)  # as the calibration computes it
    calibration.update(10.0, list(WHEELS), [0.0] * 4, [0.0] * 4, 10.0, 0.0, 0.0, 0.0)
    use = calibration.update(10.125, list(WHEELS), [per_second * 0.125, 0.0, 0.0, 0.0],
                             [0.0] * 4, 10.125, 0.001, 0.0, 0.0)
    assert use.cpr
    # a step exactly at min_speed counts for r, one exactly at min_turn_rate for l + w
    from project1.core.kinematics import MecanumKinematics
    unit = MecanumKinematics(RobotGeometry(wheel_radius=1.0, wheel_position_x=0.5,
                                           wheel_position_y=0.5, encoder_cpr=1.0))
    for turn in (False, True):
        signs = (-1.0, 1.0, -1.0, 1.0) if turn else (1.0, 1.0, 1.0, 1.0)
        delta = [10.0 * s for s in signs]
        twist = unit.twist_from_wheels(*(unit.wheel_speed_from_ticks(d, 0.125) for d in delta))
        if turn:
            threshold = dict(min_turn_rate=NOMINAL_RATIO * abs(twist[2]) / 0.369)
        else:
            threshold = dict(min_speed=NOMINAL_RATIO * math.hypot(twist[0], twist[1]))
        calibration = RunningCalibration(**threshold)
        calibration.update(10.0, list(WHEELS), [0.0] * 4, [0.0] * 4, 10.0, 0.0, 0.0, 0.0)
        use = calibration.update(10.125, list(WHEELS), delta, [0.0] * 4, 10.125, 0.001, 0.0,
                                 0.01)
        assert (use.size if turn else use.radius), threshold
    # a step a bit slower than min_speed does not count for r
    robot = started()
    slow = 0.9 * 0.03 / (NOMINAL_RATIO * N / R)  # m/s that the nominal robot sees as 0.027
    assert not robot.steps(1, slow, 0.0, 0.0)[0].radius


def test_intervals_at_their_limits():
    # exactly min_interval apart: a step; exactly max_interval: not a dropout, for the
    # ground truth and for the wheels
    calibration = RunningCalibration(min_interval=0.125, max_interval=0.5)
    robot = started(calibration)
    robot.move(0.4, 0.0, 0.0, 0.125)
    assert isinstance(robot.pair(), StepUse)
    robot.move(0.4, 0.0, 0.0, 0.5)
    assert isinstance(robot.pair(), StepUse)
    # the wheels' gap alone over max_interval is a dropout
    robot.move(0.4, 0.0, 0.0, 0.375)
    assert robot.pair(stamp=robot.stamp + 0.25, pose_stamp=robot.stamp) is Rejection.DROPOUT
    with pytest.raises(ValueError) as refused:
        RunningCalibration(min_interval=0.25, max_interval=0.25)
    assert str(refused.value) == 'max_interval (0.25) must be longer than min_interval (0.25)'


@pytest.mark.parametrize('which', ['wheel', 'pose', 'both'])
def test_a_stamp_not_later_than_the_last_pairs_resets(which):
    robot = started()
    robot.move(0.4, 0.0, 0.0, 0.125)
    assert isinstance(robot.pair(), StepUse)
    last = robot.stamp
    robot.move(0.4, 0.0, 0.0, 0.125)
    stamps = {'wheel': dict(stamp=last, pose_stamp=robot.stamp),
              'pose': dict(stamp=robot.stamp, pose_stamp=last),
              'both': dict(stamp=last, pose_stamp=last)}[which]
    assert robot.pair(**stamps) is Rejection.OLD_STAMP


def test_a_held_pose_after_a_pending_pair_is_rejected():
    robot = started()
    robot.move(0.4, 0.0, 0.0, 0.05)
    assert robot.pair() is Rejection.SHORT  # pending: under min_interval
    held = list(robot.pose)
    robot.move(0.4, 0.0, 0.0, 0.05)
    assert robot.pair(pose=held) is Rejection.HELD_POSE


@pytest.mark.parametrize('field', ['position', 'velocity'])
def test_either_field_empty_is_malformed(field):
    robot = started()
    robot.move(0.4, 0.0, 0.0, 0.125)
    assert robot.pair(**{field: []}) is Rejection.MALFORMED


def test_counts_of_steps_and_rejections():
    robot = started(twist=(0.4, 0.0, 0.0))
    robot.steps(3, 0.4, 0.0, 0.0)
    robot.pair(pose=[math.nan, 0.0, 0.0])
    robot.move(0.4, 0.0, 0.0, 0.05)
    robot.pair()
    estimates = robot.calibration.estimates()
    assert estimates.steps == 3
    assert estimates.rejected == {Rejection.FIRST: 1, Rejection.MALFORMED: 0,
                                  Rejection.NON_FINITE_POSE: 1, Rejection.HELD_POSE: 0,
                                  Rejection.OLD_STAMP: 0, Rejection.DROPOUT: 0,
                                  Rejection.SHORT: 1}


def test_estimates_are_immutable_and_refusals_name_the_setting():
    estimates = RunningCalibration().estimates()
    assert isinstance(estimates, RunningEstimates)
    with pytest.raises(dataclasses.FrozenInstanceError):
        estimates.steps = 3
    for name in ('min_interval', 'max_interval', 'min_speed', 'min_turn_rate', 'min_rpm'):
        with pytest.raises(ValueError) as refused:
            RunningCalibration(**{name: -1.0})
        assert str(refused.value) == '%s must be a finite positive number, got -1.0' % name


# --- holdout ----------------------------------------------------------------------------

def piece(moving, start=20.0, count=101, period=0.1):
    """A Course (a piece: on its whole course's time origin, from ``start`` s) whose wheels
    all turn by one tick per message where ``moving(k)`` holds for the step after message k."""
    from project1_calibration.fit import Course
    steps = np.array([1.0 if moving(k) else 0.0 for k in range(count - 1)])
    ticks = np.repeat(np.concatenate(([0.0], np.cumsum(steps)))[:, None], 4, axis=1)
    return Course('bag1 part', 0.0, start + period * np.arange(count), ticks,
                  np.full((count, 4), np.nan))


def test_the_cuts_run_from_the_first_to_the_last_stamp_through_the_standstill():
    from project1_calibration.holdout import rest_cuts
    course = piece(lambda k: not 45 <= k < 55)  # standing 24.5-25.5 s
    cuts = rest_cuts(course, 2)
    assert cuts == [20.0, pytest.approx(25.0, abs=1e-12), pytest.approx(30.0, abs=1e-12)]
    assert cuts[0] == course.stamps[0] and cuts[-1] == course.stamps[-1]


def test_a_part_without_motion_is_refused_saying_where():
    from project1_calibration.holdout import CutError, rest_cuts
    course = piece(lambda k: k < 20)  # moves 20-22 s, then stands
    with pytest.raises(CutError) as refused:
        rest_cuts(course, 2)
    # times from the piece's own start; each part needs a quarter of an even share: 12.5 %
    assert str(refused.value) == (
        'bag1 part: cannot be cut at standstills into 2 parts that each move: part 2/2 '
        '(5.0-10.0 s) would hold 0 % of the wheel motion (need 12 %); the robot moves '
        'without a pause from 0.0 s to 2.0 s')


def fake_result(value, held=False):
    from project1_calibration.fit import Estimate
    return SimpleNamespace(estimates={'wheel_radius': Estimate(value, 0.0, 'x', held)})


def spread_of(monkeypatch, parts_values, bag_values, parts=2):
    """recording_spread over two bags whose calibrations give these wheel radii (None:
    held): the leave-one-part-out ones, then each bag's alone."""
    from project1_calibration import holdout
    held_out = [holdout.HeldOut(None, fake_result(v if v is not None else 0.07, v is None))
                for v in parts_values]
    own = iter([fake_result(v if v is not None else 0.07, v is None) for v in bag_values])
    monkeypatch.setattr(holdout, 'leave_one_out', lambda *args, **kwargs: held_out)
    monkeypatch.setattr(holdout, 'calibrate', lambda *args, **kwargs: next(own))
    bags = [SimpleNamespace(name='bag%d' % k, ground_truth=object()) for k in (1, 2)]
    return holdout.recording_spread(bags, parts, ['wheel_radius'])


def test_the_recording_sigma_is_the_larger_of_the_jackknife_and_the_bags_spread(monkeypatch):
    parts, bags = [0.0671, 0.0675, 0.0669, 0.0677], [0.0672, 0.0676]
    spread = spread_of(monkeypatch, parts, bags)
    mean = sum(parts) / 4
    jackknife = math.sqrt(3.0 / 4.0 * sum((v - mean) ** 2 for v in parts))
    between_bags = abs(bags[0] - bags[1]) / math.sqrt(2.0)  # the sample std of two
    assert spread.part_sigmas['wheel_radius'] == pytest.approx(jackknife, rel=1e-12)
    assert spread.bag_sigmas['wheel_radius'] == pytest.approx(between_bags, rel=1e-12)
    assert spread.sigmas['wheel_radius'] == pytest.approx(max(jackknife, between_bags))
    assert (spread.calibrations, spread.bags, spread.notes) == (4, 2, [])
    # two leave-one-part-out calibrations are enough for a jackknife
    spread = spread_of(monkeypatch, parts[:2], bags, parts=1)
    assert spread.part_sigmas['wheel_radius'] == pytest.approx(
        math.sqrt(0.5 * 2 * ((parts[0] - parts[1]) / 2) ** 2), rel=1e-12)


def test_no_figure_from_calibrations_that_held_the_parameter(monkeypatch):
    spread = spread_of(monkeypatch, [0.0671, None, 0.0669, 0.0677], [0.0672, None])
    assert spread.part_sigmas == {} and spread.bag_sigmas == {} and spread.sigmas == {}
    assert spread.notes == ['wheel_radius: held in 1 of the 4 leave-one-part-out calibrations']
