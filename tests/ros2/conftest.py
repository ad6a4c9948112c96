"""Fixtures of the ROS 2 tests (`make ros2-test`: in the environment of scripts/with_ros2.sh,
inside a network namespace of their own, on a ROS_DOMAIN_ID of their own): rclpy for the
session, the test node, and the node under test started as a process per test."""

import pytest
import rclpy

from testsupport.course_bags import CourseBagMissing, course_bag_path
from testsupport.ros2_harness import OUTPUTS, Harness, NodeProcess, wait_until


@pytest.fixture
def course_bag():
    """course_bag('bag1'): its path; skips when absent (fails under CI=true)."""
    def path(name):
        try:
            return course_bag_path(name)
        except CourseBagMissing as missing:
            (pytest.fail if missing.must_fail else pytest.skip)(str(missing))
    return path


@pytest.fixture(scope='session')
def harness():
    rclpy.init()
    harness = Harness()
    yield harness
    harness.close()
    rclpy.try_shutdown()


@pytest.fixture
def start_node(harness, tmp_path):
    """start_node(*ros_args): the node as a process, connected to the harness (whose
    recordings are cleared; ``outputs``: the topics it publishes); stopped with SIGINT after
    the test, which must exit it with status 0."""
    started = []

    def start(*ros_args, connect=True, outputs=OUTPUTS):
        wait_until(lambda: harness.wheels.get_subscription_count() == 0,
                   'the previous node to leave the graph')
        process = NodeProcess(tmp_path / ('node%d.log' % len(started)), *ros_args)
        started.append(process)
        if connect:
            harness.wait_connected(outputs)
            harness.clear()
        return process

    yield start
    for process in started:
        if process.process.poll() is None:
            status = process.stop()
            assert status == 0, 'the node exited with %s on SIGINT:\n%s' % (status, process.log())
