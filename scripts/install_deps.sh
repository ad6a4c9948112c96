#!/usr/bin/env bash
# Installs what the workspace needs to build and test, once.
# ROS Noetic (Ubuntu 20.04): uses /opt/ros/noetic and rosdep-free apt names.
# Debian 12: ROS 1 comes from Debian's own archive.
set -euo pipefail

DEBIAN_PACKAGES=(
  build-essential cmake catkin ros-core ros-message-generation ros-message-runtime
  python3-rospy python3-rosbag python3-rostest python3-roslaunch python3-rostopic
  python3-rosservice python3-rosnode python3-rosparam rosbash
  python3-tf2-ros python3-tf2-msgs ros-tf2-msgs
  python3-dynamic-reconfigure libdynamic-reconfigure-config-init-mutex-dev librostest-dev
  python3-message-filters
  ros-std-msgs ros-std-srvs ros-geometry-msgs ros-nav-msgs ros-sensor-msgs ros-diagnostic-msgs
  libstd-msgs-dev libgeometry-msgs-dev libnav-msgs-dev libsensor-msgs-dev
  python3-std-msgs python3-std-srvs python3-geometry-msgs python3-nav-msgs python3-sensor-msgs python3-diagnostic-msgs
  python3-numpy python3-scipy python3-matplotlib python3-yaml python3-pytest python3-hypothesis
  python3-venv
)
NOETIC_PACKAGES=(
  build-essential python3-numpy python3-scipy python3-matplotlib python3-yaml python3-pytest
  python3-hypothesis python3-venv ros-noetic-ros-base ros-noetic-rostest ros-noetic-dynamic-reconfigure
  ros-noetic-tf2-ros ros-noetic-nav-msgs ros-noetic-sensor-msgs ros-noetic-diagnostic-msgs
  ros-noetic-message-filters ros-noetic-rosbag
)

SUDO=""
[ "$(id -u)" = 0 ] || SUDO="sudo"

missing() {
  local pkg out=()
  for pkg in "$@"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || out+=("$pkg")
  done
  echo "${out[@]:-}"
}

# ROS 2 bag support (rosbags from PyPI, its dependencies from apt): a script of its own,
# which never fails this one (without it only ROS 2 bags cannot be read).
bash "$(dirname "${BASH_SOURCE[0]}")/install_rosbags.sh"

if [ -d /opt/ros/noetic ]; then
  todo=$(missing "${NOETIC_PACKAGES[@]}")
else
  todo=$(missing "${DEBIAN_PACKAGES[@]}")
fi

if [ -z "$todo" ]; then
  echo "install_deps: all packages present"
  exit 0
fi
echo "install_deps: installing $todo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
# shellcheck disable=SC2086
$SUDO apt-get install -y -qq --no-install-recommends $todo
