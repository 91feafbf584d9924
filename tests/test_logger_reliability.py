"""A logger that loses nothing (issue 11): real pyserial over a pty, loop:// and socket://, real
subprocesses and signals, counts asserted against the stand-in device's own.

- SIGTERM / SIGINT mid-run: every frame the device wrote is in the CSV, summary printed, exit 0;
  SIGKILL once the logger has read everything: nothing missing (rows reach the OS after every
  read), and no half row;
- a burst of 3,000 frames then close loses nothing, and the bytes after the last delimiter are
  decoded (a frame whose delimiter never came) or counted (`truncated`);
- a failed run (no valid frame) leaves an existing --out untouched and no temporary behind;
- socket:// on 127.0.0.1 at full speed: 40,000 frames, none lost (the rate is printed, not asserted);
- a device that sends at once and closes, or streams before the logger opens: every frame from the first;
- a warning after 2 s without a valid frame; a device closing the link is said in plain words.
"""
from __future__ import annotations

import csv
import io
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import serial

from host_tools.cli import main
from host_tools.logger import log_run, log_stream
from host_tools.logger.sim_device import PacedDevice, synthetic_frame, wait_read
from lnoc_codegen.telemetry import dc_motor_schema, encode_frame

SCHEMA = dc_motor_schema()
LNOC = [sys.executable, "-m", "host_tools.cli"]
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def registry_env(tmp_path, monkeypatch):
    """An empty schema registry of this test's own (build root and user cache under tmp_path)."""
    env = dict(os.environ, LNOC_BUILD_DIR=str(tmp_path / "build"), LNOC_SCHEMA_CACHE=str(tmp_path / "cache"),
               PYTHONPATH=str(ROOT))
    env.pop("LNOC_SCHEMA_PATH", None)
    for k in ("LNOC_BUILD_DIR", "LNOC_SCHEMA_CACHE"):
        monkeypatch.setenv(k, env[k])
    monkeypatch.delenv("LNOC_SCHEMA_PATH", raising=False)
    return env


def rows_of(path: Path) -> list[list[str]]:
    with open(path, newline="") as f:
        return list(csv.reader(f))


def wait_for(cond, timeout=20.0, what="condition"):
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


