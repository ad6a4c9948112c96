#!/usr/bin/env bash
# Runs a command in the workspace's ROS environment: Debian's /usr/bin Python first,
# /opt/ros/noetic when present, and this workspace's devel space once it is built.
set -e
export PATH="/usr/bin:/bin:${PATH}"
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
set +u
# A sourced setup.bash sees this script's arguments and hands them to catkin's
# _setup_util.py, which chokes on e.g. --help: source it with none.
command=("$@")
set --
# shellcheck disable=SC1091
[ -f /opt/ros/noetic/setup.bash ] && source /opt/ros/noetic/setup.bash
# shellcheck disable=SC1091
[ -f "$top/devel/setup.bash" ] && source "$top/devel/setup.bash"
export PYTHONDONTWRITEBYTECODE=1
exec "${command[@]}"
