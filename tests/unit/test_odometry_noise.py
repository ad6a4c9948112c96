"""The odometry's noise model: estimated from simulated slip of known statistics, its amcl
alphas against amcl_odom.cpp's formulas, the covariance propagated by the pipeline against
a Monte Carlo of the same noise, the refusals of a bad model, and live == offline bytes."""

import io
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_calibration_batch import course_data

from project1.core.config import ConfigError, OdometryNodeConfig
from project1.core.frames import GroundTruthExtrinsics
from project1.core.kinematics import WHEELS, RobotGeometry
from project1.core.odometry_noise import (
    AMCL_UPDATE_MIN_A,
    AMCL_UPDATE_MIN_D,
    OdometryNoise,
    PoseCovariance,
    amcl_update_sigmas,
)
from project1.core.params_file import (
    ParamsFileError,
    load_noise_model,
    load_params_file,
    write_params_file,
)
from project1.evaluation.metrics import GroundTruthSamples, odometry_trajectory
from project1.sim.simulator import SimulationConfig, simulate
from project1_calibration.fit import prepare_course
from project1_calibration.holdout import jackknife_sigma
from project1_calibration.noise import (
    DEFAULT_NOISE,
    METHOD,
    AmclUpdates,
    GroundTruthNoise,
    amcl_updates,
    ellipse_consistency,
    endpoint_yaw_variance,
    fit_noise,
    sample_noise,
)

SLIP = OdometryNoise(along_variance_per_metre=4e-4, across_variance_per_metre=2e-4,
                     heading_variance_per_metre=1e-3, heading_variance_per_radian=8e-4,
                     position_variance_per_radian=5e-5)


def no_extrinsics():
    return GroundTruthExtrinsics()


def slipping_course(trajectory, seed, duration):
    config = SimulationConfig(trajectory=trajectory, seed=seed, duration=duration,
                              slip_noise=SLIP)
    return prepare_course(course_data(simulate(config), '%s-%d' % (trajectory, seed)))


def test_the_simulated_slip_is_recovered_within_20_percent():
    # moving, turning and both; ~900 updates, so that the estimates' own scatter (~5 %)
    # leaves room for a bias
    courses = [slipping_course('freestyle', 3, 600.0), slipping_course('rotate', 11, 600.0),
               slipping_course('rotate', 13, 600.0), slipping_course('line', 5, 600.0)]
    updates = AmclUpdates.concatenate(amcl_updates(c, RobotGeometry(), no_extrinsics())
                                      for c in courses)
    fit = fit_noise(updates)
    assert not fit.held
    for term, truth in SLIP.as_dict().items():
        estimate = getattr(fit.noise, term)
        assert abs(estimate / truth - 1.0) < 0.2, (term, estimate, truth)


def test_a_still_or_short_recording_keeps_the_stated_default_and_says_which_term():
    course = slipping_course('line', 6, 8.0)
    fit = fit_noise(amcl_updates(course, RobotGeometry(), no_extrinsics()))
    assert 'heading_variance_per_radian' in fit.held
    assert 'too little turning' in fit.held['heading_variance_per_radian']
    assert fit.noise.heading_variance_per_radian == DEFAULT_NOISE.heading_variance_per_radian
    assert fit.noise.position_variance_per_radian == DEFAULT_NOISE.position_variance_per_radian


def test_amcl_alphas_give_the_models_variances_at_the_thresholds():
    alphas = SLIP.amcl_alphas()
    assert alphas['odom_model_type'] == 'omni-corrected'
    along, across, heading = amcl_update_sigmas(alphas, AMCL_UPDATE_MIN_D, 0.0)
    assert along ** 2 == pytest.approx(SLIP.along_variance_per_metre * AMCL_UPDATE_MIN_D)
    assert across ** 2 == pytest.approx(SLIP.across_variance_per_metre * AMCL_UPDATE_MIN_D)
    assert heading ** 2 == pytest.approx(SLIP.heading_variance_per_metre * AMCL_UPDATE_MIN_D)
    along, across, heading = amcl_update_sigmas(alphas, 0.0, AMCL_UPDATE_MIN_A)
    assert heading ** 2 == pytest.approx(SLIP.heading_variance_per_radian * AMCL_UPDATE_MIN_A)
    assert along ** 2 == pytest.approx(SLIP.position_variance_per_radian * AMCL_UPDATE_MIN_A)
    assert across == along
    back = OdometryNoise.from_amcl_alphas(alphas).as_dict()
    assert back == pytest.approx(SLIP.as_dict())


