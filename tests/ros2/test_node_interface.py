"""The ROS 2 node's interface: its topics, types and QoS in the graph, the set_pose
service, its parameters (descriptors from their definitions, the integration method
changed at run time through the parameter services, refusals with the reason), a bad
parameter stopping it with one line and exit status 2, use_sim_time, /tf_static
transient-local, other nodes' cmd_vel -> wheels_rpm, /diagnostics."""

import math
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped
from rcl_interfaces.msg import ParameterType
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from tf2_msgs.msg import TFMessage

from project1.core.config import OdometryNodeConfig
from project1.core.kinematics import MecanumKinematics, RobotGeometry
from project1.core.parameters import ODOMETRY_NODE_PARAMETERS, ros2_declarations
from project1.core.pipeline import OdometryPipeline
from project1.ros2 import odometry_node
from testsupport.ros2_harness import LATCHED, T0, WHEELS, NodeProcess, readings, wait_until


def topics_of(harness):
    names = dict(harness.node.get_topic_names_and_types())
    return {topic: names.get(topic) for topic in (
        '/odom', '/cmd_vel', '/wheels_rpm', '/tf', '/diagnostics', '/wheel_states')}


def test_topics_types_and_qos(harness, start_node):
    start_node()
    assert topics_of(harness) == {
        '/odom': ['nav_msgs/msg/Odometry'], '/cmd_vel': ['geometry_msgs/msg/TwistStamped'],
        '/wheels_rpm': ['project1/msg/WheelSpeed'], '/tf': ['tf2_msgs/msg/TFMessage'],
        '/diagnostics': ['diagnostic_msgs/msg/DiagnosticArray'],
        '/wheel_states': ['sensor_msgs/msg/JointState']}
    node = harness.node
    for topic in ('/odom', '/cmd_vel', '/wheels_rpm', '/tf'):
        [info] = [i for i in node.get_publishers_info_by_topic(topic)
                  if i.node_name == 'fw_omnidirectional_robot_node']
        assert info.qos_profile.reliability == ReliabilityPolicy.RELIABLE, topic
        assert info.qos_profile.durability == DurabilityPolicy.VOLATILE, topic
    [wheels] = node.get_subscriptions_info_by_topic('/wheel_states')
    assert wheels.qos_profile.reliability == ReliabilityPolicy.RELIABLE
    assert ('/set_pose', ['project1/srv/SetPose']) in node.get_service_names_and_types()


def test_parameters_are_declared_from_their_definitions(harness, start_node):
    start_node()
    declarations = {d.name: d for d in ros2_declarations(ODOMETRY_NODE_PARAMETERS)}
    del declarations['master_check_period']  # no master in ROS 2
    described = dict(zip(declarations, harness.describe_parameters(*declarations)))
    for name, d in declarations.items():
        descriptor = described[name]
        assert descriptor.type == getattr(ParameterType, d.type), name
        assert descriptor.description == d.description, name
        assert descriptor.read_only == d.read_only, name
        assert descriptor.additional_constraints == d.additional_constraints, name
        expected_range = d.floating_point_range or d.integer_range
        found = descriptor.floating_point_range or descriptor.integer_range
        assert [(r.from_value, r.to_value, r.step) for r in found] == \
            ([tuple(expected_range)] if expected_range else []), name
    assert [n for n, d in declarations.items() if not d.read_only] == ['odometry_integration_type']
    assert harness.get_parameters('max_dt', 'wheel_names', 'odometry_integration_type') == {
        'max_dt': 1.0, 'wheel_names': WHEELS, 'odometry_integration_type': 0}


def test_the_integration_method_changes_at_run_time(harness, start_node):
    start_node()
    assert [r.successful for r in harness.set_parameters(odometry_integration_type=2)] == [True]
    assert harness.get_parameters('odometry_integration_type') == {'odometry_integration_type': 2}
    refused = {value: harness.set_parameters(odometry_integration_type=value)[0]
               for value in (3, -1, 'rk', 1.0)}
    assert not any(r.successful for r in refused.values())
    assert 'out of range' in refused[3].reason and 'out of range' in refused[-1].reason
    assert 'type' in refused['rk'].reason.lower()
    read_only = harness.set_parameters(max_dt=2.0)[0]
    assert not read_only.successful and 'read-only' in read_only.reason
    assert harness.get_parameters('odometry_integration_type', 'max_dt') == {
        'odometry_integration_type': 2, 'max_dt': 1.0}
    _, values = harness.diagnostics()
    assert values['integration'] == 'EXACT'


