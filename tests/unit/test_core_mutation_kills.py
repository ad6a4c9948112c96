"""Behaviour of the ROS-free core that mutation testing (docs/mutation.md) found no test
for: the messages a user reads (exact, naming the bad field first), the defaults of the
limits and where each limit's boundary lies, the whole-trajectory integration against
step-by-step integration, the exact step's series to double precision, plain floats on the
per-message path, and the rules of the pipeline, the alignment and the backlog that no
test observed."""

import dataclasses
import math
from fractions import Fraction

import numpy as np
import pytest

from project1.core.integration import STEPS, IntegrationMethod, exact_step, integrate_twists
from project1.core.kinematics import WHEELS, RobotGeometry
from project1.core.odometry import Event, Pose2D, Skip, VelocitySource, WheelOdometry, WheelReader

T0 = 1649348542.0
NAMES = list(WHEELS)


# --- kinematics -------------------------------------------------------------------------

def test_a_geometry_is_immutable_and_hashable():
    geometry = RobotGeometry()
    with pytest.raises(dataclasses.FrozenInstanceError):
        geometry.wheel_radius = 0.08
    assert {geometry: 1}[RobotGeometry()] == 1


@pytest.mark.parametrize('value, message', [
    ('0.07', "wheel_radius must be a number, got '0.07'"),
    (-0.07, 'wheel_radius must be finite and positive, got -0.07'),
])
def test_a_bad_geometry_value_is_refused_naming_it_first(value, message):
    with pytest.raises(ValueError) as refused:
        RobotGeometry(wheel_radius=value)
    assert str(refused.value) == message
    with pytest.raises(ValueError) as refused:
        RobotGeometry.from_mapping({'wheel_radius': 'x'})
    assert str(refused.value) == "wheel_radius must be a number, got 'x'"


# --- integration ------------------------------------------------------------------------

@pytest.mark.parametrize('value, message', [
    ('midpoint', "unknown integration method 'midpoint' (euler, rk or exact)"),
    (7, 'unknown integration method 7 (0 Euler, 1 RK, 2 Exact)'),
])
def test_an_unknown_method_is_refused_in_one_sentence(value, message):
    with pytest.raises(ValueError) as refused:
        IntegrationMethod.parse(value)
    assert str(refused.value) == message


def sin_over_a(a):
    """sin(a)/a and (1 - cos a)/a to far beyond double precision (exact rational series)."""
    f = Fraction(a)
    return (float(sum(Fraction((-1) ** k) * f ** (2 * k) / math.factorial(2 * k + 1)
                      for k in range(10))),
            float(sum(Fraction((-1) ** k) * f ** (2 * k + 1) / math.factorial(2 * k + 2)
                      for k in range(10))))


@pytest.mark.parametrize('a', [9.9e-4, -9.7e-4, 6e-4, 2e-7])
def test_the_exact_step_below_the_series_limit_is_exact_to_double_precision(a):
    # a unit forward speed over 1 s turning by a: the displacement is (sin a / a, (1 - cos a) / a)
    along, across = sin_over_a(a)
    x, y, theta = exact_step(0.0, 0.0, 0.0, 1.0, 0.0, a, 1.0)
    assert x == pytest.approx(along, rel=4e-16, abs=0.0)
    assert y == pytest.approx(across, rel=4e-16, abs=0.0)
    # sideways: (-(1 - cos a) / a, sin a / a)
    x, y, theta = exact_step(0.0, 0.0, 0.0, 0.0, 1.0, a, 1.0)
    assert (x, y) == (pytest.approx(-across, rel=4e-16, abs=0.0),
                      pytest.approx(along, rel=4e-16, abs=0.0))


@pytest.mark.parametrize('omega', [0.0, 3e-4, 0.02, 1.5])
@pytest.mark.parametrize('method', list(IntegrationMethod))
def test_a_step_of_floats_gives_plain_floats(method, omega):
    # the per-message path stays in Python floats (numpy scalars do not serialise as
    # floats everywhere, e.g. yaml.safe_dump)
    pose = STEPS[method](0.1, -0.2, 0.3, 0.5, 0.1, omega, 0.02)
    assert [type(v) for v in pose] == [float, float, float]


