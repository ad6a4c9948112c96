#!/usr/bin/env bash
# Runs the workspace's tests as catkin registers them (src/project1/CMakeLists.txt):
# `unit` (pytest over tests/unit), `ros` (every tests/ros/*.test under rostest, each with its
# own master), or both (`catkin_make run_tests`). Results: JUnit XML in build/test_results.
# Ends with one line "tests: N passed, N failed, N skipped" over every test case, and exits
# non-zero when any test failed or left no results. Run through scripts/with_ros.sh (the
# Makefile does), on a built workspace.
set -u
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$top"
what="${1:-all}"
results_dir="$top/build/test_results"
package_results="$results_dir/project1"

# Each kind's result files, so that `make unit-test` counts its own results and not those a
# former full run left behind (the run_tests target clears them all itself).
case "$what" in
  all) target=run_tests; patterns=('*.xml') ;;
  unit) target=run_tests_project1_pytest; patterns=('pytest-*.xml' 'MISSING-pytest-*.xml') ;;
  ros) target=run_tests_project1_rostest
       patterns=('rostest-*.xml' 'rosunit-*.xml' 'MISSING-rostest-*.xml') ;;
  *) echo "usage: run_tests.sh [all|unit|ros]" >&2; exit 2 ;;
esac
if [ ! -f "$top/build/Makefile" ]; then
  echo "run_tests: the workspace is not built; run 'make build' first" >&2
  exit 2
fi
result_files() {
  local pattern
  for pattern in "${patterns[@]}"; do
    find "$results_dir" -name "$pattern" -type f
  done | sort -u
}
result_files | xargs -r rm -f

# The evo_ape comparison uses the venv that scripts/install_evo.sh makes (`make test` runs it).
if [ -z "${EVO_APE:-}" ] && [ -x "$top/build/evo-venv/bin/evo_ape" ]; then
  export EVO_APE="$top/build/evo-venv/bin/evo_ape"
fi

# A test file added since the last build re-runs cmake: under `make build`'s lock, so that it
# cannot overlap a build started meanwhile (the tests themselves run without it).
flock "$top/build/.build.lock" make -C "$top/build" --no-print-directory cmake_check_build_system \
  || exit 2
# CATKIN_MAKE_ARGS: the cmake arguments of `make build` (the Makefile exports them), since
# catkin_make re-runs cmake whenever its arguments change. -j1: one test at a time (the ROS
# tests measure timing; two at once would compete for the CPU). catkin_make exits 0 even
# when tests fail: the results decide.
# shellcheck disable=SC2086
catkin_make ${CATKIN_MAKE_ARGS:-} -j1 "$target"
make_status=$?

# rostest's XML mode records a skipping test node's "SKIPPED: why" line in its results file.
grep -ho 'SKIPPED: [^<]*' "$package_results"/rosunit-*.xml 2>/dev/null | sort -u

failed=0
[ "$make_status" = 0 ] || { echo "*** catkin_make $target failed (status $make_status)"; failed=1; }
if [ "$what" = all ]; then
  catkin_test_results "$results_dir" || failed=1
fi
mapfile -t files < <(result_files)
if [ "${#files[@]}" = 0 ]; then
  echo "*** no test results in $results_dir"
  failed=1
fi
/usr/bin/python3 scripts/test_summary.py "${files[@]}" || failed=1
exit "$failed"
