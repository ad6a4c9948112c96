"""project1.core.pipeline.OdometryPipeline: every rule of the odometry node between its inputs and
its outputs, without ROS (the rostests check the same rules through the real node)."""

import math

import pytest

from project1.core.config import OdometryNodeConfig
from project1.core.frames import GroundTruthExtrinsics, compose, inverse
from project1.core.integration import IntegrationMethod, euler_step
from project1.core.kinematics import WHEELS, RobotGeometry
from project1.core.odometry import Event, Pose2D, Skip
from project1.core.pipeline import SET_POSE_AFTER_NS, OdometryPipeline, RateLimitedWarnings
from project1.core.stamps import seconds

S = 1000000000       # ns per s
T0 = 1649348542 * S  # a stamp of the course bags' day
STEP = 20000000      # 20 ms
NAMES = list(WHEELS)
GEOMETRY = RobotGeometry()
TICK_RAD = 2 * math.pi / (GEOMETRY.encoder_cpr * GEOMETRY.gear_ratio)


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def pipeline_of(clock=None, **config):
    warnings = []
    pipeline = OdometryPipeline(OdometryNodeConfig(**config), warn=warnings.append,
                                clock=clock or Clock())
    return pipeline, warnings


def forward(pipeline, steps, start=T0, ticks_per_step=10, first_ticks=0.0):
    """``steps`` + 1 readings 20 ms apart, every wheel ``ticks_per_step`` further each."""
    outputs = []
    for k in range(steps + 1):
        ticks = [first_ticks + k * ticks_per_step] * 4
        outputs.append(pipeline.wheel_states(start + k * STEP, NAMES, ticks, []))
    return outputs


def test_a_drive_forward_matches_the_equations_and_each_output_has_a_tf():
    pipeline, warnings = pipeline_of()
    outputs = forward(pipeline, 5)
    assert [o.stamp for o in outputs] == [T0 + k * STEP for k in range(6)]
    assert (outputs[0].x, outputs[0].vx) == (0.0, 0.0)  # the first anchors, zero twist
    dt = seconds(T0 + STEP) - seconds(T0)
    vx = GEOMETRY.wheel_radius * 10 * TICK_RAD / dt  # all four wheels alike: vx = r u
    assert outputs[1].vx == pytest.approx(vx, rel=1e-12)
    assert (outputs[1].vy, outputs[1].omega) == (pytest.approx(0.0), pytest.approx(0.0))
    assert outputs[-1].x == pytest.approx(5 * GEOMETRY.wheel_radius * 10 * TICK_RAD,
                                          rel=1e-9)
    assert all(o.tf for o in outputs) and warnings == []
    assert pipeline.counts.received == pipeline.counts.published == 6
    assert pipeline.counts.events[Event.FIRST] == 1


def test_a_skipped_reading_changes_nothing_and_is_warned_once_per_period():
    clock = Clock()
    pipeline, warnings = pipeline_of(clock)
    forward(pipeline, 2)
    for _ in range(3):
        assert pipeline.wheel_states(T0 + 2 * STEP, NAMES, [20.0] * 4, []) is None
    assert pipeline.counts.skipped[Skip.REPEATED_STAMP] == 3
    assert warnings == ['wheel_states message skipped: %s' % Skip.REPEATED_STAMP.value]
    clock.now += 5.0  # ~warning_period later: the next one is said, with the count held
    assert pipeline.wheel_states(T0 + STEP, NAMES, [20.0] * 4, []) is None
    assert pipeline.wheel_states(T0 + 2 * STEP, NAMES, [20.0] * 4, []) is None
    assert warnings[-1] == ('wheel_states message skipped: %s (2 more since the last '
                            'warning)' % Skip.REPEATED_STAMP.value)
    assert pipeline.counts.skipped[Skip.OLD_STAMP] == 1
    after = pipeline.wheel_states(T0 + 3 * STEP, NAMES, [30.0] * 4, [])
    clean, _ = pipeline_of()
    assert after.x == forward(clean, 3)[-1].x  # bit for bit as without the bad ones


@pytest.mark.parametrize('fields, reason', [
    ((NAMES[:3], [1.0] * 3, []), Skip.MISSING_WHEEL),
    ((NAMES, [1.0] * 3, []), Skip.LENGTH_MISMATCH),
    ((NAMES, [], [100.0] * 4), Skip.NO_POSITION),
    ((NAMES, [1.0, math.nan, 1.0, 1.0], []), Skip.NON_FINITE),
    ((NAMES, [1.0] * 4, [1.0, 1.0, math.inf, 1.0]), Skip.NON_FINITE),
])
def test_malformed_wheel_fields_are_skipped_with_their_reason(fields, reason):
    pipeline, warnings = pipeline_of()
    forward(pipeline, 1)
    assert pipeline.wheel_states(T0 + 2 * STEP, *fields) is None
    assert pipeline.counts.skipped[reason] == 1
    assert warnings == ['wheel_states message skipped: %s' % reason.value]


