#!/usr/bin/env bash
# Runs a command in the ROS 2 environment of `make ros2-env` (build/ros2-env; with
# ROS2_DISTRO=kilted build/ros2-env-kilted; or $PROJECT1_ROS2_ENV): its Python and ROS prefix
# first on PATH, the node's executable odometry_node on PATH, DDS discovery limited to this
# machine. Builds nothing.
set -e
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
distro="${ROS2_DISTRO:-jazzy}"
prefix="$top/build/ros2-env"
[ "$distro" = jazzy ] || prefix="$prefix-$distro"
prefix="${PROJECT1_ROS2_ENV:-$prefix}"
if [ ! -f "$prefix/.stamp" ] || [ ! -x "$prefix/lib/project1/odometry_node" ]; then
  echo "with_ros2.sh: no ROS 2 environment in $prefix: run 'make ros2-env' first" >&2
  exit 2
fi
export VIRTUAL_ENV="$prefix"
export AMENT_PREFIX_PATH="$prefix"
export PATH="$prefix/lib/project1:$prefix/bin:$PATH"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# DDS never leaves this machine, whatever the caller had set.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unset ROS_STATIC_PEERS ROS_LOCALHOST_ONLY
# Nothing of a ROS 1 environment (scripts/with_ros.sh, a sourced devel/setup.bash): its
# project1.msg or libraries would be taken for ROS 2's.
unset PYTHONPATH LD_LIBRARY_PATH CMAKE_PREFIX_PATH PKG_CONFIG_PATH ROS_PACKAGE_PATH \
  ROS_VERSION ROS_DISTRO ROS_PYTHON_VERSION ROS_ROOT ROS_ETC_DIR ROS_MASTER_URI
export PYTHONDONTWRITEBYTECODE=1
exec "$@"
