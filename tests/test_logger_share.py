"""host_tools/logger/share.py: the running logger's socket (issue 24, item 3), without a device:
what a client sends reaches the logger's poll, what the logger reads reaches every client, a
client that does not read is dropped without slowing the logger, a dead logger's socket is
refused and replaced, and the socket is named by the device, however it is spelt."""
import socket

import pytest

from host_tools.logger import share


@pytest.fixture
def runtime_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    return tmp_path


def test_the_socket_is_named_by_the_device(runtime_dir, tmp_path):
    dev = tmp_path / "ttyACM0"
    dev.write_text("")
    (tmp_path / "uno").symlink_to(dev)
    assert share.socket_path(str(dev)) == share.socket_path(str(tmp_path / "uno"))
    assert share.socket_path(str(dev)).parent == runtime_dir
    assert share.socket_path("socket://localhost:1234") is None and share.socket_path("loop://") is None


def test_a_client_writes_through_the_logger_and_reads_what_it_reads(runtime_dir):
    s = share.Share("/dev/ttyFAKE0").listen()
    try:
        c = share.connect("/dev/ttyFAKE0")
        assert c is not None
        assert s.poll() == b""                     # accepted, nothing sent yet
        c.write(b"\x01\x02param\x00")
        got = b""
        for _ in range(50):
            got += s.poll()
            if got:
                break
        assert got == b"\x01\x02param\x00"
        s.broadcast(b"frame-bytes")
        assert c.read(256) == b"frame-bytes"
        assert s.as_dict()["clients"] == 1 and s.as_dict()["bytes_written_for_clients"] == 8
        c.close()
    finally:
        s.close()
    assert not share.socket_path("/dev/ttyFAKE0").exists()
    with pytest.raises(share.LoggerGone):
        c2 = share.Client(socket.socket(socket.AF_UNIX, socket.SOCK_STREAM), share.socket_path("/dev/ttyFAKE0"))
        c2.read(1)


def test_a_client_that_does_not_read_is_dropped_and_the_others_go_on(runtime_dir):
    s = share.Share("/dev/ttyFAKE1").listen()
    try:
        slow, fast = share.connect("/dev/ttyFAKE1"), share.connect("/dev/ttyFAKE1")
        s.poll()
        chunk = bytes(range(256)) * 16
        received = b""
        for _ in range(400):                      # ~1.6 MB: far more than a socket buffer holds
            s.broadcast(chunk)
            while True:
                part = fast.sock.recv(1 << 20) if _readable(fast.sock) else b""
                if not part:
                    break
                received += part
        assert s.dropped == 1 and len(s.clients) == 1
        assert received == chunk * 400            # the reader lost nothing
        slow.close()
        fast.close()
    finally:
        s.close()


def _readable(sock) -> bool:
    import select

    return bool(select.select([sock], [], [], 0)[0])   # a unix socket delivers at send


def test_a_dead_loggers_socket_is_refused_and_replaced(runtime_dir):
    path = share.socket_path("/dev/ttyFAKE2")
    dead = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    dead.bind(str(path))                           # a logger killed before it could remove its socket
    dead.close()
    assert path.exists() and share.connect("/dev/ttyFAKE2") is None    # tune then opens the port itself
    s = share.Share("/dev/ttyFAKE2").listen()       # the next logger takes the name
    try:
        c = share.connect("/dev/ttyFAKE2")
        assert c is not None
        c.close()
    finally:
        s.close()
