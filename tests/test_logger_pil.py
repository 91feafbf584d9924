"""End to end without hardware: the DC-motor firmware in simavr (PIL harness) with UART0 on a
pseudo-terminal, read by the logger through pyserial; the CSV must equal the frames the
harness captured itself, with no frame lost, over at least 3 s of simulated time.

Contract this test expects from the PIL harness (issue 3, `host_tools/pil/`):
    pil --elf FW.elf --seconds S --uart OUT.bin --pty LINK [--period-cycles N]
creates a pty for UART0 (uart_pty of libsimavrparts), symlinks its slave to LINK, waits
until a reader has opened LINK before starting the simulation, writes every UART byte to
OUT.bin as before, and exits after S simulated seconds (closing the pty).
It is skipped until the harness has `--pty` and the firmware links the generated packer
(`<prefix>_telemetry_pack`, docs/telemetry.md).
"""
from __future__ import annotations

import pathlib
import subprocess
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PIL_C = ROOT / "host_tools" / "pil" / "pil.c"
FW_MAIN = ROOT / "firmware" / "main.c"


def _ready() -> str | None:
    if not PIL_C.exists() or "--pty" not in PIL_C.read_text():
        return "the PIL harness has no --pty mode yet"
    if "TLM_(_pack)(" not in FW_MAIN.read_text():    # the runtime packs with the generated packer
        return "the firmware does not use the generated telemetry packer yet"
    return None


pytestmark = [pytest.mark.slow, pytest.mark.skipif(_ready() is not None, reason=str(_ready()))]


def test_logger_reads_the_pil_over_a_pty(tmp_path):
    from host_tools.logger import log_run
    from host_tools.pil import build
    from lnoc_codegen.telemetry import Schema, StreamDecoder, dc_motor_schema

    fw = build.build_firmware("dc_motor")
    pil = build.build_harness(model=fw.model, io=fw.io)
    schema_json = pathlib.Path(fw.gen_dir) / "dc_motor_telemetry.json"
    schema = Schema.load(schema_json) if schema_json.exists() else dc_motor_schema()
    link, uart = tmp_path / "uart0", tmp_path / "uart.bin"
    seconds = 3.5
    proc = subprocess.Popen([str(pil), "--elf", str(fw.elf), "--seconds", repr(seconds), "--uart", str(uart),
                             "--pty", str(link), "--period-cycles", str(round(build.F_CPU * fw.header.h_seconds))],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        while not link.exists():
            assert proc.poll() is None, proc.communicate()[1]
            assert time.monotonic() < deadline, "the harness did not create the pty link"
            time.sleep(0.02)
        out_csv, raw = tmp_path / "pil.csv", tmp_path / "pil.bin"
        summary = log_run(str(link), out_csv, seconds=90, raw_path=raw, schema=schema, quiet=True)
    finally:
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
    assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ""
    assert summary.stop_reason == "device_gone"
    expected = StreamDecoder(schema).feed(uart.read_bytes())
    assert len(expected) >= 3.0 / (fw.telemetry_period_ms * 1e-3) - 1   # dc_motor: a frame every 20 ms
    st = summary.stats
    assert st["crc_errors"] == st["cobs_errors"] == st["bad_length"] == st["unknown_schema"] == 0
    assert st["dropped_frames"] == 0 and summary.frames == len(expected)
    rows = out_csv.read_text().splitlines()[1:]
    assert [int(r.split(",")[1]) for r in rows] == [f["seq"] for f in expected]
    ticks = [f["tick"] for f in expected]
    assert (ticks[-1] - ticks[0]) * schema.meta.get("tick_period_s", 0.001) >= 3.0 - 0.02
