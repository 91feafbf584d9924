"""`lnoc log --live` (host_tools/logger/live.py): the view never costs the logger a frame.

- over a pty at 100 frames/s (and 500), with the terminal renderer actually drawing into a
  StringIO, and without the view: every frame the device sent is in the CSV, in order, and the
  decoder counts no drop; the loss and the redraws are printed (the measurement of the issue);
- a renderer that hogs the CPU for 0.3 s a draw makes the view skip redraws, not the logger
  lose frames; a renderer that raises stops the view, not the run;
- the CLI: `--live terminal` with `--raw` and `--json` (the plot goes to stderr, the JSON stays
  clean, the capture replays to the same CSV); SIGTERM / SIGINT with --live still flush the CSV;
  `--live window` without a display and `--replay --live` are refused before any port opens;
- the window renderer's process, with matplotlib's Agg backend (no display here), draws the
  snapshots it is sent;
- what is plotted comes from the schema's roles, for any names.
"""
from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import serial

from host_tools.cli import main
from host_tools.logger import log_stream
from host_tools.logger.live import LiveView, Snapshot, TerminalRenderer, WindowRenderer, choose_mode, panels_of
from host_tools.logger.sim_device import PacedDevice, synthetic_frame
from lnoc_codegen.errors import ModelError
from lnoc_codegen.telemetry import Field, Schema, dc_motor_schema

SCHEMA = dc_motor_schema()
ROOT = Path(__file__).resolve().parents[1]
LNOC = [sys.executable, "-m", "host_tools.cli"]


def seqs_of(path: Path) -> list[int]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    k = rows[0].index("seq [1]")
    return [int(r[k]) for r in rows[1:]]


def run_paced(tmp_path: Path, rate_hz: float, seconds: float, live: LiveView | None, tag: str):
    """The device writes for `seconds` at `rate_hz` on a pty the logger already holds open (so
    every frame sent is the logger's to lose); the logger stops 0.5 s after the device."""
    dev = PacedDevice(SCHEMA, rate_hz=rate_hz)
    ser = serial.serial_for_url(dev.port, baudrate=115200, timeout=0.05)
    out = tmp_path / f"{tag}.csv"

    def device():
        time.sleep(0.2)
        dev.start()
        time.sleep(seconds)
        dev.stop()
    th = threading.Thread(target=device, daemon=True)
    th.start()
    try:
        summary = log_stream(ser, out, SCHEMA, seconds=seconds + 0.7, live=live)
    finally:
        th.join(5)
        ser.close()
        dev.close()
    return dev.sent, summary, out


@pytest.mark.slow
@pytest.mark.parametrize("rate_hz,seconds", [(100.0, 5.0), (500.0, 2.0)], ids=["100Hz", "500Hz"])
def test_live_terminal_view_loses_no_frame_over_a_pty(rate_hz, seconds, tmp_path):
    results = {}
    for live in (False, True):
        buf = io.StringIO()
        view = LiveView("terminal", stream=buf) if live else None
        sent, s, out = run_paced(tmp_path, rate_hz, seconds, view, "live" if live else "plain")
        seqs = seqs_of(out)
        lost = sent - len(seqs)
        results[live] = (sent, lost, s)
        assert seqs == list(range(sent)), f"--live={live}: frames missing or out of order"
        assert lost == 0 and s.stats["dropped_frames"] == 0 and s.stats["crc_errors"] == 0
        if live:
            info = s.live
            text = buf.getvalue()
            # it really drew, the schema's own names (how often is printed below, not asserted: the
            # redraws are paced by wall time, which the machine's load stretches)
            assert info["renderer"] == "terminal" and info["stopped"] is None, info
            assert info["redraws"] >= 2, info
            for name in ("theta [rad]", "theta_d [rad]", "u [V]", "W1_0_0", "frames/s", "dropped 0"):
                assert name in text, name
            assert "(ended)" in text                      # the last redraw has the final counters
        else:
            assert s.live is None
    (sent0, lost0, _), (sent1, lost1, s1) = results[False], results[True]
    info = s1.live
    print(f"\n{rate_hz:.0f} frames/s over a pty for {seconds:.0f} s: without --live sent {sent0}, lost {lost0}; "
          f"with --live terminal sent {sent1}, lost {lost1}, dropped {s1.stats['dropped_frames']}; "
          f"{info['redraws']} redraws ({info['redraw_hz']:.1f}/s), skipped {info['skipped']}, "
          f"draw {info['draw_ms_mean']:.1f} ms mean / {info['draw_ms_max']:.1f} ms max, "
          f"{info['kept_samples']} samples kept of {sent1}")