@pytest.mark.parametrize('arguments, line', [
    (['-p', 'max_dt:=-1.0'], 'max_dt must be a finite positive number, got -1.0'),
    (['-p', 'max_dt:=0'], 'max_dt must be a finite positive number, got 0'),
    (['-p', "publish_tf:='false'"], "publish_tf must be true or false, got 'false'"),
    (['-p', 'wheel_names:=[a, b]'], 'wheel_names must be four distinct joint names'),
    (['-p', 'velocity_source:=odometer'], "velocity_source must be 'ticks' or 'rpm'"),
    (['-p', 'odometry_integration_type:=7'], 'odometry_integration_type must be 0 (euler)'),
    (['-p', 'odometry_noise.along_variance_per_metre:=0.1'],
     'odometry_noise.across_variance_per_metre is missing'),
    (['-p', 'params_file:=/nonexistent.yaml'], 'params_file: cannot read params file'),
])
def test_a_bad_parameter_stops_the_node_in_one_line(tmp_path, arguments, line):
    node = NodeProcess(tmp_path / 'node.log', *arguments)
    assert node.wait() == 2
    lines = node.log().splitlines()
    assert len(lines) == 1 and '[FATAL]' in lines[0] and line in lines[0], lines


def test_an_integer_for_a_real_parameter_is_that_real(harness, start_node):
    start_node('-p', 'max_dt:=2', '-p', 'initial_x:=1', '-p',
               'pose_covariance_diagonal:=[1, 1, 1, 1, 1, 1]')
    values = harness.get_parameters('max_dt', 'initial_x', 'pose_covariance_diagonal')
    assert (values['max_dt'], values['initial_x']) == (2.0, 1.0)
    assert list(values['pose_covariance_diagonal']) == [1.0] * 6


def test_set_pose(harness, start_node):
    start_node()
    harness.publish_wheels(readings(5))
    harness.wait_count('/odom', 5)
    assert harness.set_pose(1.0, 2.0, 0.5) == 'a new pose has been set'
    harness.wait_count('/odom', 6)
    odom = harness.messages('/odom')[-1]
    assert (odom.pose.pose.position.x, odom.pose.pose.position.y) == (1.0, 2.0)
    assert 2 * math.atan2(odom.pose.pose.orientation.z, odom.pose.pose.orientation.w) == \
        pytest.approx(0.5, abs=1e-15)
    assert harness.count('/tf') == 6 and harness.count('/wheels_rpm') == 6
    for bad in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, -math.inf)):
        response = harness.set_pose(*bad)
        assert response.startswith('refused: ') and response.endswith('the pose is unchanged')
    time.sleep(0.5)
    assert harness.count('/odom') == 6
    harness.publish_wheels(readings(6)[5:])
    harness.wait_count('/odom', 7)
    assert harness.messages('/odom')[-1].pose.pose.position.x > 1.0  # from the set pose on


def test_other_nodes_cmd_vel_gives_wheels_rpm(harness, start_node):
    start_node()
    kinematics = MecanumKinematics(RobotGeometry())
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 42, 17
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = 0.3, -0.2, 0.5
    harness.cmd_vel.publish(msg)
    harness.wait_count('/wheels_rpm', 1)
    for value in (math.nan, math.inf):
        bad = TwistStamped()
        bad.twist.angular.z = value
        harness.cmd_vel.publish(bad)
    time.sleep(0.5)
    [rpm] = harness.messages('/wheels_rpm')
    assert (rpm.header.stamp.sec, rpm.header.stamp.nanosec) == (42, 17)
    wheels = [kinematics.rpm_from_wheel_speed(u)
              for u in kinematics.wheels_from_twist(0.3, -0.2, 0.5)]
    assert [rpm.rpm_fl, rpm.rpm_fr, rpm.rpm_rl, rpm.rpm_rr] == wheels
    _, values = harness.diagnostics()
    assert values['cmd_vel rejected'] == '2'
    assert harness.count('/odom') == 0  # cmd_vel in moves no odometry


