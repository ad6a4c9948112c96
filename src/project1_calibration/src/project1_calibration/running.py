"""Running estimates of N, r and l+w from synchronised wheel/ground-truth pairs (no ROS).

``RunningCalibration.update`` takes one pair at a time; ``estimates`` gives the
RunningEstimates so far (NaN until MIN_STEPS informative steps):

- N = dticks/dt * 2*pi*60 / rpm: as a ratio of sums over all informative steps and wheels
  (sum of |ticks| against the sum of |rpm * dt|);
- r from the body velocity against the wheel speeds (R = 4 Vx / (sum of u)), and l+w from
  the turn rate (omega = r / (4 (l+w)) * (-u_fl + u_fr - u_rl + u_rr)), both as running
  least squares through the origin of the ground truth's twist against the twist
  ``MecanumKinematics`` gives for a unit robot (r = N = l+w = 1). The wheel speeds come
  from ticks, so what the ground truth determines is r/N (docs/robot_and_data.md, What the
  data determine); r is that times the running N.
- the body velocities from the ground truth are differences of two poses (the base pose
  under the marker, through the extrinsics) over at least ``min_interval`` seconds, rotated
  into the body frame at the mid heading, the yaw difference wrapped.

A step is rejected, with a reason, when it carries no information (the ground truth holds
a repeated pose, a dropout longer than ``max_interval``, a malformed wheel message, stamps
going backwards) or is used only for the estimates it informs (at rest: for none; no
rotation: not for l+w; wheels slower than ``min_rpm``: not for N).
"""

import enum
import math
from dataclasses import dataclass

from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import wrap_angle
from project1.core.kinematics import (
    SECONDS_PER_MINUTE,
    TWO_PI,
    WHEELS,
    MecanumKinematics,
    RobotGeometry,
)
from project1.core.odometry import Skip, WheelReader

MIN_STEPS = 20  # informative steps before an estimate is given


class Rejection(enum.Enum):
    """Why a synchronised pair did not make a step; the value is the sentence a log says."""

    FIRST = 'first pair: baseline set'
    MALFORMED = 'malformed JointState'
    NON_FINITE_POSE = 'ground-truth pose is NaN or infinite'
    HELD_POSE = 'ground truth repeats its last pose (marker lost)'
    OLD_STAMP = 'a stamp is not later than the previous pair (baseline reset)'
    DROPOUT = 'gap between pairs longer than max_interval (baseline reset)'
    SHORT = 'shorter than min_interval: pending'


@dataclass
class StepUse:
    """What one step informed."""

    cpr: bool
    radius: bool
    size: bool


@dataclass(frozen=True)
class RunningEstimates:
    encoder_cpr: float       # NaN until estimated
    cpr_steps: int
    radius_over_cpr: float   # r / N, NaN until estimated
    wheel_radius: float      # r = (r/N) * N (N nominal until estimated)
    radius_steps: int
    half_size_sum: float     # l + w, NaN until estimated
    size_steps: int
    steps: int               # steps formed
    rejected: dict           # Rejection -> count

    def geometry(self, nominal):
        """RobotGeometry with the estimated values, the nominal ones for the others
        (l and w split by the nominal ratio)."""
        values = {}
        if self.cpr_steps:
            values['encoder_cpr'] = self.encoder_cpr
        if self.radius_steps:
            values['wheel_radius'] = self.wheel_radius
        geometry = RobotGeometry.from_mapping(values, base=nominal)
        return geometry.with_half_size_sum(self.half_size_sum) if self.size_steps else geometry


class _LeastSquares:
    """y = k x through the origin, accumulated."""

    def __init__(self):
        self.xy = self.xx = 0.0
        self.count = 0

    def add(self, pairs):
        for x, y in pairs:
            self.xy += x * y
            self.xx += x * x
        self.count += 1

    @property
    def slope(self):
        return self.xy / self.xx if self.xx > 0.0 else math.nan


