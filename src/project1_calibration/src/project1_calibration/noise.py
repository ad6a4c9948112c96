"""The odometry's noise model estimated from the ground truth, and how honest it is (no ROS).

- ``amcl_updates``: the odometry's errors as amcl sees them, at its filter updates (moved
  ``AMCL_UPDATE_MIN_D`` along x or y of odom, or turned ``AMCL_UPDATE_MIN_A``): the motion
  since the last update against the ground truth's, along the direction of travel, across it
  and in heading. Updates begin and end on usable ground-truth samples.
- ``ground_truth_noise``: the ground truth's own noise, a part of every variance fitted and
  checked, so that the model keeps the odometry's part only.
- ``fit_noise``: the maximum-likelihood project1.core.odometry_noise.OdometryNoise of the
  updates, a term they cannot show held at ``DEFAULT_NOISE``.
- ``normalised_rms`` and ``ellipse_consistency``: the checks; ``estimate_noise`` makes them on
  held-out parts of the bags and says why where it cannot (``NoiseEstimate.skipped``).
"""

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np
from scipy.optimize import nnls

from project1.core.config import DEFAULT_POSE_COVARIANCE
from project1.core.integration import IntegrationMethod, wrap_angle
from project1.core.odometry_noise import (
    AMCL_DEFAULT_ALPHAS,
    AMCL_UPDATE_MIN_A,
    AMCL_UPDATE_MIN_D,
    OdometryNoise,
    PoseCovariance,
    amcl_update_sigmas,
)
from project1.evaluation.metrics import EvaluationError, evaluate, odometry_trajectory
from project1_calibration.holdout import CutError, course_parts

METHOD = IntegrationMethod.RK
MAX_UPDATE_GAP = 0.25        # s: an update's end sample at most this long after the trigger
NOISE_SAMPLE_SPACING = 0.05  # s: consecutive ground-truth samples closer than this show its noise
MIN_NOISE_SAMPLES = 20
MIN_FOLLOWING_UPDATES = 20   # updates that follow another, to measure the ends' noise
MIN_UPDATES = 10             # updates a term needs (of those that move, or that turn)
MOVING_UPDATE = 0.5 * AMCL_UPDATE_MIN_D   # m: an update that says something per metre
TURNING_UPDATE = 0.5 * AMCL_UPDATE_MIN_A  # rad: an update that says something per radian
CHI2_95_2D = 5.991464547107979            # 95 % quantile of chi-square with 2 degrees of freedom

# Kept for a term the data cannot show (too few updates that move or turn; no ground truth):
# the course bags' estimate, rounded.
DEFAULT_NOISE = OdometryNoise(along_variance_per_metre=2e-4, across_variance_per_metre=3e-5,
                              heading_variance_per_metre=2e-4,
                              heading_variance_per_radian=4e-4,
                              position_variance_per_radian=1e-7)
DISTANCE_TERMS = ('along_variance_per_metre', 'across_variance_per_metre',
                  'heading_variance_per_metre')
TURN_TERMS = ('heading_variance_per_radian', 'position_variance_per_radian')


@dataclass
class GroundTruthNoise:
    position_variance: float    # m^2 per axis and sample
    yaw_variance: float         # rad^2 per sample


def sample_noise(samples):
    """GroundTruthNoise from the second differences of consecutive samples (the motion's
    share of them is negligible at the ground truth's rate), or zeros when too few samples
    are close together."""
    stamps = samples.stamps
    close = np.flatnonzero((np.diff(stamps[:-1]) < NOISE_SAMPLE_SPACING)
                           & (np.diff(stamps[1:]) < NOISE_SAMPLE_SPACING))
    if len(close) < MIN_NOISE_SAMPLES:
        return GroundTruthNoise(0.0, 0.0)

    def variance(values):
        second = values[close + 2] - 2.0 * values[close + 1] + values[close]
        return float(np.mean(second ** 2) / 6.0)  # a white sample's noise counts 1 + 4 + 1

    return GroundTruthNoise(0.5 * (variance(samples.x) + variance(samples.y)),
                            variance(samples.yaw))


