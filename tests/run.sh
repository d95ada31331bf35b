#!/usr/bin/env bash
# Set up and run the whole test suite on a new machine: Debian's chromium (for the browser
# tests, if missing), a virtualenv in .venv with the package and its test and Ray extras,
# then pytest. Extra arguments go to pytest (e.g. `bash tests/run.sh -m "not browser"`).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x /usr/bin/chromium ]; then
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium
fi
python3 -m venv .venv
.venv/bin/pip install -q --upgrade pip
.venv/bin/pip install -q -e '.[test,ray]'
exec .venv/bin/python -m pytest "$@"
