#!/usr/bin/env bash
# `make mutation-check`: mutation testing of the ROS-free core (and, on request, the
# calibration's estimators) with mutmut 2 (docs/mutation.md).
#
#   bash scripts/mutation_check.sh [--jobs N] [--sample F] [MODULE ...]
#
# MODULE is a module of project1.core (kinematics, odometry, ...), calibration/NAME for one
# of project1_calibration (fit, noise, holdout, running), or `calibration` for those four.
# Default: kinematics integration odometry pipeline odometry_noise backlog alignment config
# parameters.
# --jobs N mutates N modules at once (default 1; each uses one CPU). --sample F tests only
# the fraction F of each module's mutants (the same ones every run), the rest skipped: for
# modules whose tests take minutes.
#
# mutmut 2 mutates the file it tests in place. So that the source tree is never touched
# (others run tests on it meanwhile), each module is mutated in a copy of the two Python
# packages under build/mutation/MODULE/tree, which its test runs import first; an
# interrupted run ends its processes and puts the copy's module back from a backup.
# The scores: build/mutation/MODULE/report.txt; the mutants: mutmut's cache there
# (cd build/mutation/MODULE && ../../mutmut-venv/bin/mutmut show ID).
set -euo pipefail
export PATH="/usr/bin:/bin:${PATH}"
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
self="$top/scripts/mutation_check.sh"

# mutmut's runner: mutmut counts only exit status 1 as a kill, so an import or collection
# error (pytest's 2) of a mutant would count as survived; any failure is a kill here. It
# is pytest's own process (exec), which is what mutmut kills when a mutant hangs.
# It refuses to run on any other copy of the packages than the one being mutated (so a
# module found elsewhere fails mutmut's first, unmutated run instead of letting all survive).
if [ "${1:-}" = "--run-tests" ]; then
  shift
  exec /usr/bin/python3 -c '
import os, sys
tree = os.environ["PROJECT1_MUTATION_TREE"] + os.sep
import project1.core, project1_calibration, pytest
for package in (project1.core, project1_calibration):
    if not package.__file__.startswith(tree):
        sys.exit("mutation_check: %s is not in the copy %s" % (package.__file__, tree))
sys.exit(1 if pytest.main(sys.argv[1:]) else 0)' \
    -x -q -p no:cacheprovider --hypothesis-seed=0 "$@"
fi

if [ -z "${PROJECT1_MUTATION_ENV:-}" ]; then
  export PROJECT1_MUTATION_ENV=1
  exec "$top/scripts/with_ros.sh" bash "$self" "$@"
fi

venv="$top/build/mutmut-venv"
work="$top/build/mutation"
mutmut_requirement='mutmut>=2.5,<3'
core_dir=src/project1/src/project1/core
calibration_dir=src/project1_calibration/src/project1_calibration
default_modules=(kinematics integration odometry pipeline odometry_noise backlog alignment config
                 parameters)
calibration_modules=(calibration/fit calibration/noise calibration/holdout calibration/running)

jobs=1
sample=
modules=()
while [ $# -gt 0 ]; do
  case "$1" in
    --jobs) jobs="$2"; shift 2 ;;
    --jobs=*) jobs="${1#--jobs=}"; shift ;;
    --sample) sample="$2"; shift 2 ;;
    --sample=*) sample="${1#--sample=}"; shift ;;
    -h|--help) awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$self"
               exit 0 ;;
    calibration) modules+=("${calibration_modules[@]}"); shift ;;
    -*) echo "mutation_check: unknown option $1" >&2; exit 2 ;;
    *) modules+=("$1"); shift ;;
  esac