def endpoint_yaw_variance(updates):
    """The ground truth's yaw variance at the updates' ends, or None with fewer than
    MIN_FOLLOWING_UPDATES updates that follow another. Single updates and pairs of
    consecutive ones each have the heading-error variance their path gives the model's
    terms plus twice the noise at their two ends, whatever their length: the terms and that
    noise are fitted together (_fisher_scoring), and the noise kept."""
    follows = np.flatnonzero(updates.follows)
    if len(follows) < MIN_FOLLOWING_UPDATES:
        return None
    heading, columns = updates.heading, updates.columns[:, 2, :]
    ends = np.full((len(heading), 1), 2.0)
    design = np.vstack([np.hstack([columns, ends]),
                        np.hstack([columns[follows] + columns[follows - 1], ends[follows]])])
    squared = np.concatenate([heading, heading[follows] + heading[follows - 1]]) ** 2
    solution = _fisher_scoring(design, squared, np.zeros(len(squared)),
                               np.zeros(design.shape[1]))
    return solution[-1]


def ground_truth_noise(samples, updates=None):
    """sample_noise(samples), its yaw variance raised to endpoint_yaw_variance(updates)
    where that is larger (consecutive samples share part of their noise, which their second
    differences miss)."""
    noise = sample_noise(samples)
    yaw = endpoint_yaw_variance(updates) if updates is not None else None
    if yaw is None or yaw <= noise.yaw_variance:
        return noise
    return GroundTruthNoise(noise.position_variance, yaw)


@dataclass
class AmclUpdates:
    """The errors of the odometry's motion between amcl's filter updates."""

    translation: np.ndarray     # m, |dxy| of the odometry since the last update
    rotation: np.ndarray        # rad, its heading change (signed)
    distance: np.ndarray        # m, the path length of the odometry in between (>= |dxy|)
    turned: np.ndarray          # rad, the rotation in between, summed as it came (>= |dtheta|)
    columns: np.ndarray         # (n, 3, 5): along, across, heading variance per unit of each
                                # OdometryNoise term, propagated along the update's path
    along: np.ndarray           # m, ground truth minus odometry, along the bearing
    across: np.ndarray          # m, across it (to the right, as amcl's strafe)
    heading: np.ndarray         # rad
    truth_position: np.ndarray  # m^2: the ground truth's share of the along variance
    truth_across: np.ndarray    # m^2: ... of the across variance (its yaw turns the motion)
    truth_heading: np.ndarray   # rad^2: ... of the heading variance
    stamps: np.ndarray          # wheel-clock time of each update's end
    follows: np.ndarray         # bool: the update begins on the sample the previous one ended

    def __len__(self):
        return len(self.translation)

    @classmethod
    def concatenate(cls, parts):
        parts = list(parts)
        names = [f.name for f in fields(cls)]
        if not parts:
            return cls(*(np.zeros((0, 3, 5)) if name == 'columns' else
                         np.zeros(0, dtype=bool) if name == 'follows' else np.zeros(0)
                         for name in names))
        return cls(*(np.concatenate([getattr(p, name) for p in parts]) for name in names))

    def with_truth(self, noise):
        """These updates with the ground truth's share of their variances from a
        GroundTruthNoise: its noise at both ends of each update."""
        n = len(self)
        return replace(self, truth_position=np.full(n, 2.0 * noise.position_variance),
                       truth_across=2.0 * noise.position_variance
                       + self.translation ** 2 * noise.yaw_variance,
                       truth_heading=np.full(n, 2.0 * noise.yaw_variance))


