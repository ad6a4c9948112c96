"""The batch calibrator: robot parameters and ground-truth extrinsics from bags (no ROS).

``calibrate(courses)`` gives a CalibrationResult (CalibrationError when nothing can be
estimated); a Course is a bag prepared by ``prepare_course``, with a note for everything
left out. From ticks and ground truth only r/N and l+w are identifiable, N only through the
rad/min field (docs/robot_and_data.md, What the data determine). Hence:

1. N from encoder ticks against the rad/min field over all wheels and bags
   (``estimate_encoder_cpr``: sums over windows of ``CPR_WINDOW`` s, the field's lag
   fitted, outliers cut).
2. Robust nonlinear least squares of the odometry against the ground truth, jointly over
   all bags, over windows each aligned on its own first ground-truth pose; the residuals
   are project1.evaluation.metrics's errors:
   a. the extrinsics (marker x, y in base_link, yaw offset, time offset) over windows of
      ``WINDOW`` s;
   b. r (N fixed at its estimate) and l+w, the extrinsics fixed, over windows of
      ``SCALE_WINDOW`` s starting every ``SCALE_WINDOW_STEP`` s.

A parameter the data cannot determine (too little translation or rotation, no rad/min
field, no ground truth, ``hold``) keeps its nominal (or given) value, with the reason.
``comparison`` gives the errors against the ground truth with nominal and calibrated values.
"""

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares

from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.kinematics import SECONDS_PER_MINUTE, TWO_PI, RobotGeometry
from project1.evaluation.metrics import (
    EvaluationError,
    GroundTruthMatch,
    WheelSteps,
    coarse_samples,
    evaluate,
    ground_truth_samples,
    increasing_stamps,
    odometry_trajectory,
    travelled_distance,
)

CPR_WINDOW = 1.0          # s per tick/rpm window
CPR_MIN_RPM = 100.0       # rad/min: slower windows say little about N
CPR_OUTLIER_MADS = 6.0
MAX_RPM_LAG = 0.2         # s searched either way for the rad/min field's lag
LAG_STEP = 0.005
MIN_CPR_WINDOWS = 5

MIN_DISTANCE = 0.5        # m travelled: r and the yaw offset need translation
MIN_ROTATION = 1.0        # rad turned: l+w and the marker offset need rotation
MIN_GROUND_TRUTH = 50     # usable ground-truth samples per bag

FIT_METHOD = IntegrationMethod.RK
HEADING_WEIGHT = 0.2      # m per rad: a heading error counts like this position error
ROBUST_SCALE = 0.05       # m: residuals beyond this are weighted down (soft L1)
FD_STEP = 1e-3            # finite-difference step in units of each parameter's scale
MAX_NFEV = 100
WINDOW = 2.0              # s: the extrinsics are fitted over windows this long
SCALE_WINDOW = 16.0       # s: r and l+w are fitted over windows this long ...
SCALE_WINDOW_STEP = 2.0   # s: ... starting this often (overlapping)
WINDOW_MARGIN = 0.5       # s of odometry beyond a window's ground truth (the offset's bound)
MIN_WINDOW_SAMPLES = 20   # ground-truth samples a window needs


@dataclass(frozen=True)
class FitParameter:
    name: str
    label: str
    unit: str
    scale: float      # a typical size of its correction (the fit works in these units)
    bounds: tuple     # physical sanity, relative to nothing: absolute values


# Order matters: it is the fit vector's order.
FIT_PARAMETERS = (
    FitParameter('wheel_radius', 'wheel radius r', 'm', 1e-3, (0.02, 0.2)),
    FitParameter('half_size_sum', 'l + w', 'm', 5e-3, (0.1, 1.0)),
    FitParameter('marker_x', 'marker x (base_link)', 'm', 1e-2, (-0.5, 0.5)),
    FitParameter('marker_y', 'marker y (base_link)', 'm', 1e-2, (-0.5, 0.5)),
    FitParameter('yaw_offset', 'yaw offset', 'rad', 1e-2, (-0.5, 0.5)),
    FitParameter('time_offset', 'time offset', 's', 1e-2, (-0.5, 0.5)),
)
FIT_NAMES = tuple(p.name for p in FIT_PARAMETERS)
EXTRINSIC_NAMES = ('marker_x', 'marker_y', 'yaw_offset', 'time_offset')
HOLDABLE = FIT_NAMES + ('encoder_cpr',)