def step_by_step(method, start, twists, dts):
    poses = [start]
    for (vx, vy, omega), dt in zip(twists, dts):
        poses.append(STEPS[method](*poses[-1], vx, vy, omega, dt))
    return np.array(poses).T


@pytest.mark.parametrize('method', list(IntegrationMethod))
def test_a_whole_trajectory_at_once_equals_its_steps(method):
    # turning fast and slow (either side of the exact step's series limit), not at all,
    # backwards and sideways, from a pose away from the origin
    rng = np.random.RandomState(int(method))
    n = 60
    vx, vy = rng.uniform(-1.0, 1.0, n), rng.uniform(-0.5, 0.5, n)
    omega = rng.choice([0.0, 1e-3, -2e-2, 1.5, -3.0], n) * rng.uniform(0.5, 1.0, n)
    omega[:5] = [0.0, 4e-3, -4e-3, 2.0, 0.0]
    dt = rng.uniform(0.01, 0.1, n)
    start = (1.5, -0.7, 2.9)
    x, y, theta = integrate_twists(method, start, vx, vy, omega, dt)
    assert len(x) == len(y) == len(theta) == n + 1
    expected = step_by_step(method, start, list(zip(vx, vy, omega)), dt)
    assert np.allclose(np.array([x, y, theta]), expected, rtol=0.0, atol=1e-12)
    # by its name or number too
    again = integrate_twists(method.name.lower(), start, vx, vy, omega, dt)
    assert np.array_equal(np.array(again), np.array([x, y, theta]))


def test_a_trajectory_of_the_exact_step_has_the_series_values_below_the_limit():
    # arrays take the same branch as floats: the series below |a| = 1e-3, where the closed
    # form would lose digits (and divide by zero at a = 0)
    a = np.array([0.0, 9.9e-4, -6e-4, 2e-7, 0.5, -2.0])
    with np.errstate(all='raise'):
        x, y, theta = integrate_twists(IntegrationMethod.EXACT, (0.0, 0.0, 0.0),
                                       np.ones(6), np.zeros(6), a, np.ones(6))
    dx, dy = np.diff(x), np.diff(y)
    headings = np.concatenate(([0.0], np.cumsum(a)))[:-1]
    along = dx * np.cos(headings) + dy * np.sin(headings)
    across = -dx * np.sin(headings) + dy * np.cos(headings)
    for k, value in enumerate(a):
        reference = (1.0, 0.0) if value == 0.0 else sin_over_a(value) if abs(value) < 1e-3 \
            else (math.sin(value) / value, (1.0 - math.cos(value)) / value)
        assert along[k] == pytest.approx(reference[0], rel=1e-12, abs=1e-15)
        assert across[k] == pytest.approx(reference[1], rel=1e-12, abs=1e-15)


# --- odometry ---------------------------------------------------------------------------

SENTENCES = {
    Skip.MISSING_WHEEL: 'a wheel joint is missing from name',
    Skip.LENGTH_MISMATCH: 'name, position and velocity have different lengths',
    Skip.NO_POSITION: 'position is empty but the velocity source is ticks',
    Skip.NO_VELOCITY: 'velocity is empty but the velocity source is rpm',
    Skip.NON_FINITE: 'a wheel reading is NaN or infinite',
    Skip.ZERO_STAMP: 'the header stamp is zero',
    Skip.NON_FINITE_STAMP: 'the header stamp is not finite',
    Skip.REPEATED_STAMP: 'the stamp repeats the previous one (dt = 0)',
    Skip.OLD_STAMP: 'the stamp is older than the previous one',
    Event.FIRST: 'first message: tick baseline anchored',
    Event.TIME_JUMP: 'time jumped backwards: tick baseline re-anchored',
    Event.TIME_JUMP_RESET: 'time jumped backwards: tick baseline re-anchored and pose reset',
    Event.GAP: 'gap between messages over max_dt: not integrated, re-anchored',
    Event.WHEEL_SPEED_LIMIT: 'wheel speed over max_wheel_speed (encoder jump?): not '
                             'integrated, re-anchored',
}


def test_every_skip_and_event_says_its_own_sentence():
    # the node's warnings and its diagnostics' keys are these sentences
    assert set(SENTENCES) == set(Skip) | set(Event)
    for member, sentence in SENTENCES.items():
        assert member.value == sentence, member