def amcl_updates(course, geometry, extrinsics, truth=None, update_min_d=AMCL_UPDATE_MIN_D,
                 update_min_a=AMCL_UPDATE_MIN_A):
    """AmclUpdates of a Course with ground truth (project1_calibration.fit), the ground
    truth's share from ``truth`` (a GroundTruthNoise; default: ground_truth_noise of the
    course and these updates)."""
    trajectory = odometry_trajectory(course.stamps, course.ticks, geometry, METHOD)
    samples = course.ground_truth
    times = samples.stamps - extrinsics.time_offset
    inside = (times >= trajectory.stamps[0]) & (times <= trajectory.stamps[-1])
    times = times[inside]
    bx, by, btheta = extrinsics.base_from_marker((samples.x[inside], samples.y[inside],
                                                  samples.yaw[inside]))
    # The update triggers on the odometry, message by message, as amcl's does.
    ox, oy, otheta = trajectory.x, trajectory.y, trajectory.theta
    # What the model grows with: the path and the rotation as they come (a robot that goes
    # and comes back between two updates travelled more than their distance).
    path = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(ox), np.diff(oy)))))
    turning = np.concatenate(([0.0], np.cumsum(np.abs(np.diff(otheta)))))
    rows = []
    begin = None  # index into the samples of the last update
    anchor = 0    # index into the odometry of the last update
    k = 0
    count = len(ox)
    while k < count:
        if begin is None:
            # (Re)start at the first sample at or after this odometry stamp.
            j = int(np.searchsorted(times, trajectory.stamps[k]))
            if j >= len(times):
                break
            begin = j
            anchor = int(np.searchsorted(trajectory.stamps, times[j], side='right')) - 1
            k = anchor + 1
            continue
        if abs(ox[k] - ox[anchor]) > update_min_d or abs(oy[k] - oy[anchor]) > update_min_d \
                or abs(otheta[k] - otheta[anchor]) > update_min_a:
            j = int(np.searchsorted(times, trajectory.stamps[k]))
            if j >= len(times) or times[j] - trajectory.stamps[k] > MAX_UPDATE_GAP:
                begin = None  # no truth at this update: start again after it
                k += 1
                continue
            rows.append(_update_row(trajectory, times, bx, by, btheta, begin, j))
            begin = j
            anchor = int(np.searchsorted(trajectory.stamps, times[j], side='right')) - 1
            k = anchor + 1
            continue
        k += 1
    if not rows:
        return AmclUpdates.concatenate([])
    rows = np.array(rows)
    translation = rows[:, 0]
    begin_times, end_times = rows[:, 6], rows[:, 5]
    distance = np.interp(end_times, trajectory.stamps, path) - \
        np.interp(begin_times, trajectory.stamps, path)
    turned = np.interp(end_times, trajectory.stamps, turning) - \
        np.interp(begin_times, trajectory.stamps, turning)
    columns = np.stack([_unit_columns(trajectory, begin, end, rows[k, 7])
                        for k, (begin, end) in enumerate(zip(begin_times, end_times))])
    zeros = np.zeros(len(rows))
    updates = AmclUpdates(
        translation=translation, rotation=rows[:, 1], columns=columns,
        distance=np.maximum(distance, translation),
        turned=np.maximum(turned, np.abs(rows[:, 1])), along=rows[:, 2], across=rows[:, 3],
        heading=rows[:, 4], truth_position=zeros, truth_across=zeros, truth_heading=zeros,
        stamps=end_times, follows=np.concatenate(([False], begin_times[1:] == end_times[:-1])))
    return updates.with_truth(truth or ground_truth_noise(samples, updates))


def _update_row(trajectory, times, bx, by, btheta, i, j):
    """(translation, rotation, along, across, heading errors, end time) of the motion from
    sample i to sample j, the odometry interpolated at the samples' times."""
    (x0, x1), (y0, y1), (t0, t1) = trajectory.at(np.array([times[i], times[j]]))
    dx, dy = x1 - x0, y1 - y0
    translation = math.hypot(dx, dy)
    bearing = math.atan2(dy, dx)
    # the truth's motion, turned so that its start heading is the odometry's
    turn = t0 - btheta[i]
    c, s = math.cos(turn), math.sin(turn)
    gx, gy = bx[j] - bx[i], by[j] - by[i]
    ex, ey = c * gx - s * gy - dx, s * gx + c * gy - dy
    cb, sb = math.cos(bearing), math.sin(bearing)
    return (translation, t1 - t0, ex * cb + ey * sb, ex * sb - ey * cb,
            wrap_angle((btheta[j] - btheta[i]) - (t1 - t0)), times[j], times[i], bearing)


UNIT_MODELS = [OdometryNoise(**{key: float(key == term) for key in OdometryNoise.keys()})
               for term in OdometryNoise.keys()]


