"""`lnoc export arduino` on the model's I/O map (issue 24, item 5): the example sketch reads the
sensors and drives the actuators through the firmware's own generated adapter, on the firmware's
tick plan (Timer2 and its divider), and speaks the firmware's frames on Serial.  Built with
arduino-builder against the real Arduino core, its ELF runs in the PIL harness against the
model's plant beside the firmware's; lnoc log decodes what it sent, lnoc tune's frame is applied;
on the virtual UNO it is uploaded through the bootloader as the IDE would."""
import csv
import dataclasses
import json
import os
import pathlib
import signal
import subprocess
import sys

import numpy as np
import pytest

from host_tools.export.arduino import export
from host_tools.export.arduino.build import build_example
from host_tools.pil import build, run
from host_tools.tune import encode_param_frame
from lnoc_codegen.errors import ModelError
from lnoc_codegen.loader import load

ROOT = pathlib.Path(__file__).resolve().parents[1]
TANK = str(ROOT / "tests" / "plants" / "tank_setpoint.py")          # ADC A0 in, PWM D6 out, a tunable
PENDULUM = str(ROOT / "tests" / "plants" / "pendulum.py")            # encoder D2/D3, H-bridge D6 + D7/D8
SECONDS = 3.0
TRACKING_TOLERANCE = 0.20   # the issue's: the sketch's mean |e| within 20 % of the firmware's