def test_refusals_name_the_bad_value_first():
    with pytest.raises(ValueError) as refused:
        VelocitySource.parse('encoder')
    assert str(refused.value) == "velocity source must be 'ticks' or 'rpm', got 'encoder'"
    with pytest.raises(ValueError) as refused:
        Pose2D(0.0, math.inf, 0.0)
    assert str(refused.value) == 'y must be a finite number, got inf'
    with pytest.raises(ValueError) as refused:
        WheelReader(('a', 'a', 'b', 'c'))
    assert str(refused.value) == (
        'wheel_names must be four distinct joint names (of front_left, front_right, '
        "rear_left, rear_right, in that order), got ['a', 'a', 'b', 'c']")
    for option in ('max_dt', 'max_wheel_speed', 'time_jump_threshold'):
        with pytest.raises(ValueError) as refused:
            WheelOdometry(**{option: -2.0})
        assert str(refused.value) == '%s must be a finite positive number, got -2.0' % option


@pytest.mark.parametrize('value', [True, '1.0', None, [1.0]])
def test_a_pose_of_no_number_is_refused(value):
    with pytest.raises(ValueError, match='^x must be a finite number'):
        Pose2D(value, 0.0, 0.0)


def odometry_at_rest(**options):
    odometry = WheelOdometry(**options)
    assert odometry.update(T0, NAMES, [0.0] * 4, []).event is Event.FIRST
    return odometry


def test_the_default_limits():
    # ~max_dt 1 s: a gap of 1.25 s re-anchors, one of 0.75 s is integrated
    odometry = odometry_at_rest()
    assert odometry.update(T0 + 0.75, NAMES, [1.0] * 4, []).event is None
    assert odometry.update(T0 + 2.0, NAMES, [2.0] * 4, []).event is Event.GAP
    # ~max_wheel_speed 100 rad/s: 99.5 rad/s is integrated, 100.5 re-anchors
    ticks_per_rad = 210 / (2 * math.pi)
    odometry = odometry_at_rest()
    under, over = 99.5 * ticks_per_rad / 64, 100.5 * ticks_per_rad / 64  # over 1/64 s
    assert odometry.update(T0 + 1 / 64, NAMES, [under] * 4, []).event is None
    assert odometry.update(T0 + 2 / 64, NAMES, [under + over] * 4, []).event is \
        Event.WHEEL_SPEED_LIMIT
    # ~time_jump_threshold 1 s: 0.75 s back is an old stamp, 1.25 s back a time jump, which
    # resets the pose by default (~reset_on_time_jump true)
    odometry = odometry_at_rest(initial_pose=Pose2D(1.0, 2.0, 0.5))
    odometry.update(T0 + 0.5, NAMES, [10.0] * 4, [])
    assert odometry.update(T0 - 0.25, NAMES, [10.0] * 4, []) is Skip.OLD_STAMP
    jump = odometry.update(T0 - 0.75, NAMES, [10.0] * 4, [])
    assert jump.event is Event.TIME_JUMP_RESET and (jump.x, jump.y, jump.theta) == (1.0, 2.0, 0.5)


def test_each_limit_is_inclusive():
    # a gap of exactly max_dt is integrated; a step back of exactly time_jump_threshold is
    # an old stamp, not a time jump (power-of-two offsets: the stamps' differences are exact)
    odometry = odometry_at_rest(max_dt=0.5, time_jump_threshold=0.25)
    assert odometry.update(T0 + 0.5, NAMES, [1.0] * 4, []).event is None
    assert odometry.update(T0 + 0.25, NAMES, [1.0] * 4, []) is Skip.OLD_STAMP
    assert odometry.update(T0 + 0.125, NAMES, [1.0] * 4, []).event is Event.TIME_JUMP_RESET


def test_the_reader_accepts_either_field_empty_unless_told_otherwise():
    # the bag reader and the calibration need only the ticks: an empty field is None
    reader = WheelReader()
    assert reader.read(NAMES, [1.0, 2.0, 3.0, 4.0], []) == ((1.0, 2.0, 3.0, 4.0), None)
    assert reader.read(NAMES, [], [5.0, 6.0, 7.0, 8.0]) == (None, (5.0, 6.0, 7.0, 8.0))
    assert reader.read(NAMES, [], [], require_position=True) is Skip.NO_POSITION
    assert reader.read(NAMES, [1.0] * 4, [], require_velocity=True) is Skip.NO_VELOCITY