class RunningCalibration:
    """Feed synchronised (JointState, PoseStamped) fields with ``update``; read ``estimates``."""

    def __init__(self, nominal=None, extrinsics=None, wheel_names=WHEELS, min_interval=0.1,
                 max_interval=0.5, min_speed=0.03, min_turn_rate=0.1, min_rpm=100.0):
        for name, value in (('min_interval', min_interval), ('max_interval', max_interval),
                            ('min_speed', min_speed), ('min_turn_rate', min_turn_rate),
                            ('min_rpm', min_rpm)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value <= 0:
                raise ValueError('%s must be a finite positive number, got %r' % (name, value))
        if max_interval <= min_interval:
            raise ValueError('max_interval (%g) must be longer than min_interval (%g)'
                             % (max_interval, min_interval))
        self.nominal = nominal or RobotGeometry()
        self.extrinsics = extrinsics or GroundTruthExtrinsics()
        self.reader = WheelReader(wheel_names)
        self.min_interval, self.max_interval = float(min_interval), float(max_interval)
        self.min_speed, self.min_turn_rate = float(min_speed), float(min_turn_rate)
        self.min_rpm = float(min_rpm)
        # min_rpm as a tick rate at the nominal N (ticks, unlike rpm, are not noisy)
        self._min_ticks_per_second = min_rpm * self.nominal.encoder_cpr / (
            TWO_PI * SECONDS_PER_MINUTE)
        # The ground truth sees r/N and (r/N)/(l+w), never r, N and l+w apart: the slopes of
        # its twist against a unit robot's (r = N = l+w = 1, the nominal T) are these two.
        self._unit_robot = MecanumKinematics(RobotGeometry(
            wheel_radius=1.0, wheel_position_x=0.5, wheel_position_y=0.5, encoder_cpr=1.0,
            gear_ratio=self.nominal.gear_ratio))
        self._ticks = [0.0] * 4
        self._rpm_time = [0.0] * 4
        self._radius = _LeastSquares()
        self._turn = _LeastSquares()
        self._steps = 0
        self._cpr_count = 0
        self._rejected = {reason: 0 for reason in Rejection}
        self._baseline = None   # (wheel stamp, ticks, gt stamp, base pose) of the last step
        self._last_marker = None
        self._rpm_integral = [0.0] * 4  # rpm * dt since the baseline (rad/min * s)
        self._last = None       # (wheel stamp, rpm, gt stamp) of the last pair used

    # --- input ----------------------------------------------------------------------------

    def update(self, wheel_stamp, names, position, velocity, pose_stamp, x, y, yaw):
        """One synchronised pair: a StepUse, or the Rejection that explains why not."""
        wheels = self._wheels(names, position, velocity)
        if wheels is None:
            return self._reject(Rejection.MALFORMED)
        ticks, rpm = wheels
        marker = (x, y, yaw)
        if not all(math.isfinite(v) for v in marker + (pose_stamp,)):
            return self._reject(Rejection.NON_FINITE_POSE)
        base = self._baseline
        if base is None:
            return self._start(wheel_stamp, ticks, rpm, pose_stamp, marker, Rejection.FIRST)
        if marker == self._last_marker:
            return self._reject(Rejection.HELD_POSE)
        self._last_marker = marker
        last_wheel_stamp, _, last_pose_stamp = self._last
        if wheel_stamp <= last_wheel_stamp or pose_stamp <= last_pose_stamp:
            return self._start(wheel_stamp, ticks, rpm, pose_stamp, marker, Rejection.OLD_STAMP)
        gt_dt = pose_stamp - base[2]
        if gt_dt > self.max_interval or wheel_stamp - last_wheel_stamp > self.max_interval:
            return self._start(wheel_stamp, ticks, rpm, pose_stamp, marker, Rejection.DROPOUT)
        self._integrate_rpm(wheel_stamp, rpm, pose_stamp)
        if gt_dt < self.min_interval:
            return self._reject(Rejection.SHORT)
        use = self._step(wheel_stamp - base[0], [t - b for t, b in zip(ticks, base[1])],
                         gt_dt, base[3], self.extrinsics.base_from_marker(marker))
        self._start(wheel_stamp, ticks, rpm, pose_stamp, marker, None)
        return use

    def _wheels(self, names, position, velocity):
        """(ticks, rpm) of the four wheels, or None: the odometry's own check, with both
        fields required (N compares them)."""
        wheels = self.reader.read(names, position, velocity, require_position=True,
                                  require_velocity=True)
        return None if wheels.__class__ is Skip else wheels

    def _reject(self, reason):
        self._rejected[reason] += 1
        return reason

    def _start(self, wheel_stamp, ticks, rpm, pose_stamp, marker, reason):
        """New baseline at this pair (after a step, or after a reason to start over)."""
        self._baseline = (wheel_stamp, ticks, pose_stamp,
                          self.extrinsics.base_from_marker(marker))
        self._last_marker = marker
        self._rpm_integral = [0.0] * 4
        self._last = (wheel_stamp, rpm, pose_stamp)
        return self._reject(reason) if reason is not None else None

    def _integrate_rpm(self, wheel_stamp, rpm, pose_stamp):
        last_stamp, last_rpm, _ = self._last
        dt = wheel_stamp - last_stamp
        for k in range(4):
            self._rpm_integral[k] += 0.5 * (rpm[k] + last_rpm[k]) * dt
        self._last = (wheel_stamp, rpm, pose_stamp)

    # --- estimators -----------------------------------------------------------------------

    def _step(self, wheel_dt, tick_delta, gt_dt, start, end):
        """Adds one step to the estimators it informs. Steps are chosen by their wheel
        readings, never by the ground truth (choosing by the noisy side biases a slope)."""
        self._steps += 1
        nominal = self.nominal
        # N: |ticks| against |rpm * dt| summed over every step, not only the fast ones: the
        # field lags the ticks (~60 ms), and only complete sums over a motion cancel the lag
        for k in range(4):
            self._ticks[k] += abs(tick_delta[k])
            self._rpm_time[k] += abs(self._rpm_integral[k])
        cpr = any(abs(d) >= self._min_ticks_per_second * wheel_dt for d in tick_delta)
        self._cpr_count += cpr
        # body velocity from the ground truth: rotated into the body at the mid heading
        turn = wrap_angle(end[2] - start[2])
        heading = start[2] + 0.5 * turn
        c, s = math.cos(heading), math.sin(heading)
        dx, dy = end[0] - start[0], end[1] - start[1]
        vx, vy = (c * dx + s * dy) / gt_dt, (-s * dx + c * dy) / gt_dt
        omega = turn / gt_dt
        unit = self._unit_robot
        forward, lateral, rotation = unit.twist_from_wheels(
            *(unit.wheel_speed_from_ticks(d, wheel_dt) for d in tick_delta))
        ratio = nominal.wheel_radius / nominal.encoder_cpr
        radius = ratio * math.hypot(forward, lateral) >= self.min_speed
        if radius:
            self._radius.add(((forward, vx), (lateral, vy)))
        size = ratio * abs(rotation) / nominal.half_size_sum >= self.min_turn_rate
        if size:
            self._turn.add(((rotation, omega),))
        return StepUse(cpr, radius, size)

    def estimates(self):
        cpr_steps = self._cpr_count if self._cpr_count >= MIN_STEPS else 0
        rpm_time = sum(self._rpm_time)
        cpr = TWO_PI * SECONDS_PER_MINUTE * sum(self._ticks) / rpm_time \
            if cpr_steps >= MIN_STEPS and rpm_time > 0 else math.nan
        ratio = self._radius.slope
        cpr_used = cpr if cpr_steps else self.nominal.encoder_cpr
        turn = self._turn.slope  # = (r/N) / (l+w)
        usable_ratio = self._radius.count >= MIN_STEPS and ratio > 0.0
        size = ratio / turn \
            if usable_ratio and self._turn.count >= MIN_STEPS and turn > 0.0 \
            else math.nan
        return RunningEstimates(
            encoder_cpr=cpr, cpr_steps=cpr_steps, radius_over_cpr=ratio,
            wheel_radius=ratio * cpr_used if usable_ratio else math.nan,
            radius_steps=self._radius.count if usable_ratio else 0, half_size_sum=size,
            size_steps=self._turn.count if math.isfinite(size) else 0,
            steps=self._steps, rejected=dict(self._rejected))
