"""The logged-PIL stage of `lnoc demo` (issue 4: "`make demo` ends with a logged PIL run and
its report PNG, and prints where they are"): the DC-motor firmware in simavr with UART0 on
a pty, read by the logger through pyserial into a CSV and a raw capture, then the report's
PNG.  Run for 3 s instead of the demo's 8 s."""
from __future__ import annotations

import pathlib

import pytest

from host_tools.pil import build, demo

pytestmark = pytest.mark.slow

SECONDS = 3.0


@pytest.fixture(scope="module")
def fw():
    return build.build_firmware(demo.PIL_EXAMPLE)


def _csv(path: pathlib.Path) -> tuple[list[str], list[list[str]]]:
    lines = path.read_text().splitlines()
    return lines[0].split(","), [line.split(",") for line in lines[1:]]


def test_logged_pil_writes_csv_raw_and_report_png(fw, tmp_path):
    lp = demo.logged_pil(demo.PIL_EXAMPLE, SECONDS, tmp_path, fw=fw)

    assert lp.csv == tmp_path / "pil_dc_motor.csv" and lp.raw == tmp_path / "pil_dc_motor.bin"
    assert lp.log.stop_reason == "device_gone"          # the harness closed its pty at the end
    header, rows = _csv(lp.csv)
    expected = SECONDS / (fw.telemetry_period_ms * 1e-3)   # dc_motor: a frame every 20 ms
    assert expected - 3 <= len(rows) <= expected + 1, len(rows)
    assert lp.log.frames == len(rows) == lp.harness_frames
    assert lp.csv_matches_harness                        # same frames as the harness's own capture

    st = lp.log.stats
    assert st["dropped_frames"] == st["seq_gaps"] == st["duplicates"] == 0
    assert st["crc_errors"] == st["cobs_errors"] == st["bad_length"] == st["unknown_schema"] == 0
    seq_col = next(k for k, name in enumerate(header) if name.split(" ")[0] == "seq")
    seq = [int(r[seq_col]) for r in rows]
    assert seq == list(range(seq[0], seq[0] + len(seq)))
    dropped_col = next(k for k, name in enumerate(header) if name.split(" ")[0] == "dropped_frames")
    assert all(int(r[dropped_col]) == 0 for r in rows)  # none dropped on the device either

    assert lp.raw.stat().st_size >= len(rows) * fw.schema.wire_len
    assert lp.png is not None and lp.png.exists() and lp.png.stat().st_size > 10_000
    # the report's J and saturation follow the model (dc_motor: T = 40 ms, u_max 7 V), not the thesis's T = 1 ms
    assert lp.report["T"] == fw.model.law.T == 0.04 and lp.report["Q"] == fw.model.law.Q
    assert lp.report["settings"]["source"].startswith("--model")
    m = lp.report["runs"][0]["measures"]
    assert m["samples"] == len(rows) and m["log_dropped_frames"] == 0

    # the run behind the log is a full PIL run: firmware statistics and plant trajectory
    assert lp.run.stats["steps"] >= SECONDS / fw.header.h_seconds - 10
    assert len(lp.run.plant_t) >= SECONDS / fw.header.h_seconds - 10


def test_demo_stage_prints_where_the_files_are(fw, tmp_path, monkeypatch, capsys):
    import argparse

    monkeypatch.setattr(demo, "PIL_SECONDS", SECONDS)
    monkeypatch.setattr(build, "build_firmware", lambda example, **kw: fw)
    files = demo.demo_stage(argparse.Namespace(out=tmp_path))
    out = capsys.readouterr().out

    for key in ("logged PIL run (CSV)", "raw capture", "report plot (PNG)", "PIL summary (JSON)"):
        assert key in files and pathlib.Path(files[key]).exists(), key
    assert files["report plot (PNG)"].stat().st_size > 10_000
    for needle in ("flash", "static RAM", "stack", "cycles/step min", "CPU load", "overruns", "tracking",
                   "PIL/SIL mean|e| ratio", "lnoc log: device went away", "dropped 0",
                   "CSV rows identical to the", "average |e| [rad]", str(files["logged PIL run (CSV)"])):
        assert needle in out, needle
