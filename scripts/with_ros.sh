#!/usr/bin/env bash
# Runs a command in the workspace's ROS environment: Debian's /usr/bin Python first,
# /opt/ros/noetic when present, and this workspace's devel space once it is built.
set -e
export PATH="/usr/bin:/bin:${PATH}"
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
set +u
# shellcheck disable=SC1091
[ -f /opt/ros/noetic/setup.bash ] && source /opt/ros/noetic/setup.bash
# shellcheck disable=SC1091
[ -f "$top/devel/setup.bash" ] && source "$top/devel/setup.bash"
export PYTHONDONTWRITEBYTECODE=1
exec "$@"
