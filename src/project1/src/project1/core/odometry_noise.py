"""How the odometry's error grows with the motion, and the covariances that follow (no ROS).

``OdometryNoise`` is the model the calibration estimates from the ground truth: every bit of
motion adds an independent error (a random walk along the path), whose variance grows

- along the direction of travel: ``along_variance_per_metre`` (m^2 per metre travelled);
- across it, sideways: ``across_variance_per_metre`` (m^2 per metre travelled);
- in heading: ``heading_variance_per_metre`` (rad^2 per metre) and
  ``heading_variance_per_radian`` (rad^2 per radian turned);
- in position while turning: ``position_variance_per_radian`` (m^2 per radian, along and
  across alike).

Variances linear in the motion (not in its square) are what independent slips of each wheel
revolution add up to; they make the covariance of a path depend on its length, not on how
it is cut into steps, so the node's 50 Hz steps and amcl's 0.2 m updates agree.

``amcl_alphas`` gives ROS 1 amcl's ``odom_alpha1..5`` for its omni-corrected model at its
update thresholds; ``PoseCovariance`` propagates the pose covariance through the
integration, step by step (plain floats: it is on the node's per-message path).
"""

import math
from dataclasses import dataclass, fields

# amcl's defaults: a filter update once the odometry moved this far or turned this much.
AMCL_UPDATE_MIN_D = 0.2              # m
AMCL_UPDATE_MIN_A = math.pi / 6.0    # rad
AMCL_DEFAULT_ALPHA = 0.2             # amcl's default for every odom_alpha
AMCL_MODEL_TYPE = 'omni-corrected'

NOISE_SECTION = 'odometry_noise'
AMCL_SECTION = 'amcl'

# A standing robot's twist is not known exactly (a wheel may slip without turning): the
# twist variances never go below this ((m/s)^2, (rad/s)^2).
TWIST_VARIANCE_FLOOR = 1e-6


