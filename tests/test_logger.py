"""The serial logger: loop:// with corrupted bytes (exact counters), a pseudo-terminal pair,
raw-capture replay, device vanishing, Ctrl-C, flushing, and the CLI."""
from __future__ import annotations

import csv
import os
import struct
import threading
import time
import tty

import pytest
import serial

from host_tools.logger import log_run, log_stream, replay
from host_tools.logger.sim_device import wait_read
from host_tools.cli import main
from lnoc_codegen.telemetry import Schema, dc_motor_schema, emit_telemetry, encode_frame
from lnoc_codegen.telemetry import cobs
from lnoc_codegen.telemetry.crc import crc16_ccitt_false

SCHEMA = dc_motor_schema()


def raw_values(i: int) -> dict:
    raw = {f.name: 0 for f in SCHEMA.fields}
    raw.update(tick=10 * i, theta=0.01 * i, theta_d=1.0 + 0.5 * i, omega_e=-2.0 * i, u=7.0 if i % 7 == 0 else 0.25,
               W1_0_0=1.5, cycles_last=3000 + i, cycles_max=4000, flags=8 | (1 if i % 7 == 0 else 0))
    return raw


def frame(i: int, seq: int | None = None, schema: Schema = SCHEMA) -> bytes:
    return encode_frame(schema, i if seq is None else seq, raw_values(i) if schema is SCHEMA else
                        {f.name: 0 for f in schema.fields})


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def writer(ser_write, chunks, pause=0.0, close=None):
    def run():
        for c in chunks:
            ser_write(c)
            if pause:
                time.sleep(pause)
        if close:
            close()
    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def corrupted_stream():
    """A stream with every kind of damage, and the exact counters it must produce."""
    pieces, want = [], dict(frames=0, garbage_bytes=0, sync_bytes=0, cobs_errors=0, crc_errors=0, bad_version=0,
                            unknown_schema=0, bad_length=0, dropped_frames=0, seq_gaps=0)

    def bad(data: bytes, counter: str | None):
        pieces.append(data)
        want["garbage_bytes"] += len(data)
        if counter:
            want[counter] += 1

    tail = frame(999)[-20:]                         # joined half-way through a frame
    pieces.append(tail)
    want["garbage_bytes"] += 20
    want["sync_bytes"] += 20
    for i in range(200):
        if 50 <= i < 55:                            # lost on the wire: a sequence gap of 5
            continue
        if i == 10:                                 # payload byte changed, CRC not updated
            p = bytearray(cobs.decode(frame(i)[:-1]))
            p[9] ^= 0x40
            bad(cobs.encode(bytes(p)) + b"\x00", "crc_errors")
        if i == 20:
            bad(b"\x05\x01\x02\x00", "cobs_errors")     # code runs past the end
        if i == 30:
            bad(b"\x00\x00", None)                       # idle delimiters: garbage only
        if i == 40:
            other = dc_motor_schema(["W1_0_0"], name="other")
            bad(frame(i, schema=other), "unknown_schema")
            bad(frame(i, schema=other), "unknown_schema")
        if i == 60:
            v9 = Schema("dc_motor", SCHEMA.fields, version=9)
            bad(encode_frame(v9, 60, raw_values(60)), "bad_version")
        if i == 70:
            bad(b"\x55" * 300 + b"\x00", "bad_length")  # longer than any frame
        if i == 80:
            body = struct.pack("<BHH", 1, SCHEMA.schema_id, 0)     # a known id, but header and CRC only
            bad(cobs.encode(body + struct.pack("<H", crc16_ccitt_false(body))) + b"\x00", "bad_length")
        if i == 90:                                  # truncated frame followed by the delimiter
            bad(frame(i)[:25] + b"\x00", "cobs_errors" if _truncation_is_cobs(frame(i)[:25]) else "crc_errors")
            continue                                 # frame 90 is lost: a second gap
        pieces.append(frame(i))
        want["frames"] += 1
    want["dropped_frames"], want["seq_gaps"] = 6, 2
    return pieces, want


