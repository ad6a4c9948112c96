#!/usr/bin/env bash
# `make lint`: ruff (its configuration in ruff.toml) over the repository's Python, node scripts
# included, from build/lint-venv (made once from PyPI; reused without network after).
set -euo pipefail
export PATH="/usr/bin:/bin:${PATH}"
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$top"
RUFF_VERSION=0.17.8
venv="$top/build/lint-venv"
if [ ! -x "$venv/bin/ruff" ] || [ "$("$venv/bin/ruff" --version)" != "ruff $RUFF_VERSION" ]; then
  rm -rf "$venv"
  /usr/bin/python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check "ruff==$RUFF_VERSION"
fi
mapfile -t nodes < <(git ls-files 'src/*/nodes/*')
"$venv/bin/ruff" check . "${nodes[@]}"
echo "lint: ruff $RUFF_VERSION, no findings"