@dataclass(frozen=True)
class OdometryNoise:
    """Variance rates of the odometry's error (see the module text); all finite, >= 0."""

    along_variance_per_metre: float
    across_variance_per_metre: float
    heading_variance_per_metre: float
    heading_variance_per_radian: float
    position_variance_per_radian: float

    def __post_init__(self):
        for field in fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0.0:
                raise ValueError('%s/%s must be a finite number of at least 0, got %r'
                                 % (NOISE_SECTION, field.name, value))

    @classmethod
    def keys(cls):
        return tuple(field.name for field in fields(cls))

    def as_dict(self):
        return {key: float(getattr(self, key)) for key in self.keys()}

    @classmethod
    def from_mapping(cls, mapping, prefix=NOISE_SECTION + '/'):
        """The model from a mapping with every key (ValueError naming a missing, unknown or
        bad one, as ``prefix + key``)."""
        if not isinstance(mapping, dict):
            raise ValueError('%s must be a mapping of %s, got %r'
                             % (prefix.rstrip('/'), ', '.join(cls.keys()), mapping))
        for key in sorted(set(mapping) - set(cls.keys()), key=str):
            raise ValueError('%s%s is not a noise model term (the terms: %s)'
                             % (prefix, key, ', '.join(cls.keys())))
        for key in cls.keys():
            if key not in mapping:
                raise ValueError('%s%s is missing (a noise model needs all of %s)'
                                 % (prefix, key, ', '.join(cls.keys())))
            value = mapping[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value < 0.0:
                raise ValueError('%s%s must be a finite number of at least 0, got %r'
                                 % (prefix, key, value))
        return cls(**{key: float(mapping[key]) for key in cls.keys()})

    def variances(self, distance, turn):
        """(along, across, heading) variances after ``distance`` m and ``turn`` rad (>= 0);
        floats or numpy arrays."""
        position = self.position_variance_per_radian * turn
        return (self.along_variance_per_metre * distance + position,
                self.across_variance_per_metre * distance + position,
                self.heading_variance_per_metre * distance
                + self.heading_variance_per_radian * turn)

    def amcl_alphas(self, update_min_d=AMCL_UPDATE_MIN_D, update_min_a=AMCL_UPDATE_MIN_A):
        """amcl's omni-corrected alphas that give this model's variances for an update of
        ``update_min_d`` metres or ``update_min_a`` radians. amcl_odom.cpp takes, per update
        of translation t and rotation a, the standard deviations
        along sqrt(alpha3 t^2 + alpha1 a^2), across sqrt(alpha1 a^2 + alpha5 t^2), heading
        sqrt(alpha4 a^2 + alpha2 t^2): a variance rate q per metre is alpha = q / t there."""
        return {'odom_model_type': AMCL_MODEL_TYPE,
                'odom_alpha1': float(self.position_variance_per_radian / update_min_a),
                'odom_alpha2': float(self.heading_variance_per_metre / update_min_d),
                'odom_alpha3': float(self.along_variance_per_metre / update_min_d),
                'odom_alpha4': float(self.heading_variance_per_radian / update_min_a),
                'odom_alpha5': float(self.across_variance_per_metre / update_min_d)}

    @classmethod
    def from_amcl_alphas(cls, alphas, update_min_d=AMCL_UPDATE_MIN_D,
                         update_min_a=AMCL_UPDATE_MIN_A):
        """The model whose amcl_alphas are ``alphas`` (odom_alpha1..5): what they claim."""
        return cls(along_variance_per_metre=alphas['odom_alpha3'] * update_min_d,
                   across_variance_per_metre=alphas['odom_alpha5'] * update_min_d,
                   heading_variance_per_metre=alphas['odom_alpha2'] * update_min_d,
                   heading_variance_per_radian=alphas['odom_alpha4'] * update_min_a,
                   position_variance_per_radian=alphas['odom_alpha1'] * update_min_a)


def amcl_update_sigmas(alphas, translation, rotation):
    """amcl's (along, across, heading) standard deviations for an update, as amcl_odom.cpp
    computes them in its omni-corrected model; floats or numpy arrays."""
    t2, a2 = translation * translation, rotation * rotation
    a1, a2_, a3, a4, a5 = (alphas['odom_alpha%d' % k] for k in range(1, 6))
    return ((a3 * t2 + a1 * a2) ** 0.5, (a1 * a2 + a5 * t2) ** 0.5, (a4 * a2 + a2_ * t2) ** 0.5)


AMCL_DEFAULT_ALPHAS = {'odom_alpha%d' % k: AMCL_DEFAULT_ALPHA for k in range(1, 6)}


class PoseCovariance:
    """The x, y, yaw covariance of the odometry pose, propagated through each integration
    step, and the body twist's covariance of the last step.

    A step moves the pose by (dx, dy) in odom and turns it by dtheta: the earlier heading
    error swings the displacement (the step's Jacobian), and the step adds the model's
    variances along and across its direction and in heading. ``reset`` starts again from
    the initial covariance (set_pose, a time-jump reset). ``snapshot`` is the tuple
    (xx, xy, x_yaw, yy, y_yaw, yaw_yaw, twist xx, xy, yy, yaw_yaw) the messages carry."""

    __slots__ = ('noise', 'initial', '_qa', '_qc', '_qhd', '_qhr', '_qp',
                 'xx', 'xy', 'xt', 'yy', 'yt', 'tt', '_twist')

    def __init__(self, noise, initial=(0.0, 0.0, 0.0)):
        self.noise = noise
        self.initial = tuple(float(v) for v in initial)  # x, y, yaw variances
        self._qa = noise.along_variance_per_metre
        self._qc = noise.across_variance_per_metre
        self._qhd = noise.heading_variance_per_metre
        self._qhr = noise.heading_variance_per_radian
        self._qp = noise.position_variance_per_radian
        self.reset()

    def reset(self):
        self.xx, self.yy, self.tt = self.initial
        self.xy = self.xt = self.yt = 0.0
        floor = TWIST_VARIANCE_FLOOR
        self._twist = (floor, 0.0, floor, floor)

    def step(self, dx, dy, dtheta, vx, vy, dt):
        """One integration step: odom displacement (dx, dy), turn dtheta, body velocity
        (vx, vy) held over dt seconds."""
        tt, xt, yt = self.tt, self.xt, self.yt
        # F P F^T, F = [[1, 0, -dy], [0, 1, dx], [0, 0, 1]]
        self.xx += dy * (dy * tt - 2.0 * xt)
        self.xy += dx * xt - dy * yt - dx * dy * tt
        self.yy += dx * (dx * tt + 2.0 * yt)
        xt -= dy * tt
        yt += dx * tt
        distance = math.sqrt(dx * dx + dy * dy)
        turn = abs(dtheta)
        position = self._qp * turn
        along = self._qa * distance + position
        across = self._qc * distance + position
        heading = self._qhd * distance + self._qhr * turn
        if distance > 0.0:
            c, s = dx / distance, dy / distance
            self.xx += along * c * c + across * s * s
            self.yy += along * s * s + across * c * c
            self.xy += (along - across) * c * s
        else:
            self.xx += along
            self.yy += across
        self.tt = tt + heading
        self.xt, self.yt = xt, yt
        # The twist of this step: its displacement's variances over dt^2, in the body frame.
        floor = TWIST_VARIANCE_FLOOR
        speed = math.sqrt(vx * vx + vy * vy)
        scale = 1.0 / (dt * dt)
        if speed > 0.0:
            c, s = vx / speed, vy / speed
            txx = (along * c * c + across * s * s) * scale
            tyy = (along * s * s + across * c * c) * scale
            txy = (along - across) * c * s * scale
        else:
            txx, tyy, txy = along * scale, across * scale, 0.0
        self._twist = (txx + floor, txy, tyy + floor, heading * scale + floor)

    def snapshot(self):
        return (self.xx, self.xy, self.xt, self.yy, self.yt, self.tt) + self._twist


def covariance_template(diagonal):
    """The row-major 6x6 matrix with ``diagonal`` (six variances)."""
    matrix = [0.0] * 36
    for i, value in enumerate(diagonal):
        matrix[7 * i] = float(value)
    return matrix


def fill_covariances(pose, twist, snapshot):
    """Writes a PoseCovariance snapshot into the 6x6 lists ``pose`` and ``twist`` in place
    (their z, roll, pitch entries untouched)."""
    xx, xy, xt, yy, yt, tt, txx, txy, tyy, ttt = snapshot
    pose[0] = xx
    pose[1] = pose[6] = xy
    pose[5] = pose[30] = xt
    pose[7] = yy
    pose[11] = pose[31] = yt
    pose[35] = tt
    twist[0] = txx
    twist[1] = twist[6] = txy
    twist[7] = tyy
    twist[35] = ttt
