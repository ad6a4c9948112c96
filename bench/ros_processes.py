"""What the live benchmarks share: child processes, a ROS master of their own, the node.

Used by live_throughput.py and latency.py (run through scripts/with_ros.sh).
"""

import os
import signal
import subprocess
import time
import xmlrpc.client

import rosgraph

from project1.core.interface import WHEEL_TOPIC

NODE = '/fw_omnidirectional_robot_node'


class BenchError(RuntimeError):
    pass


class Processes:
    """Child processes, each in its own process group, stopped in reverse order."""

    def __init__(self, log_dir):
        self.log_dir = log_dir
        self.children = []

    def start(self, name, command, env):
        log = open(os.path.join(self.log_dir, name + '.log'), 'w')
        child = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env,
                                 start_new_session=True)
        self.children.append((name, child, log))
        return child

    def stop(self, child, timeout=15.0):
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGINT)
            try:
                child.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(child.pid, signal.SIGKILL)
                child.wait()

    def stop_all(self):
        for _, child, log in reversed(self.children):
            self.stop(child)
            log.close()
        self.children = []


def wait_for(condition, timeout, what):
    """Polls ``condition`` (a master that does not answer yet counts as False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if condition():
                return
        except (OSError, xmlrpc.client.Error, rosgraph.MasterException):
            pass
        time.sleep(0.2)
    raise BenchError('timed out after %.0f s waiting for %s' % (timeout, what))


def subscribers(master, topic):
    """Names of the nodes the master lists as subscribed to ``topic``."""
    _, subscribed, _ = master.getSystemState()
    for name, nodes in subscribed:
        if name == topic:
            return nodes
    return []


def start_master(processes, port, work_dir, caller):
    """A roscore on ``port``: the environment to run things against it, and its API."""
    env = dict(os.environ, ROS_MASTER_URI='http://127.0.0.1:%d' % port,
               ROS_LOG_DIR=os.path.join(work_dir, 'ros_log'))
    master = rosgraph.Master(caller, master_uri=env['ROS_MASTER_URI'])
    processes.start('roscore', ['roscore', '-p', str(port)], env)
    wait_for(lambda: master.getPid(), 30, 'the ROS master on port %d' % port)
    return env, master


def start_odometry_node(processes, env, master, params=(), launch_args=()):
    """`roslaunch project1 project1.launch` with the private ``params`` ((name, value)
    strings) and the launch file's ``launch_args`` ('name:=value'), returned once the node
    subscribes to the wheels."""
    for name, value in params:
        subprocess.run(['rosparam', 'set', NODE + '/' + name, value], env=env, check=True)
    processes.start('node', ['roslaunch', 'project1', 'project1.launch'] + list(launch_args),
                    env)
    wait_for(lambda: NODE in subscribers(master, WHEEL_TOPIC), 30, 'the odometry node')
