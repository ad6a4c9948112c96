"""project1.bags.wire: the offline tools' own reading of sensor_msgs/JointState and writing of the
four outputs, byte for byte against genpy's serialisation of the same messages."""

import io
import math
import random

import genpy
import pytest
from sensor_msgs.msg import JointState

from project1.core.config import OdometryNodeConfig
from project1.ros1.odometry_messages import OdometryMessages, WheelSpeedMessage
from project1.core.pipeline import OdometryOutput, OdometryPipeline, WheelSpeedOutput
from project1.bags.wire import JointStateReader, OutputWriter, WireError


def serialised(msg):
    buffer = io.BytesIO()
    msg.serialize(buffer)
    return buffer.getvalue()


def joint_state(rng, names):
    msg = JointState()
    msg.header.seq = rng.randrange(2 ** 32)
    msg.header.stamp = genpy.Time(rng.randrange(2 ** 31), rng.randrange(10 ** 9))
    msg.header.frame_id = rng.choice(['', 'base_link', 'ümlaut'])
    msg.name = list(names)
    msg.position = [rng.uniform(-1e6, 1e6) for _ in names]
    msg.velocity = rng.choice([[], [rng.uniform(-3e3, 3e3) for _ in names]])
    msg.effort = rng.choice([[], [1.0] * len(names)])
    return msg


@pytest.mark.parametrize('seed', range(5))
def test_joint_states_read_as_genpy_reads_them(seed):
    rng = random.Random(seed)
    reader = JointStateReader()
    name_sets = [['front_left', 'front_right', 'rear_left', 'rear_right'],
                 ['rear_right', 'front_left', 'arm', 'front_right', 'rear_left'], [], ['x']]
    for _ in range(200):
        msg = joint_state(rng, rng.choice(name_sets))
        stamp, names, position, velocity = reader.read(serialised(msg))
        decoded = JointState().deserialize(serialised(msg))
        assert stamp == decoded.header.stamp.secs * 10 ** 9 + decoded.header.stamp.nsecs
        assert (names, position, velocity) == (decoded.name, decoded.position,
                                               decoded.velocity)


def test_repeated_names_come_as_the_same_list():
    reader = JointStateReader()
    rng = random.Random(1)
    first = reader.read(serialised(joint_state(rng, ['a', 'b'])))[1]
    assert reader.read(serialised(joint_state(rng, ['a', 'b'])))[1] is first
    assert reader.read(serialised(joint_state(rng, ['a', 'c'])))[1] == ['a', 'c']


def test_truncated_or_garbled_bytes_are_wire_errors():
    data = serialised(joint_state(random.Random(2), ['front_left', 'front_right']))
    reader = JointStateReader()
    for cut in (0, 5, 12, 20, 40, len(data) - 9, len(data) - 1):
        with pytest.raises(WireError):
            reader.read(data[:cut])
    with pytest.raises(WireError):  # a name length far past the end
        reader.read(data[:20] + b'\xff\xff\xff\x7f' + data[24:])


def outputs(rng, count):
    for _ in range(count):
        stamp = rng.randrange(2 ** 31) * 10 ** 9 + rng.randrange(10 ** 9)
        values = [rng.uniform(-50, 50) for _ in range(6)] + [rng.choice([0.0, -0.0, 1e-300])]
        output = OdometryOutput(stamp, values[0], values[1], values[2] * math.pi, values[3],
                                values[4], values[5], True,
                                WheelSpeedOutput(stamp, *[rng.uniform(-9e3, 9e3)
                                                          for _ in range(4)]))
        yield output


@pytest.mark.parametrize('frames, covariances', [
    (('odom', 'base_link'), ((1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-2),) * 2),
    (('robot1/odom', 'robot1/base_footprint'), ((1, 2, 3, 4, 5, 6), (6, 5, 4, 3, 2, 1))),
])
def test_outputs_are_the_bytes_of_the_nodes_messages(frames, covariances):
    rng = random.Random(3)
    wire = OutputWriter(*frames, *covariances)
    messages = OdometryMessages(*frames, *covariances)
    wheel_speed = WheelSpeedMessage(frames[1])
    for seq, output in enumerate(outputs(rng, 300), 1):
        messages.fill(output)
        messages.odom.header.seq = seq
        assert wire.odom(seq, output) == serialised(messages.odom)
        messages.fill_tf()
        assert wire.tf(output) == serialised(messages.tf)
        messages.twist.header.seq = seq
        assert wire.cmd_vel(seq, output) == serialised(messages.twist)
        msg = wheel_speed.fill(output.wheel_speed)
        msg.header.seq = seq
        assert wire.wheels_rpm(seq, output.wheel_speed) == serialised(msg)


def test_a_pipelines_outputs_through_both_paths():
    pipeline = OdometryPipeline(OdometryNodeConfig())
    wire = OutputWriter('odom', 'base_link', *(OdometryNodeConfig().pose_covariance_diagonal,) * 2)
    messages = OdometryMessages()
    stamp = 1649348542 * 10 ** 9
    for k in range(50):
        output = pipeline.wheel_states(stamp + k * 20000000, ['front_left', 'front_right',
                                                              'rear_left', 'rear_right'],
                                       [10.0 * k, 11.0 * k, 9.0 * k, 10.5 * k], [])
        messages.fill(output)
        messages.odom.header.seq = k + 1
        assert wire.odom(k + 1, output) == serialised(messages.odom)


def test_the_message_type_constants_are_the_installed_classes():
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from nav_msgs.msg import Odometry
    from tf2_msgs.msg import TFMessage
    from project1.bags import message_types
    from project1.msg import WheelSpeed
    for constant, cls in ((message_types.ODOMETRY, Odometry),
                          (message_types.TF_MESSAGE, TFMessage),
                          (message_types.TWIST_STAMPED, TwistStamped),
                          (message_types.WHEEL_SPEED, WheelSpeed),
                          (message_types.JOINT_STATE, JointState),
                          (message_types.POSE_STAMPED, PoseStamped)):
        assert (constant._type, constant._md5sum, constant._full_text) == \
            (cls._type, cls._md5sum, cls._full_text), \
            'regenerate with scripts/generate_message_types.py'


def test_odometry_from_bag_imports_neither_genpy_nor_numpy():
    """Its start-up is part of every run: the generated message classes (genpy, and numpy
    through it) are not on its path."""
    import subprocess
    import sys
    code = ('import sys, project1.offline.bag_odometry; '
            'print(sorted(m for m in ("genpy", "numpy", "yaml", "rospy") if m in sys.modules))')
    result = subprocess.run([sys.executable, '-c', code], stdout=subprocess.PIPE, check=True,
                            universal_newlines=True)
    assert result.stdout.strip() == '[]'