class Hog:
    """A renderer that keeps the CPU (and the GIL, in Python bytecode) busy 0.3 s per draw."""

    kind = "hog"

    def __init__(self, seconds=0.3, fail_after=None):
        self.seconds, self.fail_after, self.draws = seconds, fail_after, 0

    def draw(self, snap: Snapshot) -> None:
        self.draws += 1
        if self.fail_after is not None and self.draws > self.fail_after:
            raise RuntimeError("the renderer broke")
        end = time.perf_counter() + self.seconds
        x = 0
        while time.perf_counter() < end:
            x += 1

    def close(self) -> dict:
        return {}


@pytest.mark.slow
def test_a_slow_renderer_skips_redraws_not_frames(tmp_path):
    hog = Hog(0.3)
    view = LiveView(renderer=hog, rate_hz=10.0)
    sent, s, out = run_paced(tmp_path, 100.0, 2.5, view, "hog")
    assert seqs_of(out) == list(range(sent)) and s.stats["dropped_frames"] == 0
    # 10 Hz asked, 0.3 s a draw at most 25 % of the time: about one draw in 1.2 s, the rest skipped
    # (more skipped than drawn, and never more draws than the budget allows: a loaded machine
    # only stretches the draws, so neither bound depends on its load)
    assert s.live["skipped"] > s.live["redraws"] >= 1 and s.live["redraws"] <= 5, s.live
    print(f"\nCPU-bound renderer (0.3 s a draw) at 100 frames/s: sent {sent}, lost {sent - len(seqs_of(out))}; "
          f"{s.live['redraws']} redraws, {s.live['skipped']} skipped")


def test_a_failing_renderer_stops_the_view_not_the_run(tmp_path):
    ser = serial.serial_for_url("loop://", timeout=0.05)
    ser.write(b"".join(synthetic_frame(SCHEMA, k, 10 * k) for k in range(60)))
    view = LiveView(renderer=Hog(0.0, fail_after=1), rate_hz=50.0)
    s = log_stream(ser, tmp_path / "f.csv", SCHEMA, seconds=0.5, live=view)
    assert s.frames == 60 and seqs_of(tmp_path / "f.csv") == list(range(60))
    assert s.live["stopped"] and "the renderer broke" in s.live["stopped"]
    assert any("live view stopped" in m and "logging went on" in m for m in s.messages), s.messages


# --- the CLI ---------------------------------------------------------------------------------------
@pytest.fixture
def schema_json(tmp_path):
    path = tmp_path / "dc_motor_telemetry.json"
    path.write_text(SCHEMA.to_json())
    return path


@pytest.mark.slow
def test_cli_live_terminal_with_raw_and_json(tmp_path, capsys, schema_json):
    dev = PacedDevice(SCHEMA, rate_hz=500.0, frames=400)
    out, raw = tmp_path / "run.csv", tmp_path / "run.bin"
    timer = threading.Timer(0.8, dev.start)
    timer.start()
    try:
        code = main(["log", "--port", dev.port, "--out", str(out), "--raw", str(raw), "--schema", str(schema_json),
                     "--seconds", "2.2", "--live", "terminal", "--json"])
    finally:
        timer.join()
        dev.close()
    assert code == 0
    cap = capsys.readouterr()
    summary = json.loads(cap.out)                         # stdout is the JSON only
    seqs = seqs_of(out)
    first = seqs[0]                        # frames before the port was opened are not the logger's
    assert seqs == list(range(first, 400)) and summary["frames"] == 400 - first
    assert summary["stats"]["dropped_frames"] == 0
    assert summary["live"]["renderer"] == "terminal" and summary["live"]["redraws"] >= 2
    assert "theta_d [rad]" in cap.err and "lnoc log: time limit reached" in cap.err   # the plot on stderr
    again = tmp_path / "again.csv"
    assert main(["log", "--replay", str(raw), "--out", str(again), "--schema", str(schema_json), "--quiet"]) == 0
    assert again.read_text() == out.read_text()


def test_cli_refuses_live_window_without_display_and_live_replay(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("MPLBACKEND", raising=False)
    # refused before the (missing) port is opened: exit 2 about --live, not 3 about --port
    assert main(["log", "--port", str(tmp_path / "no-tty"), "--out", str(tmp_path / "x.csv"), "--live", "window"]) == 2
    assert "--live window" in capsys.readouterr().err
    raw = tmp_path / "r.bin"
    raw.write_bytes(synthetic_frame(SCHEMA, 0, 0))
    assert main(["log", "--replay", str(raw), "--out", str(tmp_path / "x.csv"), "--live"]) == 2
    assert "--live" in capsys.readouterr().err
    assert choose_mode("auto") == ("terminal", None) and choose_mode("terminal") == ("terminal", None)
    with pytest.raises(ModelError):
        choose_mode("window")
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setenv("MPLBACKEND", "Agg")                # a display but no GUI backend: the terminal
    assert choose_mode("auto") == ("terminal", None)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=lambda s: s.name)
