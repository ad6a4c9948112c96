"""ROS 2 node ``fw_omnidirectional_robot_node`` (rclpy): wheel_states -> odom, cmd_vel, TF;
cmd_vel -> wheels_rpm. The ROS 1 node's contract (README.md) over the same pipeline;
docs/ros2.md says what differs.

The wiring of rclpy to project1.core.pipeline, which holds every rule: parameters declared
from their definitions (project1.core.parameters) and read into an OdometryNodeConfig,
messages translated by project1.ros2.messages (bytes in and out on the per-message path).

Threads: wheel_states and cmd_vel are taken by a thread of their own (TakeThread), from a
wait set of just those two subscriptions: rclpy's executor rebuilds its wait set from every
entity of the node on each wake, which costs several times the odometry per message, and
the node receives each of its own cmd_vel messages (rclpy cannot ignore local
publications), which that thread drops for the price of a comparison. It queues the wheel
messages for a work thread that handles them at ~max_rate (project1.core.backlog), as the
ROS 1 node does. Everything else (set_pose, the parameter services, the ground truth,
/clock, diagnostics) runs in a SingleThreadedExecutor. One lock serialises the pipeline
between the three.
"""

import contextlib
import sys
import threading
import time
import traceback

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from project1.bags.wire import WireError
from project1.core.backlog import PacedBacklog
from project1.core.config import ConfigError, OdometryNodeConfig
from project1.core.frames import yaw_from_quaternion
from project1.core.interface import DIAGNOSTICS_TOPIC, NODE_NAME, TF_STATIC_TOPIC, TF_TOPIC
from project1.core.parameters import ODOMETRY_NODE_PARAMETERS, get_param_from, ros2_declarations
from project1.core.params_file import ParamsFileError, load_noise_model, load_params_file
from project1.core.pipeline import OdometryPipeline
from project1.msg import WheelSpeed
from project1.ros2.messages import (
    JointStateCdr,
    OutputCdr,
    read_twist_stamped,
    stamp_ns,
    transform_cdr,
)
from project1.srv import SetPose

SET_POSE_RESPONSE = 'a new pose has been set'
# No master in ROS 2: nothing to check.
PARAMETERS = tuple(p for p in ODOMETRY_NODE_PARAMETERS if p.name != '~master_check_period')
PARAMS_FILE = 'params_file'
# Reliable and deep: a burst (a bag played fast) is not dropped; wheel_states' depth is
# ~input_queue_size. The outputs keep as many for a slow subscriber, as the ROS 1 node's
# publisher queues do.
OUTPUT_DEPTH = 100000
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=OUTPUT_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE)
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE)
STATIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,  # as tf2's static broadcaster
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
INPUT_DROPPED = ('wheel_states message dropped: %d messages wait to be processed '
                 '(input_queue_size)')
WAIT_NS = 100000000  # the take thread looks at its stop flag this often
OWN_CMD_VEL_KEPT = 10000  # own cmd_vel messages remembered until they come back
DIAGNOSTIC_LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN}


class TakenByOwnThread(CallbackGroup):
    """The executor never takes these subscriptions' messages: a TakeThread does."""

    def can_execute(self, entity):
        return False

    def beginning_execution(self, entity):
        return False

    def ending_execution(self, entity):
        pass


def taken_here(message):
    """The callback of a subscription a TakeThread serves (never called)."""


class TakeThread:
    """A thread that waits on some raw subscriptions of ``node`` (made in a TakenByOwnThread
    group, with callback ``taken_here``) and calls ``handlers[i](bytes)`` for each message
    of ``subscriptions[i]``, taking from them in turn."""

    def __init__(self, node, subscriptions, handlers, name='take'):
        self._node = node
        self._subscriptions = subscriptions
        self._handlers = handlers
        self._running = True
        self._wake = node.create_guard_condition(taken_here,
                                                 callback_group=subscriptions[0].callback_group)
        self._thread = threading.Thread(target=self._run, name=name)

    def start(self):
        self._thread.start()

    def stop(self):
        self._running = False
        self._wake.trigger()
        if self._thread.is_alive():
            self._thread.join()

    def _run(self):
        handles = [sub.handle for sub in self._subscriptions]
        taking = [(h, sub.msg_type, handler) for h, sub, handler in
                  zip(handles, self._subscriptions, self._handlers)]
        context = self._node.context
        wait_set = _rclpy.WaitSet(len(handles), 1, 0, 0, 0, 0, context.handle)
        with contextlib.ExitStack() as in_use:  # not destroyed while waited on
            for handle in handles + [self._wake.handle]:
                in_use.enter_context(handle)
            while self._running and context.ok():
                wait_set.clear_entities()
                for handle in handles:
                    wait_set.add_subscription(handle)
                wait_set.add_guard_condition(self._wake.handle)
                wait_set.wait(WAIT_NS)
                taken = True
                while taken and self._running:
                    taken = False
                    for handle, msg_type, handler in taking:
                        message = handle.take_message(msg_type, True)
                        if message is not None:
                            handler(message[0])
                            taken = True