def lnoc(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, "-m", "host_tools.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=ROOT)


def test_the_library_carries_the_firmwares_adapter_and_no_uart_of_its_own(tmp_path):
    """The adapter and the packer in the library are the bytes lnoc build writes for the firmware;
    the sketch's loop is the library's, the UART the core's (no uart.c, params.c or main.c)."""
    model = load(TANK)
    r = export(model, tmp_path / "libs")
    src = pathlib.Path(r["library"]) / "src"
    gen = build.generate(model, tmp_path / "gen")
    from host_tools.pil import telemetry_files

    telemetry_files.emit(gen, model.name, model)
    for name in ("lnoc_io.h", "lnoc_io.c", "tank_sp_telemetry.h", "tank_sp_telemetry.c"):
        assert (src / name).read_bytes() == (gen / name).read_bytes(), name
    names = {p.name for p in src.iterdir()}
    assert {"lnoc_sketch.c", "lnoc_sketch.h", "lnoc_build.h", "stats.h", "adc.c", "wire.c", "timing.c"} <= names
    assert not names & {"main.c", "uart.c", "params.c"} and not any(n.endswith(".json") for n in names)
    ino = pathlib.Path(r["example"]).read_text()
    assert "lnoc_sketch_step" in ino and "TIMER1" not in ino and "testSignal" not in ino
    assert "#define LNOC_TICK_CS 5" in (src / "lnoc_io.h").read_text()                 # Timer2 at /128, 250 counts
    assert r["sketch"] == "io-map" and r["io"].startswith("level <- ADC A0") and r["tunables"] == ["setpoint"]
    assert r["tick"] == "Timer2 CTC, prescaler 128, 250 counts (32,000 cycles)" and r["frame_bytes"] == 57
    assert "LNOC_OUTPUT_FIRST" not in (src / "lnoc_build.h").read_text()
    # the shipped dc_motor learns every 2nd step: its sketch writes the actuators after the output part,
    # as the firmware does, and sends a frame every 20 ms, its I/O map's telemetry_ms, as lnoc build does
    dc = export(load("dc_motor"), tmp_path / "dc")
    assert "#define LNOC_OUTPUT_FIRST 1" in (pathlib.Path(dc["library"]) / "src" / "lnoc_build.h").read_text()
    assert dc["telemetry_period_ms"] == 20
    # the test signal is an option
    t = export(model, tmp_path / "plain", test_signal=True)
    assert t["sketch"] == "test-signal" and "testSignal" in pathlib.Path(t["example"]).read_text()
    assert not (pathlib.Path(t["library"]) / "src" / "lnoc_io.h").exists()


def test_bad_telemetry_settings_are_refused_naming_the_option_and_nothing_changes(tmp_path):
    model = load(TANK)
    first = export(model, tmp_path)
    before = sorted((p.relative_to(tmp_path), p.read_bytes()) for p in tmp_path.rglob("*") if p.is_file())
    with pytest.raises(ModelError) as err:
        export(model, tmp_path, baud=9600, force=True)   # a 57-byte frame every 10 ms needs 62,700 baud
    assert err.value.field == "--telemetry-period-ms/--baud" and "9600 baud carries only 9 bytes" in str(err.value)
    after = sorted((p.relative_to(tmp_path), p.read_bytes()) for p in tmp_path.rglob("*") if p.is_file())
    assert after == before and [p.name for p in tmp_path.iterdir()] == [first["name"]]   # no staging folder left


def sketch_and_firmware(model_path: str, tmp_path: pathlib.Path):
    model = load(model_path)
    lib = export(model, tmp_path / "libs")
    built = build_example(lib["library"], tmp_path / "sketch")
    fw = build.build_firmware(model, build_dir=tmp_path / "fw")
    return model, lib, built, fw, dataclasses.replace(fw, elf=pathlib.Path(built["elf"]))


def pil_pair(fw, sketch, tmp_path, rx=None):
    runs = {}
    for name, f in (("firmware", fw), ("sketch", sketch)):
        wd = tmp_path / f"pil_{name}"
        wd.mkdir()
        r = run.run_pil(fw=f, seconds=SECONDS, workdir=wd, rx=rx)
        runs[name] = (r, float(np.mean(np.abs(run.tracking_error(r)))), wd / "uart.bin")
    return runs


def logged(capture: pathlib.Path, out: pathlib.Path) -> tuple[dict, list[dict]]:
    """`lnoc log --replay`: the logger's own decoder on the bytes the sketch sent."""
    p = lnoc("log", "--replay", str(capture), "--out", str(out), "--quiet", "--json")
    assert p.returncode == 0, p.stderr
    with out.open() as f:
        return json.loads(p.stdout), list(csv.DictReader(f))


def check_sketch_run(r, frames_expected: int) -> None:
    st = r.stats
    assert st["steps"] == round(SECONDS / r.fw.header.h_seconds) - 1, st        # a step every tick
    assert st["overruns"] == 0 and st["faults"] == [] and st["fault_tick"] is None, st
    assert abs(len(r.frames) - frames_expected) <= 1   # the firmware's last frame may still be on the line at the end


@pytest.mark.slow
def test_the_tank_sketch_tracks_as_the_firmware_and_takes_a_setpoint(tmp_path):
    """ADC in, PWM out; setpoint=0.3 written at 1 s (lnoc tune's frame) is applied by both."""
    model, lib, built, fw, sketch = sketch_and_firmware(TANK, tmp_path)
    assert built["flash_bytes"] < build.FLASH_BUDGET
    rx = [(1.0, encode_param_frame(fw.schema.schema_id, 7, {0: 0.3}))]
    runs = pil_pair(fw, sketch, tmp_path, rx)
    (rf, ef, _), (rs, es, capture) = runs["firmware"], runs["sketch"]
    print(f"tank_setpoint {SECONDS:g} s: mean |e| firmware {ef:.6g} m, sketch {es:.6g} m ({es / ef - 1:+.2%}); "
          f"sketch {built['flash_bytes']:,} B flash")
    assert abs(es / ef - 1) <= TRACKING_TOLERANCE, (es, ef)
    check_sketch_run(rs, len(rf.frames))
    assert rs.stats["params"]["revision"] == 1 and rs.stats["params"]["last_request"] == 7, rs.stats["params"]
    assert not any(rs.stats["params"]["rejected"].values()), rs.stats["params"]
    summary, rows = logged(capture, tmp_path / "sketch.csv")
    st = summary["stats"]
    assert summary["frames"] == len(rows) == len(rs.frames)   # the acknowledgement is a frame, a frame period on
    assert st["seq_gaps"] == st["crc_errors"] == st["cobs_errors"] == st["dropped_frames"] == 0, st
    revs = [int(x["param_rev [1]"]) for x in rows]
    assert revs[0] == 0 and revs[-1] == 1 and sorted(revs) == revs
    # y_d on its way from 0.25 to 0.3 through the prefilter in both (the sketch's last frame is a few
    # ticks from the firmware's, the set applied a tick apart): within 1e-3 m
    yd_sketch, yd_firmware = float(rows[-1]["level_d [m]"]), float(rf.frames.cols["level_d"][-1])
    assert 0.27 < yd_sketch < 0.3 and abs(yd_sketch - yd_firmware) < 1e-3, (yd_sketch, yd_firmware)


@pytest.mark.slow
def test_the_pendulum_sketch_tracks_as_the_firmware_and_uploads_through_the_bootloader(tmp_path):
    """Encoder in, H-bridge out; then the sketch's hex through optiboot on lnoc board and lnoc log on
    the port, as a user with the IDE's upload would have it."""
    model, lib, built, fw, sketch = sketch_and_firmware(PENDULUM, tmp_path)
    runs = pil_pair(fw, sketch, tmp_path)
    (rf, ef, _), (rs, es, capture) = runs["firmware"], runs["sketch"]
    print(f"pendulum {SECONDS:g} s: mean |e| firmware {ef:.6g} rad, sketch {es:.6g} rad ({es / ef - 1:+.2%}); "
          f"sketch {built['flash_bytes']:,} B flash")
    assert abs(es / ef - 1) <= TRACKING_TOLERANCE, (es, ef)
    check_sketch_run(rs, len(rf.frames))
    assert rs.stats["encoder_errors"] == 0
    summary, rows = logged(capture, tmp_path / "sketch.csv")
    assert summary["frames"] == len(rows) == len(rs.frames) and summary["stats"]["crc_errors"] == 0

    link = tmp_path / "uno0"
    board = subprocess.Popen([sys.executable, "-m", "host_tools.cli", "board", PENDULUM, "--port", str(link),
                              "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert json.loads(board.stdout.readline())["port"] == str(link)
        f = lnoc("flash", built["hex"], "--port", str(link), "--json")
        assert f.returncode == 0, f.stderr
        assert json.loads(f.stdout)["verified"] == built["flash_bytes"]
        p = lnoc("log", "--port", str(link), "--out", str(tmp_path / "board.csv"), "--frames", "100",
                 "--seconds", "120", "--quiet", "--json")
        assert p.returncode == 0, p.stderr
        st = json.loads(p.stdout)["stats"]
        assert json.loads(p.stdout)["frames"] == 100 and st["seq_gaps"] == st["crc_errors"] == 0, st
    finally:
        board.send_signal(signal.SIGTERM)
        board.communicate(timeout=60)