def test_signal_with_live_still_flushes_every_frame(sig, tmp_path, schema_json):
    dev = PacedDevice(SCHEMA, rate_hz=100.0)
    out = tmp_path / "run.csv"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(LNOC + ["log", "--port", dev.port, "--out", str(out), "--schema", str(schema_json),
                                    "--live", "terminal"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        time.sleep(0.5)
        dev.start()
        deadline = time.monotonic() + 20
        while not out.exists():
            assert time.monotonic() < deadline, "no CSV"
            time.sleep(0.01)
        time.sleep(1.5)
        sent = dev.stop()
        proc.send_signal(sig)
        stdout, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
        dev.close()
    seqs = seqs_of(out)
    first = seqs[0]                        # frames before the port was opened are not the logger's
    assert seqs == list(range(first, sent)), (first, sent, len(seqs))
    assert proc.returncode == 0, err
    assert "theta_d [rad]" in stdout and "frames/s" in stdout            # the view drew on stdout
    word = "terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted (Ctrl-C)"
    assert f"lnoc log: {word} after" in err
    print(f"\n{sig.name} with --live: sent {sent - first} from the first logged, CSV {len(seqs)}, "
          f"lost {sent - first - len(seqs)}")


# --- the window, headless --------------------------------------------------------------------------
@pytest.mark.slow
def test_window_renderer_process_draws_with_agg(tmp_path):
    png = tmp_path / "live.png"
    window = WindowRenderer("agg", save=str(png))
    # the child's start (a process, matplotlib imported) is wall time: with both cores busy it
    # took longer than the run; wait for it, so that what follows does not depend on the load
    assert window.wait_ready(120)
    view = LiveView(renderer=window, rate_hz=5.0)
    sent, s, out = run_paced(tmp_path, 100.0, 3.0, view, "window")
    assert seqs_of(out) == list(range(sent)) and s.stats["dropped_frames"] == 0
    assert s.live["stopped"] is None, s.live
    assert s.live["sent"] >= 1 and s.live["window_draws"] >= 1, s.live
    assert png.is_file() and png.stat().st_size > 10_000
    print(f"\nwindow (agg) at 100 frames/s: sent {sent}, lost {sent - len(seqs_of(out))}; "
          f"{s.live['sent']} snapshots sent, {s.live['window_draws']} drawn")


# --- what is plotted -------------------------------------------------------------------------------
def test_panels_come_from_the_schema_roles():
    assert panels_of(SCHEMA) == [("output y and reference y_d", ["theta", "theta_d"]),
                                 ("actuator u", ["u"]), ("estimates", ["W1_0_0", "W1_0_1", "W2_0_0"])]
    # any plant's names: a rig_schema's meta roles, or the naming alone
    fields = [Field("tick", "u32", "ticks"), Field("level", "f32", "m"), Field("level_d", "f32", "m"),
              Field("u_0", "f32", "%"), Field("u_1", "f32", "%"), Field("k_hat", "f32"), Field("flags", "u8", "bits")]
    by_names = Schema("tank", tuple(fields), meta={"tick_period_s": 0.01})
    assert panels_of(by_names) == [("output y and reference y_d", ["level", "level_d"]),
                                   ("actuator u", ["u_0", "u_1"]), ("estimates", ["k_hat"])]
    roles = {"inputs": ["level"], "references": ["level_d"], "actuators": ["u_0"], "estimates": [],
             "tracking": [["level", "level_d"]]}
    by_meta = Schema("tank", tuple(fields), meta={"tick_period_s": 0.01, "roles": roles})
    assert panels_of(by_meta) == [("output y and reference y_d", ["level", "level_d"]), ("actuator u", ["u_0"])]
    # and drawn by those names, units from the schema
    view = LiveView(renderer=TerminalRenderer(io.StringIO(), width=90, height=30))
    view.bind(by_names)
    for k in range(300):
        view.add({"seq": k, "tick": 2 * k, "level": 0.01 * k, "level_d": 1.0, "u_0": 50.0, "u_1": float("nan"),
                  "k_hat": 0.5, "flags": 0}, 0)
    view.renderer.draw(view.snapshot())
    text = view.renderer.stream.getvalue()
    for name in ("level [m]", "level_d [m]", "u_0 [%]", "u_1 [%]", "k_hat", "tank"):
        assert name in text, name
    assert "theta" not in text
