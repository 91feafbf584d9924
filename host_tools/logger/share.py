"""One port, several clients: a running `lnoc log` shares its device over a local socket.

A serial device has one reader: two programs that read it take each other's bytes (pyserial's
"device reports readiness to read but returned no data"), so the logger holds the port's lock.
While it runs, it also listens on a unix socket that the device's path names (socket_path:
the same device, however it is spelt, gives the same socket; in $XDG_RUNTIME_DIR, else the
temporary directory; the user's own, mode 0600).  A client (lnoc tune) that connects

- receives a copy of every byte the logger reads from the device from then on, and
- sends bytes, which the logger writes to the device between two of its reads.

The logger logs every byte as before (a client's acknowledgement is in the log too), and never
waits for a client: one that does not read what it is sent (its socket's buffer full) is
dropped.  The socket is the logger's: made when it has the port, removed when it stops.  A
socket left by a logger that was killed refuses connections (ConnectionRefusedError), so a
client opens the port itself, and the next logger replaces it.  URLs (socket://, loop://) are
not shared: their clients open them as before.

Clients that write take turns: Client.take_turn() holds a lock file beside the socket for one
exchange, so that two lnoc tune through one logger do not pick the same request id.
"""
from __future__ import annotations

import errno
import fcntl
import hashlib
import os
import socket
import tempfile
from pathlib import Path

MAX_CLIENT_WRITE = 4096   # bytes a poll takes from one client (a parameter frame is <= 255)


def _runtime_dir() -> Path:
    d = os.environ.get("XDG_RUNTIME_DIR")
    return Path(d) if d and Path(d).is_dir() and os.access(d, os.W_OK) else Path(tempfile.gettempdir())


def socket_path(port: str) -> Path | None:
    """The socket a logger of `port` listens on; None for a pyserial URL (not shared)."""
    if "://" in str(port):
        return None
    real = os.path.realpath(str(port))
    digest = hashlib.sha1(real.encode()).hexdigest()[:16]
    return _runtime_dir() / f"lnoc-{os.getuid()}-{digest}.sock"   # a unix socket's path is short: a digest


class Share:
    """The logger's side: listen(), then poll() and broadcast() from its read loop, close() at the end."""

    def __init__(self, port: str):
        self.port = port
        self.path = socket_path(port)
        self.server: socket.socket | None = None
        self.clients: list[socket.socket] = []
        self.connected = 0          # clients accepted over the run
        self.written = 0            # bytes clients had the logger write to the device
        self.dropped = 0            # clients dropped because they did not read

    def listen(self) -> "Share":
        if self.path is None:
            return self
        try:
            self.path.unlink()      # the logger holds the port's lock: a socket there is a dead logger's
        except FileNotFoundError:
            pass
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        old = os.umask(0o177)
        try:
            s.bind(str(self.path))
        finally:
            os.umask(old)
        s.listen(8)
        s.setblocking(False)
        self.server = s
        return self

    def _accept(self) -> None:
        while True:
            try:
                c, _ = self.server.accept()
            except (BlockingIOError, InterruptedError):
                return
            c.setblocking(False)
            self.clients.append(c)
            self.connected += 1

    def _drop(self, c: socket.socket) -> None:
        self.clients.remove(c)
        c.close()

    def poll(self) -> bytes:
        """New clients accepted; the bytes clients sent, for the device (b"" when none)."""
        if self.server is None:
            return b""
        self._accept()
        out = b""
        for c in list(self.clients):
            try:
                data = c.recv(MAX_CLIENT_WRITE)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                self._drop(c)
                continue
            if not data:             # the client closed its end
                self._drop(c)
                continue
            out += data
        self.written += len(out)
        return out

    def broadcast(self, data: bytes) -> None:
        """A copy of the device's bytes to every client, never waiting for one."""
        for c in list(self.clients):
            try:
                sent = c.send(data)
            except (BlockingIOError, InterruptedError):
                sent = 0
            except OSError:
                self._drop(c)
                continue
            if sent != len(data):    # its buffer is full: it does not read, and a gap would corrupt its stream
                self.dropped += 1
                self._drop(c)

    def close(self) -> None:
        for c in list(self.clients):
            self._drop(c)
        if self.server is not None:
            self.server.close()
            self.server = None
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass

    def as_dict(self) -> dict:
        return {"socket": str(self.path) if self.path else None, "clients": self.connected,
                "bytes_written_for_clients": self.written, "clients_dropped": self.dropped}


class LoggerGone(Exception):
    """The logger closed the socket (it stopped)."""


class Client:
    """A client of a running logger, read and written as a pyserial port: read(n) waits up to
    `timeout` s and returns b"" then; write(data); close()."""

    def __init__(self, sock: socket.socket, path: Path, timeout: float = 0.02):
        self.sock, self.path, self.timeout = sock, path, timeout
        sock.settimeout(timeout)
        self._turn = None

    def read(self, n: int = 256) -> bytes:
        try:
            data = self.sock.recv(n)
        except socket.timeout:
            return b""
        except OSError as exc:
            raise LoggerGone(str(exc)) from exc
        if not data:
            raise LoggerGone("the logger closed its socket")
        return data

    def write(self, data: bytes) -> int:
        try:
            self.sock.sendall(data)
        except OSError as exc:
            raise LoggerGone(str(exc)) from exc
        return len(data)

    def flush(self) -> None:
        """sendall has handed every byte to the logger"""

    def take_turn(self) -> None:
        """Hold the writers' lock beside the socket until close (another writer waits for it)."""
        self._turn = open(f"{self.path}.turn", "a")   # noqa: SIM115 - held until close()
        fcntl.flock(self._turn, fcntl.LOCK_EX)

    def close(self) -> None:
        self.sock.close()
        if self._turn is not None:
            self._turn.close()
            self._turn = None


def connect(port: str, timeout: float = 0.02) -> Client | None:
    """A client of the logger running on `port`, or None when none runs (no socket, or a dead one's)."""
    path = socket_path(port)
    if path is None or not path.exists():
        return None
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect(str(path))
    except OSError as exc:
        s.close()
        if exc.errno in (errno.ECONNREFUSED, errno.ENOENT):
            return None
        raise
    return Client(s, path, timeout)
