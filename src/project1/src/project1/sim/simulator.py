"""A simulated mecanum robot recording in the course format, from known true parameters.

``simulate(SimulationConfig(...))`` returns a ``Recording``: encoder ticks and noisy motor
rad/min at ~49 Hz with jitter, a noisy ~170 Hz OptiTrack marker pose with dropouts, and
the true poses, all from one smooth body-twist profile. The true pose is integrated with
integration.exact_step on a 1 ms grid of piecewise-constant twists and the wheel angles
from the same twists through MecanumKinematics, so the two agree exactly; the only
differences an odometry sees are those of the real data (sampling, tick quantisation,
rpm noise, ground-truth noise, extrinsics). Deterministic for a seed; numpy only, no ROS.
The ``simulate_bag`` command (project1.tools.simulate_bag) writes it as a bag.
"""

import math
import os
from dataclasses import dataclass, field

import numpy as np
import yaml

from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import exact_step, wrap_angle
from project1.core.kinematics import MecanumKinematics, RobotGeometry
from project1.core.params_file import SIMULATION_SECTION, write_params_file

TRAJECTORIES = ('line', 'rotate', 'freestyle')

GRID_STEP = 0.001      # s, the true motion's integration step
REST_AT_ENDS = 1.0     # s at rest at the start and the end, as in the course bags
MAX_ACCELERATION = 0.5          # m/s^2 of the segment ramps
MAX_ANGULAR_ACCELERATION = 2.0  # rad/s^2
MIN_RAMP = 0.3                  # s


