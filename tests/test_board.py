"""The virtual UNO on a serial port (`lnoc board`) and the upload through its bootloader (`lnoc flash`),
run as a user runs them: avrdude -- a client nobody here wrote -- talks to the UNO's real bootloader
(optiboot) in the simulated chip, and the new firmware's telemetry comes out of the port afterwards,
read by `lnoc log`.  On an ADC plant (tests/plants/tank_setpoint.py) and on an encoder plant
(tests/plants/pendulum.py).  Nothing here compares a figure measured from wall time: a run waits for
a number of frames, and the board's counters (resets, uploads) are counts.
"""
from __future__ import annotations

import contextlib
import csv
import json
import pathlib
import signal
import subprocess
import sys
import time

import pytest
import serial

ROOT = pathlib.Path(__file__).resolve().parents[1]
TANK = str(ROOT / "tests" / "plants" / "tank_setpoint.py")
PENDULUM = str(ROOT / "tests" / "plants" / "pendulum.py")
TIMEOUT = 240   # s, for one command on two busy cores (a first build of a model included)

pytestmark = pytest.mark.slow


def lnoc(*args: str, timeout: float = TIMEOUT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "host_tools.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


@contextlib.contextmanager
def virtual_uno(model: str, link: pathlib.Path, *extra: str):
    """`lnoc board MODEL --port LINK --json` in the background: (process, its first line)."""
    proc = subprocess.Popen([sys.executable, "-m", "host_tools.cli", "board", model, "--port", str(link), "--json",
                             *extra], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("{"), (line, proc.stderr.read() if proc.poll() is not None else "")
        yield proc, json.loads(line)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def stop(proc: subprocess.Popen, sig: int) -> tuple[int, dict, list[str]]:
    """Stop the board: (exit code, its summary, its stderr lines)."""
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, json.loads(out.strip().splitlines()[-1]), [ln for ln in err.splitlines() if ln.strip()]


def log(link: pathlib.Path, out: pathlib.Path, frames: int) -> tuple[dict, list[dict]]:
    """`lnoc log --port LINK --frames N`: its JSON summary and the CSV's rows."""
    p = lnoc("log", "--port", str(link), "--out", str(out), "--frames", str(frames), "--seconds", "120", "--quiet",
             "--json")
    assert p.returncode == 0, p.stderr
    with out.open() as f:
        rows = list(csv.DictReader(f))
    return json.loads(p.stdout), rows


def flash(model: str, link: pathlib.Path, *extra: str) -> dict:
    p = lnoc("flash", model, "--port", str(link), "--json", *extra)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def check_clean(summary: dict, rows: list[dict], frames: int, every: int) -> None:
    """Every frame there, none lost or damaged, one every `every` ticks, from one boot."""
    st = summary["stats"]
    assert summary["frames"] == len(rows) == frames
    assert st["dropped_frames"] == st["seq_gaps"] == st["crc_errors"] == st["cobs_errors"] == 0, st
    assert st["seq_resets"] == 0 and st["unknown_schema"] == 0, st
    seq = [int(r["seq [1]"]) for r in rows]
    assert seq == list(range(seq[0], seq[0] + frames))
    ticks = [int(r["tick [ticks]"]) for r in rows]
    assert {b - a for a, b in zip(ticks, ticks[1:])} == {every}


def test_board_flash_log_on_the_tank_adc_plant(tmp_path):
    """Blank board: no telemetry.  lnoc flash: avrdude writes and verifies every byte of the hex.
    lnoc log: the tank's frames, the level moving under the controller.  The port's opens reset the
    board (a second open while it is open does not), SIGTERM stops it (exit 0, one line), and the
    application comes back from --flash-file in a new run without an upload."""
    link, flash_file = tmp_path / "uno0", tmp_path / "uno-flash.bin"
    with virtual_uno(TANK, link, "--flash-file", str(flash_file)) as (proc, ready):
        assert ready["port"] == str(link) and pathlib.Path(ready["pty"]).exists() and ready["plant"] == "symbolic"
        assert "ADC A0" in ready["io"] and "PWM D6" in ready["io"]
        # a blank chip: the port opens (a reset), nothing but the bootloader, which says nothing
        blank = lnoc("log", "--port", str(link), "--out", str(tmp_path / "blank.csv"), "--seconds", "3", "--quiet")
        assert blank.returncode == 1 and "no valid frame received (0 bytes" in blank.stderr, blank.stderr

        # at the tank's h = 2 ms the budget prices its step and I/O at 48 % of the period: built as is
        r = flash(TANK, link)
        assert r["build"]["example"] == "tank_sp" and r["hex"].endswith("lnoc_fw.hex")
        assert r["written"] == r["verified"] == r["bytes"] == r["build"]["flash_bytes"] > 1000, r
        assert r["span"][1] <= 32256 and r["command"][:7] == ["avrdude", "-p", "m328p", "-c", "arduino", "-P", str(link)]

        summary, rows = log(link, tmp_path / "run.csv", 200)
        check_clean(summary, rows, 200, 5)                         # a frame every 10 ms, 5 ticks of 2 ms
        assert any("(tank_sp)" in m for m in summary["messages"]), summary["messages"]
        level = [float(x["level [m]"]) for x in rows]
        assert all(0.0 <= v <= 1.0 for v in level) and max(level) - min(level) > 0.005, (min(level), max(level))
        assert all(0.0 <= float(x["u [V]"]) <= 12.0 for x in rows)

        with serial.Serial(str(link), 115200, timeout=1):            # one more reset: the open
            time.sleep(0.2)
            with serial.Serial(str(link), 115200, timeout=1):         # the port is open: no reset
                time.sleep(0.2)
        rc, s, err = stop(proc, signal.SIGTERM)
    assert rc == 0, err
    b = s["board"]
    # opens: the blank log, avrdude, the log, the first serial.Serial (not the second)
    assert b["resets_by_port"] == 4 and b["uploads"] == 1 and b["stopped_by"] == "SIGTERM", b
    assert b["dropped_buffer_full"] == b["dropped_receive_queue_full"] == b["dropped_receiver_off"] == 0, b
    assert err[-1].startswith("lnoc board: stopped (SIGTERM) after ") and "1 upload(s)" in err[-1], err
    assert all(ln.startswith("lnoc board: note: ") for ln in err[:-1]), err   # the bootloader's origin, if rebuilt
    assert not link.exists()   # the link goes with the board

    image = flash_file.read_bytes()
    assert len(image) == 32256 and image[:2] != b"\xff\xff"
    with virtual_uno(TANK, link, "--flash-file", str(flash_file)) as (proc, _):
        summary, rows = log(link, tmp_path / "again.csv", 50)
        check_clean(summary, rows, 50, 5)
        rc, s, _ = stop(proc, signal.SIGTERM)
    assert rc == 0 and s["board"]["uploads"] == 0 and flash_file.read_bytes() == image


def test_board_flash_log_on_the_pendulum_encoder_plant(tmp_path):
    """The encoder (D2/D3) and the H-bridge (D6, D7/D8) through the board: the arm swings.  A second
    upload (frames every 20 ms) replaces the first (every 10 ms) in the same run.  Ctrl-C stops the
    board: exit 130, one line."""
    link = tmp_path / "uno1"
    with virtual_uno(PENDULUM, link) as (proc, ready):
        assert "encoder D2/D3" in ready["io"] and "H-bridge" in ready["io"], ready["io"]
        r1 = flash(PENDULUM, link)
        assert r1["written"] == r1["verified"] == r1["bytes"], r1
        summary, rows = log(link, tmp_path / "run10.csv", 150)
        check_clean(summary, rows, 150, 10)
        theta = [float(x["theta [rad]"]) for x in rows]
        assert max(theta) > 0.2, max(theta)   # from 0 (hanging) toward 0.5 + 0.4 sin(2 pi t)

        r2 = flash(PENDULUM, link, "--telemetry-period-ms", "20")
        assert r2["verified"] == r2["bytes"] and r2["build"]["telemetry"]["period_ms"] == 20, r2
        summary, rows = log(link, tmp_path / "run20.csv", 60)
        check_clean(summary, rows, 60, 20)
        rc, s, err = stop(proc, signal.SIGINT)
    assert rc == 130 and s["board"]["uploads"] == 2 and s["board"]["resets_by_port"] == 4, (rc, s, err)
    assert err[-1].startswith("lnoc board: stopped (Ctrl-C) after ") and sum("stopped" in ln for ln in err) == 1, err
    assert all(ln.startswith("lnoc board: note: ") for ln in err[:-1]), err


def test_board_ends_after_its_seconds_and_with_its_parent(tmp_path):
    """--seconds ends a board by itself, a blank one too (its time goes on while it waits for a
    reset); a `lnoc board` killed outright (SIGKILL: nothing to forward) takes its harness with it,
    link and all."""
    p = lnoc("board", TANK, "--seconds", "0.5", "--json")
    assert p.returncode == 0, p.stderr
    first, last = (json.loads(ln) for ln in (p.stdout.splitlines()[0], p.stdout.splitlines()[-1]))
    assert first["port"].startswith("/dev/pts/") and last["board"]["stopped_by"] == "seconds"
    assert last["board"]["halted"] == "blank" and 0.5 <= last["sim_seconds"] < 0.6, last
    assert p.stderr.splitlines()[-1].startswith("lnoc board: stopped (--seconds) after 0.5 s simulated")

    link = tmp_path / "uno2"
    with virtual_uno(TANK, link) as (proc, ready):
        assert link.exists() and ready["port"] == str(link)
        proc.kill()
        proc.wait()
        deadline = time.monotonic() + 30
        while link.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not link.exists()