class CalibrationError(ValueError):
    """Input that gives nothing to calibrate; the message says why in one line."""


@dataclass
class Course:
    """One bag, cleaned for calibration: times relative to its first wheel stamp."""

    name: str
    origin: float                 # wheel stamp subtracted from every time (s)
    stamps: np.ndarray            # wheel stamps, strictly increasing
    ticks: np.ndarray             # (n, 4) WHEELS order
    rpm: np.ndarray               # (n, 4) motor rad/min, NaN where absent
    ground_truth: object = None   # evaluation.GroundTruthSamples on the same time origin
    notes: list = field(default_factory=list)
    source: object = None         # the whole Course a piece was cut from (None: itself)

    @property
    def duration(self):
        return float(self.stamps[-1] - self.stamps[0])

    @property
    def whole(self):
        return self.source or self


def prepare_course(data, name=None):
    """Course from project1.bags.course.CourseData, with a note for everything left out."""
    name = name or data.path
    wheels = data.wheels
    notes = ['%d wheel message(s) skipped: %s' % (count, reason)
             for reason, count in sorted(data.skipped.items())]
    keep = increasing_stamps(wheels.stamps)
    dropped = int(np.count_nonzero(~keep))
    if dropped:
        notes.append('%d wheel message(s) left out: stamp not later than an earlier one '
                     '(non-monotonic stamps)' % dropped)
    if np.count_nonzero(keep) < 2:
        raise CalibrationError('%s: fewer than two wheel messages with increasing stamps'
                               % name)
    origin = float(wheels.stamps[keep][0])
    course = Course(name, origin, wheels.stamps[keep] - origin, wheels.position[keep],
                    wheels.velocity[keep], notes=notes)
    if data.ground_truth is None or len(data.ground_truth.stamps) == 0:
        notes.append('no ground truth (/robot/pose): used for N only')
        return course
    samples = ground_truth_samples(data.ground_truth)
    samples.stamps = samples.stamps - origin
    for reason, count in sorted(samples.excluded.items()):
        notes.append('%d ground-truth sample(s) left out: %s' % (count, reason))
    if len(samples.stamps) < MIN_GROUND_TRUTH:
        notes.append('only %d usable ground-truth sample(s): used for N only'
                     % len(samples.stamps))
        return course
    course.ground_truth = samples
    return course


@dataclass
class Estimate:
    value: float
    sigma: float        # 1-sigma; NaN-free: 0 for held values
    source: str         # what it was estimated from, or why it was held
    held: bool = False


def _rpm_integral(course):
    """(n, 4) running integral of the rad/min field over the wheel stamps (trapezoid)."""
    steps = 0.5 * (course.rpm[1:] + course.rpm[:-1]) * np.diff(course.stamps)[:, None]
    return np.vstack([np.zeros((1, 4)), np.cumsum(steps, axis=0)])