# --- signals: SIGTERM / SIGINT / SIGKILL mid-run, against the device's own count -----------------
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL], ids=lambda s: s.name)
def test_signal_mid_run_loses_nothing_the_logger_read(sig, tmp_path, registry_env):
    """Every frame the device wrote is in the CSV, from the first one (the port is opened
    without a flush: the frames written before the logger opened it are there too).  SIGTERM /
    SIGINT: the logger drains the port, closes the files, exit 0.  SIGKILL, sent once the
    logger has read every byte and its rows have reached the OS (they are handed to it after
    every read, not at close): nothing lost, no half row.  No figure here depends on the
    machine's load: the SIGKILL waits for the rows instead of racing them."""
    dev = PacedDevice(SCHEMA, rate_hz=100.0)
    out = tmp_path / "run.csv"
    # SIGINT at its default in the child (a shell's background job would inherit it ignored)
    proc = subprocess.Popen(LNOC + ["log", "--port", dev.port, "--out", str(out)], env=registry_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        time.sleep(0.3)
        dev.start()
        wait_for(out.exists, what="the CSV's first row")
        time.sleep(1.0)
        sent = dev.stop()                                  # the device's own count; nothing written after
        if sig == signal.SIGKILL:
            wait_for(lambda: len(rows_of(out)) - 1 == sent, what="every row in the OS before SIGKILL")
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        dev.close()
    text = out.read_text()
    rows = rows_of(out)[1:]
    assert text.endswith("\n") and all(len(r) == len(rows_of(out)[0]) for r in rows)   # no half row
    seqs = [int(r[1]) for r in rows]
    assert seqs == list(range(sent)), (seqs[:3], len(seqs), sent)     # from the first frame, none missing
    print(f"{sig.name}: device sent {sent} frames, CSV has {len(rows)}; exit {proc.returncode}")
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    else:
        word = "terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted (Ctrl-C)"
        assert proc.returncode == 0
        assert f"lnoc log: {word} after" in err and f"{sent} frames" in err, err


def test_stop_signal_drains_what_the_port_holds(tmp_path):
    """SIGTERM only sets a flag; the loop then reads and decodes what the port already holds."""
    import host_tools.logger.run as run

    ser = serial.serial_for_url("loop://", timeout=0.05)     # holds 4096 bytes
    data = b"".join(synthetic_frame(SCHEMA, k, 10 * k) for k in range(60))
    before = signal.getsignal(signal.SIGTERM)
    reads = []

    class Once(run._Reader):
        def read(self, wait=run.READ_WAIT_S):
            reads.append(wait)
            if len(reads) == 1:
                ser.write(data[:1000])
                got = super().read(wait)                     # the loop reads 1000 bytes ...
                ser.write(data[len(got):])                   # ... the rest is in the port when SIGTERM comes
                handler = signal.getsignal(signal.SIGTERM)
                assert "_Stop" in getattr(handler, "__qualname__", ""), handler   # the logger's own
                os.kill(os.getpid(), signal.SIGTERM)
                return got
            return super().read(wait)
    orig = run._Reader
    run._Reader = Once
    try:
        s = log_stream(ser, tmp_path / "t.csv", SCHEMA, seconds=10)
    finally:
        run._Reader = orig
    assert s.stop_reason == "terminated" and s.frames == 60 and s.stats["dropped_frames"] == 0
    assert reads[-1] == 0                                    # the drain: reads that do not wait
    assert signal.getsignal(signal.SIGTERM) is before        # restored


# --- the end of a stream --------------------------------------------------------------------------
def serve_socket(payload: bytes, linger: float = 0.0, delay: float = 0.0):
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    sent_at = {}

    def serve():
        conn, _ = server.accept()
        if delay:                       # none: the bytes go out at once (no sleep(0) yielding to the logger
            time.sleep(delay)           # first), so they are there before its open() returns
        sent_at["t"] = time.monotonic()
        conn.sendall(payload)
        sent_at["done"] = time.monotonic()
        time.sleep(linger)
        conn.close()
        server.close()
    threading.Thread(target=serve, daemon=True).start()
    return f"socket://127.0.0.1:{port}", sent_at


def test_burst_then_close_over_socket_loses_nothing(tmp_path):
    """3,000 frames written at once, then close: all 3,000 in the CSV; plain words at the end.
    (pyserial's socket read(n) throws away what it gathered when the peer closes during the call;
    the logger's own read does not.)"""
    data = b"".join(synthetic_frame(SCHEMA, k, 10 * k) for k in range(3000))
    url, _ = serve_socket(data + encode_frame(SCHEMA, 3000, {f.name: 0 for f in SCHEMA.fields})[:20])
    status = io.StringIO()
    s = log_run(url, tmp_path / "b.csv", seconds=30, schema=SCHEMA, quiet=False, status_stream=status)
    assert s.frames == 3000 and s.stop_reason == "device_gone"
    assert s.stats["dropped_frames"] == 0 and s.stats["truncated"] == 1          # the 20-byte tail: counted
    assert s.stats["garbage_bytes"] == 20 and s.stats["bytes_in"] == len(data) + 20
    assert [int(r[1]) for r in rows_of(tmp_path / "b.csv")[1:]] == list(range(3000))
    err = status.getvalue()
    assert "lnoc log: device went away after" in err and ": 3000 frames (" in err
    assert "note: the serial port went away: the device closed it after 3000 frames" in err
    assert "returned no data" not in err and "socket disconnected" not in err and "Errno" not in err


def test_a_burst_sent_at_accept_then_close_is_logged_from_the_first_byte(tmp_path):
    """A device on socket:// that sends 60,000 frames as soon as it accepts and closes at once.
    pyserial's open() reads the socket until it is briefly empty and throws that away: this
    run logged 0 of 60,000 frames ("bytes 0").  The logger opens the port without that flush."""
    n = 60_000
    data = b"".join(synthetic_frame(SCHEMA, k, 10 * k) for k in range(n))
    url, _ = serve_socket(data)
    s = log_run(url, tmp_path / "b.csv", seconds=60, schema=SCHEMA)
    print(f"socket:// burst then close: {s.frames} of {n} frames logged, {s.stats['bytes_in']} of {len(data)} B")
    assert s.frames == n and s.stats["bytes_in"] == len(data) and s.stats["garbage_bytes"] == 0
    assert s.stop_reason == "device_gone" and s.stats["dropped_frames"] == 0


def test_a_device_streaming_before_the_logger_opens_loses_no_frame(tmp_path):
    """A device that is already streaming when the logger connects (socket://) or opens (a pty):
    its frames from the first one are in the CSV (pyserial's flush on open lost the first 144
    frames of the socket, and what the pty held)."""
    data = b"".join(synthetic_frame(SCHEMA, k, 10 * k) for k in range(400))
    url, _ = serve_socket(data, linger=0.2)
    s = log_run(url, tmp_path / "s.csv", seconds=30, schema=SCHEMA)
    assert [int(r[1]) for r in rows_of(tmp_path / "s.csv")[1:]] == list(range(400)) and s.frames == 400
    dev = PacedDevice(SCHEMA, rate_hz=1000.0, frames=100).start()
    try:
        wait_for(lambda: dev.sent == 100, what="the device's 100 frames")     # all in the pty, none read yet
        s = log_run(dev.port, tmp_path / "p.csv", seconds=0.5, schema=SCHEMA)
    finally:
        dev.close()
    assert [int(r[1]) for r in rows_of(tmp_path / "p.csv")[1:]] == list(range(100)) and s.frames == 100


def test_burst_then_close_over_a_pty_decodes_the_last_frame(tmp_path):
    """A device that sends the delimiter first (0x00 + frame): its last frame has no delimiter
    after it.  The logger decodes it when the stream ends (it used to stay pending, unseen)."""
    master, slave = os.openpty()
    import tty
    tty.setraw(slave)
    frames = [synthetic_frame(SCHEMA, k, 10 * k) for k in range(3000)]
    data = b"".join(b"\x00" + f[:-1] for f in frames)

    def device():
        time.sleep(0.3)
        os.write(master, data)          # the whole burst at once
        wait_read(slave)             # a pty loses what is unread when its master closes (the kernel
        os.close(master)                # flushes it on hang-up): close once the logger has it all
    threading.Thread(target=device, daemon=True).start()
    s = log_run(os.ttyname(slave), tmp_path / "p.csv", seconds=30, schema=SCHEMA)
    os.close(slave)
    assert s.frames == 3000 and s.stop_reason == "device_gone" and s.stats["truncated"] == 0
    assert int(rows_of(tmp_path / "p.csv")[-1][1]) == 2999


# --- --out is never overwritten before the first valid frame ---------------------------------------
def test_failed_runs_leave_an_existing_out_untouched(tmp_path, capsys, registry_env):
    out = tmp_path / "keep.csv"
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"\x01\x02\x03" + encode_frame(dc_motor_schema(["zz"], name="other"), 1, {
        f.name: 0 for f in dc_motor_schema(["zz"], name="other").fields}))
    for argv in (["log", "--replay", str(junk), "--out", str(out), "--quiet"],
                 ["log", "--port", "loop://", "--out", str(out), "--seconds", "0.3", "--quiet"]):
        out.write_text("precious\n")
        assert main(argv) == 1
        assert out.read_text() == "precious\n"
        assert "not written" in capsys.readouterr().err
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]       # no temporary left
    # a good run replaces it, with the usual permissions
    good = tmp_path / "good.bin"
    good.write_bytes(b"".join(synthetic_frame(SCHEMA, k, 10 * k) for k in range(5)))
    assert main(["log", "--replay", str(good), "--out", str(out), "--quiet"]) == 0
    assert len(rows_of(out)) == 6 and (out.stat().st_mode & 0o777) == (0o666 & ~_umask())
    # an --out that cannot be written is refused before the port is opened
    assert main(["log", "--port", "loop://", "--out", str(tmp_path), "--seconds", "0.1"]) == 2
    assert "is a directory" in capsys.readouterr().err


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