def test_a_message_without_names_is_a_missing_wheel():
    # a decoder may hand over None (or anything without .index) for the names
    odometry = WheelOdometry()
    assert odometry.update(T0, None, [], []) is Skip.MISSING_WHEEL
    assert odometry.update(T0, NAMES, [0.0] * 4, []).event is Event.FIRST
    assert odometry.update(T0 + 0.02, None, [], []) is Skip.MISSING_WHEEL
    assert odometry.update(T0 + 0.02, 42, [], []) is Skip.MISSING_WHEEL


# --- pipeline ---------------------------------------------------------------------------

S = 1000000000
T0_NS = 1649348542 * S
STEP_NS = 20000000


from test_pipeline import Clock, pipeline_of  # noqa: E402  (the pipeline tests' own)


def drive(pipeline, steps, start=T0_NS, ticks=(10.0, 14.0, 8.0, 12.0), first=0):
    outputs = []
    for k in range(first, first + steps + 1):
        outputs.append(pipeline.wheel_states(start + k * STEP_NS, NAMES,
                                             [k * t for t in ticks], []))
    return outputs


def test_every_output_carries_the_wheel_speeds_of_its_own_twist():
    pipeline, _ = pipeline_of()
    r, lw, gear = 0.07, 0.369, 5.0
    for output in drive(pipeline, 3):
        vx, vy, omega = output.vx, output.vy, output.omega
        wheels = output.wheel_speed
        expected = [(vx - vy - lw * omega) / r * 60 * gear, (vx + vy + lw * omega) / r * 60 * gear,
                    (vx + vy - lw * omega) / r * 60 * gear, (vx - vy + lw * omega) / r * 60 * gear]
        assert [wheels.rpm_fl, wheels.rpm_fr, wheels.rpm_rl, wheels.rpm_rr] == \
            pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert wheels.stamp == output.stamp
    assert output.vx != 0.0 and output.omega != 0.0


def test_set_pose_goes_out_one_microsecond_after_an_output_of_the_same_stamp_or_later():
    pipeline, _ = pipeline_of()
    # before any output: at the clock's time
    first = pipeline.set_pose(1.0, 0.0, 0.0, now=T0_NS)
    assert first.output.stamp == T0_NS and first.output.tf
    last = drive(pipeline, 2, start=T0_NS + S)[-1]
    # the clock exactly at the last output's stamp: 1 us after it, with its own TF
    same = pipeline.set_pose(2.0, 0.0, 0.0, now=last.stamp)
    assert same.output.stamp == last.stamp + 1000 and same.output.tf
    # the clock behind the data: 1 us after the last output (here the set_pose just sent)
    behind = pipeline.set_pose(3.0, 0.0, 0.0, now=T0_NS)
    assert behind.output.stamp == last.stamp + 2000


def test_the_world_to_odom_transform_says_what_it_joined():
    from project1.core.frames import GroundTruthExtrinsics
    extrinsics = GroundTruthExtrinsics(marker_x=0.05, yaw_offset=0.1)
    pipeline, _ = pipeline_of(align_to_ground_truth=True, extrinsics=extrinsics)
    outputs = drive(pipeline, 3)
    world = pipeline.ground_truth(T0_NS + STEP_NS, 'world', 2.0, 1.0, 0.3)
    odom = (outputs[1].x, outputs[1].y, outputs[1].theta)
    base = tuple(extrinsics.base_from_marker((2.0, 1.0, 0.3)))
    assert world.odom_pose == pytest.approx(odom, abs=1e-15)
    assert world.base_pose == pytest.approx(base, abs=1e-15)
    assert world.warning is None
    assert world.description() == (
        'world -> odom = (%.3f, %.3f, %.3f): the odometry pose (%.3f, %.3f, %.3f) at the first '
        'ground-truth stamp %.3f put on its pose (%.3f, %.3f, %.3f)'
        % ((world.x, world.y, world.theta) + odom + (1649348542.02,) + base))