def test_a_time_jump_resets_to_the_initial_pose_and_is_warned():
    pipeline, warnings = pipeline_of(initial_pose=Pose2D(1.0, 2.0, 0.5))
    forward(pipeline, 3)
    output = pipeline.wheel_states(T0 - 10 * S, NAMES, [0.0] * 4, [])
    assert (output.x, output.y, output.theta, output.vx) == (1.0, 2.0, 0.5, 0.0)
    assert pipeline.counts.events[Event.TIME_JUMP_RESET] == 1
    assert warnings == ['wheel_states: %s' % Event.TIME_JUMP_RESET.value]


def test_no_tf_for_a_stamp_already_sent_and_none_at_all_without_publish_tf():
    pipeline, _ = pipeline_of()
    forward(pipeline, 1)
    moved = pipeline.set_pose(1.0, 0.0, 0.0, now=T0 + 2 * STEP)
    assert moved.output.stamp == T0 + 2 * STEP and moved.output.tf
    same_stamp = pipeline.wheel_states(T0 + 2 * STEP, NAMES, [20.0] * 4, [])
    assert same_stamp is not None and not same_stamp.tf  # odom yes, a second TF no
    silent, _ = pipeline_of(publish_tf=False)
    assert not any(o.tf for o in forward(silent, 3))


def test_set_pose_moves_the_pose_and_publishes_after_the_last_output():
    pipeline, _ = pipeline_of()
    forward(pipeline, 2)
    result = pipeline.set_pose(3.0, -1.0, 0.25, now=T0)  # a clock behind the data
    assert result.refusal is None
    output = result.output
    assert (output.stamp, output.x, output.y, output.theta) == (
        T0 + 2 * STEP + SET_POSE_AFTER_NS, 3.0, -1.0, 0.25)
    # an instant later, and still later in float seconds too (as tf2's Python buffer holds it)
    assert seconds(output.stamp) > seconds(T0 + 2 * STEP)
    assert (output.vx, output.vy, output.omega) == (0.0, 0.0, 0.0)
    assert pipeline.set_pose(0.0, 0.0, 0.0, now=T0 + 10 * S).output.stamp == T0 + 10 * S
    pipeline.set_pose(3.0, -1.0, 0.25, now=T0 + 10 * S)
    # the tick baseline stays: the next reading integrates one ordinary step from there
    nxt = pipeline.wheel_states(T0 + 3 * STEP, NAMES, [30.0] * 4, [])
    dt = seconds(T0 + 3 * STEP) - seconds(T0 + 2 * STEP)
    vx = GEOMETRY.wheel_radius * 10 * TICK_RAD / dt
    expected = euler_step(3.0, -1.0, 0.25, nxt.vx, nxt.vy, nxt.omega, dt)
    assert nxt.vx == pytest.approx(vx, rel=1e-12)
    assert (nxt.x, nxt.y, nxt.theta) == expected


@pytest.mark.parametrize('bad', [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0),
                                 (0.0, 0.0, -math.inf)])
def test_set_pose_refuses_non_finite_values_and_keeps_the_pose(bad):
    pipeline, _ = pipeline_of()
    last = forward(pipeline, 2)[-1]
    result = pipeline.set_pose(*bad, now=T0 + S)
    assert result.output is None and 'must be a finite number' in result.refusal
    assert pipeline.odometry.pose() == Pose2D(last.x, last.y, last.theta)


def test_cmd_vel_gives_the_inverse_kinematics_in_motor_rad_per_min():
    pipeline, warnings = pipeline_of()
    vx, vy, omega = 0.3, -0.2, 0.5
    r, lw, T = GEOMETRY.wheel_radius, GEOMETRY.wheel_position_x + GEOMETRY.wheel_position_y, \
        GEOMETRY.gear_ratio
    expected = [(vx - vy - lw * omega) / r, (vx + vy + lw * omega) / r,
                (vx + vy - lw * omega) / r, (vx - vy + lw * omega) / r]
    output = pipeline.cmd_vel(T0, vx, vy, omega)
    got = [output.rpm_fl, output.rpm_fr, output.rpm_rl, output.rpm_rr]
    assert got == pytest.approx([u * 60 * T for u in expected], rel=1e-12)
    assert output.stamp == T0
    assert pipeline.cmd_vel(T0, math.nan, 0.0, 0.0) is None
    assert pipeline.counts.cmd_vel_rejected == 1
    assert warnings == ['cmd_vel ignored: a velocity is NaN or infinite']