def _rpm_lag(courses):
    """How late the rad/min field reports the wheel motion (s): the shift that best fits
    the field's running integral to the tick count (on a LAG_STEP grid, refined by a
    parabola). Counts are smooth where rates are noisy, so the minimum is well defined."""
    lags = np.arange(-MAX_RPM_LAG, MAX_RPM_LAG + 0.5 * LAG_STEP, LAG_STEP)
    cost = np.zeros(len(lags))
    for course in courses:
        integral = _rpm_integral(course)
        if not np.all(np.isfinite(integral[-1])):
            continue
        inner = (course.stamps >= course.stamps[0] + MAX_RPM_LAG) & \
            (course.stamps <= course.stamps[-1] - MAX_RPM_LAG)
        times = course.stamps[inner]
        for wheel in range(4):
            ticks = course.ticks[inner, wheel] - np.mean(course.ticks[inner, wheel])
            for k, lag in enumerate(lags):
                shifted = np.interp(times + lag, course.stamps, integral[:, wheel])
                shifted -= np.mean(shifted)
                scale = np.dot(shifted, ticks) / max(np.dot(shifted, shifted), 1e-12)
                cost[k] += np.sum((ticks - scale * shifted) ** 2)
    best = int(np.argmin(cost))
    if 0 < best < len(lags) - 1:
        left, centre, right = cost[best - 1:best + 2]
        curvature = left - 2 * centre + right
        if curvature > 0:
            return float(lags[best] + 0.5 * LAG_STEP * (left - right) / curvature)
    return float(lags[best])


def _window_sums(course, lag):
    """Per window and wheel: ticks counted, and the integral (rad/min * s) of the rad/min
    field over the same window shifted by ``lag``."""
    stamps, ticks = course.stamps, course.ticks
    edges = np.unique(np.append(np.searchsorted(stamps, np.arange(stamps[0], stamps[-1],
                                                                  CPR_WINDOW)),
                                len(stamps) - 1))
    cumulative = _rpm_integral(course)
    at = stamps[edges] + lag
    integral = np.diff(np.stack([np.interp(at, stamps, cumulative[:, k]) for k in range(4)],
                                axis=1), axis=0)
    counted = np.diff(ticks[edges], axis=0)
    duration = np.diff(stamps[edges])[:, None]
    return counted.ravel(), integral.ravel(), np.repeat(duration, 4, axis=1).ravel()


def estimate_encoder_cpr(courses):
    """Estimate of N from ticks against the rad/min field, or None and the reason."""
    lag = _rpm_lag(courses)
    counted, integral, duration = (np.concatenate(parts) for parts in
                                   zip(*(_window_sums(course, lag) for course in courses)))
    finite = np.isfinite(integral)
    # Compared where finite only: a comparison with NaN warns under older numpy (1.17).
    moving = np.zeros(len(integral), bool)
    moving[finite] = np.abs(integral[finite]) >= CPR_MIN_RPM * duration[finite]
    if np.count_nonzero(moving) < MIN_CPR_WINDOWS:
        if not finite.any():
            return None, 'the wheel messages have no velocity (rad/min) field'
        return None, ('too little wheel motion: %d window(s) of %g s with a wheel over '
                      '%g rad/min (need %d)' % (np.count_nonzero(moving), CPR_WINDOW,
                                                CPR_MIN_RPM, MIN_CPR_WINDOWS))
    y = TWO_PI * SECONDS_PER_MINUTE * counted[finite]  # = N * integral, ideally
    x = integral[finite]
    first = float(np.median(y[moving[finite]] / x[moving[finite]]))
    residual = y - first * x
    spread = 1.4826 * np.median(np.abs(residual[moving[finite]]))
    inlier = np.abs(residual) <= CPR_OUTLIER_MADS * max(spread, 1e-9 * np.max(np.abs(y)))
    x, y = x[inlier], y[inlier]
    weight = np.abs(x)
    value = float(np.sum(y * np.sign(x)) / np.sum(weight))
    sigma = float(math.sqrt(np.sum((np.sign(x) * y - value * weight) ** 2)) / np.sum(weight))
    return Estimate(value, sigma, 'ticks against the rad/min field (%.0f ms late), %d '
                    'wheel-windows of %g s, %d outlier(s) cut'
                    % (1000 * lag, len(x), CPR_WINDOW, np.count_nonzero(~inlier))), None


