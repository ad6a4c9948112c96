#!/usr/bin/env bash
# Installs what reading and writing ROS 2 bags (rosbag2: sqlite3 and MCAP) needs, once: the
# `rosbags` library (PyPI, pure Python) and, for the tests that read the outputs back with
# another reader, `mcap` and `mcap-ros2-support`. Called by scripts/install_deps.sh, so
# `make test`, `make demo` and CI run it; the ROS 1 paths never need any of it.
#
# No Debian-installed Python package is replaced: the libraries' dependencies come from
# Debian's archive (apt), and the PyPI packages go in with --no-deps into
# /usr/local/lib/python3.X/dist-packages, the site folder Debian leaves to local installs
# (dpkg never writes there). /usr/bin/python3 has it on sys.path ahead of Debian's own
# folder, so every way the tools start (rosrun, roslaunch, the catkin relays, a plain
# /usr/bin/python3) sees them, and with --no-deps nothing in it shadows Debian's numpy.
# rosbags-convert lands in /usr/local/bin.
#
# The versions are pinned: rosbags 0.11.6 is the newest whose dependencies Debian 12 ships
# (0.11.7 and later need backports.zstd instead of zstandard). It asks for typing_extensions
# 4.5, Debian 12 has 4.4.0, which has all it imports from there (override, on Python < 3.12);
# tests/unit/test_ros2_bags.py runs it so.
# rosbags needs Python 3.10 or newer; on an older system Python (ROS Noetic's 3.8) this
# says so and installs nothing: the ROS 2 bag support is then unavailable, the rest works.
# Without PyPI the install fails with a message and exit status 0; what needs rosbags then
# says what to install, and its tests skip (they fail under CI=true).
set -u
ROSBAGS_VERSION=0.11.6
MCAP_VERSION=1.6.0
MCAP_ROS2_VERSION=0.6.0
PYTHON=/usr/bin/python3
DEBIAN_DEPENDENCIES=(python3-apsw python3-lz4 python3-numpy python3-ruamel.yaml
                     python3-typing-extensions python3-zstandard python3-pip)

installed_version() {  # the installed version of a distribution, or nothing
  "$PYTHON" - "$1" <<'EOF' 2> /dev/null
import sys
from importlib import metadata
try:
    print(metadata.version(sys.argv[1]))
except metadata.PackageNotFoundError:
    pass
EOF
}

if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 10))' 2> /dev/null; then
  echo "install_rosbags: $PYTHON is older than Python 3.10, which rosbags needs: ROS 2 bags are not supported here"
  exit 0
fi
if [ "$(installed_version rosbags)" = "$ROSBAGS_VERSION" ] \
    && [ "$(installed_version mcap)" = "$MCAP_VERSION" ] \
    && [ "$(installed_version mcap-ros2-support)" = "$MCAP_ROS2_VERSION" ]; then
  exit 0
fi

SUDO=""
[ "$(id -u)" = 0 ] || SUDO="sudo"
missing=()
for pkg in "${DEBIAN_DEPENDENCIES[@]}"; do
  dpkg-query -W -f='${Status}' "$pkg" 2> /dev/null | grep -q "install ok installed" \
    || missing+=("$pkg")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "install_rosbags: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  if ! { $SUDO apt-get update -qq && $SUDO apt-get install -y -qq --no-install-recommends \
           "${missing[@]}"; }; then
    echo "install_rosbags: could not install ${missing[*]}: ROS 2 bags will not be readable"
    exit 0
  fi
fi

# Debian marks its Python as externally managed: --break-system-packages lets pip write to
# /usr/local (its default place for root on Debian), and --no-deps keeps it from touching
# anything else.
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
mkdir -p "$top/build"
log="$top/build/rosbags-install.log"
echo "install_rosbags: installing rosbags $ROSBAGS_VERSION, mcap $MCAP_VERSION, mcap-ros2-support $MCAP_ROS2_VERSION from PyPI"
if $SUDO "$PYTHON" -m pip install -q --disable-pip-version-check --no-deps \
     --break-system-packages --no-warn-script-location "rosbags==$ROSBAGS_VERSION" \
     "mcap==$MCAP_VERSION" "mcap-ros2-support==$MCAP_ROS2_VERSION" > "$log" 2>&1 \
   && "$PYTHON" -c 'import rosbags.rosbag2, rosbags.typesys, mcap_ros2.decoder' >> "$log" 2>&1; then
  echo "install_rosbags: installed in $("$PYTHON" -c 'import os, rosbags; print(os.path.dirname(list(rosbags.__path__)[0]))')"
else
  echo "install_rosbags: could not install them (see build/rosbags-install.log): ROS 2 bags will not be readable"
fi
exit 0