def _truncation_is_cobs(seg: bytes) -> bool:
    try:
        cobs.decode(seg)
        return False
    except cobs.CobsError:
        return True


def test_loop_url_with_corrupted_bytes_counts_exactly(tmp_path, capsys):
    pieces, want = corrupted_stream()
    ser = serial.serial_for_url("loop://", timeout=0.05)   # loop:// holds 4096 bytes: write from a thread
    writer(ser.write, pieces)
    out = tmp_path / "run.csv"
    summary = log_stream(ser, out, SCHEMA, seconds=20, max_frames=want["frames"], quiet=False)
    got = {k: summary.stats[k] for k in want}
    print("corruption counters:", got)
    assert got == want
    rows = read_csv(out)
    assert len(rows) == 1 + want["frames"]
    assert [int(r[1]) for r in rows[1:]] == [i for i in range(200) if not (50 <= i < 55 or i == 90)]
    assert summary.stop_reason == "frames"
    err = capsys.readouterr().err
    assert "crc errors 1" in err and "unknown schema 2" in err and "0x" in err


def test_csv_header_and_values(tmp_path):
    ser = serial.serial_for_url("loop://", timeout=0.05)
    ser.write(b"".join(frame(i) for i in range(3)))
    out = tmp_path / "run.csv"
    log_stream(ser, out, SCHEMA, seconds=5, max_frames=3)
    rows = read_csv(out)
    assert rows[0][:8] == ["t [s]", "seq [1]", "segment [1]", "tick [ticks]", "theta [rad]", "theta_d [rad]",
                           "omega_e [rad/s]", "u [V]"]
    assert rows[0][-1] == ("flags [bits:running|saturated|fault_nonfinite|fault_stall|encoder_error|tx_dropped|"
                           "wdt_reset|fault_overrun]")
    assert rows[2][:8] == ["0.01", "1", "0", "10", "0.00999999978", "1.5", "-2", "0.25"]


def test_pseudo_terminal_and_replay_equals_live_csv(tmp_path):
    master, slave = os.openpty()
    tty.setraw(slave)                      # no line discipline: bytes pass unchanged
    port = os.ttyname(slave)
    data = b"".join(frame(i) for i in range(300))
    chunks = [data[k:k + 97] for k in range(0, len(data), 97)]
    out, raw = tmp_path / "pty.csv", tmp_path / "pty.bin"
    done = threading.Event()

    def write_all():
        time.sleep(0.2)                    # let the logger open the port
        for c in chunks:
            os.write(master, c)
            time.sleep(0.001)
        wait_read(slave)                   # a pty loses what is unread when its master closes
        os.close(master)                   # the "device" goes away
        done.set()
    threading.Thread(target=write_all, daemon=True).start()
    summary = log_run(port, out, seconds=30, raw_path=raw, schema=SCHEMA)
    os.close(slave)
    assert done.is_set()
    assert summary.stop_reason == "device_gone"
    assert "the serial port went away: the device closed it after 300 frames; every byte received was decoded" \
        in summary.messages
    assert summary.frames == 300 and summary.stats["dropped_frames"] == 0 and summary.stats["crc_errors"] == 0
    assert raw.read_bytes() == data
    rep = replay(raw, tmp_path / "replay.csv", SCHEMA)
    assert rep.frames == 300
    assert (tmp_path / "replay.csv").read_text() == out.read_text()


class FakeSerial:
    """Feeds prepared chunks; then raises whatever `end` is (SerialException, KeyboardInterrupt)."""

    def __init__(self, chunks, end, clock=None, step=0.0):
        self.chunks, self.end, self.clock, self.step = list(chunks), end, clock, step
        self.in_waiting = 0

    def read(self, n):
        if self.clock is not None:
            self.clock.t += self.step
        if self.chunks:
            return self.chunks.pop(0)
        raise self.end


class Clock:
    t = 0.0

    def __call__(self):
        return self.t