def _unit_columns(trajectory, begin, end, bearing):
    """(3, 5): the along, across (of ``bearing``) and heading variances of the odometry's
    motion from ``begin`` to ``end`` per unit of each term, propagated step by step as the
    node does (a path that curves or comes back mixes along and across, and its heading
    errors swing its later steps)."""
    inside = (trajectory.stamps > begin) & (trajectory.stamps < end)
    x0, y0, t0 = trajectory.at(np.array([begin, end]))
    xs = np.concatenate(([x0[0]], trajectory.x[inside], [x0[1]])).tolist()
    ys = np.concatenate(([y0[0]], trajectory.y[inside], [y0[1]])).tolist()
    ts = np.concatenate(([t0[0]], trajectory.theta[inside], [t0[1]])).tolist()
    c, s = math.cos(bearing), math.sin(bearing)
    out = np.zeros((3, 5))
    for k, model in enumerate(UNIT_MODELS):
        propagation = PoseCovariance(model)
        for i in range(1, len(xs)):
            propagation.step(xs[i] - xs[i - 1], ys[i] - ys[i - 1], ts[i] - ts[i - 1],
                             0.0, 0.0, 1.0)
        xx, xy, _, yy, _, tt = propagation.snapshot()[:6]
        out[0, k] = c * c * xx + 2 * c * s * xy + s * s * yy
        out[1, k] = s * s * xx - 2 * c * s * xy + c * c * yy
        out[2, k] = tt
    return out


def _model_part(noise, updates):
    terms = np.array([noise.as_dict()[key] for key in OdometryNoise.keys()])
    # (a projection of a covariance is >= 0; clipped for the last bit of rounding)
    return tuple(np.maximum(updates.columns[:, k, :] @ terms, 0.0) for k in range(3))


def model_variances(noise, updates):
    """(along, across, heading) variances the model and the ground truth's noise give."""
    along, across, heading = _model_part(noise, updates)
    return (along + updates.truth_position, across + updates.truth_across,
            heading + updates.truth_heading)


@dataclass
class NoiseFit:
    noise: OdometryNoise
    held: dict            # term -> why it kept its default
    updates: int
    moving: int
    turning: int
    truth: GroundTruthNoise = None


def fit_noise(updates, truth=None, default=DEFAULT_NOISE):
    """NoiseFit: the maximum-likelihood OdometryNoise of AmclUpdates, a term the updates
    cannot show (fewer than MIN_UPDATES that move, or that turn) held at ``default``."""
    moving = int(np.count_nonzero(updates.distance >= MOVING_UPDATE))
    turning = int(np.count_nonzero(updates.turned >= TURNING_UPDATE))
    held = {}
    if moving < MIN_UPDATES:
        for term in DISTANCE_TERMS:
            held[term] = ('too little travel: %d update(s) of %g m or more (need %d)'
                          % (moving, MOVING_UPDATE, MIN_UPDATES))
    if turning < MIN_UPDATES:
        for term in TURN_TERMS:
            held[term] = ('too little turning: %d update(s) of %.2f rad or more (need %d)'
                          % (turning, TURNING_UPDATE, MIN_UPDATES))
    free = [term for term in OdometryNoise.keys() if term not in held]
    if not free:
        return NoiseFit(default, held, len(updates), moving, turning, truth)
    values = default.as_dict()
    values.update(zip(free, _scoring_fit(updates, free, default)))
    return NoiseFit(OdometryNoise(**values), held, len(updates), moving, turning, truth)


def _design(updates):
    """Each error's variance as (columns over OdometryNoise.keys(), known part), stacked
    along, across, heading: variance = columns . terms + known."""
    columns = updates.columns
    return (np.vstack([columns[:, 0, :], columns[:, 1, :], columns[:, 2, :]]),
            np.concatenate([updates.truth_position, updates.truth_across, updates.truth_heading]),
            np.concatenate([updates.along, updates.across, updates.heading]) ** 2)


def _scoring_fit(updates, free, default, iterations=50):
    """Maximum likelihood of variances linear in the terms (a zero-mean normal error each):
    Fisher scoring, i.e. least squares of the squared errors on the variances weighted by
    1 / variance^2, repeated with the new variances; terms kept >= 0 (non-negative least
    squares). The held terms stay at ``default``'s values."""
    columns, known, squared = _design(updates)
    keys = OdometryNoise.keys()
    index = [keys.index(term) for term in free]
    fixed = [k for k in range(len(keys)) if k not in index]
    values = np.array([default.as_dict()[key] for key in keys])
    known = known + columns[:, fixed] @ values[fixed]
    return _fisher_scoring(columns[:, index], squared, known, values[index])


