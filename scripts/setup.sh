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
# LNOC_SETUP_APT=always runs apt-get on the whole list even when everything is installed (it then
# only takes the dpkg lock and finds nothing to do: tests/test_setup.py checks the lock wait so)
if [ "${LNOC_SETUP_APT:-}" = always ] && [ -z "$missing" ]; then
  missing=" $DEBS"
  echo "setup: apt-get install of the installed Debian packages (LNOC_SETUP_APT=always)" >&2
elif [ -n "$missing" ]; then
  echo "setup: installing Debian packages:$missing" >&2
fi
if [ -n "$missing" ]; then
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  # another apt or dpkg (unattended-upgrades, a second make setup) may hold the dpkg lock: wait
  # for it, saying so once; apt-get itself waits as long (DPkg::Lock::Timeout, apt >= 1.9)
  wait_s=${LNOC_APT_LOCK_WAIT:-300}
  holder=$($SUDO "${PYTHON:-python3}" scripts/dpkg_lock.py 2>/dev/null || true)
  if [ -n "$holder" ]; then
    echo "setup: the dpkg lock is held by $holder; waiting up to $wait_s s for it" >&2
  fi
  APT="$SUDO apt-get -qq -o DPkg::Lock::Timeout=$wait_s"
  # the package lists are fetched only when one of the missing packages has no candidate yet
  for p in $missing; do
    if ! apt-cache policy "$p" 2>/dev/null | grep "Candidate: [^(]" >/dev/null; then  # all read: no SIGPIPE under pipefail
      $APT update
      break
    fi
  done
  if ! DEBIAN_FRONTEND=noninteractive $APT install -y $missing >/dev/null; then
    echo "setup: error: apt-get install failed (above); if the dpkg lock was still held after $wait_s s," \
         "fix: wait for the other apt/dpkg to finish (or set LNOC_APT_LOCK_WAIT=seconds) and run make setup again" >&2
    exit 3
  fi
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv" >&2
  $PY -m venv .venv
fi
stamp=.venv/.lnoc-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  echo "setup: installing the lnoc package into .venv" >&2
  # -qq: pip's errors only (a pip configuration's index or find-links that is missing on this
  # machine makes one WARNING line per package, ~50 for lnoc's dependencies)
  .venv/bin/python -m pip install -qq --disable-pip-version-check --upgrade pip >/dev/null
  # setuptools notes "Editable installation ... be careful with folders named as your package" for
  # every editable install whose package-dir maps a package elsewhere (host_tools.firmware =
  # firmware/); it is information, not a fault of the project, so it is not shown
  PYTHONWARNINGS="ignore:Editable installation" \
    .venv/bin/python -m pip install -qq --disable-pip-version-check -e ".[test]"
  touch "$stamp"
fi