def test_the_propagated_covariance_matches_a_monte_carlo_of_the_noise():
    """Arc of 2 m, turning 1 rad, in 100 steps: the propagation against 4000 sampled paths
    with the model's noise added per step."""
    rng = np.random.RandomState(0)
    steps, dt = 100, 0.02
    vx, vy, omega = 1.0, 0.3, 0.5
    propagation = PoseCovariance(SLIP)
    samples = 4000
    x = np.zeros(samples)
    y = np.zeros(samples)
    theta = np.zeros(samples)
    px = py = pt = 0.0
    for _ in range(steps):
        # nominal step (Euler) and its covariance
        dx = (vx * math.cos(pt) - vy * math.sin(pt)) * dt
        dy = (vx * math.sin(pt) + vy * math.cos(pt)) * dt
        propagation.step(dx, dy, omega * dt, vx, vy, dt)
        px, py, pt = px + dx, py + dy, pt + omega * dt
        distance = math.hypot(vx, vy) * dt
        along, across, heading = SLIP.variances(distance, abs(omega) * dt)
        bearing = theta + math.atan2(vy, vx)
        na = rng.normal(0, math.sqrt(along), samples)
        nc = rng.normal(0, math.sqrt(across), samples)
        x += distance * np.cos(bearing) + na * np.cos(bearing) - nc * np.sin(bearing)
        y += distance * np.sin(bearing) + na * np.sin(bearing) + nc * np.cos(bearing)
        theta += omega * dt + rng.normal(0, math.sqrt(heading), samples)
    xx, xy, xt, yy, yt, tt = propagation.snapshot()[:6]
    sampled = np.cov(np.stack([x, y, theta]))
    predicted = np.array([[xx, xy, xt], [xy, yy, yt], [xt, yt, tt]])
    assert np.allclose(predicted, sampled, rtol=0.12, atol=0.05 * np.max(np.abs(sampled)))


def run(pipeline, count=100, start=10 ** 9):
    outputs = []
    for k in range(count):
        outputs.append(pipeline.wheel_states(start + k * 20000000, list(WHEELS),
                                             [10.0 * k, 12.0 * k, 10.0 * k, 12.0 * k], []))
    return outputs


def test_pose_covariance_grows_and_set_pose_and_time_jumps_reset_it():
    from project1.core.pipeline import OdometryPipeline
    pipeline = OdometryPipeline(OdometryNodeConfig(noise=SLIP,
                                                   initial_pose_covariance=(1e-4, 2e-4, 3e-4)))
    outputs = run(pipeline)
    assert outputs[0].covariance[:6] == (1e-4, 0.0, 0.0, 2e-4, 0.0, 3e-4)
    traces = [o.covariance[0] + o.covariance[3] for o in outputs]
    assert all(b >= a for a, b in zip(traces, traces[1:])) and traces[-1] > traces[1]
    # the twist's follows the motion: the along variance of one step over dt^2
    distance = math.hypot(outputs[-1].vx, outputs[-1].vy) * 0.02
    along = SLIP.along_variance_per_metre * distance + \
        SLIP.position_variance_per_radian * abs(outputs[-1].omega) * 0.02
    assert max(outputs[-1].covariance[6], outputs[-1].covariance[8]) >= along / 0.02 ** 2
    reset = pipeline.set_pose(1.0, 2.0, 0.5, 10 ** 10)
    assert reset.output.covariance[:6] == (1e-4, 0.0, 0.0, 2e-4, 0.0, 3e-4)
    grown = run(pipeline, 20, start=3 * 10 ** 9)[-1]
    assert grown.covariance[0] > 1e-4
    jumped = pipeline.wheel_states(10 ** 9, list(WHEELS), [0.0] * 4, [])  # 2.4 s back
    assert jumped.covariance[:6] == (1e-4, 0.0, 0.0, 2e-4, 0.0, 3e-4)