def _fisher_scoring(design, squared, known, start, iterations=50):
    """[terms >= 0] that make ``design @ terms + known`` the variances of zero-mean normal
    errors whose squares are ``squared``, by maximum likelihood, from ``start``."""
    scale = np.maximum(np.abs(design).max(axis=0), 1e-12)
    terms = start
    for _ in range(iterations):
        variance = np.maximum(design @ terms + known, 1e-18)
        weight = 1.0 / variance
        solution, _ = nnls(design / scale * weight[:, None], (squared - known) * weight)
        solution = solution / scale
        if np.allclose(solution, terms, rtol=1e-6, atol=1e-15):
            terms = solution
            break
        terms = solution
    return [float(v) for v in terms]


def normalised_rms(sigmas, updates):
    """(along, across, heading) RMS of the errors over the standard deviations claimed for
    them, the ground truth's noise included (1.0 is honest)."""
    sa, sc, sh = sigmas
    return tuple(float(np.sqrt(np.mean((error ** 2) / (sigma ** 2 + truth))))
                 for error, sigma, truth in ((updates.along, sa, updates.truth_position),
                                             (updates.across, sc, updates.truth_across),
                                             (updates.heading, sh, updates.truth_heading)))


def model_sigmas(noise, updates):
    along, across, heading = _model_part(noise, updates)
    return np.sqrt(along), np.sqrt(across), np.sqrt(heading)


def alpha_sigmas(alphas, updates):
    return amcl_update_sigmas(alphas, updates.translation, updates.rotation)


def diagonal_sigmas(diagonal, updates):
    """What a fixed pose covariance says of a motion between two poses: the variance of the
    difference of two poses that each carry it."""
    n = len(updates)
    return (np.full(n, math.sqrt(2.0 * diagonal[0])), np.full(n, math.sqrt(2.0 * diagonal[1])),
            np.full(n, math.sqrt(2.0 * diagonal[5])))


class CheckError(ValueError):
    """A check of the noise model that cannot be made on these data; the message says why
    in one line."""


@dataclass
class EllipseCheck:
    inside: float        # share of ground-truth positions inside the 95 % ellipse
    sigma_ratio: float   # RMS of the ellipses' sigma over the RMS position error
    samples: int
    rms_error: float
    times: np.ndarray = None
    normalised: np.ndarray = None  # Mahalanobis distance of each sample's position error
    covariances: np.ndarray = None  # (n, 3): xx, xy, yy in the world at each sample


def covariance_along(trajectory, noise):
    """(n, 6) PoseCovariance snapshots' pose part after each odometry pose, from 0."""
    propagation = PoseCovariance(noise)
    out = np.zeros((len(trajectory.stamps), 6))
    x, y, theta, stamps = (trajectory.x.tolist(), trajectory.y.tolist(),
                           trajectory.theta.tolist(), trajectory.stamps.tolist())
    for k in range(1, len(x)):
        dt = stamps[k] - stamps[k - 1]
        dx, dy = x[k] - x[k - 1], y[k] - y[k - 1]
        # the body velocity only feeds the twist covariance, not needed here
        propagation.step(dx, dy, theta[k] - theta[k - 1], 0.0, 0.0, dt)
        out[k] = propagation.snapshot()[:6]
    return out