def _motion(course, geometry):
    """(distance travelled by the ground truth, rotation turned by the odometry) of a bag."""
    trajectory = odometry_trajectory(course.stamps, course.ticks, geometry, FIT_METHOD)
    rotation = float(np.sum(np.abs(np.diff(coarse_samples(trajectory.stamps,
                                                          trajectory.theta)))))
    gt = course.ground_truth
    return travelled_distance(gt.stamps, gt.x, gt.y), rotation


def _identifiability(courses, geometry, hold):
    """Which fit parameters the motion determines: {name: reason held} for the others."""
    distance = rotation = 0.0
    for course in courses:
        d, r = _motion(course, geometry)
        distance, rotation = distance + d, rotation + r
    held = {}
    few_metres = 'too little translation (%.2f m travelled, need %g m)' % (distance, MIN_DISTANCE)
    few_turns = 'too little rotation (%.2f rad turned, need %g rad)' % (rotation, MIN_ROTATION)
    if distance < MIN_DISTANCE:
        held['wheel_radius'] = few_metres
        held['yaw_offset'] = few_metres
    if rotation < MIN_ROTATION:
        held['half_size_sum'] = few_turns + ': l+w shows only in turns'
        held['marker_x'] = held['marker_y'] = few_turns + ': the lever arm shows only in turns'
    if distance < MIN_DISTANCE and rotation < MIN_ROTATION:
        held['time_offset'] = 'the robot hardly moved'
    for name in set(hold) & set(FIT_NAMES):
        held[name] = 'held on request (--hold)'
    return held, distance, rotation


def _with_values(geometry, extrinsics, names, values):
    """(geometry, extrinsics) with the named fit parameters set (l, w by the nominal ratio)."""
    e = {}
    for name, value in zip(names, values):
        if name == 'half_size_sum':
            geometry = geometry.with_half_size_sum(value)
        elif name == 'wheel_radius':
            geometry = replace(geometry, wheel_radius=value)
        else:
            e[name] = value
    return geometry, replace(extrinsics, **e)


def parameter_value(geometry, extrinsics, name):
    """A geometry field or property (half_size_sum) or an extrinsics field, by name."""
    return getattr(geometry if hasattr(geometry, name) else extrinsics, name)


class _TrajectoryFit:
    """Residuals of the courses' (bags' or windows') odometry against their ground truth,
    for least_squares.

    Each whole course is integrated once per evaluation and every window cut from it is
    compared on that trajectory: a window aligns on its own first ground-truth pose, and the
    integration does not depend on where it starts (a rigid transform), so this equals
    integrating each window by itself, without doing it for each of the overlapping ones."""

    def __init__(self, courses, geometry, extrinsics, names):
        self.geometry, self.extrinsics = geometry, extrinsics
        self.names = names
        self.parameters = [p for p in FIT_PARAMETERS if p.name in names]
        self.start = np.array([parameter_value(geometry, extrinsics, n) for n in names])
        self.scale = np.array([p.scale for p in self.parameters])
        wholes = list({id(course.whole): course.whole for course in courses}.values())
        self.steps = [WheelSteps(whole.stamps, whole.ticks, geometry) for whole in wholes]
        nominal = [steps.trajectory(geometry, FIT_METHOD) for steps in self.steps]
        self.matches = []  # (index of the whole course, GroundTruthMatch)
        for course in courses:
            k = next(i for i, whole in enumerate(wholes) if whole is course.whole)
            start, end = course.stamps[0], course.stamps[-1]
            self.matches.append((k, GroundTruthMatch(
                course.ground_truth, start, end, nominal[k].between(start, end).rest_until(),
                extrinsics.time_offset)))
        self.evaluations = 0

    def values(self, q):
        return self.start + self.scale * q

    def models(self, q):
        return _with_values(self.geometry, self.extrinsics, self.names, self.values(q))

    def residuals(self, q):
        self.evaluations += 1
        geometry, extrinsics = self.models(q)
        trajectories = [steps.trajectory(geometry, FIT_METHOD) for steps in self.steps]
        parts = []
        for k, match in self.matches:
            ex, ey, eyaw = match.errors(trajectories[k], extrinsics)
            parts += [ex, ey, HEADING_WEIGHT * eyaw]
        return np.concatenate(parts)

    def jacobian(self, q):
        base = self.residuals(q)
        columns = []
        for k in range(len(q)):
            moved = q.copy()
            moved[k] += FD_STEP
            columns.append((self.residuals(moved) - base) / FD_STEP)
        return np.stack(columns, axis=1)

    def bounds(self):
        low = np.array([p.bounds[0] for p in self.parameters])
        high = np.array([p.bounds[1] for p in self.parameters])
        return (low - self.start) / self.scale, (high - self.start) / self.scale

    def streams(self):
        """Lengths of the residual blocks (per course and component), for the correlation."""
        return [len(match.stamps) for _, match in self.matches for _ in range(3)]