def test_without_a_noise_model_the_outputs_carry_no_covariance():
    from project1.core.pipeline import OdometryPipeline
    assert all(o.covariance is None for o in run(OdometryPipeline(OdometryNodeConfig())))


def test_offline_bytes_equal_the_nodes_messages_with_a_noise_model():
    from project1.bags.wire import OutputWriter
    from project1.core.pipeline import OdometryPipeline
    from project1.ros1.odometry_messages import OdometryMessages
    config = OdometryNodeConfig(noise=SLIP)
    wire = OutputWriter('odom', 'base_link', config.pose_covariance_diagonal,
                        config.twist_covariance_diagonal)
    messages = OdometryMessages('odom', 'base_link', config.pose_covariance_diagonal,
                                config.twist_covariance_diagonal)
    for seq, output in enumerate(run(OdometryPipeline(config)), 1):
        messages.fill(output)
        messages.odom.header.seq = seq
        buffer = io.BytesIO()
        messages.odom.serialize(buffer)
        assert wire.odom(seq, output) == buffer.getvalue()
        covariance = messages.odom.pose.covariance
        assert covariance[14] == covariance[21] == covariance[28] == 1e6  # z, roll, pitch
        assert covariance[0] == output.covariance[0] and covariance[35] == output.covariance[5]


def node_params(values):
    return lambda name, default=None: values.get(name, default)


@pytest.mark.parametrize('mapping, named', [
    ({'along_variance_per_metre': -1e-4}, 'along_variance_per_metre must be a finite number'),
    ({'heading_variance_per_radian': float('nan')}, 'heading_variance_per_radian must be'),
    ({'across_variance_per_metre': None}, 'across_variance_per_metre is missing'),
    ({'wobble': 1.0}, 'wobble is not a noise model term'),
])
def test_a_bad_noise_model_is_refused_in_one_line_naming_the_term(tmp_path, mapping, named):
    terms = SLIP.as_dict()
    terms.update(mapping)
    terms = {key: value for key, value in terms.items() if value is not None}
    with pytest.raises(ConfigError) as refused:
        OdometryNodeConfig.from_params(node_params({'~odometry_noise': terms}))
    assert '~odometry_noise/' in str(refused.value) and named in str(refused.value)
    assert '\n' not in str(refused.value)
    path = tmp_path / 'params.yaml'
    write_params_file(path, RobotGeometry())
    import yaml
    data = yaml.safe_load(path.read_text())
    data['odometry_noise'] = terms
    path.write_text(yaml.safe_dump(data))
    for load in (load_params_file, load_noise_model):
        with pytest.raises(ParamsFileError) as refused:
            load(str(path))
        assert 'odometry_noise/' in str(refused.value) and named in str(refused.value)


def test_a_params_file_with_the_model_loads_everywhere(tmp_path):
    path = tmp_path / 'params.yaml'
    write_params_file(path, RobotGeometry(wheel_radius=0.068), noise=SLIP)
    import yaml
    data = yaml.safe_load(path.read_text())
    assert data['amcl']['odom_model_type'] == 'omni-corrected'
    assert load_params_file(str(path), complete=True)[0].wheel_radius == 0.068
    assert load_noise_model(str(path)) == SLIP
    # as the launch file loads it into the node's namespace
    params = {'~' + key: value for key, value in data.items()}
    config = OdometryNodeConfig.from_params(node_params(params))
    assert config.noise == SLIP and config.geometry.wheel_radius == 0.068


@pytest.mark.parametrize('value', [[0.1, 0.1], [-1.0, 0.0, 0.0], [float('inf'), 0, 0], 'x'])
def test_a_bad_initial_pose_covariance_is_refused(value):
    with pytest.raises(ConfigError, match=r'~initial_pose_covariance must be a list of three'):
        OdometryNodeConfig.from_params(node_params({'~initial_pose_covariance': value}))


