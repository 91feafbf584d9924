#!/usr/bin/env bash
# Installs what lnoc needs on a Debian/Ubuntu machine: the host and AVR toolchains,
# simavr, and a .venv with the Python package. Idempotent; safe to re-run.
set -euo pipefail
cd "$(dirname "$0")/.."

# clang and libclang-rt-dev: libFuzzer and the sanitizers of `lnoc fuzz` (host_tools/fuzz)
DEBS="gcc g++ make gcc-avr avr-libc binutils-avr simavr libsimavr-dev libsimavrparts1 avrdude arduino-core-avr arduino-builder arduino-ctags clang libclang-rt-dev"
missing=""
for p in $DEBS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "setup: installing Debian packages:$missing" >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv" >&2
  $PY -m venv .venv
fi
stamp=.venv/.lnoc-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  echo "setup: installing the lnoc package into .venv" >&2
  .venv/bin/python -m pip install -q --upgrade pip >/dev/null
  .venv/bin/python -m pip install -q -e ".[test]"
  touch "$stamp"
fi