def _correlation_time(residuals, lengths):
    """Integrated autocorrelation time (in samples) of the residual blocks, sample-weighted.

    Neighbouring ground-truth samples share the odometry's drift, so they are not
    independent; the formal covariance is scaled by this factor.
    """
    total, weight, start = 0.0, 0, 0
    for length in lengths:
        block = residuals[start:start + length]
        start += length
        block = block - np.mean(block)
        variance = np.dot(block, block)
        if length < 10 or variance == 0.0:
            continue
        spectrum = np.fft.rfft(block, 2 * length)
        acf = np.fft.irfft(spectrum * np.conj(spectrum))[:length] / variance
        negative = np.flatnonzero(acf[1:] <= 0.0)
        cut = negative[0] + 1 if len(negative) else length
        tau = 1.0 + 2.0 * np.sum(acf[1:cut])
        total += min(max(tau, 1.0), length / 2.0) * length
        weight += length
    return total / weight if weight else 1.0


def _covariance(result, fit, overlap):
    """1-sigma covariance of the fit values: Gauss-Newton with robust weights, scaled for
    correlated residuals and for ``overlap`` (how many windows see each sample)."""
    jac = result.jac  # least_squares scales it by the loss's weights already
    m, n = jac.shape
    z = (result.fun / ROBUST_SCALE) ** 2
    weighted = result.fun / np.sqrt(np.sqrt(1.0 + z))  # soft L1: weight (1 + z)^-1/2
    variance = float(np.dot(weighted, weighted)) / max(m - n, 1)
    tau = _correlation_time(weighted, fit.streams())
    try:
        inverse = np.linalg.inv(jac.T @ jac)
    except np.linalg.LinAlgError:
        inverse = np.linalg.pinv(jac.T @ jac)
    return inverse * variance * tau * overlap * np.outer(fit.scale, fit.scale), tau


def course_piece(course, begin, end, margin=0.0, name=None):
    """The part of a Course with the ground truth between ``begin`` and ``end`` (s, on its
    time origin) and the wheel messages up to ``margin`` s beyond them."""
    wheel = (course.stamps >= begin - margin) & (course.stamps <= end + margin)
    gt = course.ground_truth
    truth = (gt.stamps >= begin) & (gt.stamps <= end)
    samples = replace(gt.where(truth), excluded={})
    return replace(course, name=name or course.name, stamps=course.stamps[wheel],
                   ticks=course.ticks[wheel], rpm=course.rpm[wheel], ground_truth=samples,
                   notes=[], source=course.whole)


