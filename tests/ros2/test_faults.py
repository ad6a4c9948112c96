"""The bad-input rules (docs/bad_input.md) hold for the ROS 2 node. Bad messages among valid
ones: those the rules skip leave the valid messages' outputs bit for bit as without them;
re-anchoring (a gap, a tick jump, a time jump) goes as the pipeline rules. Every output is
the ROS 1 node's for the same input (the pipeline and the offline tool's writer), field by
field, and finite; /diagnostics counts each reason as the pipeline counts it; each problem
gets a warning, at most one per reason per warning_period."""

import math
import time

import pytest
import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from project1.core.config import OdometryNodeConfig
from project1.core.pipeline import OdometryPipeline
from project1.offline.bag_odometry import BagOutputs
from testsupport.ros2_harness import (
    DEEP,
    OUTPUTS,
    T0,
    WHEELS,
    all_finite,
    differences,
    joint_state,
    readings,
    ros1_messages_of,
    wait_until,
)

MS = 1000000  # ns
GARBAGE = b'\x00\x01\x00\x00' + b'\xff' * 11  # CDR, but not a JointState


def skipped_between(previous, following):
    """Bad messages between two valid readings: each one the rules skip."""
    stamp = (previous[0] + following[0]) // 2
    _, _, ticks, speeds = following
    items = [(stamp, WHEELS[:3], ticks[:3], speeds[:3]),   # a wheel missing
             (stamp, WHEELS, ticks[:3], speeds),           # lengths differ
             (stamp, WHEELS, [], speeds),                  # no position, velocity from ticks
             (0, WHEELS, ticks, speeds),                   # zero stamp
             (previous[0], WHEELS, ticks, speeds),         # the stamp repeats
             (previous[0] - 500 * MS, WHEELS, ticks, speeds)]  # older, not a time jump
    for wheel in range(4):
        for value in (math.nan, math.inf, -math.inf):
            bad = list(ticks)
            bad[wheel] = value
            items.append((stamp, WHEELS, bad, speeds))
            bad = list(speeds)
            bad[wheel] = value
            items.append((stamp, WHEELS, ticks, bad))
    return items + [GARBAGE]


def permuted(reading):
    """The same reading, its wheels in another order, with a joint that is not a wheel."""
    stamp, names, ticks, speeds = reading
    order = [2, 0, 3, 1]
    return (stamp, ['caster'] + [names[i] for i in order], [5.0] + [ticks[i] for i in order],
            [0.5] + [speeds[i] for i in order])


def publish(harness, items):
    for item in items:
        harness.wheels.publish(item if isinstance(item, bytes) else joint_state(*item))


def ros1_reference(items, config=OdometryNodeConfig()):
    """{topic: [ROS 1 message]} of the pipeline over ``items``, serialised by the offline
    tool's writer, and the pipeline."""
    pipeline = OdometryPipeline(config)
    writer = BagOutputs(pipeline)
    records = []
    for item in items:
        if isinstance(item, bytes):
            pipeline.malformed('garbage')
            continue
        output = pipeline.wheel_states(*item)
        if output is not None:
            records += writer.update(output)
    return ros1_messages_of(records), pipeline


def assert_outputs(harness, expected):
    harness.wait_count('/wheels_rpm', len(expected['/wheels_rpm']))
    time.sleep(0.3)  # nothing more comes
    for topic in OUTPUTS:
        received = harness.messages(topic)
        assert len(received) == len(expected[topic]), topic
        assert all(all_finite(msg) for msg in received), topic
        found = [d for ros1, ros2 in zip(expected[topic], received)
                 for d in differences(ros1, ros2)]
        assert found == [], topic


def assert_diagnostics(harness, pipeline):
    _, values = harness.diagnostics()
    expected = dict(pipeline.diagnostics(time.monotonic()).values)
    del values['input rate (Hz)'], expected['input rate (Hz)']
    assert values == expected