done
[ ${#modules[@]} -gt 0 ] || modules=("${default_modules[@]}")

source_of() {  # path of a module's file, relative to the top
  case "$1" in
    calibration/*) echo "$calibration_dir/${1#calibration/}.py" ;;
    *) echo "$core_dir/$1.py" ;;
  esac
}

# The tests that exercise each module: its runner (the fewer, the faster every mutant), the
# fast files first (pytest -x stops at the first failure).
tests_of() {
  local t name
  case "$1" in
    kinematics) t='test_kinematics test_odometry_core test_wheel_rules_per_wheel' ;;
    integration) t='test_integration test_odometry_core' ;;
    odometry) t='test_odometry_core test_wheel_rules_per_wheel test_pipeline' ;;
    pipeline) t='test_pipeline test_covariance_propagation test_odometry_noise' ;;
    odometry_noise) t='test_covariance_propagation test_odometry_noise' ;;
    backlog) t='test_backlog' ;;
    alignment) t='test_alignment test_pipeline' ;;
    config) t='test_config test_parameters test_ros_params' ;;
    parameters) t='test_parameters test_config test_ros_params' ;;
    calibration/running) t='test_calibration_mutation_kills test_calibration_running' ;;
    calibration/fit) t='test_calibration_mutation_kills test_calibration_continuous_motion
                         test_calibration_batch test_calibration_cli' ;;
    calibration/noise) t='test_calibration_mutation_kills test_calibration_continuous_motion
                           test_odometry_noise test_calibration_cli' ;;
    calibration/holdout) t='test_calibration_mutation_kills test_calibration_continuous_motion
                             test_calibration_holdout test_calibration_cli' ;;
    calibration/*) t="test_calibration_mutation_kills test_calibration_${1#calibration/}" ;;
    *) t="test_$1" ;;
  esac
  case "$1" in calibration/*) ;; *) t="$t test_core_mutation_kills" ;; esac
  for name in $t; do
    [ -f "$top/tests/unit/$name.py" ] && echo "$top/tests/unit/$name.py"
  done
  # 20 s of simulated calibration, on the path of no core module's rule
  case "$1" in pipeline|odometry_noise)
    echo '-k'; echo 'not test_the_simulated_slip_is_recovered_within_20_percent' ;;
  esac
}

for module in "${modules[@]}"; do
  if [ ! -f "$top/$(source_of "$module")" ]; then
    echo "mutation_check: no module $module ($(source_of "$module"))" >&2
    exit 2
  fi
  if [ -z "$(tests_of "$module" | grep '^/')" ]; then
    echo "mutation_check: no test file for $module (add it to tests_of in $self)" >&2
    exit 2
  fi
done

if ! "$venv/bin/mutmut" version > /dev/null 2>&1; then
  echo "installing $mutmut_requirement into $venv"
  /usr/bin/python3 -m venv --system-site-packages "$venv"
  "$venv/bin/pip" install -q "$mutmut_requirement"
fi

# A copy of both packages, the module's tests importing it first. Should project1 have no
# __init__.py of its own (catkin's in devel/ finding it), the copy gets one that also
# reaches devel's generated messages.
prepare_tree() {
  local tree="$1"
  rm -rf "$tree"
  mkdir -p "$tree"
  cp -r "$top/src/project1/src/project1" "$tree/project1"
  cp -r "$top/$calibration_dir" "$tree/project1_calibration"
  find "$tree" -name __pycache__ -prune -exec rm -rf {} +
  if [ ! -f "$tree/project1/__init__.py" ]; then
    printf '__path__.append(%s)\n' "'$top/devel/lib/python3/dist-packages/project1'" \
      > "$tree/project1/__init__.py"
  fi
}

copy_of() {  # the module's file in a copy, relative to the copy's top
  case "$1" in
    calibration/*) echo "project1_calibration/${1#calibration/}.py" ;;
    *) echo "project1/core/$1.py" ;;
  esac
}

# Score and surviving mutants of a finished module, from mutmut's cache in the cwd.
report() {
  "$venv/bin/python" - "$1" "$2" "$3" << 'EOF'
import difflib
import sys
from mutmut import (BAD_SURVIVED, BAD_TIMEOUT, OK_KILLED, OK_SUSPICIOUS, SKIPPED, UNTESTED,
                    Context, mutate)
from mutmut.cache import Mutant, db_session, filename_and_mutation_id_from_pk, init_db

module, source_name, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])

@init_db
@db_session
def main():
    mutants = sorted(Mutant.select(), key=lambda m: m.id)
    counts = {status: sum(m.status == status for m in mutants)
              for status in (OK_KILLED, OK_SUSPICIOUS, BAD_TIMEOUT, BAD_SURVIVED, SKIPPED,
                             UNTESTED)}
    killed = counts[OK_KILLED] + counts[OK_SUSPICIOUS]
    total = len(mutants)
    print('SCORE\t%s\t%d\t%d\t%d\t%d\t%d\t%.0f' % (
        module, total, killed, counts[BAD_TIMEOUT], counts[BAD_SURVIVED],
        counts[SKIPPED] + counts[UNTESTED], seconds))
    for mutant in mutants:
        if mutant.status not in (BAD_SURVIVED, BAD_TIMEOUT):
            continue
        filename, mutation_id = filename_and_mutation_id_from_pk(mutant.id)
        with open(filename) as f:
            source = f.read()
        mutated, _ = mutate(Context(source=source, filename=filename,
                                    mutation_id=mutation_id, dict_synonyms=['']))
        old, new = source.split('\n'), mutated.split('\n')
        for tag, a0, a1, b0, b1 in difflib.SequenceMatcher(None, old, new).get_opcodes():
            if tag != 'equal':
                print('%s %s:%d (mutant %d)' % (
                    'SURVIVED' if mutant.status == BAD_SURVIVED else 'TIMEOUT', source_name,
                    a0 + 1, mutant.id))
                print('\n'.join(['    - ' + line.strip() for line in old[a0:a1]]
                                + ['    + ' + line.strip() for line in new[b0:b1]]))

main()
EOF
}

# One module: a fresh copy, mutmut over it, the report. Runs in its own process group.
run_module() {
  local module="$1" dir="$work/${1//\//_}"
  local source tree relative start
  source="$(source_of "$module")"
  tree="$dir/tree"
  relative="$(copy_of "$module")"
  prepare_tree "$tree"
  cp "$tree/$relative" "$dir/original.py"
  rm -f "$dir/.mutmut-cache" "$dir/report.txt" "$dir/mutmut_config.py"
  if [ -n "$sample" ]; then  # mutmut imports mutmut_config from its working directory
    cat > "$dir/mutmut_config.py" << EOF
import hashlib


def pre_mutation(context):
    # the same mutants every run: chosen by a hash of the line and the mutant's index
    key = '%s|%d' % (context.mutation_id.line, context.mutation_id.index)
    if int(hashlib.sha256(key.encode()).hexdigest()[:8], 16) >= $sample * 16 ** 8:
        context.skip = True
EOF
  fi
  export PYTHONPATH="$tree${PYTHONPATH:+:$PYTHONPATH}" PROJECT1_MUTATION_TREE="$tree"
  local imported dotted="${relative%.py}"
  imported="$(cd "$dir" && /usr/bin/python3 -c \
    'import importlib, sys; print(importlib.import_module(sys.argv[1]).__file__)' \
    "${dotted//\//.}")"
  if [ "$imported" != "$tree/$relative" ]; then
    echo "mutation_check: $module imports from $imported, not the copy $tree/$relative" \
      > "$dir/report.txt"
    return 1
  fi
  local -a tests
  mapfile -t tests < <(tests_of "$module")
  local runner
  runner="bash $(printf '%q' "$self") --run-tests$(printf ' %q' "${tests[@]}")"
  start=$(date +%s)
  (cd "$dir" && "$venv/bin/mutmut" run --paths-to-mutate "$tree/$relative" \
      --tests-dir "$top/tests/unit" --runner "$runner" --simple-output) \
    > "$dir/mutmut.log" 2>&1 || true
  # mutmut's exit status is a bit field of the mutants' outcomes; a failed baseline is 1
  if grep -q "Tests don't run cleanly" "$dir/mutmut.log"; then
    { echo "mutation_check: $module: the tests fail without mutation (see $dir/mutmut.log)"
      grep -v '^\s*$' "$dir/mutmut.log" | tail -20; } > "$dir/report.txt"
    return 1
  fi
  (cd "$dir" && report "$module" "$source" "$(( $(date +%s) - start ))") > "$dir/report.txt"
  return 0
}

# mutmut's progress line ("12/130  KILLED 10  TIMEOUT 0  ...") at the end of its log.
progress_of() {
  local log="$work/${1//\//_}/mutmut.log"
  [ -f "$log" ] || { echo 'preparing'; return; }
  tail -c 300 "$log" | tr '\r' '\n' | grep -a 'KILLED' | tail -n 1 | sed 's/^[^0-9]*//' \
    || true
}

declare -A running=()  # pid -> module of the runs under way

stop_running() {  # ends the runs under way and puts their copies back as they were
  local pid dir
  for pid in "${!running[@]}"; do
    kill -TERM -- "-$pid" 2> /dev/null || true
  done
  for pid in "${!running[@]}"; do
    wait "$pid" 2> /dev/null || true
    dir="$work/${running[$pid]//\//_}"
    if [ -f "$dir/original.py" ]; then
      cp "$dir/original.py" "$dir/tree/$(copy_of "${running[$pid]}")"
      rm -f "$dir/tree/$(copy_of "${running[$pid]}").bak"
    fi
  done
  running=()
}

score_line() {  # the SCORE fields of a module's report, or nothing
  grep '^SCORE' "$work/${1//\//_}/report.txt" 2> /dev/null || true
}

percent() {
  awk -v k="$1" -v t="$2" 'BEGIN { printf "%.1f%%", t ? 100 * k / t : 100 }'
}

summary() {
  local module line total killed timeout survived skipped seconds tested
  local sum_total=0 sum_killed=0 sum_timeout=0 sum_survived=0 sum_skipped=0 failed=0
  echo
  printf '%-20s %7s %7s %7s %8s %7s %7s %8s\n' module mutants killed timeout survived \
    skipped score seconds
  for module in "${modules[@]}"; do
    line="$(score_line "$module")"
    if [ -z "$line" ]; then
      printf '%-20s %7s\n' "$module" FAILED
      failed=1
      continue
    fi
    IFS=$'\t' read -r _ _ total killed timeout survived skipped seconds <<< "$line"
    tested=$(( total - skipped ))
    printf '%-20s %7d %7d %7d %8d %7d %7s %8s\n' "$module" "$total" "$killed" "$timeout" \
      "$survived" "$skipped" "$(percent $(( killed + timeout )) "$tested")" "$seconds"
    sum_total=$(( sum_total + total )); sum_killed=$(( sum_killed + killed ))
    sum_timeout=$(( sum_timeout + timeout )); sum_survived=$(( sum_survived + survived ))
    sum_skipped=$(( sum_skipped + skipped ))
  done
  printf '%-20s %7d %7d %7d %8d %7d %7s %8s\n' total "$sum_total" "$sum_killed" \
    "$sum_timeout" "$sum_survived" "$sum_skipped" \
    "$(percent $(( sum_killed + sum_timeout )) $(( sum_total - sum_skipped )))" "$1"
  echo "score: (killed + timed out) / tested; a timeout is a mutant that makes the tests hang"
  echo
  echo "surviving mutants (docs/mutation.md says why the remaining ones are equivalent):"
  for module in "${modules[@]}"; do
    grep -v '^SCORE' "$work/${module//\//_}/report.txt" 2> /dev/null || true
  done
  return "$failed"
}

# The run itself, parsed whole before it starts (an edit of this file meanwhile is harmless).
main() {
  local module pid line total killed timeout survived skipped seconds now
  local start last_progress=0
  local -a queue=("${modules[@]}")
  mkdir -p "$work"
  set -m  # every module's run in a process group of its own, to end it as a whole
  trap 'echo; echo "mutation_check: interrupted; the source tree was not modified" >&2
        stop_running; exit 130' INT TERM
  trap stop_running EXIT
  echo "mutation testing of: ${modules[*]} ($jobs at a time${sample:+, a sample of $sample});" \
    "logs in $work"
  start=$(date +%s)
  while [ ${#queue[@]} -gt 0 ] || [ ${#running[@]} -gt 0 ]; do
    while [ ${#queue[@]} -gt 0 ] && [ ${#running[@]} -lt "$jobs" ]; do
      module="${queue[0]}"
      queue=("${queue[@]:1}")
      mkdir -p "$work/${module//\//_}"
      rm -f "$work/${module//\//_}/mutmut.log"
      run_module "$module" &
      running[$!]="$module"
      echo "[$(( $(date +%s) - start )) s] $module: started"
    done
    sleep 2
    for pid in "${!running[@]}"; do
      kill -0 "$pid" 2> /dev/null && continue
      module="${running[$pid]}"
      wait "$pid" || true
      unset "running[$pid]"
      line="$(score_line "$module")"
      if [ -n "$line" ]; then
        IFS=$'\t' read -r _ _ total killed timeout survived skipped seconds <<< "$line"
        echo "[$(( $(date +%s) - start )) s] $module: done in $seconds s: of $total mutants" \
          "$killed killed, $timeout timed out, $survived survived, $skipped skipped"
      else
        echo "[$(( $(date +%s) - start )) s] $module: FAILED"
        cat "$work/${module//\//_}/report.txt" 2> /dev/null || true
      fi
    done
    now=$(date +%s)
    if [ $(( now - last_progress )) -ge 30 ] && [ ${#running[@]} -gt 0 ]; then
      last_progress=$now
      for pid in "${!running[@]}"; do
        echo "[$(( now - start )) s] ${running[$pid]}: $(progress_of "${running[$pid]}")"
      done
    fi
  done
  trap - INT TERM EXIT
  summary "$(( $(date +%s) - start ))"
}

main; exit "$?"
