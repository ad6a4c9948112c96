#!/usr/bin/env bash
# The demo: plays a course-format bag through `roslaunch project1 project1.launch` under
# use_sim_time, records every output, then summarises messages in/out, the final pose and
# the error against the bag's ground truth, and writes a trajectory plot.
# Usage (through scripts/with_ros.sh, as `make demo [BAG=path.bag]` does): demo.sh [BAG]
set -euo pipefail
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${DEMO_OUTPUT:-$top/output/demo}"
mkdir -p "$out"
bag="${1:-}"

if [ -z "$bag" ]; then
  bag="$out/sample.bag"
  echo "demo: no BAG given; simulating a free-motion course bag -> $bag"
  rosrun project1 simulate_bag "$bag" --trajectory freestyle --seed 1 --duration 60
elif [ ! -f "$bag" ]; then
  echo "demo: bag not found: $bag" >&2
  exit 2
fi
bag="$(cd "$(dirname "$bag")" && pwd)/$(basename "$bag")"
recorded="$out/$(basename "$bag" .bag).odometry.bag"

port="$(/usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
export ROS_MASTER_URI="http://127.0.0.1:$port"
export ROS_LOG_DIR="$out/log"
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT

echo "demo: ROS master on port $port (logs in $ROS_LOG_DIR)"
roscore -p "$port" > "$out/roscore.log" 2>&1 & pids+=($!)
until rosparam list > /dev/null 2>&1; do sleep 0.2; done
rosparam set use_sim_time true

# DEMO_PARAMS: a params file (as calibrate writes it) for the node and for the evaluation
roslaunch project1 project1.launch align_to_ground_truth:=true \
  ${DEMO_PARAMS:+params_file:="$(cd "$(dirname "$DEMO_PARAMS")" && pwd)/$(basename "$DEMO_PARAMS")"} \
  > "$out/odometry_node.log" 2>&1 &
pids+=($!)
until rosservice list 2>/dev/null | grep -q '^/set_pose$'; do sleep 0.2; done

rosbag record -q -O "$recorded" /odom /cmd_vel /wheels_rpm /tf /tf_static /wheel_states \
  /robot/pose /diagnostics > "$out/record.log" 2>&1 &
recorder=$!
until rostopic info /odom 2>/dev/null | grep -q record; do sleep 0.2; done

echo "demo: playing $bag (rosbag play --clock --queue 100000)"
rosbag play --clock --queue 100000 -q -r "${DEMO_RATE:-1}" "$bag"
sleep 2  # let the last outputs reach the recorder
kill -INT "$recorder"
wait "$recorder" || true

label="the node's /odom ($(basename "${DEMO_PARAMS:-nominal parameters}"), Euler)"
rosrun project1 demo_report "$bag" "$recorded" --plot "$out" --label "$label" \
  ${DEMO_PARAMS:+--params "$DEMO_PARAMS"}