def ellipse_consistency(course, geometry, extrinsics, noise=None, diagonal=None,
                        truth=None):
    """EllipseCheck of the position covariance gained since the start of a Course (the
    model's, or a fixed ``diagonal``'s) against the errors of the odometry aligned on the
    first ground-truth pose, as the evaluation aligns it; the ground truth's own noise is
    added to every ellipse. CheckError, naming the course, when it cannot be made (fewer
    than two wheel messages, no ground truth inside the odometry's time span)."""
    if len(course.stamps) < 2:
        raise CheckError('%s: no ellipse check: %d wheel message(s), need two'
                         % (course.name, len(course.stamps)))
    if course.ground_truth is None:
        raise CheckError('%s: no ellipse check: no ground truth' % course.name)
    trajectory = odometry_trajectory(course.stamps, course.ticks, geometry, METHOD)
    try:
        evaluation = evaluate(trajectory, course.ground_truth, extrinsics)
    except EvaluationError as error:
        raise CheckError('%s: no ellipse check: %s' % (course.name, error))
    if truth is None:
        truth = ground_truth_noise(course.ground_truth,
                                   amcl_updates(course, geometry, extrinsics))
    index = np.clip(np.searchsorted(trajectory.stamps, evaluation.times, side='right') - 1,
                    0, len(trajectory.stamps) - 1)
    if noise is not None:
        covariance = covariance_along(trajectory, noise)[index]
        # odom -> world: the alignment's rotation (odom's axes are the world's turned by it)
        turn = float(np.interp(evaluation.times[0], evaluation.times, evaluation.truth_yaw)
                     - extrinsics.yaw_offset - np.interp(evaluation.times[0], trajectory.stamps,
                                                         trajectory.theta))
        c, s = math.cos(turn), math.sin(turn)
        xx, xy, yy = covariance[:, 0], covariance[:, 1], covariance[:, 3]
        wxx = c * c * xx - 2 * c * s * xy + s * s * yy
        wyy = s * s * xx + 2 * c * s * xy + c * c * yy
        wxy = c * s * (xx - yy) + (c * c - s * s) * xy
    else:
        n = len(index)
        wxx, wxy, wyy = np.full(n, diagonal[0]), np.zeros(n), np.full(n, diagonal[1])
    wxx = wxx + truth.position_variance
    wyy = wyy + truth.position_variance
    ex, ey = evaluation.error_x, evaluation.error_y
    determinant = wxx * wyy - wxy * wxy
    mahalanobis = (wyy * ex * ex - 2 * wxy * ex * ey + wxx * ey * ey) / np.maximum(determinant,
                                                                                1e-30)
    rms_error = float(np.sqrt(np.mean(ex * ex + ey * ey)))
    rms_sigma = float(np.sqrt(np.mean(wxx + wyy)))
    return EllipseCheck(inside=float(np.mean(mahalanobis <= CHI2_95_2D)),
                        sigma_ratio=rms_sigma / rms_error if rms_error > 0 else float('inf'),
                        samples=len(ex), rms_error=rms_error, times=evaluation.times,
                        normalised=np.sqrt(mahalanobis),
                        covariances=np.stack([wxx, wxy, wyy], axis=1))


# --- the estimate calibrate reports ---------------------------------------------------------

HOLDOUT_PARTS = (2, 3)   # each bag cut at standstills into halves, then thirds
# What the noise model is checked against, side by side with it: (label, amcl alphas or
# None, fixed pose covariance diagonal or None).
ALTERNATIVES = (("amcl's default alphas (0.2)", AMCL_DEFAULT_ALPHAS, None),
                ('fixed diagonal (1e-3 m^2, 1e-2 rad^2)', None, DEFAULT_POSE_COVARIANCE))


@dataclass
class Consistency:
    """The checks of one set of noise figures on held-out data."""

    label: str
    normalised_rms: tuple     # along, across, heading
    inside: float
    sigma_ratio: float


@dataclass
class NoiseEstimate:
    fit: NoiseFit
    per_bag: dict                                   # bag -> NoiseFit of that bag alone
    spread: dict                                    # term -> 1-sigma between the bags
    truth: dict                                     # bag -> its GroundTruthNoise
    holdout: dict = field(default_factory=dict)     # parts -> [Consistency] (model first)
    holdout_updates: dict = field(default_factory=dict)  # parts -> updates checked
    skipped: dict = field(default_factory=dict)     # parts -> why that check was not made


def _pooled(checks):
    inside = sum(c.inside * c.samples for c in checks) / sum(c.samples for c in checks)
    sigma = math.sqrt(sum((c.sigma_ratio * c.rms_error) ** 2 * c.samples for c in checks)
                      / sum(c.samples for c in checks))
    error = math.sqrt(sum(c.rms_error ** 2 * c.samples for c in checks)
                      / sum(c.samples for c in checks))
    return inside, sigma / error if error > 0 else float('inf')