# --- parameters ---------------------------------------------------------------------------

def _descriptor(declaration):
    d = declaration
    descriptor = ParameterDescriptor(description=d.description, read_only=d.read_only,
                                     additional_constraints=d.additional_constraints,
                                     type=getattr(ParameterType, d.type))
    if d.floating_point_range is not None:
        low, high, step = d.floating_point_range
        descriptor.floating_point_range = [FloatingPointRange(from_value=low, to_value=high,
                                                              step=step)]
    if d.integer_range is not None:
        low, high, step = d.integer_range
        descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=step)]
    return descriptor


def _as_declared(parameter, declaration, value):
    """``value`` checked, as its declared type holds it: a choice by number or name as its
    number or name, an integer given for a double that double (as ROS 1 takes it)."""
    checked = parameter.checked(value, declaration.name)
    if parameter.choices is not None:
        return int(checked) if declaration.type == 'PARAMETER_INTEGER' else checked.value
    if declaration.type == 'PARAMETER_DOUBLE' and type(value) is int:
        return float(value)
    if declaration.type == 'PARAMETER_DOUBLE_ARRAY' and all(type(v) is int for v in value):
        return [float(v) for v in value]
    return value


def _params_file_defaults(node):
    """{ROS 2 name: value} of the ``params_file`` parameter's file (as calibrate writes it),
    the defaults of the parameters it sets; ConfigError."""
    path = node.declare_parameter(PARAMS_FILE, '', ParameterDescriptor(
        type=ParameterType.PARAMETER_STRING, read_only=True, description=(
            'a params file as calibrate writes it (robot keys, ground_truth:, '
            'odometry_noise:); its values are the defaults of those parameters'))).value
    if not path:
        return {}
    try:
        geometry, extrinsics = load_params_file(path)
        noise = load_noise_model(path)
    except ParamsFileError as error:
        raise ConfigError('%s: %s' % (PARAMS_FILE, error))
    values = geometry.as_dict()
    values.update(('ground_truth.' + key, value) for key, value in extrinsics.as_dict().items())
    if noise is not None:
        values.update(('odometry_noise.' + key, value) for key, value in noise.as_dict().items())
    return values


def declare_parameters(node):
    """Declares every parameter from its definition; the OdometryNodeConfig of their values
    or ConfigError naming the first bad one in ROS 1's words (with its ROS 2 name).

    Each is declared untyped first, so that a value of another type or out of range reaches
    the definition's check (rclpy would refuse it in words of its own), then typed, with its
    range, read-only unless it may change at run time."""
    defaults = _params_file_defaults(node)
    values = {}
    for p, d in zip(PARAMETERS, ros2_declarations(PARAMETERS)):
        value = node.declare_parameter(d.name, defaults.get(d.name, d.default),
                                       ParameterDescriptor(dynamic_typing=True)).value
        descriptor = _descriptor(d)
        if value is None:  # a noise term not set: typed, without a value
            node.undeclare_parameter(d.name)
            node.declare_parameter(d.name, Parameter.Type(descriptor.type), descriptor,
                                   ignore_override=True)
            continue
        value = values[d.name] = _as_declared(p, d, value)
        node.set_descriptor(d.name, descriptor, Parameter(d.name, value=value)
                            .get_parameter_value())
    try:
        return OdometryNodeConfig.from_params(get_param_from(PARAMETERS, values))
    except ConfigError as error:  # checks across parameters: named as ROS 1 names them
        name, _, rest = str(error).partition(' ')
        raise ConfigError('%s %s' % (name.lstrip('~').replace('/', '.'), rest))


# --- the node -----------------------------------------------------------------------------

