"""The live node's outputs computed over a bag, without a master: the offline front end
behind the ``odometry_from_bag`` command (project1.tools.odometry_from_bag).

The same pipeline (project1.core.pipeline) as fw_omnidirectional_robot_node, and the bytes
of its messages (project1.ros1.odometry_messages), packed by project1.bags.wire without ROS,
driven by the bag instead of subscribers. The wheel messages are taken in bag-time order
(the order rosbag play publishes them in); each output is what the node publishes for it:
/odom, /tf when the pipeline says it is due, /cmd_vel, and /wheels_rpm of that cmd_vel.
Header seq numbers count from 1 per topic, as a rospy publisher numbers them. Each output is
recorded at its stamp (bag time = header stamp); the input messages are copied unchanged
(bytes, bag times, connection headers), except those the new outputs replace: every input
message on /odom, /cmd_vel and /wheels_rpm, and the /tf messages of an odometry node (caller
id .../fw_omnidirectional_robot_node, e.g. a previous output); other /tf publishers'
transforms stay. The output bag is written sorted by bag time, like a recording.

A ROS 2 input (rosbag2, project1.bags.ros2_bag) gives a rosbag2 output, the same messages in CDR
(no header seq: ROS 2 has none) under their ROS 2 types; its messages do not say who
published them, so the input /tf messages replaced are those holding only the odometry's
own transform (odom -> base_link, the configured frames).

The bag is streamed: read chunk by chunk and written as it goes (project1.bags.ros1_bag; rosbag's
per-message API would cost more than everything else together, docs/benchmarks.md), so
memory holds a chunk and ``REORDER_WINDOW`` of messages, whatever the bag's size.
"""

import bisect
import os
from dataclasses import dataclass, field

from project1.bags.access import bag_writer_for, open_raw_bag
from project1.bags.course import WHEEL_TYPE, check_definition, check_topic, no_usable_messages
from project1.bags.message_types import (
    JOINT_STATE,
    ODOMETRY,
    TF_MESSAGE,
    TWIST_STAMPED,
    WHEEL_SPEED,
)
from project1.bags.records import Connection, CourseBagError, RawMessage
from project1.bags.ros2_bag import Rosbag2Connection
from project1.bags.wire import JointStateReader, OutputWriter, WireError, transform_frames
from project1.core.config import OdometryNodeConfig
from project1.core.frames import GroundTruthExtrinsics
from project1.core.integration import IntegrationMethod
from project1.core.interface import (
    CMD_VEL_TOPIC,
    NODE_NAME,
    ODOM_TOPIC,
    TF_TOPIC,
    WHEEL_TOPIC,
    WHEELS_RPM_TOPIC,
)
from project1.core.kinematics import RobotGeometry
from project1.core.odometry import Event, Pose2D, VelocitySource
from project1.core.params_file import load_noise_model, load_params_file
from project1.core.pipeline import OdometryPipeline
from project1.core.stamps import NANOSECONDS

OUTPUT_TYPES = {ODOM_TOPIC: ODOMETRY, TF_TOPIC: TF_MESSAGE, CMD_VEL_TOPIC: TWIST_STAMPED,
                WHEELS_RPM_TOPIC: WHEEL_SPEED}
# ns of bag time the output is held back to be written in time order: an output's bag time
# is its input's header stamp, a little before the input's own record time.
REORDER_WINDOW = 10 * NANOSECONDS


@dataclass
class OfflineSummary:
    """What one run read and wrote."""

    wheel_messages: int = 0
    copied: int = 0                                # input messages copied unchanged
    replaced: int = 0                              # input messages the outputs replace
    written: dict = field(default_factory=dict)    # output topic -> messages written
    skipped: dict = field(default_factory=dict)    # Skip -> count
    events: dict = field(default_factory=dict)     # Event (re-anchoring, not FIRST) -> count
    final_pose: tuple = None                       # (x, y, theta) of the last update
    malformed: int = 0                             # wheel messages that did not decode


def output_connection(topic, msg_type):
    """The connection a recording of the node's topic would have."""
    return Connection(topic, {
        b'topic': topic.encode(), b'type': msg_type._type.encode(),
        b'md5sum': msg_type._md5sum.encode(), b'message_definition': msg_type._full_text.encode(),
        b'callerid': ('/' + NODE_NAME).encode(), b'latching': b'0'})


