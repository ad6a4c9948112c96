"""The ROS 2 node's outputs for the course bags are the ROS 1 node's, field by field, stamps
included (ROS 2 headers have no seq): odom, /tf, cmd_vel and wheels_rpm of every wheel
message of bag1 and bag2, for each integration method, with the calibration's params file
(its noise model: propagated covariances) through `params_file` and through ROS 2's own
`--params-file`, and after a set_pose and a change of method mid-stream.

The ROS 1 reference: odometry_from_bag (byte-identical to the live ROS 1 node, as
tests/ros/test_offline_matches_live.py shows), or, for the run with a set_pose and a method
change, which that tool has no options for, the same pipeline driven with those events and
its outputs serialised by the offline tool's own writer (BagOutputs)."""

import pytest
import yaml

from project1.core.integration import IntegrationMethod
from project1.core.pipeline import OdometryPipeline
from project1.offline.bag_odometry import BagOutputs, odometry_for
from testsupport.course_bags import REPO_ROOT
from testsupport.ros2_harness import (
    OUTPUTS,
    differences,
    ros1_messages_of,
    ros1_outputs,
    wheel_readings,
)

PARAMS = REPO_ROOT / 'docs' / 'calibration' / 'params_bag1_bag2.yaml'


def assert_same_outputs(expected, harness):
    for topic in OUTPUTS:
        received = harness.messages(topic)
        assert len(received) == len(expected[topic]), topic
        found = []
        for index, (ros1, ros2) in enumerate(zip(expected[topic], received)):
            found += ['%s[%d]%s' % (topic, index, d) for d in differences(ros1, ros2)]
            if len(found) > 10:
                break
        assert found == []


def run(harness, readings, outputs):
    """Publishes the readings as fast as the publisher goes, until ``outputs`` wheels_rpm."""
    harness.publish_wheels(readings)
    harness.wait_count('/wheels_rpm', outputs)


@pytest.mark.parametrize('bag, method, params', [
    pytest.param('bag1', IntegrationMethod.EULER, None, id='bag1-euler'),
    pytest.param('bag2', IntegrationMethod.RK, None, id='bag2-rk'),
    pytest.param('bag1', IntegrationMethod.EXACT, PARAMS, id='bag1-exact-params_file'),
    pytest.param('bag2', IntegrationMethod.EXACT, PARAMS, id='bag2-exact-params_file'),
])
def test_the_ros1_nodes_outputs(harness, start_node, course_bag, tmp_path, bag, method,
                                params):
    path = course_bag(bag)
    readings = wheel_readings(path)
    config, _ = odometry_for(params and str(params), method)
    expected = ros1_outputs(path, config, tmp_path)
    args = ['-p', 'odometry_integration_type:=%d' % method]
    if params:
        args += ['-p', 'params_file:=%s' % params]
    start_node(*args)
    run(harness, readings, len(expected['/wheels_rpm']))
    assert_same_outputs(expected, harness)


def ros2_params_file(params, path):
    """The calibration's params file as a ROS 2 --params-file (the node's parameters)."""
    with open(str(params)) as stream:
        data = yaml.safe_load(stream)
    data.pop('amcl')  # amcl's, not the node's
    with open(str(path), 'w') as stream:
        yaml.safe_dump({'fw_omnidirectional_robot_node': {'ros__parameters': data}}, stream)
    return path


def test_ros2_params_file(harness, start_node, course_bag, tmp_path):
    path = course_bag('bag1')
    config, _ = odometry_for(str(PARAMS), IntegrationMethod.RK)
    expected = ros1_outputs(path, config, tmp_path)
    start_node('--params-file', str(ros2_params_file(PARAMS, tmp_path / 'ros2.yaml')),
               '-p', 'odometry_integration_type:=1')
    assert harness.get_parameters('wheel_radius', 'ground_truth.yaw_offset') == {
        'wheel_radius': config.geometry.wheel_radius,
        'ground_truth.yaw_offset': config.extrinsics.yaw_offset}
    run(harness, wheel_readings(path), len(expected['/wheels_rpm']))
    assert_same_outputs(expected, harness)


def test_set_pose_and_method_change_mid_stream(harness, start_node, course_bag):
    readings = wheel_readings(course_bag('bag2'))
    at_pose, at_method = len(readings) // 3, 2 * len(readings) // 3
    pose = (1.5, -0.5, 2.0)
    config, _ = odometry_for(str(PARAMS))
    start_node('-p', 'params_file:=%s' % PARAMS)

    run(harness, readings[:at_pose], at_pose)
    assert harness.set_pose(*pose) == 'a new pose has been set'
    harness.wait_count('/odom', at_pose + 1)
    set_pose_stamp = harness.messages('/odom')[-1].header.stamp
    run(harness, readings[at_pose:at_method], at_method + 1)
    assert [r.successful for r in harness.set_parameters(odometry_integration_type=1)] == [True]
    run(harness, readings[at_method:], len(readings) + 1)

    pipeline = OdometryPipeline(config)
    writer = BagOutputs(pipeline)
    records = []
    for index, reading in enumerate(readings):
        if index == at_pose:
            now = set_pose_stamp.sec * 1000000000 + set_pose_stamp.nanosec
            records += writer.update(pipeline.set_pose(*pose, now).output)
        if index == at_method:
            assert pipeline.set_method(1).changed
        output = pipeline.wheel_states(*reading)
        if output is not None:
            records += writer.update(output)
    assert_same_outputs(ros1_messages_of(records), harness)
