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

rm -rf "$top/build/test_results/unit"
bash scripts/install_evo.sh
if [ -z "${EVO_APE:-}" ] && [ -x "$top/build/evo-venv/bin/evo_ape" ]; then
  export EVO_APE="$top/build/evo-venv/bin/evo_ape"
fi
if [ "$what" = all ] || [ "$what" = unit ]; then
  run_suite "unit tests (pytest)" /usr/bin/python3 -m pytest -q -p no:cacheprovider \
    --junitxml="$top/build/test_results/unit/pytest.xml" tests/unit
fi

# ROS tests live in tests/ros, outside any package, so rostest cannot find their package by
# itself: --package/--pkgdir name project1 (whose devel space relays tests/ros/*.py, see its
# CMakeLists.txt, so a .test file says <test pkg="project1" type="test_x.py" .../>).
# No --text: in text mode rostest exits 0 even when a test case fails; in XML mode it reads
# each test node's results and exits non-zero on any failure (and prints the failures).
# A test that skips prints "SKIPPED: why" (captured into its results file), listed below.
# No re-run of a failed suite: a retry hid a real race (a subscriber taken as connected
# before its publisher had the connection, see Inbox.wait_connected) instead of showing it.
run_rostest() {
  local test_file="$1"
  rostest --package=project1 --pkgdir="$package_dir" --results-base-dir="$results_dir" \
    --results-filename="$(basename "$test_file" .test).xml" "$test_file"
}

if [ "$what" = all ] || [ "$what" = ros ]; then
  results_dir="$top/build/test_results/ros"
  rm -rf "$results_dir"
  package_dir="$(rospack find project1)"
  for test_file in tests/ros/*.test; do
    [ -e "$test_file" ] || continue
    run_suite "rostest $(basename "$test_file")" run_rostest "$test_file"
  done
  grep -ho 'SKIPPED: [^<]*' "$results_dir"/project1/rosunit-*.xml 2>/dev/null | sort -u
fi

echo "test suites: $passed_suites ran clean, $failed_suites had failures"
# One closing line over every test case (pytest's and rostest's XML results); nullglob:
# after `run_tests.sh ros` there are no unit results, and a literal *.xml is no file.
shopt -s nullglob
/usr/bin/python3 scripts/test_summary.py "$top"/build/test_results/unit/*.xml \
  "$top"/build/test_results/ros/project1/*.xml 2>/dev/null
exit "$failed"