def holdout_checks(courses, parts, geometry, extrinsics, truth, alternatives=()):
    """([Consistency], amcl updates checked): each course cut at standstills into ``parts``,
    every piece checked with the model fitted to all the others (and with each of
    ``alternatives``, see estimate_noise); ``truth``: course name -> its GroundTruthNoise.
    CutError or CheckError when the check cannot be made."""
    pieces = [course_parts(c, parts) for c in courses]
    flat = [(k, piece) for k, bag in enumerate(pieces) for piece in bag]
    piece_updates = [amcl_updates(piece, geometry, extrinsics, truth[courses[k].name])
                     for k, piece in flat]
    checked = sum(len(u) for u in piece_updates)
    if not checked:
        raise CheckError('no amcl update (%g m or %.2f rad) in any of the %d parts'
                         % (AMCL_UPDATE_MIN_D, AMCL_UPDATE_MIN_A, len(flat)))
    checks = {'model': ([], []), **{label: ([], []) for label, _, _ in alternatives}}
    for index, (k, piece) in enumerate(flat):
        rest = AmclUpdates.concatenate(u for j, u in enumerate(piece_updates) if j != index)
        model = fit_noise(rest).noise
        held_out = piece_updates[index]
        noise_truth = truth[courses[k].name]
        checks['model'][0].append((model_sigmas(model, held_out), held_out))
        checks['model'][1].append(ellipse_consistency(piece, geometry, extrinsics, model,
                                                      truth=noise_truth))
        for label, alphas, diagonal in alternatives:
            if alphas is not None:
                sigmas = alpha_sigmas(alphas, held_out)
                ellipse = ellipse_consistency(piece, geometry, extrinsics,
                                              OdometryNoise.from_amcl_alphas(alphas),
                                              truth=noise_truth)
            else:
                sigmas = diagonal_sigmas(diagonal, held_out)
                ellipse = ellipse_consistency(piece, geometry, extrinsics,
                                              diagonal=diagonal, truth=noise_truth)
            checks[label][0].append((sigmas, held_out))
            checks[label][1].append(ellipse)
    results = []
    for label, (update_checks, ellipses) in checks.items():
        pooled = AmclUpdates.concatenate(u for _, u in update_checks)
        sigmas = tuple(np.concatenate([s[i] for s, _ in update_checks]) for i in range(3))
        inside, ratio = _pooled(ellipses)
        results.append(Consistency(label, normalised_rms(sigmas, pooled), inside, ratio))
    return results, checked


def estimate_noise(courses, geometry, extrinsics, alternatives=()):
    """NoiseEstimate of the courses with ground truth, with the calibrated geometry and
    extrinsics: the model from all of them, each bag's own (and the 1-sigma spread between
    them), and the held-out checks (holdout_checks) in each of HOLDOUT_PARTS; a check that
    cannot be made is left out, and ``skipped`` says why. ``alternatives``: (label, alphas
    or None, diagonal or None) checked on the same pieces."""
    with_truth = [c for c in courses if c.ground_truth is not None]
    updates = {c.name: amcl_updates(c, geometry, extrinsics) for c in with_truth}
    truth = {c.name: ground_truth_noise(c.ground_truth, updates[c.name]) for c in with_truth}
    fit = fit_noise(AmclUpdates.concatenate(updates.values()))
    per_bag = {name: fit_noise(u) for name, u in updates.items()}
    spread = {}
    for term in OdometryNoise.keys():
        values = [getattr(f.noise, term) for f in per_bag.values() if term not in f.held]
        spread[term] = float(np.std(values, ddof=1)) if len(values) > 1 else None
    estimate = NoiseEstimate(fit, per_bag, spread, truth)
    for parts in HOLDOUT_PARTS:
        try:
            results, checked = holdout_checks(with_truth, parts, geometry, extrinsics, truth,
                                              alternatives)
        except (CutError, CheckError) as error:
            estimate.skipped[parts] = ' '.join(str(error).split())
            continue
        estimate.holdout[parts] = results
        estimate.holdout_updates[parts] = checked
    return estimate


def calibration_noise(result, alternatives=ALTERNATIVES):
    """estimate_noise of a fit.CalibrationResult's courses with its geometry and extrinsics
    (checked against ``alternatives``), or None when no course has ground truth."""
    if not any(course.ground_truth is not None for course in result.courses):
        return None
    return estimate_noise(result.courses, result.geometry, result.extrinsics, alternatives)
