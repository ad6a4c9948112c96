"""Odometry against ground truth: the one evaluation of the workspace (no ROS).

An odometry ``Trajectory`` (wheel clock, odom frame) is compared with the OptiTrack marker
poses through ``GroundTruthExtrinsics`` (the node's ~align_to_ground_truth world -> odom,
project1.core.alignment, uses the same formula with the first pose alone and the last odometry
pose at or before its stamp: no averaging, no interpolation):

- odom is aligned to the world by the first ground-truth pose (the base pose under the
  marker, composed with the inverse of the odometry pose at that time). While the robot
  stands still at the start, the poses of up to ``ANCHOR_WINDOW`` seconds are averaged:
  one OptiTrack sample's yaw scatters by ~0.01 rad, which over metres is centimetres;
- the marker pose is predicted from the odometry interpolated at (ground-truth stamp -
  time_offset), and compared only at ground-truth samples: samples outside the odometry's
  time span, held (repeated) poses and repeated stamps are left out, and nothing is
  interpolated across a ground-truth dropout (the odometry is the dense side).

Reported: position errors (RMSE, mean, median, max, final), heading error RMSE, the final
error per metre travelled, and the per-sample series for plots. The calibration's fit
(project1_calibration) uses ``GroundTruthMatch`` so that it minimises exactly these errors.
"""

from dataclasses import dataclass, field, replace

import numpy as np

from project1.core.frames import GroundTruthExtrinsics, compose, inverse
from project1.core.integration import IntegrationMethod, integrate_twists, wrap_angle
from project1.core.kinematics import MecanumKinematics
from project1.core.odometry import DEFAULT_MAX_DT, DEFAULT_MAX_WHEEL_SPEED

ANCHOR_WINDOW = 1.0     # s of ground truth averaged for the alignment while at rest
COARSE_STEP = 0.5       # s between the poses a distance travelled or angle turned sums

HELD_POSE = 'held poses (a pose repeating the previous message exactly)'
REPEATED_STAMP = 'repeated ground-truth stamps'
OUTSIDE_SPAN = "outside the odometry's time span"


class EvaluationError(ValueError):
    """Data that cannot be evaluated; the message says why in one line."""


@dataclass
class Trajectory:
    """Odometry poses in the odom frame at wheel stamps (heading continuous, not wrapped)."""

    stamps: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray

    def at(self, times):
        """(x, y, theta) linearly interpolated at ``times`` (held at the ends)."""
        return (np.interp(times, self.stamps, self.x), np.interp(times, self.stamps, self.y),
                np.interp(times, self.stamps, self.theta))

    def between(self, start, end):
        """The poses with stamps from ``start`` to ``end``."""
        inside = (self.stamps >= start) & (self.stamps <= end)
        return Trajectory(self.stamps[inside], self.x[inside], self.y[inside],
                          self.theta[inside])

    def rest_until(self):
        """Last stamp before the pose first changes (the end of the initial standstill)."""
        moved = (self.x != self.x[0]) | (self.y != self.y[0]) | (self.theta != self.theta[0])
        first = int(np.argmax(moved)) if moved.any() else len(self.stamps)
        return self.stamps[max(first - 1, 0)]


def increasing_stamps(stamps):
    """Mask of the messages whose stamp is later than every earlier message's stamp."""
    stamps = np.asarray(stamps, dtype=float)
    before = np.maximum.accumulate(np.concatenate(([-np.inf], stamps[:-1])))
    return stamps > before