class BagOutputs:
    """The live node's publishing as serialised messages: the same bytes, seq and stamps."""

    def __init__(self, pipeline):
        config = pipeline.config
        self.wire = OutputWriter(config.odom_frame, config.base_frame,
                                 config.pose_covariance_diagonal,
                                 config.twist_covariance_diagonal)
        self.connections = {topic: output_connection(topic, msg_type)
                            for topic, msg_type in OUTPUT_TYPES.items()
                            if config.publish_tf or topic != TF_TOPIC}
        self.written = {topic: 0 for topic in self.connections}

    def update(self, output):
        """The RawMessages the node publishes for one pipeline.OdometryOutput, in order;
        header seq numbers count from 1 per topic, as rospy's publisher numbers them."""
        written, connections, wire = self.written, self.connections, self.wire
        secs, nsecs = divmod(output.stamp, NANOSECONDS)
        odom_seq = written[ODOM_TOPIC] = written[ODOM_TOPIC] + 1
        records = [RawMessage(connections[ODOM_TOPIC], secs, nsecs, wire.odom(odom_seq, output))]
        if output.tf:
            written[TF_TOPIC] += 1
            records.append(RawMessage(connections[TF_TOPIC], secs, nsecs, wire.tf(output)))
        seq = written[CMD_VEL_TOPIC] = written[CMD_VEL_TOPIC] + 1
        records.append(RawMessage(connections[CMD_VEL_TOPIC], secs, nsecs,
                                  wire.cmd_vel(seq, output)))
        seq = written[WHEELS_RPM_TOPIC] = written[WHEELS_RPM_TOPIC] + 1
        records.append(RawMessage(connections[WHEELS_RPM_TOPIC], secs, nsecs,
                                  wire.wheels_rpm(seq, output.wheel_speed)))
        return records


class TimeOrderedWriter:
    """Writes messages in bag-time order, holding each back ``window`` ns of bag time:
    inputs come in time order, and the outputs of an input, stamped a little earlier, are
    put among them. At equal times inputs come first, outputs in publication order. One
    that comes more than ``window`` late is still written, out of order (a bag's index
    allows it)."""

    def __init__(self, write, window=REORDER_WINDOW):
        self.write = write  # of a list of messages
        self.window = window
        self._inputs, self._input_times = [], []  # in time order, as they come
        self._outputs = []                        # (time, publication order, message)
        self._published = 0
        self._due = None  # input time at which the pending ones are written next

    def add_input(self, message, time_ns):
        self._inputs.append(message)
        self._input_times.append(time_ns)
        if self._due is None:
            self._due = time_ns + 2 * self.window
        elif time_ns >= self._due:
            self._write_before(time_ns - self.window)
            self._due = time_ns + self.window

    def add_outputs(self, messages, time_ns):
        """Outputs published together, all at bag time ``time_ns``."""
        for message in messages:
            self._published += 1
            self._outputs.append((time_ns, self._published, message))

    def _write_before(self, limit=None):
        """Writes, merged in time order, what is older than ``limit`` (None: everything)."""
        inputs, times = self._inputs, self._input_times
        outputs = self._outputs
        outputs.sort()  # publication numbers are unique: messages are never compared
        if limit is None:
            count, inputs_count = len(outputs), len(times)
        else:
            count = bisect.bisect_left(outputs, (limit,))
            inputs_count = bisect.bisect_left(times, limit)
        merged, start = [], 0
        for time_ns, _, message in outputs[:count]:
            end = bisect.bisect_right(times, time_ns, start, inputs_count)
            merged += inputs[start:end]
            merged.append(message)
            start = end
        merged += inputs[start:inputs_count]
        self.write(merged)
        del outputs[:count], inputs[:inputs_count], times[:inputs_count]

    def flush(self):
        self._write_before()
def no_progress(label):
    """The progress factory that reports nothing (ProgressLine is the one that does)."""
    return None