def test_a_ground_truth_older_than_the_kept_history_is_settled_with_a_warning():
    from project1.core.alignment import HISTORY
    pipeline, _ = pipeline_of(align_to_ground_truth=True)
    steps = int(HISTORY * S / STEP_NS) + 100
    drive(pipeline, steps)
    world = pipeline.ground_truth(T0_NS + 10 * STEP_NS, 'world', 0.0, 0.0, 0.0)
    assert world is not None and world.warning is not None
    assert 'older than the oldest odometry pose kept' in world.warning


def test_without_alignment_no_ground_truth_is_wanted_or_used():
    pipeline, _ = pipeline_of()
    assert not pipeline.wants_ground_truth
    assert pipeline.ground_truth(T0_NS, 'world', 1.0, 2.0, 0.0) is None
    assert all(o.world_from_odom is None for o in drive(pipeline, 2))


def test_counts_and_warnings_of_malformed_input_gaps_and_rejected_commands():
    clock = Clock()
    pipeline, warnings = pipeline_of(clock)
    pipeline.malformed('it is a std_msgs/String')
    pipeline.malformed('it is a std_msgs/String')
    assert warnings == ['wheel_states message skipped: it is a std_msgs/String']
    assert (pipeline.counts.received, pipeline.counts.malformed) == (2, 2)
    drive(pipeline, 1)
    # two gaps over max_dt (1 s): each re-anchors and is counted
    pipeline.wheel_states(T0_NS + 3 * S, NAMES, [30.0] * 4, [])
    pipeline.wheel_states(T0_NS + 5 * S, NAMES, [40.0] * 4, [])
    pipeline.cmd_vel(T0_NS, math.inf, 0.0, 0.0)
    pipeline.cmd_vel(T0_NS, 0.0, math.nan, 0.0)
    counts = pipeline.counts
    assert counts.events[Event.GAP] == 2 and counts.events[Event.FIRST] == 1
    assert counts.cmd_vel_rejected == 2 and counts.received == 6
    # the first message is no problem; the rest are: 2 malformed + 2 gaps + 2 commands
    assert counts.problems() == 6
    clock.now += 2.0
    summary = pipeline.diagnostics(clock.now)
    assert summary.message == '6 messages skipped, re-anchored or dropped in the last 2.0 s'


def test_diagnostics_name_every_value_and_rate_the_last_window():
    clock = Clock()
    pipeline, _ = pipeline_of(clock)
    drive(pipeline, 4)
    clock.now += 1.0
    pipeline.diagnostics(clock.now)
    drive(pipeline, 2, first=5)  # 3 more in 0.5 s: 6 Hz
    clock.now += 0.5
    summary = pipeline.diagnostics(clock.now)
    assert summary.level == 'OK'
    assert summary.message == 'all input messages integrated in the last 0.5 s'
    values = dict(summary.values)
    assert values['input rate (Hz)'] == '6.0'
    assert [key for key, _ in summary.values] == (
        ['input messages', 'odometry published', 'input rate (Hz)', 'input backlog',
         'input dropped (queue full)', 'skipped: not a sensor_msgs/JointState', 'integration',
         'cmd_vel rejected']
        + ['skipped: %s' % SENTENCES[reason] for reason in Skip]
        + ['re-anchored: %s' % SENTENCES[event] for event in Event])
    assert (values['input messages'], values['odometry published']) == ('8', '8')
    assert (values['input backlog'], values['input dropped (queue full)']) == ('0', '0')
    assert values['cmd_vel rejected'] == '0'
    # a second summary at the same instant: no window, no rate (and no division by it)
    again = dict(pipeline.diagnostics(clock.now).values)
    assert again['input rate (Hz)'] == '0.0'


def test_warnings_are_rate_limited_to_one_per_five_seconds_by_default():
    from project1.core.pipeline import RateLimitedWarnings
    clock, said = Clock(), []
    warnings = RateLimitedWarnings(emit=said.append, clock=clock)
    assert warnings.warn('a', 'A') == 'A'
    clock.now += 4.999
    assert warnings.warn('a', 'A') is None
    clock.now += 0.001
    assert warnings.warn('a', 'A') == 'A (1 more since the last warning)'