def test_device_vanishing_leaves_data_on_disk(tmp_path):
    ser = FakeSerial([frame(i) for i in range(10)], serial.SerialException("device disconnected"))
    out = tmp_path / "gone.csv"
    s = log_stream(ser, out, SCHEMA, raw_path=tmp_path / "gone.bin")
    assert s.stop_reason == "device_gone" and s.frames == 10
    assert len(read_csv(out)) == 11 and len((tmp_path / "gone.bin").read_bytes()) == 10 * len(frame(0))


def test_ctrl_c_closes_files(tmp_path):
    ser = FakeSerial([frame(i) for i in range(5)] + [frame(5)[:10]], KeyboardInterrupt())
    s = log_stream(ser, tmp_path / "int.csv", SCHEMA)
    assert s.stop_reason == "interrupted" and s.frames == 5
    assert len(read_csv(tmp_path / "int.csv")) == 6


def test_rows_reach_the_os_after_every_chunk(tmp_path):
    """Behaviour changed on purpose: rows used to be flushed once a second (a killed logger lost up
    to a second); now every chunk's rows are in the file before the next read, and the file only
    exists from the first row on."""
    clock = Clock()
    out = tmp_path / "flush.csv"
    seen = []

    class Watch(FakeSerial):
        def read(self, n):
            seen.append(len(out.read_text().splitlines()) - 1 if out.exists() else 0)
            return super().read(n)
    ser = Watch([frame(i) for i in range(30)], KeyboardInterrupt(), clock=clock, step=0.25)
    s = log_stream(ser, out, SCHEMA, clock=clock)
    assert s.stop_reason == "interrupted" and s.frames == 30
    assert seen == list(range(31))          # before read k, the k rows of reads 0 .. k-1 are on disk


def test_cli_log_and_replay(tmp_path, capsys):
    paths = emit_telemetry(SCHEMA, tmp_path / "gen")
    schema_json = [p for p in paths if p.suffix == ".json"][0]
    raw = tmp_path / "in.bin"
    raw.write_bytes(b"junk\x00" + b"".join(frame(i) for i in range(20)))
    out = tmp_path / "r.csv"
    assert main(["log", "--replay", str(raw), "--out", str(out), "--schema", str(schema_json), "--json"]) == 0
    captured = capsys.readouterr()
    assert '"frames": 20' in captured.out and "lnoc log:" in captured.err
    assert len(read_csv(out)) == 21
    # nothing decodable: exit code 1 and a message
    raw.write_bytes(b"\x01\x02\x03")
    assert main(["log", "--replay", str(raw), "--out", str(out), "--quiet"]) == 1
    assert "no valid frame" in capsys.readouterr().err


def test_cli_bad_port_and_options(tmp_path, capsys):
    assert main(["log", "--port", str(tmp_path / "no-such-tty"), "--out", str(tmp_path / "x.csv"), "--seconds", "1"]) == 3
    assert "--port" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["log", "--port", "loop://", "--out", "x.csv", "--seconds", "-1"])
    with pytest.raises(SystemExit):
        main(["log", "--port", "loop://", "--out", "x.csv", "--bogus"])
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["log", "--replay", str(bad), "--out", str(tmp_path / "x.csv"), "--schema", str(bad)]) == 2
    assert "bad.json" in capsys.readouterr().err


def test_socket_url(tmp_path):
    """socket://host:port, as from a ser2net bridge: the server closing ends the run cleanly."""
    import socket

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    data = b"".join(frame(i) for i in range(50))

    def serve():
        conn, _ = server.accept()
        time.sleep(0.3)          # pyserial's socket:// discards what is buffered when it opens
        conn.sendall(data)
        time.sleep(0.2)
        conn.close()
        server.close()
    threading.Thread(target=serve, daemon=True).start()
    s = log_run(f"socket://127.0.0.1:{port}", tmp_path / "sock.csv", seconds=20, schema=SCHEMA)
    assert s.frames == 50 and s.stop_reason == "device_gone"
