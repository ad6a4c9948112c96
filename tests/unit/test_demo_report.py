"""demo_report (what `make demo` prints): counts in and out, and a recording that lost
ground truth says so instead of giving other figures without a word."""

import math

import pytest

from project1.bags import access, ros1_bag
from project1.bags.course import write_course_bag
from project1.core.config import OdometryNodeConfig
from project1.offline import bag_odometry
from project1.sim.simulator import SimulationConfig, simulate
from project1.tools import demo_report


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """(input bag, the node's outputs recorded with it: odometry_from_bag's output)."""
    directory = tmp_path_factory.mktemp('demo')
    played = str(directory / 'played.bag')
    write_course_bag(played, simulate(SimulationConfig(duration=8.0, seed=5)))
    recorded = str(directory / 'recorded.bag')
    bag_odometry.odometry_from_bag(played, recorded, OdometryNodeConfig())
    return played, recorded


def report(capsys, *argv):
    demo_report.main([str(a) for a in argv])
    return capsys.readouterr().out.splitlines()


def test_a_complete_recording(bags, capsys):
    played, recorded = bags
    lines = report(capsys, played, recorded, '--label', "the node's /odom (nominal, Euler)")
    with access.open_raw_bag(played) as bag:
        wheels = sum(1 for _ in bag.messages(['/wheel_states']))
    assert 'messages in : %d /wheel_states' % wheels in lines
    assert 'odometry: one /odom per input message, none lost' in lines
    assert not any(line.startswith('note:') for line in lines)
    assert any("the node's /odom (nominal, Euler)" in line for line in lines)


def test_ground_truth_the_recorder_dropped_is_said(bags, capsys, tmp_path):
    played, recorded = bags
    with access.open_raw_bag(recorded) as bag:
        messages = list(bag.messages())
    poses = [k for k, m in enumerate(messages) if m.connection.topic == '/robot/pose']
    dropped = set(poses[100:130])
    thinner = str(tmp_path / 'thinner.bag')
    ros1_bag.write_bag(thinner, [m for k, m in enumerate(messages) if k not in dropped])
    lines = report(capsys, played, thinner)
    assert ("note: the recording has %d of the bag's %d /robot/pose messages (rosbag record "
            "dropped 30): the errors below are over those it kept"
            % (len(poses) - 30, len(poses))) in lines


def test_the_final_pose_is_the_last_odom_of_the_recording(bags, capsys):
    """The pose printed is the last /odom's, as genpy reads it (an independent reader)."""
    odometry = pytest.importorskip('nav_msgs.msg', reason='genpy reads the /odom here')
    played, recorded = bags
    with access.open_raw_bag(recorded) as bag:
        last = [m for m in bag.messages(['/odom'])][-1]
    odom = odometry.Odometry()
    odom.deserialize(bytes(last.data))
    pose = odom.pose.pose
    q = pose.orientation
    theta = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    assert abs(pose.position.x) + abs(pose.position.y) > 0.1  # the robot moved
    line = next(line for line in report(capsys, played, recorded)
                if line.startswith('final pose (odom): '))
    assert line == 'final pose (odom): x %.4f m, y %.4f m, theta %.4f rad' % (
        pose.position.x, pose.position.y, theta)
