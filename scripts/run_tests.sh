#!/usr/bin/env bash
# Runs the workspace's tests: `unit` (pytest on the ROS-free cores and offline tools),
# `ros` (every tests/ros/*.test under rostest, each with its own master), or both.
# Exits non-zero when any test fails. Run through scripts/with_ros.sh (the Makefile does).
set -u
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$top"
what="${1:-all}"
failed=0
passed_suites=0
failed_suites=0

run_suite() {
  local name="$1"; shift
  echo "=== $name"
  if "$@"; then
    passed_suites=$((passed_suites + 1))
  else
    echo "*** FAILED: $name"
    failed_suites=$((failed_suites + 1))
    failed=1
  fi
}

if [ "$what" = all ] || [ "$what" = unit ]; then
  run_suite "unit tests (pytest)" /usr/bin/python3 -m pytest -q -p no:cacheprovider tests/unit
fi

if [ "$what" = all ] || [ "$what" = ros ]; then
  for test_file in tests/ros/*.test; do
    [ -e "$test_file" ] || continue
    run_suite "rostest $(basename "$test_file")" \
      rostest --text "$test_file"
  done
fi

echo "test suites: $passed_suites passed, $failed_suites failed"
exit "$failed"
