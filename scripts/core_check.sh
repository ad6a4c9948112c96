#!/usr/bin/env bash
# `make core-check`: the ROS-free layers as the plain Python package they install as
# (project1-core, pyproject.toml), tested where no ROS package exists. A venv
# (build/core-venv) made with /usr/bin/python3 -m venv, without the system's site packages,
# gets numpy, scipy, matplotlib, PyYAML, pytest and hypothesis from PyPI (and, on Python
# 3.10 or newer, rosbags and the mcap readers the ROS 2 bag tests use), once: a complete
# venv is reused, so later runs need no network. Each run then installs a copy of the
# repository's package (non-editable, from a staging copy of its sources, so nothing is
# built in the work tree) and runs the unit tests from a directory outside the repository,
# so that only the installed copy is importable. Inside the venv `import rospy` and
# `import genpy` must fail; tests that need ROS skip there (tests/conftest.py says which).
# Arguments replace tests/unit as pytest's (a file, -k NAME, ...). JUnit XML:
# build/core-check/pytest.xml. Fails when a test fails or, over the whole tests/unit, fewer
# than CORE_CHECK_MIN_PASSED (300) pass.
set -euo pipefail
export PATH="/usr/bin:/bin:${PATH}"
# Nothing of a ROS environment (a sourced setup.bash) may reach the venv's Python.
unset PYTHONPATH PYTHONHOME PYTHONSTARTUP PYTHONUSERBASE ROS_PACKAGE_PATH ROS_DISTRO \
  ROS_VERSION ROS_PYTHON_VERSION AMENT_PREFIX_PATH CMAKE_PREFIX_PATH
export PYTHONNOUSERSITE=1 PIP_DISABLE_PIP_VERSION_CHECK=1
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$top/build/core-venv"
results="$top/build/core-check"
python=/usr/bin/python3
min_passed="${CORE_CHECK_MIN_PASSED:-300}"
# The package's dependencies unpinned (the newest releases: what a pip install gets);
# setuptools 61 or newer reads pyproject.toml's [project] (a venv's own may be older); the
# test tools pinned to the versions the other checks run (Debian 12's pytest,
# scripts/noetic_requirements.txt), so that a new pytest cannot fail a test here alone.
requirements=("setuptools>=61" wheel numpy scipy matplotlib PyYAML pytest==7.2.1
              hypothesis==6.67.1)
# ROS 2 bags (the `ros2bags` extra): rosbags needs Python 3.10; the versions of
# scripts/install_rosbags.sh, so that the same library is tested as the ROS side uses.
if "$python" -c 'import sys; sys.exit(sys.version_info < (3, 10))'; then
  requirements+=("rosbags==0.11.6" "mcap==1.6.0" "mcap-ros2-support==0.6.0")
fi

mkdir -p "$top/build" "$results"
log="$top/build/core-venv.log"
# The venv is remade when the interpreter or the list changes; its stamp is written last,
# so an interrupted or failed install is never taken for a made venv.
stamp="$("$python" -c 'import sys; print(sys.version.replace("\n", " "))') $(printf '%s\n' "${requirements[@]}" | sha256sum)"
if [ ! -f "$venv/.stamp" ] || [ "$(cat "$venv/.stamp")" != "$stamp" ]; then
  echo "core-check: making $venv with $python (packages from PyPI, once)"
  rm -rf "$venv"
  if ! { "$python" -m venv "$venv" \
         && "$venv/bin/python" -m pip install -q --upgrade pip \
         && "$venv/bin/python" -m pip install -q --upgrade "${requirements[@]}" \
         && "$venv/bin/python" -m pip check; } > "$log" 2>&1; then
    tail -20 "$log"
    echo "core-check: FAILED: could not make the venv (log: build/core-venv.log)"
    exit 1
  fi
  echo "$stamp" > "$venv/.stamp"
fi

# A venv that sees ROS would prove nothing.
for module in rospy genpy rosbag sensor_msgs; do
  if "$venv/bin/python" -c "import $module" > /dev/null 2>&1; then
    echo "core-check: FAILED: 'import $module' works in $venv: it must not see ROS"
    exit 1
  fi
done

# The package, from a copy of its sources: pyproject.toml and the two package trees.
stage="$(mktemp -d "${TMPDIR:-/tmp}/core-check.XXXXXX")"
trap 'rm -rf "$stage"' EXIT
mkdir -p "$stage/source/src/project1/src" "$stage/source/src/project1_calibration/src" \
  "$stage/run"
cp "$top/pyproject.toml" "$stage/source/"
cp -r "$top/src/project1/src/project1" "$stage/source/src/project1/src/"
cp -r "$top/src/project1_calibration/src/project1_calibration" \
  "$stage/source/src/project1_calibration/src/"
find "$stage/source" \( -name __pycache__ -o -name .ruff_cache -o -name '*.pyc' \) -prune \
  -exec rm -rf {} +
if ! "$venv/bin/python" -m pip install -q --no-deps --no-build-isolation --force-reinstall \
    "$stage/source" >> "$log" 2>&1; then
  tail -20 "$log"
  echo "core-check: FAILED: pip install of the repository failed (log: build/core-venv.log)"
  exit 1
fi

# Arguments that are paths of the repository (tests/unit/test_wire.py) are made absolute: pytest
# runs elsewhere. With arguments, only a failure fails the check (not the count).
if [ "$#" = 0 ]; then
  set -- "$top/tests/unit"
else
  min_passed=0
  arguments=()
  for argument in "$@"; do
    if [ -e "$top/${argument%%::*}" ]; then argument="$top/$argument"; fi
    arguments+=("$argument")
  done
  set -- "${arguments[@]}"
fi
# The evo_ape comparison runs evo from its own venv (scripts/install_evo.sh), when made.
if [ -z "${EVO_APE:-}" ] && [ -x "$top/build/evo-venv/bin/evo_ape" ]; then
  export EVO_APE="$top/build/evo-venv/bin/evo_ape"
fi
xml="$results/pytest.xml"
rm -f "$results"/*.xml
cd "$stage/run"  # outside the repository: only the installed copy is importable
if ! versions="$("$venv/bin/python" -c 'import sys, numpy, scipy, matplotlib, project1.core, project1_calibration.fit; print("Python %s, numpy %s, scipy %s, matplotlib %s; project1 from %s" % (sys.version.split()[0], numpy.__version__, scipy.__version__, matplotlib.__version__, project1.core.__path__[0]))')"; then
  echo "core-check: FAILED: the installed package does not import (log: build/core-venv.log)"
  exit 1
fi
echo "core-check: $versions"
status=0
"$venv/bin/python" -m pytest -q -rs -p no:cacheprovider --rootdir "$top" --junitxml="$xml" "$@" \
  || status=$?
cd "$top"
summary="$("$python" scripts/test_summary.py "$xml")" || true
passed="$(echo "$summary" | sed -n 's/^tests: \([0-9]*\) passed.*/\1/p')"
echo "core-check: $summary (without ROS)"
if [ "$status" != 0 ]; then
  echo "core-check: FAILED (pytest status $status)"
  exit 1
fi
if [ "${passed:-0}" -lt "$min_passed" ]; then
  echo "core-check: FAILED: $passed tests passed, fewer than $min_passed"
  exit 1
fi