class WheelSteps:
    """A wheel series prepared for odometry: wheel speeds per step, with the steps
    WheelOdometry would not integrate (a gap longer than ``max_dt``, a wheel faster than
    ``max_wheel_speed``) set to zero. They depend on N and T only, so a fit that varies r
    and l+w prepares a series once: stamps (n,) strictly increasing, ticks (n, 4) in WHEELS
    order."""

    def __init__(self, stamps, ticks, geometry, max_dt=DEFAULT_MAX_DT,
                 max_wheel_speed=DEFAULT_MAX_WHEEL_SPEED):
        self.stamps = np.asarray(stamps, dtype=float)
        self.dt = np.diff(self.stamps)
        if not np.all(self.dt > 0.0):
            raise EvaluationError('wheel stamps are not strictly increasing')
        self.encoders = (geometry.encoder_cpr, geometry.gear_ratio)
        self.speeds = MecanumKinematics(geometry).wheel_speed_from_ticks(
            np.diff(np.asarray(ticks, dtype=float), axis=0), self.dt[:, None])
        skipped = (self.dt > max_dt) | np.any(np.abs(self.speeds) > max_wheel_speed, axis=1)
        self.speeds[skipped] = 0.0

    def trajectory(self, geometry, method=IntegrationMethod.EULER):
        """The Trajectory (start at 0) with ``geometry``'s r and l+w."""
        if (geometry.encoder_cpr, geometry.gear_ratio) != self.encoders:
            raise ValueError('wheel steps prepared for N, T = %r, not %r' % (
                self.encoders, (geometry.encoder_cpr, geometry.gear_ratio)))
        vx, vy, omega = MecanumKinematics(geometry).twist_from_wheels(*self.speeds.T)
        x, y, theta = integrate_twists(method, (0.0, 0.0, 0.0), vx, vy, omega, self.dt)
        return Trajectory(self.stamps, x, y, theta)


def odometry_trajectory(stamps, ticks, geometry, method=IntegrationMethod.EULER,
                        max_dt=DEFAULT_MAX_DT, max_wheel_speed=DEFAULT_MAX_WHEEL_SPEED):
    """The pose WheelOdometry (velocities from ticks, start at 0) gives after each message,
    for a whole series at once (see WheelSteps)."""
    return WheelSteps(stamps, ticks, geometry, max_dt, max_wheel_speed).trajectory(geometry,
                                                                                   method)


@dataclass
class GroundTruthSamples:
    """Usable marker poses in stamp order; yaw unwrapped; what was left out, by reason."""

    stamps: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    frame_id: str = ''
    excluded: dict = field(default_factory=dict)

    def where(self, keep):
        """These samples where the boolean array ``keep`` is true (``excluded`` as it was)."""
        return replace(self, stamps=self.stamps[keep], x=self.x[keep], y=self.y[keep],
                       yaw=self.yaw[keep])


def ground_truth_samples(poses):
    """GroundTruthSamples from a bags.course.PoseSeries (or anything with the same fields).

    OptiTrack repeats its last pose, with new stamps, while it has lost the marker (44 % of
    the samples in bag2): such exact repeats are not measurements and are left out.
    """
    stamps = np.asarray(poses.stamps, dtype=float)
    columns = np.stack([np.asarray(poses.x, float), np.asarray(poses.y, float),
                        np.asarray(poses.yaw, float)], axis=1)
    excluded = {}
    held = np.zeros(len(stamps), bool)
    held[1:] = np.all(columns[1:] == columns[:-1], axis=1)
    if held.any():
        excluded[HELD_POSE] = int(held.sum())
    stamps, columns = stamps[~held], columns[~held]
    order = np.argsort(stamps, kind='stable')
    stamps, columns = stamps[order], columns[order]
    repeated = np.zeros(len(stamps), bool)
    repeated[1:] = stamps[1:] == stamps[:-1]
    if repeated.any():
        excluded[REPEATED_STAMP] = int(repeated.sum())
    stamps, columns = stamps[~repeated], columns[~repeated]
    return GroundTruthSamples(stamps, columns[:, 0], columns[:, 1], np.unwrap(columns[:, 2]),
                              getattr(poses, 'frame_id', ''), excluded)


def _count(excluded, reason, count):
    if count:
        excluded[reason] = excluded.get(reason, 0) + int(count)


