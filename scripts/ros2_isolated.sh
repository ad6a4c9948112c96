#!/usr/bin/env bash
# Runs CMD in the ROS 2 environment (scripts/with_ros2.sh) on a ROS_DOMAIN_ID of its own
# (kept when set), where no DDS packet can leave the machine: as root inside a network
# namespace of its own (`unshare -n`, only its loopback up), which also keeps other runs'
# nodes out; otherwise with discovery limited to this host (with_ros2.sh always sets
# ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST), where another run on the same domain id would
# be seen. Then removes the Fast DDS shared-memory files a killed process leaves behind.
set -u
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# 1..101 (0 is every default install's); the pid keeps concurrent runs apart
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( $$ % 101 + 1 ))}"
if [ "$(id -u)" = 0 ] && command -v unshare > /dev/null && unshare -n true 2> /dev/null; then
  echo "ros2: in a private network namespace, ROS_DOMAIN_ID=$ROS_DOMAIN_ID" >&2
  unshare -n bash -c 'ip link set lo up && exec "$@"' bash "$top/scripts/with_ros2.sh" "$@"
else
  echo "ros2: no private network namespace (not root, or no unshare): DDS discovery" \
       "limited to this host, ROS_DOMAIN_ID=$ROS_DOMAIN_ID" >&2
  "$top/scripts/with_ros2.sh" "$@"
fi
status=$?
"$top/scripts/with_ros2.sh" fastdds shm clean > /dev/null 2>&1 || true
exit "$status"