def _windows(course, geometry, length, step):
    """Pieces of ``length`` s of the course, starting every ``step`` s, that move and have
    ground truth, each a Course (aligned on its own first ground-truth pose when fitted).
    A piece's odometry reaches WINDOW_MARGIN beyond its ground truth on both sides, so that
    no time offset within the bounds compares a sample with odometry held at a piece's end."""
    gt = course.ground_truth
    trajectory = odometry_trajectory(course.stamps, course.ticks, geometry, FIT_METHOD)
    pieces = []
    for begin in np.arange(course.stamps[0] + WINDOW_MARGIN,
                           course.stamps[-1] - WINDOW_MARGIN - 0.5 * length,
                           step):
        end = begin + length
        truth = np.count_nonzero((gt.stamps >= begin) & (gt.stamps <= end))
        inside = (trajectory.stamps >= begin) & (trajectory.stamps <= end)
        moved = np.count_nonzero(inside) > 1 and (
            np.hypot(np.ptp(trajectory.x[inside]), np.ptp(trajectory.y[inside])) > 0.02
            or np.ptp(trajectory.theta[inside]) > 0.05)
        if moved and truth >= MIN_WINDOW_SAMPLES:
            pieces.append(course_piece(course, begin, end, WINDOW_MARGIN))
    return pieces


def _fit(result, courses, geometry, extrinsics, names, overlap):
    """(values, 1-sigma) of ``names`` fitted to ``courses`` (``overlap``: how many of them
    see each ground-truth sample); counts, time and warnings go into ``result``."""
    fit = _TrajectoryFit(courses, geometry, extrinsics, names)
    began = time.monotonic()
    solution = least_squares(fit.residuals, np.zeros(len(names)), jac=fit.jacobian,
                             bounds=fit.bounds(), loss='soft_l1', f_scale=ROBUST_SCALE,
                             x_scale=1.0, max_nfev=MAX_NFEV)
    result.fit_seconds += time.monotonic() - began
    result.fit_iterations += int(solution.nfev)
    result.fit_evaluations += fit.evaluations
    values = fit.values(solution.x)
    covariance, result.correlation_time = _covariance(solution, fit, overlap)
    for p, value in zip(fit.parameters, values):
        low, high = p.bounds
        if min(value - low, high - value) < 1e-6 * (high - low):
            result.warnings.append('%s ended at its bound %g %s: the fit is not trustworthy'
                                   % (p.label, low if value - low < high - value else high,
                                      p.unit))
    if not solution.success:
        result.warnings.append('the trajectory fit stopped without converging: %s'
                               % solution.message)
    return values, np.sqrt(np.clip(np.diag(covariance), 0.0, None))


def _fit_windowed(result, courses, geometry, extrinsics, names, keep, length, step, why,
                  notes=None):
    """Fits ``names`` over the courses cut into windows of ``length`` s every ``step`` s (a
    course too short for one goes in whole); stores the estimates of ``keep`` in
    ``result`` (with ``notes``: name -> text added to its source) and returns (geometry,
    extrinsics) with them set. The other names are provisional: a later stage fits them
    where they show best."""
    pieces = []
    for course in courses:
        pieces += _windows(course, geometry, length, step) or [course]
    values, sigma = _fit(result, pieces, geometry, extrinsics, names, length / step)
    every = '' if step == length else ' every %g s' % step
    source = 'fit to the ground truth over %d windows of %g s%s (%s)' % (len(pieces), length,
                                                                       every, why)
    kept = {name: (float(values[k]), float(sigma[k])) for k, name in enumerate(names)
            if name in keep}
    for name, (value, s) in kept.items():
        result.estimates[name] = Estimate(value, s, source + (notes or {}).get(name, ''))
    return _with_values(geometry, extrinsics, list(kept), [v for v, _ in kept.values()])


@dataclass
class CalibrationResult:
    geometry: RobotGeometry
    extrinsics: GroundTruthExtrinsics
    estimates: dict             # parameter name -> Estimate (FIT_NAMES, encoder_cpr, gear_ratio)
    courses: list
    fit_seconds: float = 0.0
    fit_iterations: int = 0
    fit_evaluations: int = 0
    correlation_time: float = 1.0
    distance: float = 0.0
    rotation: float = 0.0
    warnings: list = field(default_factory=list)

    @property
    def estimated(self):
        return [name for name, estimate in self.estimates.items() if not estimate.held]