class GroundTruthMatch:
    """The ground-truth samples an odometry trajectory is compared at, and its alignment.

    The samples are chosen once (inside the odometry's span for ``time_offset``), so that a
    fit that varies the time offset compares at a fixed set; the odometry is held at its
    ends (the robot stands still there) for samples that move outside.
    """

    def __init__(self, ground_truth, start, end, rest_until, time_offset=0.0):
        times = ground_truth.stamps - time_offset
        inside = (times >= start) & (times <= end)
        self.excluded = dict(ground_truth.excluded)
        _count(self.excluded, OUTSIDE_SPAN, np.count_nonzero(~inside))
        if not inside.any():
            raise EvaluationError('no ground-truth sample lies inside the odometry time span '
                                  '(%.3f to %.3f s on the wheel clock, ground truth %s)'
                                  % (start, end, _span_text(ground_truth.stamps - time_offset)))
        self.stamps = ground_truth.stamps[inside]
        self.x, self.y, self.yaw = (ground_truth.x[inside], ground_truth.y[inside],
                                    ground_truth.yaw[inside])
        first = self.stamps[0] - time_offset
        at_rest = (self.stamps - time_offset <= max(first, min(rest_until, first + ANCHOR_WINDOW)))
        self.anchor_stamp = self.stamps[0]
        self.anchor = (float(np.mean(self.x[at_rest])), float(np.mean(self.y[at_rest])),
                       float(np.mean(self.yaw[at_rest])))
        self.anchor_samples = int(np.count_nonzero(at_rest))

    def world_from_odom(self, trajectory, extrinsics):
        """The world -> odom transform putting the odometry on the anchor's base pose."""
        base = extrinsics.base_from_marker(self.anchor)
        odom = trajectory.at(self.anchor_stamp - extrinsics.time_offset)
        return compose(base, inverse(odom))

    def predicted_marker(self, trajectory, extrinsics):
        """Marker poses (x, y, yaw arrays) the odometry predicts at the samples."""
        world = self.world_from_odom(trajectory, extrinsics)
        odom = trajectory.at(self.stamps - extrinsics.time_offset)
        return extrinsics.marker_from_base(compose(world, odom))

    def errors(self, trajectory, extrinsics):
        """Predicted minus measured marker x, y (m) and yaw (rad, wrapped) per sample."""
        px, py, pyaw = self.predicted_marker(trajectory, extrinsics)
        return px - self.x, py - self.y, wrap_angle(pyaw - self.yaw)


def _span_text(stamps):
    return '%.3f to %.3f s' % (stamps[0], stamps[-1]) if len(stamps) else 'empty'


def coarse_samples(stamps, values):
    """``values`` taken every COARSE_STEP s (and the last), so that sample noise does not
    add up in a sum of differences (distance travelled, angle turned)."""
    if len(stamps) == 0:
        return values
    marks = np.arange(stamps[0], stamps[-1], COARSE_STEP)
    return values[np.unique(np.append(np.searchsorted(stamps, marks), len(stamps) - 1))]


def travelled_distance(stamps, x, y):
    """Path length of positions (coarse_samples), metres."""
    return float(np.sum(np.hypot(np.diff(coarse_samples(stamps, x)),
                                 np.diff(coarse_samples(stamps, y)))))


@dataclass
class Evaluation:
    """Errors of one odometry trajectory against the ground truth (marker poses, metres)."""

    times: np.ndarray           # sample stamps on the wheel clock (GT stamp - time_offset)
    error_x: np.ndarray
    error_y: np.ndarray
    position_error: np.ndarray
    heading_error: np.ndarray   # rad, wrapped
    truth_x: np.ndarray         # measured marker positions at the samples
    truth_y: np.ndarray
    path_x: np.ndarray          # predicted marker path at every odometry stamp
    path_y: np.ndarray
    distance: float             # m travelled by the marker
    excluded: dict              # ground-truth samples left out, by reason
    anchor_samples: int         # samples averaged for the alignment
    truth_yaw: np.ndarray = None  # measured marker yaw at the samples (unwrapped)

    @property
    def samples(self):
        return len(self.times)

    @property
    def rmse(self):
        return float(np.sqrt(np.mean(self.position_error ** 2)))

    @property
    def mean(self):
        return float(np.mean(self.position_error))

    @property
    def median(self):
        return float(np.median(self.position_error))

    @property
    def max(self):
        return float(np.max(self.position_error))

    @property
    def final(self):
        return float(self.position_error[-1])

    @property
    def heading_rmse(self):
        return float(np.sqrt(np.mean(self.heading_error ** 2)))

    @property
    def final_per_metre(self):
        """Final position error per metre travelled (NaN-free: 0 when nothing moved)."""
        return self.final / self.distance if self.distance > 0.0 else 0.0

    def summary(self):
        return {'rmse': self.rmse, 'mean': self.mean, 'median': self.median, 'max': self.max,
                'final': self.final, 'heading_rmse': self.heading_rmse,
                'distance': self.distance, 'final_per_metre': self.final_per_metre,
                'samples': self.samples}