def test_the_ground_truths_noise_at_the_updates_ends_is_told_from_the_drift():
    # Heading errors of consecutive updates: a random walk of the path (the odometry's) plus
    # white noise at each update's end, shared with the next update (the ground truth's).
    rng = np.random.default_rng(7)
    n, step, rate, end_variance = 4000, 0.2, 1e-3, 2e-4
    ends = rng.normal(0.0, math.sqrt(end_variance), n + 1)
    heading = rng.normal(0.0, math.sqrt(rate * step), n) + ends[1:] - ends[:-1]
    columns = np.zeros((n, 3, 5))
    columns[:, 2, OdometryNoise.keys().index('heading_variance_per_metre')] = step
    zeros = np.zeros(n)
    updates = AmclUpdates(translation=np.full(n, step), rotation=zeros, distance=np.full(n, step),
                          turned=zeros, columns=columns, along=zeros, across=zeros,
                          heading=heading, truth_position=zeros, truth_across=zeros,
                          truth_heading=zeros, stamps=np.arange(n, dtype=float),
                          follows=np.arange(n) > 0)
    assert endpoint_yaw_variance(updates) == pytest.approx(end_variance, rel=0.15)
    # the single-update variance alone cannot tell them apart: ends and drift together
    assert np.var(heading) == pytest.approx(rate * step + 2 * end_variance, rel=0.1)
    # too few updates that follow another: no figure, and the samples' own figure is kept
    alone = replace(updates, follows=np.zeros(n, dtype=bool))
    assert endpoint_yaw_variance(alone) is None


def test_jackknife_of_a_mean_is_its_standard_error():
    values = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0])
    leave_one_out = [(values.sum() - v) / (len(values) - 1) for v in values]
    assert jackknife_sigma(leave_one_out) == pytest.approx(
        np.std(values, ddof=1) / math.sqrt(len(values)), rel=1e-12)


class Forward:
    """A simulator profile: straight ahead at 0.5 m/s from the first instant."""

    def __init__(self, config, rng):
        pass

    def twist(self, t):
        return np.array([np.full(len(t), 0.5), np.zeros(len(t)), np.zeros(len(t))])


def forward_course(truth_gap=None):
    """A 20 s straight drive without noise or dropouts; ``truth_gap`` (begin, end) s: no
    ground truth between."""
    config = SimulationConfig(duration=20.0, seed=3, dropouts_per_minute=0.0,
                              position_noise=0.0, yaw_noise=0.0, tilt_noise=0.0)
    course = prepare_course(course_data(simulate(config, Forward), 'forward'))
    if truth_gap is not None:
        gt = course.ground_truth
        keep = (gt.stamps < truth_gap[0]) | (gt.stamps > truth_gap[1])
        course.ground_truth = gt.where(keep)
    return course


def odometry_x(course, times):
    return odometry_trajectory(course.stamps, course.ticks, RobotGeometry(), METHOD).at(
        np.asarray(times))[0]


def test_amcl_updates_tile_a_straight_drive_from_its_first_ground_truth_sample():
    """Each update begins where the last ended, the first on the first ground-truth sample,
    and ends on the first sample after the odometry has gone 0.2 m: their translations add
    up to the odometry's path from that sample to the last update's end."""
    course = forward_course()
    updates = amcl_updates(course, RobotGeometry(), no_extrinsics())
    assert len(updates) > 40
    assert not updates.follows[0] and updates.follows[1:].all()
    first = course.ground_truth.stamps[0]
    assert first >= course.stamps[0]
    path = odometry_x(course, [first, updates.stamps[-1], course.stamps[-1]])
    assert updates.translation.sum() == pytest.approx(path[1] - path[0], abs=1e-6)
    # 0.2 m, then up to a wheel period and a ground-truth period more at 0.5 m/s
    longest = AMCL_UPDATE_MIN_D + 0.5 * (1.13 / 49 + 1.1 / 170)
    assert np.all(updates.translation > AMCL_UPDATE_MIN_D)
    assert np.all(updates.translation < longest)
    assert path[2] - path[1] < longest  # what is left after the last is less than one