def calibrate(courses, nominal=None, nominal_extrinsics=None, hold=()):
    """CalibrationResult for a list of Course; CalibrationError if nothing is identifiable."""
    geometry = nominal or RobotGeometry()
    extrinsics = nominal_extrinsics or GroundTruthExtrinsics()
    unknown = sorted(set(hold) - set(HOLDABLE))
    if unknown:
        raise CalibrationError('cannot hold %s: the parameters are %s'
                               % (', '.join(unknown), ', '.join(HOLDABLE)))
    estimates = {'gear_ratio': Estimate(geometry.gear_ratio, 0.0, 'held: T is not separable '
                                        'from r (ticks give r/(N T), rpm gives N)', True)}
    warnings = []
    if 'encoder_cpr' in hold:
        cpr, why = None, 'held on request (--hold)'
    else:
        cpr, why = estimate_encoder_cpr(courses)
    if cpr is None:
        estimates['encoder_cpr'] = Estimate(geometry.encoder_cpr, 0.0, 'held: ' + why, True)
    else:
        estimates['encoder_cpr'] = cpr
        geometry = replace(geometry, encoder_cpr=cpr.value)
    radius_note = '' if cpr else ' (with N held, r stands for r/N times N)'

    with_truth = [course for course in courses if course.ground_truth is not None]
    result = CalibrationResult(geometry, extrinsics, estimates, courses, warnings=warnings)
    if not with_truth:
        for p in FIT_PARAMETERS:
            estimates[p.name] = Estimate(parameter_value(geometry, extrinsics, p.name), 0.0,
                                         'held: no bag has usable ground truth', True)
        _check_anything_estimated(result)
        return result

    held, result.distance, result.rotation = _identifiability(with_truth, geometry, hold)
    names = [p.name for p in FIT_PARAMETERS if p.name not in held]
    for name, reason in held.items():
        estimates[name] = Estimate(parameter_value(geometry, extrinsics, name), 0.0,
                                   'held: ' + reason, True)
    local = [name for name in names if name in EXTRINSIC_NAMES]
    if local:
        geometry, extrinsics = _fit_windowed(result, with_truth, geometry, extrinsics, names,
                                             local, WINDOW, WINDOW, 'no drift to absorb')
        names = [name for name in names if name not in local]
    if names:
        geometry, extrinsics = _fit_windowed(
            result, with_truth, geometry, extrinsics, names, names, SCALE_WINDOW,
            SCALE_WINDOW_STEP, 'the yaw the wheels miss has no time to bend the path',
            {'wheel_radius': radius_note})
    result.geometry, result.extrinsics = geometry, extrinsics
    _check_anything_estimated(result)
    return result


def _check_anything_estimated(result):
    if not result.estimated:
        reasons = '; '.join('%s %s' % (name, e.source) for name, e in result.estimates.items()
                            if name != 'gear_ratio')
        raise CalibrationError('nothing could be estimated: ' + reasons)


NOMINAL, CALIBRATED = 'nominal', 'calibrated'
REPORT_METHODS = (IntegrationMethod.EULER, IntegrationMethod.RK)


def course_evaluations(course, geometry, extrinsics, methods=REPORT_METHODS):
    """{method: Evaluation} of a course with given parameters (EvaluationError if none)."""
    if course.ground_truth is None:
        raise EvaluationError('%s has no usable ground truth' % course.name)
    return {method: evaluate(odometry_trajectory(course.stamps, course.ticks, geometry,
                                                 method), course.ground_truth, extrinsics)
            for method in methods}


def comparison(result, nominal=None, nominal_extrinsics=None):
    """{course name: {NOMINAL/CALIBRATED: {method: Evaluation}}} for the bags with truth."""
    nominal = nominal or RobotGeometry()
    nominal_extrinsics = nominal_extrinsics or GroundTruthExtrinsics()
    table = {}
    for course in result.courses:
        if course.ground_truth is None:
            continue
        table[course.name] = {
            NOMINAL: course_evaluations(course, nominal, nominal_extrinsics),
            CALIBRATED: course_evaluations(course, result.geometry, result.extrinsics)}
    return table

