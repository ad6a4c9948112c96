#!/usr/bin/env bash
# Installs the evo trajectory tools (PyPI) into build/evo-venv for the test that compares
# `evaluate`'s TUM files with evo_ape, when no evo_ape is there yet. evo is not a runtime
# dependency and not in Debian, so it gets a virtual environment of its own, away from the
# ROS interpreter's packages. Run by `make test`, never by `make unit-test`.
# Without PyPI the install fails and that one comparison is skipped (with a message); a
# working venv is never removed, only a half-made one this run created.
set -u
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$top/build/evo-venv"
if command -v evo_ape > /dev/null || [ -x "$venv/bin/evo_ape" ]; then
  exit 0
fi
mkdir -p "$top/build"
log="$top/build/evo-install.log"
echo "install_evo: installing evo from PyPI into $venv (for the evo_ape comparison test)"
fresh_venv=0
[ -d "$venv" ] || fresh_venv=1
if /usr/bin/python3 -m venv "$venv" > "$log" 2>&1 \
    && "$venv/bin/pip" install -q --disable-pip-version-check evo >> "$log" 2>&1 \
    && [ -x "$venv/bin/evo_ape" ]; then
  echo "install_evo: $("$venv/bin/pip" show evo 2>/dev/null | grep '^Version') installed"
else
  echo "install_evo: could not install evo (see build/evo-install.log); the evo_ape comparison will be skipped"
  # Only a venv made by this failed run goes: it has no evo_ape, and the next run retries.
  [ "$fresh_venv" = 1 ] && rm -rf "$venv"
fi
exit 0