def test_amcl_updates_start_again_after_a_gap_in_the_ground_truth():
    """No truth for 1 s (more than an update may wait for its end sample): no update spans
    the gap, and they start again on the first sample after it."""
    course = forward_course(truth_gap=(8.0, 9.0))
    updates = amcl_updates(course, RobotGeometry(), no_extrinsics())
    restart = np.flatnonzero(~updates.follows)
    assert restart.tolist() == [0, int(np.argmax(updates.stamps > 9.0))]
    assert updates.stamps[restart[1] - 1] < 8.0
    gt = course.ground_truth.stamps
    after = gt[gt > 9.0][0]
    path = odometry_x(course, [after, updates.stamps[-1]])
    assert updates.translation[restart[1]:].sum() == pytest.approx(path[1] - path[0], abs=1e-6)


def test_the_ground_truths_own_noise_needs_twenty_close_triples():
    """Second differences of samples under 50 ms apart: a white noise's variance, from 20
    consecutive triples on; fewer give zeros (nothing to tell)."""
    rng = np.random.default_rng(5)
    n = 20000
    samples = GroundTruthSamples(stamps=np.arange(n) * 0.01, x=rng.normal(0.0, 1e-3, n),
                                 y=rng.normal(0.0, 1e-3, n), yaw=rng.normal(0.0, 5e-3, n))
    noise = sample_noise(samples)
    assert noise.position_variance == pytest.approx(1e-6, rel=0.05)
    assert noise.yaw_variance == pytest.approx(2.5e-5, rel=0.05)
    for count, measured in ((22, True), (21, False)):  # count - 2 triples
        noise = sample_noise(samples.where(np.arange(n) < count))
        assert (noise.position_variance > 0 and noise.yaw_variance > 0) == measured, count
    spread = replace(samples, stamps=np.arange(n) * 0.06)  # no two samples close enough
    assert sample_noise(spread) == GroundTruthNoise(0.0, 0.0)


def test_the_default_model_is_the_one_the_docs_state():
    text = (Path(__file__).parents[2] / 'docs' / 'calibration.md').read_text()
    stated = re.search(r"DEFAULT_NOISE` \(bag1 \+ bag2's estimate,\s+rounded: ([^)]*)\)", text)
    assert stated, 'docs/calibration.md no longer states the default noise model'
    values = [float(v) for v in stated.group(1).split(',')]
    assert values == list(DEFAULT_NOISE.as_dict().values())
    assert tuple(DEFAULT_NOISE.as_dict()) == OdometryNoise.keys()


def cut_at(course, last):
    """The course up to its wheel message ``last``, with its truth before that message and
    one sample stamped on it."""
    gt, t = course.ground_truth, course.stamps[last]
    before = gt.where(gt.stamps < t)
    truth = replace(before, **{name: np.append(getattr(before, name),
                                               np.interp(t, gt.stamps, getattr(gt, name)))
                               for name in ('x', 'y', 'yaw')},
                    stamps=np.append(before.stamps, t))
    return replace(course, stamps=course.stamps[:last + 1], ticks=course.ticks[:last + 1],
                   rpm=course.rpm[:last + 1], ground_truth=truth)


def test_a_ground_truth_sample_at_the_last_wheel_message_can_end_an_update():
    """The odometry's time span includes its last stamp: when the 0.2 m are reached on the
    last wheel message, a sample stamped exactly then ends the update. The drive is cut at
    each of 25 consecutive messages (more than an update's 0.2 m)."""
    course = forward_course()
    ends = []
    for last in range(len(course.stamps) - 26, len(course.stamps) - 1):
        cut = cut_at(course, last)
        if amcl_updates(cut, RobotGeometry(), no_extrinsics()).stamps[-1] == cut.stamps[-1]:
            ends.append(last)
    assert len(ends) in (1, 2), ends


def test_each_ellipse_is_the_covariance_at_the_last_message_before_its_sample():
    """Samples between two wheel messages share the first one's covariance; a sample
    stamped on the last message gets that message's, which has grown."""
    cut = cut_at(forward_course(), 500)
    check = ellipse_consistency(cut, RobotGeometry(), no_extrinsics(), noise=SLIP)
    assert check.times[-1] == cut.stamps[-1]
    trace = check.covariances[:, 0] + check.covariances[:, 2]
    between = (check.times >= cut.stamps[-2]) & (check.times < cut.stamps[-1])
    assert np.count_nonzero(between) >= 2
    assert np.ptp(trace[between]) == 0.0
    assert trace[-1] > trace[between][0] > trace[check.times < cut.stamps[-2]][-1]
