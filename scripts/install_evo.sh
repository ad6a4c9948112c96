#!/usr/bin/env bash
# Installs the evo trajectory tools (PyPI) into build/evo-venv for the test that compares
# `evaluate`'s TUM files with evo_ape. evo is not a runtime dependency and not in Debian, so
# it gets a virtual environment of its own, away from the ROS interpreter's packages.
# Without PyPI the install fails and that one comparison is skipped (with a message).
set -u
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$top/build/evo-venv"
if command -v evo_ape > /dev/null || [ -x "$venv/bin/evo_ape" ]; then
  exit 0
fi
echo "install_evo: installing evo from PyPI into $venv (for the evo_ape comparison test)"
if /usr/bin/python3 -m venv "$venv" && "$venv/bin/pip" install -q --disable-pip-version-check evo \
    > "$top/build/evo-install.log" 2>&1; then
  echo "install_evo: $("$venv/bin/pip" show evo 2>/dev/null | grep '^Version') installed"
else
  echo "install_evo: could not install evo (see build/evo-install.log); the evo_ape comparison will be skipped"
  rm -rf "$venv"
fi
exit 0