def test_use_sim_time(harness, start_node):
    clock = harness.node.create_publisher(Clock, '/clock', 10)
    try:
        start_node('-p', 'use_sim_time:=true')
        wait_until(lambda: clock.get_subscription_count() >= 1, 'the node on /clock')
        sim = Clock()
        sim.clock.sec, sim.clock.nanosec = 1234, 5678

        def set_pose_stamp():
            clock.publish(sim)
            time.sleep(0.2)
            harness.clear()
            harness.set_pose(0.0, 0.0, 0.0)
            harness.wait_count('/odom', 1)
            stamp = harness.messages('/odom')[-1].header.stamp
            return stamp.sec, stamp.nanosec
        # set_pose goes out at the node's clock's now: the /clock time
        wait_until(lambda: set_pose_stamp() == (1234, 5678), 'set_pose at the /clock time', 20)
    finally:
        harness.node.destroy_publisher(clock)


def test_the_world_alignment_is_transient_local(harness, start_node):
    ground_truth = harness.node.create_publisher(PoseStamped, '/robot/pose', 10)
    try:
        start_node('-p', 'align_to_ground_truth:=true')
        wait_until(lambda: ground_truth.get_subscription_count() >= 1, 'the node on robot/pose')
        harness.publish_wheels(readings(10))
        harness.wait_count('/odom', 10)
        pose = PoseStamped()
        pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(T0 + 50000000, 1000000000)
        pose.header.frame_id = 'world'
        pose.pose.position.x, pose.pose.orientation.w = 2.0, 1.0
        ground_truth.publish(pose)
        harness.wait_count('/tf_static', 1)
        # a subscriber that comes later gets it too
        late = []
        subscription = harness.node.create_subscription(TFMessage, '/tf_static', late.append,
                                                        LATCHED)
        wait_until(lambda: late, 'the static transform on a late subscription')
        harness.node.destroy_subscription(subscription)
        [transform] = late[0].transforms
        assert (transform.header.frame_id, transform.child_frame_id) == ('world', 'odom')
        assert [t.transforms for t in harness.messages('/tf_static')] == [late[0].transforms]
    finally:
        harness.node.destroy_publisher(ground_truth)


def test_diagnostics_count_as_the_pipeline_does(harness, start_node):
    start_node()
    harness.publish_wheels(readings(20))
    harness.wait_count('/odom', 20)
    status, values = harness.diagnostics()
    assert status.name == 'fw_omnidirectional_robot_node: odometry'
    assert status.hardware_id == 'mecanum_base'
    pipeline = OdometryPipeline(OdometryNodeConfig())
    for reading in readings(20):
        pipeline.wheel_states(*reading)
    expected = dict(pipeline.diagnostics(time.monotonic()).values)
    assert values.keys() == expected.keys()
    for key in ('input rate (Hz)',):
        del values[key], expected[key]
    assert values == expected


def test_shutdown_when_rclpys_ctrl_c_thread_got_there_first(monkeypatch):
    """On SIGINT rclpy's own thread shuts the context down; when it does so between
    try_shutdown's ok() check and its rcl_shutdown, rcl raises "already called": the node's
    shutdown takes that as done. A failure that leaves the context running still shows."""
    def racing(context=None):
        context.shutdown()
        raise RuntimeError('failed to shutdown: rcl_shutdown already called on the given'
                           ' context')

    def failing(context=None):
        raise RuntimeError('failed to shutdown: something else')

    for try_shutdown, raises in ((racing, False), (failing, True)):
        context = rclpy.Context()
        rclpy.init(context=context)
        monkeypatch.setattr(rclpy, 'try_shutdown', try_shutdown)
        if raises:
            with pytest.raises(RuntimeError, match='something else'):
                odometry_node._shutdown(context)
            assert rclpy.ok(context=context)
            monkeypatch.undo()
            rclpy.try_shutdown(context=context)
        else:
            odometry_node._shutdown(context)
            monkeypatch.undo()
        assert not rclpy.ok(context=context)


def test_ctrl_c_while_it_starts(harness, tmp_path):
    """SIGINT as soon as its subscription shows (it may still be constructing): exit status
    0, no traceback, no thread left running."""
    for attempt in range(3):
        node = NodeProcess(tmp_path / ('node%d.log' % attempt))
        wait_until(lambda: harness.wheels.get_subscription_count() >= 1, 'the node', 30)
        assert node.stop(timeout=10) == 0, node.log()
        assert 'Traceback' not in node.log()
        wait_until(lambda: harness.wheels.get_subscription_count() == 0, 'the node to leave')