@dataclass(frozen=True)
class SimulationConfig:
    geometry: RobotGeometry = field(default_factory=RobotGeometry)  # the TRUE parameters
    extrinsics: GroundTruthExtrinsics = field(default_factory=GroundTruthExtrinsics)
    trajectory: str = 'line'   # line | rotate | freestyle
    duration: float = 60.0     # s
    seed: int = 0
    start_time: float = 1649348542.0  # wheel clock at the first message (s)
    initial_pose: tuple = (0.0, 0.0, 0.0)  # robot (base_link) pose in world at the start
    wheel_rate: float = 49.0   # Hz; intervals jitter by 2 %, within -14 % and +13 % ...
    wheel_late_probability: float = 0.003  # ... except rare late ones (1.25-1.95 periods)
    ground_truth_rate: float = 170.0  # Hz
    ground_truth_jitter: float = 0.002  # s, uniform +- on each pose stamp
    dropouts_per_minute: float = 4.0   # ground-truth gaps ...
    max_dropout: float = 0.2           # ... of 0.05 s up to this long
    position_noise: float = 0.001      # m, std of the marker position
    yaw_noise: float = 0.005           # rad, std of the marker yaw
    tilt_noise: float = 0.005          # rad, std of the marker roll and pitch
    marker_height: float = 0.37        # m
    # The course bags' velocity field is integer rad/min. Against the tick rate it is
    # ~60 ms late and scatters by ~30 rad/min (bag1, bag2: residual of a 0.2 s window
    # average, 3 samples of lag; part of that is tick quantisation), and it reads exactly
    # 0 when the wheel stands still.
    rpm_noise: float = 35.0            # rad/min, std of white noise
    rpm_lag: float = 0.06              # s, the velocity field reports the speed this long ago
    tick_offset_range: tuple = (10000, 20000)  # encoder counts at the start
    # Yaw (rad) the robot turns per metre it moves forward and per metre to its left that its
    # wheels do not show (roller slip). The course bags show about (0.004, -0.017): bag1
    # turns by +0.035 rad over a 2.1 m move to the right and -0.043 rad over 2.2 m to the left.
    unseen_yaw_per_metre: tuple = (0.0, 0.0)
    # Random slip of known statistics (a project1.core.odometry_noise.OdometryNoise, None: none):
    # every 1 ms of true motion moves along, across and turns by independent normal amounts
    # of the model's variances for that bit of motion, which the wheels do not show.
    slip_noise: object = None

    def __post_init__(self):
        if self.trajectory not in TRAJECTORIES:
            raise ValueError('trajectory must be one of %s, got %r'
                             % (', '.join(TRAJECTORIES), self.trajectory))
        if not (math.isfinite(self.duration) and self.duration >= 4 * REST_AT_ENDS):
            raise ValueError('duration must be at least %g s, got %r'
                             % (4 * REST_AT_ENDS, self.duration))
        for name in ('wheel_rate', 'ground_truth_rate'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError('%s must be finite and positive, got %r' % (name, value))
        if len(self.initial_pose) != 3 or not all(math.isfinite(v) for v in self.initial_pose):
            raise ValueError('initial_pose must be three finite numbers (x, y, theta)')
        if len(self.unseen_yaw_per_metre) != 2 or not all(
                math.isfinite(v) for v in self.unseen_yaw_per_metre):
            raise ValueError('unseen_yaw_per_metre must be two finite numbers (forward, left)')


@dataclass
class Recording:
    config: SimulationConfig
    wheel_stamps: np.ndarray    # (n,) s, wheel clock
    wheel_position: np.ndarray  # (n, 4) cumulative integer ticks as floats, WHEELS order
    wheel_velocity: np.ndarray  # (n, 4) motor rad/min with noise, integer-valued
    true_pose: np.ndarray       # (n, 3) robot x, y, theta (continuous) in world at wheel_stamps
    gt_stamps: np.ndarray       # (m,) s, ground-truth clock (= wheel clock + time_offset)
    gt_true_times: np.ndarray   # (m,) s, wheel clock of the same instants
    gt_position: np.ndarray     # (m, 3) marker x, y, z in world, with noise
    gt_orientation: np.ndarray  # (m, 4) marker quaternion x, y, z, w, with noise
    gt_yaw: np.ndarray          # (m,) marker yaw in (-pi, pi], with noise
    gt_true_pose: np.ndarray    # (m, 3) robot pose in world at gt_true_times, no noise


def _ramped(t, start, duration, ramp):
    """0 -> 1 -> 0 over [start, start + duration] with half-cosine ramps.

    Its integral is duration - ramp."""
    s = t - start
    rise = 0.5 * (1.0 - np.cos(np.pi * np.clip(s / ramp, 0.0, 1.0)))
    fall = 0.5 * (1.0 - np.cos(np.pi * np.clip((duration - s) / ramp, 0.0, 1.0)))
    return np.minimum(rise, fall)


class _Moves:
    """A sequence of ramped constant-twist moves separated by pauses."""

    def __init__(self):
        self.moves = []  # (start, duration, ramp, vx, vy, omega)

    def add(self, start, duration, ramp, vx=0.0, vy=0.0, omega=0.0):
        self.moves.append((start, duration, ramp, vx, vy, omega))

    def twist(self, t):
        twist = np.zeros((3, len(t)))
        for start, duration, ramp, vx, vy, omega in self.moves:
            inside = (t > start) & (t < start + duration)
            shape = _ramped(t[inside], start, duration, ramp)
            twist[:, inside] += np.outer((vx, vy, omega), shape)
        return twist


def _linear_ramp(speed):
    return max(MIN_RAMP, speed * math.pi / (2.0 * MAX_ACCELERATION))


def _angular_ramp(rate):
    return max(MIN_RAMP, rate * math.pi / (2.0 * MAX_ANGULAR_ACCELERATION))


_LINE_DIRECTIONS = [(math.cos(a), math.sin(a)) for a in np.arange(8) * math.pi / 4]


def _line_moves(rng, end):
    """Forward, backward, lateral and diagonal segments, no rotation (like bag1)."""
    moves, t, position = _Moves(), REST_AT_ENDS, np.zeros(2)
    while True:
        speed = rng.uniform(0.1, 0.25)
        ramp = _linear_ramp(speed)
        duration = max(2.0 * ramp, rng.uniform(1.5, 4.0))
        if t + duration > end - REST_AT_ENDS:
            return moves
        if np.hypot(*position) > 1.0:  # head back so the robot stays in the capture area
            direction = min(_LINE_DIRECTIONS, key=lambda d: np.dot(d, position))
        else:
            direction = _LINE_DIRECTIONS[rng.integers(len(_LINE_DIRECTIONS))]
        moves.add(t, duration, ramp, vx=speed * direction[0], vy=speed * direction[1])
        position += speed * (duration - ramp) * np.asarray(direction)
        t += duration + rng.uniform(0.3, 1.0)


def _rotate_moves(rng, end):
    """Forward segments and in-place rotations (like bag2)."""
    moves, t = _Moves(), REST_AT_ENDS
    position, heading, turn_sign, forward = np.zeros(2), 0.0, 1.0, True
    while True:
        if forward:
            speed = rng.uniform(0.15, 0.25)
            ramp = _linear_ramp(speed)
            duration = max(2.0 * ramp, rng.uniform(2.0, 4.0))
            twist = dict(vx=speed)
        else:
            rate = rng.uniform(0.4, 0.8)
            ramp = _angular_ramp(rate)
            if np.hypot(*position) > 1.5:  # turn towards the start
                angle = wrap_angle(math.atan2(-position[1], -position[0]) - heading)
            else:
                if rng.uniform() > 0.7:  # mostly one way, so the heading wraps through pi
                    turn_sign = -turn_sign
                angle = turn_sign * rng.uniform(math.pi / 3, math.pi)
            angle = math.copysign(max(abs(angle), math.pi / 4), angle)
            duration = max(2.0 * ramp, abs(angle) / rate + ramp)
            twist = dict(omega=math.copysign(abs(angle) / (duration - ramp), angle))
        if t + duration > end - REST_AT_ENDS:
            return moves
        moves.add(t, duration, ramp, **twist)
        if forward:
            position += speed * (duration - ramp) * np.array([math.cos(heading), math.sin(heading)])
        else:
            heading += angle
        forward = not forward
        t += duration + rng.uniform(0.3, 1.0)


class _Freestyle:
    """Smooth combined vx, vy, omega: a few slow random sinusoids under an envelope."""

    AMPLITUDES = (0.25, 0.15, 0.5)  # vx m/s, vy m/s, omega rad/s

    def __init__(self, rng, end):
        self.end = end
        self.waves = [(amplitude / 3.0 * rng.uniform(0.6, 1.0, 3),
                       rng.uniform(0.03, 0.25, 3), rng.uniform(0.0, 2 * math.pi, 3))
                      for amplitude in self.AMPLITUDES]

    def twist(self, t):
        envelope = _ramped(t, REST_AT_ENDS, self.end - 2 * REST_AT_ENDS, 2.0)
        return np.array([envelope * sum(a * np.sin(2 * np.pi * f * t + p)
                                        for a, f, p in zip(*wave)) for wave in self.waves])


def _profile(config, rng):
    end = config.duration
    if config.trajectory == 'line':
        return _line_moves(rng, end)
    if config.trajectory == 'rotate':
        return _rotate_moves(rng, end)
    return _Freestyle(rng, end)


class _TrueMotion:
    """Piecewise-constant twists on the fine grid; exact poses and wheel angles at any time.

    The wheels turn for the profile's twist; the robot moves by it plus the yaw rate its
    wheels do not show (``unseen_yaw_per_metre`` times the body velocities)."""

    def __init__(self, config, profile, slip_rng=None):
        self.kinematics = MecanumKinematics(config.geometry)
        cells = int(math.ceil(config.duration / GRID_STEP)) + 1
        self.grid = np.arange(cells + 1) * GRID_STEP  # relative to start_time
        wheel_twist = profile.twist(self.grid[:-1] + 0.5 * GRID_STEP)  # (3, cells), mid-cell
        self.wheel_speed = np.array(self.kinematics.wheels_from_twist(*wheel_twist))  # (4, cells)
        per_forward, per_left = config.unseen_yaw_per_metre
        self.twist = np.array(wheel_twist, dtype=float)
        self.twist[2] += per_forward * self.twist[0] + per_left * self.twist[1]
        if config.slip_noise is not None:
            self._add_slip(config.slip_noise, wheel_twist, slip_rng)
        self.angle = np.hstack([np.zeros((4, 1)), np.cumsum(self.wheel_speed * GRID_STEP, axis=1)])
        poses = np.empty((cells + 1, 3))
        pose = tuple(float(v) for v in config.initial_pose)
        poses[0] = pose
        for k, (vx, vy, omega) in enumerate(self.twist.T.tolist()):
            pose = exact_step(*pose, vx, vy, omega, GRID_STEP)
            poses[k + 1] = pose
        self.poses = poses

    def _add_slip(self, noise, wheel_twist, rng):
        vx, vy, omega = wheel_twist
        speed = np.hypot(vx, vy)
        along, across, heading = noise.variances(speed * GRID_STEP, np.abs(omega) * GRID_STEP)
        cells = len(speed)
        slip_along = rng.normal(0.0, 1.0, cells) * np.sqrt(along)
        slip_across = rng.normal(0.0, 1.0, cells) * np.sqrt(across)
        slip_heading = rng.normal(0.0, 1.0, cells) * np.sqrt(heading)
        moving = speed > 0.0
        c = np.where(moving, vx / np.where(moving, speed, 1.0), 1.0)
        s = np.where(moving, vy / np.where(moving, speed, 1.0), 0.0)
        self.twist[0] += (c * slip_along - s * slip_across) / GRID_STEP
        self.twist[1] += (s * slip_along + c * slip_across) / GRID_STEP
        self.twist[2] += slip_heading / GRID_STEP

    def _cells(self, t):
        k = np.clip(np.floor(t / GRID_STEP).astype(int), 0, self.twist.shape[1] - 1)
        return k, t - self.grid[k]

    def at(self, t):
        """(pose (n, 3), wheel angles (n, 4)) at times t."""
        k, s = self._cells(t)
        twist = self.twist[:, k].T
        pose = np.array([exact_step(*self.poses[i], *twist[j], s[j])
                         for j, i in enumerate(k.tolist())]).reshape(-1, 3)
        speed = self.wheel_speed[:, k].T
        return pose, self.angle[:, k].T + speed * s[:, None]

    def wheel_speed_at(self, t):
        return self.wheel_speed[:, self._cells(t)[0]].T


def _wheel_times(config, rng):
    # The course bags' intervals: 17.7-23 ms around 20.4 ms, std 0.4 ms; the rare late ones
    # (up to 40 ms) are there so that odometry and calibration also meet longer steps.
    period = 1.0 / config.wheel_rate
    shortest = 0.86 * period
    count = int(config.duration / shortest) + 1
    intervals = np.clip(rng.normal(period, 0.02 * period, count), shortest, 1.13 * period)
    late = rng.uniform(size=count) < config.wheel_late_probability
    intervals[late] = rng.uniform(1.25 * period, 1.95 * period, late.sum())
    times = np.concatenate([[0.0], np.cumsum(intervals)])
    return times[times <= config.duration]


def _ground_truth_times(config, rng):
    period = 1.0 / config.ground_truth_rate
    times = np.arange(0.0, config.duration, period)
    times = np.sort(np.clip(times + rng.uniform(-1, 1, len(times)) * config.ground_truth_jitter,
                            0.0, config.duration))
    gaps = rng.poisson(config.dropouts_per_minute * config.duration / 60.0)
    keep = np.ones(len(times), bool)
    for start, length in zip(rng.uniform(REST_AT_ENDS, config.duration - REST_AT_ENDS, gaps),
                             rng.uniform(0.05, max(0.05, config.max_dropout), gaps)):
        # A gap of ``length`` between the samples around it: drop what lies strictly inside.
        keep &= ~((times > start) & (times < start + length - period))
    return times[keep]


def _rpm_noise(config, rng, true_rpm):
    # A standing wheel reads exactly 0 in the course bags; the noise fades in with speed.
    gate = np.clip(np.abs(true_rpm) / 50.0, 0.0, 1.0)
    return gate * rng.normal(0.0, config.rpm_noise, true_rpm.shape)


def _quaternions(roll, pitch, yaw):
    """x, y, z, w of R = Rz(yaw) Ry(pitch) Rx(roll), whose heading is exactly yaw."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy], axis=1)


def simulate(config=SimulationConfig(), profile=None):
    """The Recording of one simulated run; the same config (and seed) gives the same data.

    ``profile(config, rng)`` makes the true motion (by default, that of ``config.trajectory``):
    an object whose ``twist(t)`` gives base_link's twist (vx, vy in m/s, omega in rad/s) as a
    (3, n) array at the n times ``t`` (s from the start); ``rng`` is the simulator's random
    stream for the motion, so that the seed decides it too."""
    # Independent streams per part, so that e.g. the wheel timing is not a shifted copy
    # of the ground truth's random numbers. Seeded by entropy words, not SeedSequence.spawn,
    # whose children differ between numpy releases (1.17, ROS Noetic's, and later ones):
    # the same seed gives the same bag with either.
    trajectory = TRAJECTORIES.index(config.trajectory)
    profile_rng, wheel_rng, truth_rng = (
        np.random.default_rng(np.random.SeedSequence([config.seed, trajectory, part]))
        for part in range(3))
    slip_rng = np.random.default_rng(np.random.SeedSequence([config.seed, trajectory, 3]))
    motion = _TrueMotion(config, (profile or _profile)(config, profile_rng), slip_rng)
    kinematics = motion.kinematics

    times = _wheel_times(config, wheel_rng)
    pose, angle = motion.at(times)
    low, high = config.tick_offset_range
    offsets = wheel_rng.integers(low, high, 4).astype(float)
    ticks = np.floor(kinematics.ticks_from_wheel_angle(angle)) + offsets
    lagged_speed = motion.wheel_speed_at(times - config.rpm_lag)
    true_rpm = kinematics.rpm_from_wheel_speed(lagged_speed)
    rpm = np.round(true_rpm + _rpm_noise(config, wheel_rng, true_rpm))

    gt_times = _ground_truth_times(config, truth_rng)
    gt_pose = motion.at(gt_times)[0]
    count = len(gt_times)
    # Contiguous copies of the columns: numpy's SIMD sin/cos give results differing in the
    # last bit on strided input depending on memory alignment, which would break determinism.
    marker_x, marker_y, marker_yaw = config.extrinsics.marker_from_base(
        np.ascontiguousarray(gt_pose.T))
    position = np.stack([marker_x, marker_y, np.full(count, config.marker_height)], axis=1) \
        + truth_rng.normal(0.0, config.position_noise, (count, 3))
    yaw = -wrap_angle(-(marker_yaw + truth_rng.normal(0.0, config.yaw_noise, count)))  # (-pi, pi]
    tilt = truth_rng.normal(0.0, config.tilt_noise, (2, count))
    start = config.start_time
    return Recording(
        config=config, wheel_stamps=start + times, wheel_position=ticks, wheel_velocity=rpm,
        true_pose=pose,
        gt_stamps=start + gt_times + config.extrinsics.time_offset,
        gt_true_times=start + gt_times, gt_position=position,
        gt_orientation=_quaternions(tilt[0], tilt[1], yaw), gt_yaw=yaw, gt_true_pose=gt_pose)


def write_true_params(path, config, bag_name):
    """The true-parameters file of a simulated bag: the params file of its robot and marker,
    and under ``simulation:`` the yaw per metre its wheels did not show, which no robot
    parameter expresses (the params-file readers skip that section)."""
    write_params_file(path, config.geometry, config.extrinsics,
                      comment='true parameters of the simulated bag %s\n'
                              '(trajectory %s, seed %d, duration %g s)%s'
                              % (bag_name, config.trajectory, config.seed, config.duration,
                                 '' if config.slip_noise is None else
                                 '\nodometry_noise: the slip simulated'),
                      noise=config.slip_noise)
    forward, left = config.unseen_yaw_per_metre
    with open(path, 'a') as stream:
        stream.write('# yaw (rad) per metre forward and per metre left the wheels do not show\n')
        yaml.safe_dump({SIMULATION_SECTION: {'unseen_yaw_per_metre_forward': float(forward),
                                             'unseen_yaw_per_metre_left': float(left)}},
                       stream, default_flow_style=False, sort_keys=False)


def true_params_path(bag_path):
    """OUT.true.yaml beside OUT.bag."""
    root, extension = os.path.splitext(bag_path)
    return (root if extension == '.bag' else bag_path) + '.true.yaml'