@pytest.fixture
def other_participant():
    """other_participant(msg_type, topic): a publisher of another DDS participant (in one,
    a topic has one type; and a publisher's stream is its own)."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('other_participant', context=context)
    yield lambda msg_type, topic: node.create_publisher(msg_type, topic, DEEP)
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def test_skipped_messages_change_nothing(harness, start_node, other_participant):
    strings = other_participant(String, '/wheel_states')
    node = start_node()
    clean = readings(40)
    faulty = []
    for index, reading in enumerate(clean):
        if index in (1, 7, 20, 33):
            faulty += skipped_between(clean[index - 1], reading)
        faulty.append(permuted(reading) if index in (5, 25) else reading)
    for index, item in enumerate(faulty):
        publish(harness, [item])
        if index % 10 == 0:
            strings.publish(String(data='not a JointState'))
    expected, pipeline = ros1_reference(faulty)
    assert_outputs(harness, expected)
    assert ros1_reference(clean)[0] == expected  # the skipped ones changed nothing
    assert_diagnostics(harness, pipeline)
    counts = pipeline.counts
    assert counts.malformed == 4 and sum(counts.skipped.values()) == 4 * 30
    log = node.log()
    for reason in ('a wheel joint is missing from name',
                   'name, position and velocity have different lengths',
                   'position is empty but the velocity source is ticks',
                   'a wheel reading is NaN or infinite', 'the header stamp is zero',
                   'the stamp repeats the previous one (dt = 0)',
                   'the stamp is older than the previous one',
                   'it does not deserialise as sensor_msgs/JointState'):
        # warned once: the others came within the warning period
        assert log.count(reason) == 1, (reason, log)


def test_re_anchoring(harness, start_node):
    start_node('-p', 'initial_x:=0.5')
    before_gap = readings(20)
    after_gap = readings(20, start=before_gap[-1][0] + 2000 * MS, first_ticks=20)
    jumped = [(stamp, names, [t + 1e6 for t in ticks], speeds)
              for stamp, names, ticks, speeds in readings(5, start=after_gap[-1][0] + 20 * MS)]
    back = readings(10, start=T0 - 5000 * MS, first_ticks=100)  # a looped bag
    items = before_gap + after_gap + jumped + back
    publish(harness, items)
    expected, pipeline = ros1_reference(items, OdometryNodeConfig.from_params(
        lambda name, default: 0.5 if name == 'initial_x' else default))
    assert_outputs(harness, expected)
    assert_diagnostics(harness, pipeline)
    odom = harness.messages('/odom')
    gap, jump, reset = odom[20], odom[40], odom[45]
    for msg in (gap, jump, reset):
        twist = msg.twist.twist
        assert (twist.linear.x, twist.linear.y, twist.angular.z) == (0.0, 0.0, 0.0)
    assert gap.pose.pose == odom[19].pose.pose and jump.pose.pose == odom[39].pose.pose
    assert (reset.pose.pose.position.x, reset.pose.pose.position.y) == (0.5, 0.0)
    assert {e.name: n for e, n in pipeline.counts.events.items() if n} == {
        'FIRST': 1, 'GAP': 1, 'WHEEL_SPEED_LIMIT': 1, 'TIME_JUMP_RESET': 1}


def test_set_pose_while_messages_stream(harness, start_node):
    start_node()
    items = readings(3000)
    poses = [(0.1 * i, -0.1 * i, 0.01 * i) for i in range(1, 31)]
    answers = []
    for index in range(0, len(items), 100):
        publish(harness, items[index:index + 100])
        answers.append(harness.set_pose(*poses[index // 100]))
    harness.wait_count('/odom', len(items) + len(poses))
    assert answers == ['a new pose has been set'] * len(poses)
    odom = harness.messages('/odom')
    assert all(all_finite(msg) for msg in odom)
    # set_pose's outputs are stamped at the node's clock's now, the readings long before
    set_poses = [(m.pose.pose.position.x, m.pose.pose.position.y,
                  2 * math.atan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w))
                 for m in odom if m.header.stamp.sec > T0 // 1000000000 + 3600]
    assert len(set_poses) == len(poses)
    for (x, y, theta), found in zip(poses, set_poses):  # each whole, in order
        assert found == pytest.approx((x, y, theta), abs=1e-15)
    stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in harness.messages('/tf')
              for m in m.transforms]
    assert len(set(stamps)) == len(stamps)  # no two transforms at one stamp


def test_the_node_survives_a_flood_of_garbage(harness, start_node):
    node = start_node()
    publish(harness, [GARBAGE[:n] for n in range(1, len(GARBAGE))] * 20 + readings(10))
    harness.wait_count('/odom', 10)
    _, values = harness.diagnostics()
    assert values['skipped: not a sensor_msgs/JointState'] == str((len(GARBAGE) - 1) * 20)
    assert node.log().count('it does not deserialise as sensor_msgs/JointState') == 1
    assert node.process.poll() is None


def test_an_empty_payload_stalls_only_its_own_publisher(harness, start_node,
                                                       other_participant):
    """Fast DDS delivers nothing after an empty serialised message on its writer's stream
    (the node never sees it); another publisher's messages go on reaching the node."""
    node = start_node()
    other = other_participant(JointState, '/wheel_states')
    wait_until(lambda: other.get_subscription_count() >= 1, 'the other publisher')
    harness.wheels.publish(b'')
    for reading in readings(5):
        other.publish(joint_state(*reading))
    harness.wait_count('/odom', 5)
    assert node.process.poll() is None