def odometry_from_bag(in_path, out_path, config, wheel_topic=WHEEL_TOPIC, progress=no_progress,
                      storage=None):
    """Runs the pipeline of ``config`` (a config.OdometryNodeConfig) over IN.bag and writes
    OUT.bag; an OfflineSummary. A ROS 2 input (rosbag2) gives a rosbag2 directory OUT, in
    the input's storage unless ``storage`` ('sqlite3', 'mcap').

    ``progress(label)`` gives the optional callable(done, total) of the run ('odometry
    IN.bag'), e.g. ``ProgressLine``. CourseBagError for an input that cannot be read or has
    no usable wheel message, or an output that cannot be written (nothing is left of it).
    """
    if os.path.abspath(in_path) == os.path.abspath(out_path):
        raise CourseBagError('%s: the output would overwrite the input' % out_path)
    summary = OfflineSummary()
    pipeline = OdometryPipeline(config)
    outputs = BagOutputs(pipeline)
    reader = JointStateReader()
    with open_raw_bag(in_path) as bag:
        check_topic(in_path, {c.topic: c.datatype for c in bag.connections}, wheel_topic,
                    WHEEL_TYPE, required=True)
        check_definition(in_path, bag, wheel_topic, JOINT_STATE)
        replaced = {id(c): _replaced(c, config) for c in bag.connections}
        make_writer = bag_writer_for(bag, out_path, storage)
        try:
            with make_writer() as writer:
                ordered = TimeOrderedWriter(writer.write_all)
                add_input, add_outputs = ordered.add_input, ordered.add_outputs
                for message in bag.messages(progress=progress('odometry %s' % in_path)):
                    connection = message.connection
                    if connection.topic == wheel_topic:
                        output = _wheel_update(in_path, reader, message, pipeline, summary)
                        if output is not None:
                            add_outputs(outputs.update(output), output.stamp)
                    rule = replaced[id(connection)]
                    if rule is True or (rule is not False and rule(message)):
                        summary.replaced += 1
                    else:
                        summary.copied += 1
                        add_input(message, message.time_ns)
                _count_pipeline(pipeline, summary)
                if summary.final_pose is None:
                    skipped = {why.value: n for why, n in summary.skipped.items()}
                    if summary.malformed:
                        skipped['not a decodable sensor_msgs/JointState'] = summary.malformed
                    raise no_usable_messages(in_path, wheel_topic, skipped)
                ordered.flush()
        except OSError as error:
            remove_output(out_path)
            raise CourseBagError('cannot write bag %s: %s' % (out_path, error.strerror or error))
        except BaseException:
            remove_output(out_path)
            raise
    summary.written = dict(outputs.written)
    return summary


def _replaced(connection, config):
    """Whether an input connection carries what the new outputs replace: True, False, or a
    test of each message for a ROS 2 /tf (whose messages do not say who published them)."""
    if connection.topic == TF_TOPIC:
        if isinstance(connection, Rosbag2Connection):
            return _odometry_transform(config)
        return connection.header.get(b'callerid', b'').decode().endswith(NODE_NAME)
    return connection.topic in OUTPUT_TYPES


def _odometry_transform(config):
    """The test of a /tf message for being an odometry's: only odom -> base_link transforms
    (the configured frames), which the new /tf replaces."""
    frames = (config.odom_frame, config.base_frame)

    def replaced(message):
        try:
            transforms = transform_frames(message.data)
        except (CourseBagError, WireError):  # its CDR, or its ROS 1 bytes, do not decode
            return False  # not an odometry's transform: copied unchanged, like other inputs
        return bool(transforms) and all(pair == frames for pair in transforms)
    return replaced


def _wheel_update(path, reader, message, pipeline, summary):
    """The pipeline.OdometryOutput of one wheel RawMessage, or None when it is skipped (as
    the node skips a message that does not decode)."""
    summary.wheel_messages += 1
    try:
        stamp, names, position, velocity = reader.read(message.data)
    except WireError as error:
        pipeline.malformed('it does not deserialise as sensor_msgs/JointState (%s)' % error)
        return None
    output = pipeline.wheel_states(stamp, names, position, velocity)
    if output is not None:
        summary.final_pose = (output.x, output.y, output.theta)
    return output


def _count_pipeline(pipeline, summary):
    """The pipeline's counts of skips and re-anchoring events into ``summary``."""
    counts = pipeline.counts
    summary.skipped = {why: n for why, n in counts.skipped.items() if n}
    summary.malformed = counts.malformed
    summary.events = {event: n for event, n in counts.events.items()
                      if n and event is not Event.FIRST}


def remove_output(path):
    try:
        os.remove(path)
    except OSError:
        pass


def odometry_for(params_path=None, method=IntegrationMethod.EULER,
                 velocity_source=VelocitySource.TICKS, initial_pose=Pose2D(), publish_tf=True):
    """(OdometryNodeConfig, GroundTruthExtrinsics) from a params file (nominal without one)."""
    noise = None
    if params_path:
        geometry, extrinsics = load_params_file(params_path, complete=True)
        noise = load_noise_model(params_path)  # covariances as the node derives them
    else:
        geometry, extrinsics = RobotGeometry(), GroundTruthExtrinsics()
    config = OdometryNodeConfig(geometry=geometry, extrinsics=extrinsics, method=method,
                                noise=noise,
                                velocity_source=VelocitySource.parse(
                                    getattr(velocity_source, 'value', velocity_source)),
                                initial_pose=initial_pose, publish_tf=publish_tf)
    return config, extrinsics
