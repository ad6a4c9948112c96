"""ROS node ``calibration_node``: running N, r and l+w from wheel_states and robot/pose.

A thin layer over running.RunningCalibration, configured by a CalibrationNodeConfig
(project1_calibration.parameters) read from the parameter server: message_filters'
ApproximateTimeSynchronizer pairs each JointState with a PoseStamped by header stamp; the
estimates are logged every ``~print_period`` seconds (wall clock) with their step counts, and
written in the params-file format at shutdown and on the ``~save`` service (std_srvs/Trigger).
"""

import threading
import time

import message_filters
import rospy
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger, TriggerResponse

from project1.core.frames import yaw_from_quaternion
from project1.core.params_file import write_params_file
from project1.ros1.ros_params import construct_node
from project1_calibration.parameters import CalibrationNodeConfig
from project1_calibration.running import MIN_STEPS, Rejection, RunningCalibration

NODE_NAME = 'calibration_node'
# Rejections worth a word in the periodic log (SHORT and FIRST are normal operation).
REPORTED = (Rejection.HELD_POSE, Rejection.DROPOUT, Rejection.MALFORMED,
            Rejection.NON_FINITE_POSE, Rejection.OLD_STAMP)


def describe(estimates, nominal):
    """The one-line summary the node logs (and the save service answers)."""
    parts = []
    if estimates.cpr_steps:
        parts.append('N = %.3f (%d steps)' % (estimates.encoder_cpr, estimates.cpr_steps))
    else:
        parts.append('N: not yet (%d steps with turning wheels needed)' % MIN_STEPS)
    if estimates.radius_steps:
        parts.append('r = %.5f m (%d steps, r/N = %.7f)' % (
            estimates.wheel_radius, estimates.radius_steps, estimates.radius_over_cpr))
    else:
        parts.append('r: not yet (%d moving steps needed)' % MIN_STEPS)
    if estimates.size_steps:
        geometry = estimates.geometry(nominal)
        parts.append('l+w = %.4f m (%d steps): l = %.4f m, w = %.4f m' % (
            estimates.half_size_sum, estimates.size_steps, geometry.wheel_position_x,
            geometry.wheel_position_y))
    else:
        parts.append('l+w: not yet (%d turning steps needed)' % MIN_STEPS)
    rejected = ', '.join('%d %s' % (estimates.rejected[reason], reason.value)
                         for reason in REPORTED if estimates.rejected[reason])
    parts.append('%d steps%s' % (estimates.steps, '; rejected: ' + rejected if rejected else ''))
    return ' | '.join(parts)


class CalibrationNode:
    def __init__(self, config):
        self._lock = threading.Lock()
        self._nominal, self._extrinsics = config.nominal, config.extrinsics
        self._calibration = RunningCalibration(
            self._nominal, self._extrinsics, wheel_names=config.wheel_names, **config.limits())
        slop = config.slop
        self._print_period = config.print_period
        self._output = config.output
        self._pairs = 0
        wheels = message_filters.Subscriber('wheel_states', JointState, queue_size=None)
        poses = message_filters.Subscriber('robot/pose', PoseStamped, queue_size=None)
        self._sync = message_filters.ApproximateTimeSynchronizer([wheels, poses],
                                                                 config.queue_size, slop)
        self._sync.registerCallback(self._on_pair)
        self._service = rospy.Service('~save', Trigger, self._on_save)
        rospy.on_shutdown(self._on_shutdown)
        threading.Thread(target=self._print_loop, daemon=True).start()
        rospy.loginfo('calibration ready: pairing %s and %s (slop %.3f s); nominal r=%.4f '
                      'l=%.4f w=%.4f N=%.2f T=%.2f; estimates go to %s',
                      wheels.getTopic(), poses.getTopic(), slop, self._nominal.wheel_radius,
                      self._nominal.wheel_position_x, self._nominal.wheel_position_y,
                      self._nominal.encoder_cpr, self._nominal.gear_ratio, self._output)

    def _on_pair(self, wheel_msg, pose_msg):
        p, q = pose_msg.pose.position, pose_msg.pose.orientation
        yaw = float(yaw_from_quaternion(q.x, q.y, q.z, q.w))
        with self._lock:
            self._pairs += 1
            self._calibration.update(wheel_msg.header.stamp.to_sec(), wheel_msg.name,
                                     wheel_msg.position, wheel_msg.velocity,
                                     pose_msg.header.stamp.to_sec(), p.x, p.y, yaw)

    def _summary(self):
        with self._lock:
            return self._calibration.estimates(), self._pairs

    def _print_loop(self):
        printed = 0
        while not rospy.is_shutdown():
            time.sleep(self._print_period)
            estimates, pairs = self._summary()
            if pairs != printed:
                printed = pairs
                rospy.loginfo('calibration after %d pairs: %s', pairs,
                              describe(estimates, self._nominal))

    def save(self):
        """Writes the estimates (nominal values where there are none yet); the summary."""
        estimates, pairs = self._summary()
        geometry = estimates.geometry(self._nominal)
        summary = 'after %d synchronised pairs: %s' % (pairs, describe(estimates, self._nominal))
        write_params_file(self._output, geometry, self._extrinsics, comment=(
            'running estimates of calibration_node %s\n'
            'parameters without an estimate keep their nominal value' % summary))
        return summary

    def _on_save(self, _request):
        try:
            summary = self.save()
        except OSError as error:
            message = 'cannot write %s: %s' % (self._output, error.strerror or error)
            rospy.logerr(message)
            return TriggerResponse(False, message)
        rospy.loginfo('calibration saved to %s %s', self._output, summary)
        return TriggerResponse(True, 'saved to %s %s' % (self._output, summary))

    def _on_shutdown(self):
        try:
            summary = self.save()
            rospy.loginfo('calibration saved to %s at shutdown %s', self._output, summary)
        except OSError as error:
            rospy.logerr('cannot write %s at shutdown: %s', self._output,
                         error.strerror or error)


def main():
    rospy.init_node(NODE_NAME)
    config = construct_node(NODE_NAME, CalibrationNodeConfig.from_params, rospy.get_param)
    construct_node(NODE_NAME, CalibrationNode, config)
    rospy.spin()
