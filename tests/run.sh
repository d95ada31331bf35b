#!/usr/bin/env bash
# Set up and run the whole test suite on a new machine: Debian's chromium (for the browser
# tests, if missing), a virtualenv in .venv with the package and its test and Ray extras,
# then pytest. Only what is missing is set up: a second call starts pytest within seconds
# (the install is redone when pyproject.toml changes). Extra arguments go to pytest (e.g.
# `bash tests/run.sh -m "not slow"`, the fast subset).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x /usr/bin/chromium ]; then
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium
fi
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
stamp=.venv/.evolab-installed
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ] || ! .venv/bin/python -c "import app, pytest, ray" 2>/dev/null; then
  .venv/bin/pip install -q --upgrade pip
  .venv/bin/pip install -q -e '.[test,ray]'
  echo "$want" > "$stamp"
fi
exec .venv/bin/python -m pytest "$@"