# --- backlog ----------------------------------------------------------------------------

from test_backlog import SimulatedTime  # noqa: E402  (the backlog tests' own)


def test_the_backlogs_default_credit_and_shortest_sleep():
    from project1.core.backlog import PacedBacklog
    time = SimulatedTime()
    backlog = PacedBacklog(1000, 1000.0, clock=time.clock, sleep=time.sleep)
    for k in range(200):
        backlog.put(k)
    handed = []
    while len(backlog):
        backlog.get(timeout=0)
        handed.append(time.now - 50.0)
    # 20 ms of credit (21 items: the one due now and 20 ms at 1000/s) and up to 5 ms ahead
    # of the pace before the first sleep: 26 at once, then paced in sleeps of 6 ms
    assert sum(1 for t in handed if t == 0.0) == 26
    assert len(time.sleeps) == 29 and all(s == pytest.approx(0.006) for s in time.sleeps)
    assert handed[-1] == pytest.approx((200 - 26) / 1000.0)


def test_the_backlog_sleeps_only_when_more_than_the_shortest_sleep_ahead():
    from project1.core.backlog import PacedBacklog
    time = SimulatedTime()
    # 200/s, no credit: the second item is due exactly 5 ms ahead, the third 10 ms
    backlog = PacedBacklog(10, 200.0, credit=0.0, min_sleep=0.005, clock=time.clock,
                           sleep=time.sleep)
    for k in range(3):
        backlog.put(k)
    backlog.get(timeout=0)
    backlog.get(timeout=0)
    assert time.sleeps == []
    backlog.get(timeout=0)
    assert time.sleeps == [pytest.approx(0.01)]


class Stop(Exception):
    pass


def test_run_goes_on_until_told_and_waits_for_input_in_half_seconds():
    from project1.core.backlog import PacedBacklog
    backlog = PacedBacklog(10, 0)
    timeouts, handled = [], []
    items = iter([queue_empty, 'a', queue_empty, 'b'])

    def get(timeout=None):
        timeouts.append(timeout)
        item = next(items)
        if item is queue_empty:
            raise queue_empty()
        return item

    def handle(item):
        handled.append(item)
        if item == 'b':
            raise Stop()
    backlog.get = get
    with pytest.raises(Stop):
        backlog.run(handle)  # running by default: only the handler's exception ends it
    assert handled == ['a', 'b']
    assert timeouts == [0.5] * 4  # stops within half a second of running() turning false


def queue_empty():
    import queue
    return queue.Empty()


# --- alignment --------------------------------------------------------------------------

def arc(stamp):
    theta = 0.3 * stamp
    return (0.5 / 0.3 * math.sin(theta), 0.5 / 0.3 * (1.0 - math.cos(theta)), theta)


def test_the_alignment_keeps_ten_seconds_of_odometry_by_default():
    from project1.core.alignment import FirstPoseAlignment
    from project1.core.frames import GroundTruthExtrinsics
    for ground_truth, kept in ((20.04, True), (19.96, False)):
        alignment = FirstPoseAlignment(GroundTruthExtrinsics())
        for k in range(1501):  # 0 to 30 s, 50 Hz
            alignment.add_odometry(k * 0.02, arc(k * 0.02))
        alignment.add_ground_truth(ground_truth, (0.0, 0.0, 0.0))
        # from 30 s, 10 s back: the pose at 20.0 s is the oldest kept
        assert alignment.odom_pose == pytest.approx(arc(20.04 if kept else 20.0), abs=1e-12)
        assert (alignment.warning is None) == kept


def test_nothing_is_settled_until_both_have_come():
    from project1.core.alignment import FirstPoseAlignment
    from project1.core.frames import GroundTruthExtrinsics
    alignment = FirstPoseAlignment(GroundTruthExtrinsics(marker_x=0.1))
    assert (alignment.world_from_odom, alignment.odom_pose, alignment.base_pose,
            alignment.warning) == (None, None, None, None)
    alignment.add_odometry(1.0, (0.0, 0.0, 0.0))
    assert alignment.add_ground_truth(2.0, (1.0, 0.0, 0.0)) is None  # waits for wheel time 2
    assert alignment.base_pose == pytest.approx((0.9, 0.0, 0.0))
    assert (alignment.world_from_odom, alignment.odom_pose) == (None, None)