# --- throughput --------------------------------------------------------------------------------------
@pytest.mark.slow
def test_socket_url_at_full_speed_loses_nothing(tmp_path):
    n = 40_000
    data = b"".join(synthetic_frame(SCHEMA, k, 10 * k) for k in range(n))
    url, sent_at = serve_socket(data, linger=30)
    s = log_run(url, tmp_path / "fast.csv", seconds=60, schema=SCHEMA, max_frames=n)
    end = time.monotonic()
    rate = n / (end - sent_at["t"])
    # the rate is printed, not asserted: it is wall time, and depends on the machine's load
    print(f"socket:// on 127.0.0.1: {n} frames ({len(data)} B) in {end - sent_at['t']:.2f} s = {rate:,.0f} frames/s")
    assert s.frames == n and s.stats["dropped_frames"] == 0 and s.stats["crc_errors"] == 0


# --- silence and the end of the link ----------------------------------------------------------------
@pytest.mark.slow
def test_warning_after_two_seconds_without_a_valid_frame(tmp_path):
    master, slave = os.openpty()
    import tty
    tty.setraw(slave)

    def device():
        time.sleep(2.4)                                   # silent, then garbage at the wrong "baud"
        os.write(master, bytes(range(1, 200)) * 3)
    threading.Thread(target=device, daemon=True).start()
    status = io.StringIO()
    s = log_run(os.ttyname(slave), tmp_path / "s.csv", seconds=2.8, quiet=False, status_stream=status)
    os.close(master)
    os.close(slave)
    err = status.getvalue()
    assert "lnoc log: warning: no byte received for 2.0 s since the start" in err
    assert s.frames == 0 and not (tmp_path / "s.csv").exists()
    assert any("no byte received" in m for m in s.messages)


def test_device_closing_is_reported_in_plain_words(tmp_path):
    master, slave = os.openpty()
    import tty
    tty.setraw(slave)

    def device():
        time.sleep(0.2)
        for k in range(50):
            os.write(master, synthetic_frame(SCHEMA, k, 10 * k))
        wait_read(slave)
        os.close(master)
    threading.Thread(target=device, daemon=True).start()
    status = io.StringIO()
    s = log_run(os.ttyname(slave), tmp_path / "c.csv", seconds=30, schema=SCHEMA, quiet=False,
                status_stream=status)
    os.close(slave)
    err = status.getvalue()
    assert s.stop_reason == "device_gone" and s.frames == 50
    assert "note: the serial port went away: the device closed it after 50 frames; every byte received was " \
        "decoded" in err
    assert "device reports readiness" not in err and "Input/output error" not in err
    assert s.port_detail                               # pyserial's / the OS's words stay in the JSON
