#!/usr/bin/env bash
# `make noetic-check`: runs the unit tests (tests/unit) under ROS Noetic's interpreter,
# Python 3.8 with numpy 1.17.4, scipy 1.3.3 and matplotlib 3.1.2, on a Debian machine whose
# own Python is newer. The venv (build/noetic-venv) is made once from wheels
# (scripts/noetic_requirements.txt) and remade only when that list or the interpreter changes.
# ROS itself comes from the system: its pure-Python packages (rospy, rosbag, genpy, ...)
# are on sys.path after the venv's own packages, and the workspace's generated messages
# come from devel/ as usual. Compiled ROS extensions (tf2_py, roslz4) are built for the
# system's Python and do not load here; the unit tests need none (rosbag only warns that
# roslz4 is missing). Arguments replace tests/unit as pytest's (a file, -k NAME, ...).
# Python 3.8: $NOETIC_PYTHON, else a pyenv 3.8, else python3.8 on PATH. Without one this
# says so and exits 0, except under CI=true, where it fails.
set -u
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$top"
venv="$top/build/noetic-venv"
requirements="$top/scripts/noetic_requirements.txt"
# The system's ROS Python packages: Noetic's own under /opt/ros, or Debian's.
ros_python_dirs=(/opt/ros/noetic/lib/python3/dist-packages /usr/lib/python3/dist-packages)

is_python38() {
  [ -x "$1" ] && "$1" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 8))' 2> /dev/null
}

find_python38() {
  local candidate
  for candidate in "${NOETIC_PYTHON:-}" "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.8*/bin/python3.8 \
      "$(command -v python3.8 2> /dev/null)"; do
    if [ -n "$candidate" ] && is_python38 "$candidate"; then
      echo "$candidate"
      return 0
    fi
  done
  return 1
}

if [ -n "${NOETIC_PYTHON:-}" ] && ! is_python38 "$NOETIC_PYTHON"; then
  echo "noetic-check: NOETIC_PYTHON=$NOETIC_PYTHON is not a Python 3.8 interpreter" >&2
  exit 2
fi
if ! python38="$(find_python38)"; then
  echo "noetic-check: no Python 3.8 found (set NOETIC_PYTHON, or install one, e.g. pyenv install 3.8)"
  if [ "${CI:-}" = true ]; then
    echo "noetic-check: FAILED: CI=true and no Python 3.8"
    exit 1
  fi
  echo "noetic-check: skipped"
  exit 0
fi
if [ ! -f "$top/devel/setup.bash" ]; then
  echo "noetic-check: the workspace is not built; run 'make build' first" >&2
  exit 2
fi

# The venv is remade when the package list or the interpreter changes. Its stamp is written
# last: an interrupted or failed install is never taken for a made venv.
stamp="$("$python38" -c 'import sys; print(sys.version.replace("\n", " "))') $(sha256sum < "$requirements")"
if [ ! -f "$venv/.stamp" ] || [ "$(cat "$venv/.stamp")" != "$stamp" ]; then
  echo "noetic-check: making $venv with $python38 (wheels from PyPI, once)"
  rm -rf "$venv"
  mkdir -p "$top/build"
  log="$top/build/noetic-venv.log"
  if ! { "$python38" -m venv "$venv" \
         && "$venv/bin/pip" install --disable-pip-version-check --only-binary=:all: --no-deps \
              -r "$requirements" \
         && "$venv/bin/pip" check; } > "$log" 2>&1; then
    grep -v 'is ignored: it is neither a file nor a directory' "$log" | tail -20
    echo "noetic-check: FAILED: could not make the venv (log: build/noetic-venv.log)"
    exit 1
  fi
  echo "$stamp" > "$venv/.stamp"
fi

# The system's Python folders go after the venv's site-packages on sys.path (a .pth file
# appends them), so the venv's numpy, yaml, pytest... always win over the system's builds for
# another Python; what only the system has (rospy, rosbag, genpy, the message packages) comes
# from there. Not PYTHONPATH, which the system's tools the tests run (rosbag, roslaunch)
# would inherit.
site_packages="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
: > "$site_packages/system_ros.pth"
for dir in "${ros_python_dirs[@]}"; do
  [ -d "$dir" ] && echo "$dir" >> "$site_packages/system_ros.pth"
done

# with_ros.sh: the ROS environment (ROS_PACKAGE_PATH, the devel space's messages on
# PYTHONPATH, rosrun/roslaunch on PATH). PROJECT1_NOETIC_CHECK tells the tests where they
# run (tests/conftest.py).
echo "noetic-check: $("$venv/bin/python" -c 'import sys, numpy, scipy, matplotlib; print("Python %s, numpy %s, scipy %s, matplotlib %s" % (sys.version.split()[0], numpy.__version__, scipy.__version__, matplotlib.__version__))')"
# The evo_ape comparison runs evo from its own venv (scripts/install_evo.sh), when made.
if [ -z "${EVO_APE:-}" ] && [ -x "$top/build/evo-venv/bin/evo_ape" ]; then
  export EVO_APE="$top/build/evo-venv/bin/evo_ape"
fi
[ "$#" -gt 0 ] || set -- tests/unit
# JUnit XML for .ci/run's closing count, beside (not in) catkin's build/test_results.
results="$top/build/noetic-check/pytest.xml"
rm -f "$results"
PROJECT1_NOETIC_CHECK=1 exec scripts/with_ros.sh "$venv/bin/python" -m pytest -q -rs \
  -p no:cacheprovider --junitxml="$results" "$@"