def evaluate(trajectory, ground_truth, extrinsics=None):
    """Evaluation of ``trajectory`` against GroundTruthSamples through ``extrinsics``."""
    extrinsics = extrinsics or GroundTruthExtrinsics()
    if len(trajectory.stamps) < 2:
        raise EvaluationError('the odometry has fewer than two poses')
    match = GroundTruthMatch(ground_truth, trajectory.stamps[0], trajectory.stamps[-1],
                             trajectory.rest_until(), extrinsics.time_offset)
    ex, ey, eyaw = match.errors(trajectory, extrinsics)
    world = match.world_from_odom(trajectory, extrinsics)
    path_x, path_y, _ = extrinsics.marker_from_base(
        compose(world, (trajectory.x, trajectory.y, trajectory.theta)))
    error = np.hypot(ex, ey)
    if not np.all(np.isfinite(error)):
        raise EvaluationError('the odometry or the ground truth contains NaN or infinity')
    return Evaluation(
        times=match.stamps - extrinsics.time_offset, error_x=ex, error_y=ey,
        position_error=error, heading_error=eyaw, truth_x=match.x, truth_y=match.y,
        path_x=np.asarray(path_x), path_y=np.asarray(path_y),
        distance=travelled_distance(match.stamps, match.x, match.y), excluded=match.excluded,
        anchor_samples=match.anchor_samples, truth_yaw=match.yaw)


# --- relative errors and TUM export (the evaluate command, evaluation.bag_evaluation) ----

def marker_poses(evaluation):
    """((x, y, yaw) measured, (x, y, yaw) predicted) marker poses at the samples."""
    truth = (evaluation.truth_x, evaluation.truth_y, evaluation.truth_yaw)
    predicted = (evaluation.truth_x + evaluation.error_x, evaluation.truth_y + evaluation.error_y,
                 evaluation.truth_yaw + evaluation.heading_error)
    return truth, predicted


@dataclass
class RelativeError:
    """Errors of the odometry's motion between sample pairs ``delta`` seconds or metres
    apart (the relative pose error of Sturm et al. 2012, in the plane)."""

    delta: float
    unit: str                 # 's' or 'm'
    translation: np.ndarray   # m, per pair
    rotation: np.ndarray      # rad, per pair (absolute, wrapped)

    @property
    def pairs(self):
        return len(self.translation)

    @property
    def rmse(self):
        return float(np.sqrt(np.mean(self.translation ** 2))) if self.pairs else 0.0

    @property
    def mean(self):
        return float(np.mean(self.translation)) if self.pairs else 0.0

    @property
    def rotation_rmse(self):
        return float(np.sqrt(np.mean(self.rotation ** 2))) if self.pairs else 0.0


def relative_error(evaluation, delta, unit='s'):
    """RelativeError over pairs (i, j): j the first sample at least ``delta`` seconds
    (unit 's') or metres of measured path (unit 'm') after sample i, for every i that has one.
    The error of a pair is (Q_i^-1 Q_j)^-1 (P_i^-1 P_j), Q measured and P predicted poses."""
    if unit == 's':
        along = evaluation.times
    elif unit == 'm':
        along = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(evaluation.truth_x),
                                                          np.diff(evaluation.truth_y)))))
    else:
        raise ValueError("unit must be 's' or 'm', got %r" % (unit,))
    if not delta > 0.0:
        raise ValueError('delta must be positive, got %r' % (delta,))
    j = np.searchsorted(along, along + delta, side='left')
    i = np.flatnonzero(j < len(along))
    j = j[i]
    truth, predicted = marker_poses(evaluation)

    def motion(pose):
        start = tuple(value[i] for value in pose)
        end = tuple(value[j] for value in pose)
        return compose(inverse(start), end)

    ex, ey, et = compose(inverse(motion(truth)), motion(predicted))
    return RelativeError(float(delta), unit, np.hypot(ex, ey), np.abs(wrap_angle(et)))


def tum_lines(stamps, x, y, yaw):
    """Lines 'timestamp tx ty tz qx qy qz qw' of planar poses (z = 0, roll = pitch = 0)."""
    half = 0.5 * np.asarray(yaw, dtype=float)
    return ['%.9f %.9f %.9f 0 0 0 %.12f %.12f' % row
            for row in zip(stamps, x, y, np.sin(half), np.cos(half))]


def write_tum(path, stamps, x, y, yaw):
    """Writes planar poses as a TUM trajectory file (evo, the TUM RGB-D benchmark tools)."""
    with open(path, 'w') as stream:
        stream.write('# timestamp tx ty tz qx qy qz qw\n')
        stream.write('\n'.join(tum_lines(stamps, x, y, yaw)) + '\n')
