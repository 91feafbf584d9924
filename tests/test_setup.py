"""scripts/setup.sh waits for the dpkg lock another apt or dpkg holds, says so once, and then
succeeds (issue 26: `make demo` failed in 1.8 s on `Could not get lock /var/lib/dpkg/lock-frontend`).
The lock is held by another process with fcntl, as apt and dpkg take it; the script runs in a copy
whose .venv is already installed, so only its apt step runs (LNOC_SETUP_APT=always: apt-get finds
every package installed and has nothing to do but take the lock)."""
from __future__ import annotations

import os
import pathlib
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
LOCK = pathlib.Path("/var/lib/dpkg/lock-frontend")
HOLD_S = 30
HOLDER = f"""
import fcntl, pathlib, sys, time
f = open({str(LOCK)!r}, "w")
fcntl.lockf(f, fcntl.LOCK_EX)
print("locked", flush=True)
time.sleep({HOLD_S})
pathlib.Path(sys.argv[1]).write_text("released")
f.close()
"""

needs_root_apt = pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("apt-get") is None or not LOCK.exists(),
    reason="needs root and apt (CI runs as root)")


def _copy(tmp: pathlib.Path) -> pathlib.Path:
    """scripts/ and pyproject.toml in tmp, with a .venv whose install stamp is newer than them."""
    (tmp / "scripts").mkdir(parents=True)
    for f in ("setup.sh", "dpkg_lock.py"):
        shutil.copy(ROOT / "scripts" / f, tmp / "scripts" / f)
    shutil.copy(ROOT / "pyproject.toml", tmp / "pyproject.toml")
    (tmp / ".venv" / "bin").mkdir(parents=True)
    (tmp / ".venv" / "bin" / "python").symlink_to(sys.executable)
    (tmp / ".venv" / ".lnoc-installed").touch()
    os.utime(tmp / "pyproject.toml", (0, 0))
    return tmp


def test_dpkg_lock_names_the_holder(tmp_path):
    """scripts/dpkg_lock.py: nothing when the lock is free, the holder's pid when it is held."""
    lock = tmp_path / "lock"
    lock.touch()
    code = ("import sys; sys.path.insert(0, 'scripts'); import dpkg_lock as d; "
            f"print(d.holder({str(lock)!r}))")
    free = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert free.stdout.strip() == "None"
    hold = subprocess.Popen([sys.executable, "-c", HOLDER.replace(repr(str(LOCK)), repr(str(lock))).replace(
        f"time.sleep({HOLD_S})", "sys.stdin.read()"), str(tmp_path / "released")],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert hold.stdout.readline().strip() == "locked"
        held = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
        assert held.stdout.strip() == str(hold.pid)
    finally:
        hold.stdin.close()
        hold.wait(timeout=10)


@pytest.mark.slow
@needs_root_apt
def test_setup_waits_for_the_dpkg_lock_and_succeeds(tmp_path):
    work = _copy(tmp_path / "repo")
    released = tmp_path / "released"
    hold = subprocess.Popen([sys.executable, "-c", HOLDER, str(released)], stdout=subprocess.PIPE, text=True)
    try:
        assert hold.stdout.readline().strip() == "locked"
        env = {k: v for k, v in os.environ.items() if k not in ("LNOC_APT_LOCK_WAIT",)}
        env["LNOC_SETUP_APT"] = "always"
        p = subprocess.run(["bash", str(work / "scripts" / "setup.sh")], env=env, capture_output=True, text=True,
                           timeout=HOLD_S + 120)
        # it finished only after the other process let the lock go: it waited
        waited = released.exists()
    finally:
        hold.wait(timeout=HOLD_S + 30)
    assert p.returncode == 0, p.stderr
    assert waited, p.stderr
    said = [line for line in p.stderr.splitlines() if "waiting up to" in line]
    assert len(said) == 1 and f"process {hold.pid}" in said[0], p.stderr
    assert len(p.stderr.splitlines()) < 5, p.stderr