def test_a_repeated_odometry_stamp_is_no_time_jump():
    from project1.core.alignment import FirstPoseAlignment
    from project1.core.frames import GroundTruthExtrinsics
    alignment = FirstPoseAlignment(GroundTruthExtrinsics())
    for k in range(51):
        alignment.add_odometry(k * 0.02, arc(k * 0.02))
    alignment.add_odometry(1.0, (9.0, 9.0, 0.0))  # the same stamp again: history kept
    alignment.add_ground_truth(0.5, (0.0, 0.0, 0.0))
    assert alignment.odom_pose == pytest.approx(arc(0.5), abs=1e-12)


# --- odometry_noise ---------------------------------------------------------------------

def noise_model(*rates):
    from project1.core.odometry_noise import OdometryNoise
    return OdometryNoise(*rates)


RATES = (4e-4, 2e-4, 1e-3, 8e-4, 5e-5)  # along, across, heading /m, heading /rad, position /rad
TERMS = ('along_variance_per_metre', 'across_variance_per_metre', 'heading_variance_per_metre',
         'heading_variance_per_radian', 'position_variance_per_radian')


def test_a_noise_model_is_immutable_and_hashable():
    noise = noise_model(*RATES)
    with pytest.raises(dataclasses.FrozenInstanceError):
        noise.along_variance_per_metre = 1.0
    assert {noise: 1}[noise_model(*RATES)] == 1


@pytest.mark.parametrize('value, shown', [(-1e-4, '-0.0001'), (True, 'True'), ('1', "'1'"),
                                          (math.nan, 'nan')])
def test_a_bad_noise_term_is_refused_naming_it(value, shown):
    from project1.core.odometry_noise import OdometryNoise
    with pytest.raises(ValueError) as refused:
        OdometryNoise(RATES[0], value, *RATES[2:])
    assert str(refused.value) == ('odometry_noise/across_variance_per_metre must be a finite '
                                  'number of at least 0, got %s' % shown)
    terms = dict(zip(TERMS, RATES))
    terms['across_variance_per_metre'] = value
    with pytest.raises(ValueError) as refused:
        OdometryNoise.from_mapping(terms, prefix='~odometry_noise/')
    assert str(refused.value) == ('~odometry_noise/across_variance_per_metre must be a finite '
                                  'number of at least 0, got %s' % shown)


def test_from_mapping_says_which_term_is_wrong_and_takes_zeros():
    from project1.core.odometry_noise import OdometryNoise
    listed = ', '.join(TERMS)
    with pytest.raises(ValueError) as refused:
        OdometryNoise.from_mapping([1.0])
    assert str(refused.value) == 'odometry_noise must be a mapping of %s, got [1.0]' % listed
    terms = dict(zip(TERMS, RATES))
    with pytest.raises(ValueError) as refused:
        OdometryNoise.from_mapping(dict(terms, wobble=1.0))
    assert str(refused.value) == \
        'odometry_noise/wobble is not a noise model term (the terms: %s)' % listed
    del terms['heading_variance_per_radian']
    with pytest.raises(ValueError) as refused:
        OdometryNoise.from_mapping(terms)
    assert str(refused.value) == ('odometry_noise/heading_variance_per_radian is missing (a '
                                  'noise model needs all of %s)' % listed)
    zeros = OdometryNoise.from_mapping({term: 0 for term in TERMS})
    assert zeros.as_dict() == {term: 0.0 for term in TERMS}
    assert all(type(v) is float for v in zeros.as_dict().values())


def test_the_variances_of_a_motion():
    # along: qa d + qp t, across: qc d + qp t, heading: qhd d + qhr t
    noise = noise_model(*RATES)
    qa, qc, qhd, qhr, qp = RATES
    assert noise.variances(0.5, 0.25) == pytest.approx(
        (qa * 0.5 + qp * 0.25, qc * 0.5 + qp * 0.25, qhd * 0.5 + qhr * 0.25), rel=1e-15)
    d, t = np.array([0.0, 0.2, 1.0]), np.array([0.3, 0.0, 2.0])
    along, across, heading = noise.variances(d, t)
    assert np.allclose(along, qa * d + qp * t, rtol=1e-15, atol=0.0)
    assert np.allclose(across, qc * d + qp * t, rtol=1e-15, atol=0.0)
    assert np.allclose(heading, qhd * d + qhr * t, rtol=1e-15, atol=0.0)


