"""Prints who holds the dpkg lock (lock-frontend or lock, the fcntl locks apt and dpkg take),
e.g. "process 1234 (apt-get)", and nothing when it is free.  scripts/setup.sh says so once
before apt-get waits for it; the lock is only tested (F_GETLK), never taken."""
from __future__ import annotations

import fcntl
import os
import struct
import sys

LOCKS = ("/var/lib/dpkg/lock-frontend", "/var/lib/dpkg/lock")
FLOCK = "hhqqi"   # struct flock on Linux: l_type, l_whence, l_start, l_len, l_pid


def holder(path: str) -> int | None:
    """The pid holding a write-conflicting lock on `path`, None when there is none."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        got = fcntl.fcntl(fd, fcntl.F_GETLK, struct.pack(FLOCK, fcntl.F_WRLCK, os.SEEK_SET, 0, 0, 0))
    finally:
        os.close(fd)
    l_type, _, _, _, pid = struct.unpack(FLOCK, got)
    return None if l_type == fcntl.F_UNLCK else pid


def describe(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/comm") as f:
            return f"process {pid} ({f.read().strip()})"
    except OSError:
        return f"process {pid}"


def main() -> int:
    for path in LOCKS:
        pid = holder(path)
        if pid is not None:
            print(f"{describe(pid)} ({path})")
            return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