def test_the_method_changes_by_number_or_name_and_a_bad_value_keeps_it():
    pipeline, _ = pipeline_of()
    change = pipeline.set_method(1)
    assert (change.method, change.changed, change.refusal) == (IntegrationMethod.RK, True, None)
    assert not pipeline.set_method('rk').changed
    refused = pipeline.set_method(9)
    assert refused.method is IntegrationMethod.RK and not refused.changed
    assert refused.refusal and pipeline.method is IntegrationMethod.RK


def test_ground_truth_fixes_world_to_odom_once():
    extrinsics = GroundTruthExtrinsics(marker_x=0.05, yaw_offset=0.1)
    pipeline, warnings = pipeline_of(align_to_ground_truth=True, extrinsics=extrinsics)
    assert pipeline.wants_ground_truth
    assert pipeline.ground_truth(T0, 'world', math.nan, 0.0, 0.0) is None
    assert warnings == ['ground truth pose with NaN ignored'] and pipeline.wants_ground_truth
    outputs = forward(pipeline, 3)
    marker = (2.0, 1.0, 0.3)
    world = pipeline.ground_truth(T0 + STEP, '', *marker)  # the odometry is past its stamp
    assert not pipeline.wants_ground_truth
    base = extrinsics.base_from_marker(marker)
    odom = (outputs[1].x, outputs[1].y, outputs[1].theta)
    assert (world.x, world.y, world.theta) == pytest.approx(compose(base, inverse(odom)))
    assert (world.stamp, world.frame_id, world.child_frame_id) == (T0 + STEP, 'world', 'odom')
    assert pipeline.ground_truth(T0 + 2 * STEP, 'world', 0.0, 0.0, 0.0) is None
    assert all(o.world_from_odom is None for o in forward(pipeline, 2, start=T0 + 4 * STEP,
                                                          first_ticks=40.0))


def test_ground_truth_ahead_of_the_odometry_comes_with_the_output_that_reaches_it():
    pipeline, _ = pipeline_of(align_to_ground_truth=True)
    assert pipeline.ground_truth(T0 + 2 * STEP, 'map', 1.0, 0.0, 0.0) is None
    outputs = forward(pipeline, 3)
    settled = [o for o in outputs if o.world_from_odom is not None]
    assert [o.stamp for o in settled] == [T0 + 2 * STEP]
    assert settled[0].world_from_odom.frame_id == 'map'


def test_diagnostics_warn_while_problems_occur_and_are_ok_once_input_is_clean():
    clock = Clock()
    pipeline, _ = pipeline_of(clock)
    forward(pipeline, 4)
    clock.now += 1.0
    summary = pipeline.diagnostics(clock.now)
    values = dict(summary.values)
    assert summary.level == 'OK' and values['input messages'] == '5'
    assert values['input rate (Hz)'] == '5.0' and values['integration'] == 'EULER'
    pipeline.wheel_states(0, NAMES, [1.0] * 4, [])
    pipeline.malformed('it is a std_msgs/String')
    clock.now += 2.0
    summary = pipeline.diagnostics(clock.now, backlog=7, dropped=3)
    values = dict(summary.values)
    assert summary.level == 'WARN'
    assert summary.message == '5 messages skipped, re-anchored or dropped in the last 2.0 s'
    assert values['skipped: %s' % Skip.ZERO_STAMP.value] == '1'
    assert values['skipped: not a sensor_msgs/JointState'] == '1'
    assert (values['input backlog'], values['input dropped (queue full)']) == ('7', '3')
    clock.now += 1.0
    assert pipeline.diagnostics(clock.now, dropped=3).level == 'OK'


def test_rate_limited_warnings_per_reason():
    clock, said = Clock(), []
    warnings = RateLimitedWarnings(2.0, said.append, clock)
    assert warnings.warn('a', 'A') == 'A' and warnings.warn('b', 'B') == 'B'
    assert warnings.warn('a', 'A') is None
    clock.now += 1.9
    assert warnings.warn('a', 'A') is None
    clock.now += 0.1
    assert warnings.warn('a', 'A') == 'A (2 more since the last warning)'
    assert said == ['A', 'B', 'A (2 more since the last warning)']


def test_stamps_become_seconds_as_genpy_converts_them():
    import genpy
    for stamp in (T0, T0 + 123456789, 1, 0, 5 * S + 999999999):
        secs, nsecs = divmod(stamp, S)
        assert seconds(stamp) == genpy.Time(secs, nsecs).to_sec()