class OdometryNode(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        self.config = config = declare_parameters(self)
        self._lock = threading.Lock()
        self.pipeline = OdometryPipeline(config, warn=self.get_logger().warning)
        self._cdr = OutputCdr(config.odom_frame, config.base_frame,
                              config.pose_covariance_diagonal, config.twist_covariance_diagonal)
        self._joint_states = JointStateCdr()
        self._own_cmd_vel = {}  # bytes -> None, in publication order

        self._odom_pub = self.create_publisher(Odometry, 'odom', OUTPUT_QOS)
        self._twist_pub = self.create_publisher(TwistStamped, 'cmd_vel', OUTPUT_QOS)
        self._rpm_pub = self.create_publisher(WheelSpeed, 'wheels_rpm', OUTPUT_QOS)
        self._tf_pub = self.create_publisher(TFMessage, TF_TOPIC, OUTPUT_QOS) \
            if config.publish_tf else None
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_service(SetPose, 'set_pose', self._on_set_pose)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if config.align_to_ground_truth:
            self._static_tf_pub = self.create_publisher(TFMessage, TF_STATIC_TOPIC, STATIC_QOS)
            self._ground_truth_sub = self.create_subscription(
                PoseStamped, config.ground_truth_topic, self._on_ground_truth, 10)
        own_thread = TakenByOwnThread()
        wheel_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=config.input_queue_size,
                               reliability=ReliabilityPolicy.RELIABLE)
        # As the ROS 1 node: the take thread only queues wheel messages, a work thread
        # handles them at ~max_rate. Left in DDS's history instead, a backlog beyond Fast
        # DDS's resource limits is sent again and again by the publisher (docs/ros2.md).
        self._backlog = PacedBacklog(config.input_queue_size, config.max_rate)
        self._working = True
        self._worker = threading.Thread(target=self._backlog.run, name='odometry', args=(
            self._guarded(self._on_wheel_states), lambda: self._working))
        self._taker = TakeThread(self, [
            self.create_subscription(JointState, 'wheel_states', taken_here, wheel_qos,
                                     raw=True, callback_group=own_thread),
            self.create_subscription(TwistStamped, 'cmd_vel', taken_here, COMMAND_QOS,
                                     raw=True, callback_group=own_thread)],
            [self._queue_wheel_states, self._guarded(self._on_cmd_vel)], 'wheel_states')
        self.create_timer(config.diagnostics_period, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _guarded(self, handle):
        """``handle`` that logs what it raises (a fault of this code, not of the input: that
        is skipped with its reason) instead of ending the thread."""
        def guarded(data):
            try:
                handle(data)
            except Exception:
                self.pipeline.warnings.warn(handle, '%s failed on a message: %s'
                                            % (handle.__name__, traceback.format_exc()))
        return guarded

    def start(self):
        """The work and take threads (after construction: a Ctrl-C during it leaves none)."""
        self._worker.start()
        self._taker.start()
        config = self.config
        g, pose = config.geometry, config.initial_pose
        self.get_logger().info(
            'odometry ready: %s integration, velocities from %s, r=%.5f l=%.5f w=%.5f N=%.3f '
            'T=%.3f, initial pose (%.3f, %.3f, %.3f)' % (
                config.method.name, config.velocity_source.value, g.wheel_radius,
                g.wheel_position_x, g.wheel_position_y, g.encoder_cpr, g.gear_ratio,
                pose.x, pose.y, pose.theta))

    def stop(self):
        self._taker.stop()
        self._working = False
        if self._worker.is_alive():
            self._worker.join()

    # --- the take thread ------------------------------------------------------------------

    def _queue_wheel_states(self, data):
        if not self._backlog.put(data):
            self.pipeline.warnings.warn('input queue', INPUT_DROPPED % self.config.input_queue_size)

    def _on_wheel_states(self, data):
        try:  # (the work thread's own reader: outside the lock)
            reading = self._joint_states.read(data)
        except WireError as error:
            reading = None
            problem = 'it does not deserialise as sensor_msgs/JointState (%s)' % error
        with self._lock:
            output = self.pipeline.malformed(problem) if reading is None \
                else self.pipeline.wheel_states(*reading)
            if output is not None:
                self._publish(output)
                if output.world_from_odom is not None:
                    self._send_alignment(output.world_from_odom)

    def _publish(self, output):
        """odom, TF, cmd_vel and its wheels_rpm of one output; called with the lock held."""
        cdr = self._cdr
        self._odom_pub.publish(cdr.odom(output))
        if output.tf and self._tf_pub is not None:
            self._tf_pub.publish(cdr.tf(output))
        twist = cdr.cmd_vel(output)
        own = self._own_cmd_vel
        own[twist] = None
        if len(own) > OWN_CMD_VEL_KEPT:  # one that never came back
            del own[next(iter(own))]
        self._twist_pub.publish(twist)
        self._rpm_pub.publish(cdr.wheels_rpm(output.wheel_speed))

    def _on_cmd_vel(self, data):
        with self._lock:
            if self._own_cmd_vel.pop(bytes(data), 0) is None:
                return  # the node's own: its wheels_rpm went out with it
            try:
                stamp, vx, vy, omega = read_twist_stamped(data)
            except WireError as error:
                self.pipeline.warnings.warn('cmd_vel decode', 'cmd_vel ignored: %s' % error)
                return
            output = self.pipeline.cmd_vel(stamp, vx, vy, omega)
            if output is not None:
                self._rpm_pub.publish(self._cdr.wheels_rpm(output))

    # --- the executor's callbacks ---------------------------------------------------------

    def _on_set_pose(self, request, response):
        with self._lock:
            result = self.pipeline.set_pose(request.x, request.y, request.theta,
                                            self.get_clock().now().nanoseconds)
            if result.output is not None:
                self._publish(result.output)
        if result.refusal is not None:
            self.get_logger().warning('set_pose refused: %s' % result.refusal)
            response.response = 'refused: %s; the pose is unchanged' % result.refusal
        else:
            output = result.output
            self.get_logger().info('set_pose: pose reset to (%.4f, %.4f, %.4f)'
                                   % (output.x, output.y, output.theta))
            response.response = SET_POSE_RESPONSE
        return response

    def _on_set_parameters(self, parameters):
        """Run-time changes: the descriptors have refused read-only, mistyped and
        out-of-range values already."""
        for parameter in parameters:
            if parameter.name == 'odometry_integration_type':
                with self._lock:
                    change = self.pipeline.set_method(parameter.value)
                if change.refusal is not None:
                    return SetParametersResult(successful=False, reason=change.refusal)
                if change.changed:
                    self.get_logger().info('odometry integration method: %s'
                                           % change.method.name)
        return SetParametersResult(successful=True)

    def _on_ground_truth(self, msg):
        stamp, p, q = msg.header.stamp, msg.pose.position, msg.pose.orientation
        pose = (stamp_ns(stamp.sec, stamp.nanosec), msg.header.frame_id, p.x, p.y,
                yaw_from_quaternion(q.x, q.y, q.z, q.w))
        with self._lock:
            world = self.pipeline.ground_truth(*pose)  # None once one was taken
            if world is not None:
                self._send_alignment(world)
            settled = not self.pipeline.wants_ground_truth
        if settled and self._ground_truth_sub is not None:  # (one executor thread)
            self.destroy_subscription(self._ground_truth_sub)
            self._ground_truth_sub = None

    def _send_alignment(self, world):
        self._static_tf_pub.publish(transform_cdr(world.stamp, world.frame_id,
                                                  world.child_frame_id, world.x, world.y,
                                                  world.theta))
        self.get_logger().info(world.description())
        if world.warning is not None:
            self.get_logger().warning('%s -> %s: %s' % (world.frame_id, world.child_frame_id,
                                                        world.warning))

    def _publish_diagnostics(self):
        with self._lock:
            summary = self.pipeline.diagnostics(time.monotonic(), len(self._backlog),
                                                self._backlog.dropped)
        status = DiagnosticStatus(
            name='%s: odometry' % self.get_fully_qualified_name().lstrip('/'),
            hardware_id='mecanum_base', level=DIAGNOSTIC_LEVELS[summary.level],
            message=summary.message,
            values=[KeyValue(key=key, value=value) for key, value in summary.values])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(array)


def _shutdown(context=None):
    """rclpy.try_shutdown(context), safe against rclpy's own Ctrl-C handling: on SIGINT a thread
    of rclpy's shuts the context down itself, and try_shutdown() checks ok() before its
    own rcl_shutdown() without that thread's lock, so the two can meet and the second
    raise "rcl_shutdown already called". A context that is no longer ok is what was
    wanted; anything else is raised."""
    try:
        rclpy.try_shutdown(context=context)
    except Exception:
        if rclpy.ok(context=context):
            raise


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = OdometryNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.start()
        executor.spin()
    except ConfigError as error:
        rclpy.logging.get_logger(NODE_NAME).fatal(str(error))
        _shutdown()
        sys.exit(2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        _shutdown()
