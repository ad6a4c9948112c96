#!/usr/bin/env bash
# `make ros2-test`: the ROS 2 tests (tests/ros2/test_*.py, or the pytest arguments given)
# with pytest in the ROS 2 environment (scripts/with_ros2.sh), JUnit XML in
# build/ros2-test/pytest.xml, through scripts/ros2_isolated.sh: as root inside a network
# namespace of their own (`unshare -n`, only its loopback up), on a ROS_DOMAIN_ID of their
# own, so that no DDS packet leaves the machine and no other run's nodes are seen; not as
# root, with discovery limited to this host on a domain id picked per run.
# The environment is built first (make ros2-env); when it cannot be, this fails under
# CI=true and says it skipped elsewhere.
set -u
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$top"
results="$top/build/ros2-test"
mkdir -p "$results"
rm -f "$results"/*.xml
if ! bash scripts/ros2_env.sh > /dev/null; then
  if [ "${CI:-}" = true ]; then
    echo "ros2-test: FAILED: CI=true and the ROS 2 environment does not build (make ros2-env)"
    exit 1
  fi
  echo "ros2-test: skipped: the ROS 2 environment does not build here (make ros2-env says why)"
  exit 0
fi
[ "$#" -gt 0 ] || set -- tests/ros2
# (lark, which rosidl's parser imports, warns on import under Python 3.12)
exec scripts/ros2_isolated.sh python -m pytest -q -rs -p no:cacheprovider \
  -W 'ignore::DeprecationWarning:lark.utils' --junitxml="$results/pytest.xml" "$@"