def test_amcls_alphas_at_its_default_thresholds():
    # amcl's update_min_d 0.2 m and update_min_a pi/6, and its default alpha 0.2
    from project1.core.odometry_noise import AMCL_DEFAULT_ALPHAS
    noise = noise_model(*RATES)
    qa, qc, qhd, qhr, qp = RATES
    alphas = noise.amcl_alphas()
    assert alphas == pytest.approx({
        'odom_model_type': 'omni-corrected', 'odom_alpha1': qp / (math.pi / 6),
        'odom_alpha2': qhd / 0.2, 'odom_alpha3': qa / 0.2, 'odom_alpha4': qhr / (math.pi / 6),
        'odom_alpha5': qc / 0.2}, rel=1e-15)
    assert AMCL_DEFAULT_ALPHAS == {'odom_alpha1': 0.2, 'odom_alpha2': 0.2, 'odom_alpha3': 0.2,
                                   'odom_alpha4': 0.2, 'odom_alpha5': 0.2}


def test_a_fresh_covariance_is_the_initial_one_and_a_twist_of_the_floor():
    from project1.core.odometry_noise import PoseCovariance
    noise = noise_model(*RATES)
    covariance = PoseCovariance(noise, (1e-4, 2e-4, 3e-4))
    # a standing robot's twist is never claimed better than 1e-6 (m/s)^2, (rad/s)^2
    assert covariance.snapshot() == (1e-4, 0.0, 0.0, 2e-4, 0.0, 3e-4, 1e-6, 0.0, 1e-6, 1e-6)
    assert covariance.noise is noise and covariance.initial == (1e-4, 2e-4, 3e-4)
    covariance.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.02)
    assert covariance.snapshot()[6:] == (1e-6, 0.0, 1e-6, 1e-6)


def test_the_covariances_go_into_the_six_by_six_matrices_row_major():
    from project1.core.odometry_noise import covariance_template, fill_covariances
    diagonal = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    pose, twist = covariance_template(diagonal), covariance_template(diagonal)
    assert np.array_equal(np.array(pose).reshape(6, 6), np.diag(diagonal))
    snapshot = (11.0, 12.0, 16.0, 22.0, 26.0, 66.0, 111.0, 112.0, 122.0, 166.0)
    fill_covariances(pose, twist, snapshot)
    # rows and columns x, y, z, roll, pitch, yaw; z, roll, pitch untouched
    expected_pose = np.diag(diagonal)
    expected_pose[0, 0], expected_pose[1, 1], expected_pose[5, 5] = 11.0, 22.0, 66.0
    expected_pose[0, 1] = expected_pose[1, 0] = 12.0
    expected_pose[0, 5] = expected_pose[5, 0] = 16.0
    expected_pose[1, 5] = expected_pose[5, 1] = 26.0
    assert np.array_equal(np.array(pose).reshape(6, 6), expected_pose)
    expected_twist = np.diag(diagonal)
    expected_twist[0, 0], expected_twist[1, 1], expected_twist[5, 5] = 111.0, 122.0, 166.0
    expected_twist[0, 1] = expected_twist[1, 0] = 112.0
    assert np.array_equal(np.array(twist).reshape(6, 6), expected_twist)


def test_without_history_only_the_last_odometry_pose_is_kept():
    # history 0: "the last pose at or before stamp - history" is the newest one
    from project1.core.alignment import FirstPoseAlignment
    from project1.core.frames import GroundTruthExtrinsics
    alignment = FirstPoseAlignment(GroundTruthExtrinsics(), history=0.0)
    for k in range(11):
        alignment.add_odometry(k * 0.1, arc(k * 0.1))
    alignment.add_ground_truth(0.95, (0.0, 0.0, 0.0))
    assert alignment.odom_pose == pytest.approx(arc(1.0), abs=1e-12)
    assert alignment.warning.startswith('the first ground-truth pose is 0.050 s')
