"""The schema found without --schema (issue 11): `lnoc build` writes every firmware's schema into
the registry by its id; `lnoc log --port` and `lnoc log --replay` look it up on the first frame
whose id they do not know; --schema still overrides.  Covered: a non-default frame (the
out-of-tree motor of tests/user_models.py, 4 estimates) live and replayed, a real firmware
built by `lnoc build` and run in simavr, and the demo's own capture."""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from host_tools.cli import main
from host_tools.logger import log_run, registry, replay
from host_tools.logger.sim_device import PacedDevice, wait_read
from lnoc_codegen.telemetry import Schema, dc_motor_schema, encode_frame

import user_models

ROOT = Path(__file__).resolve().parents[1]
FOUR = dc_motor_schema(["W1_0_0", "W1_0_1", "W1_0_2", "W2_0_0"], name="my_motor", tick_period_s=0.002, u_max=7.0)


@pytest.fixture
def isolated(tmp_path, monkeypatch):
    """An empty registry of this test's own; returns the environment for subprocesses."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("LNOC_BUILD_DIR", str(tmp_path / "build"))
    monkeypatch.setenv("LNOC_SCHEMA_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("LNOC_SCHEMA_PATH", raising=False)
    return dict(os.environ, PYTHONPATH=str(ROOT))


def rows_of(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


def raw_for(schema, k):
    raw = {f.name: 0 for f in schema.fields}
    raw.update(tick=5 * k, theta=0.001 * k, theta_d=0.002 * k, W1_0_0=0.5, W2_0_0=50.0)
    return raw


def test_register_and_lookup(isolated, tmp_path):
    written = registry.register(FOUR)
    assert [p.parent for p in written] == [tmp_path / "build" / "telemetry", tmp_path / "cache"]
    assert written[0].name == f"{FOUR.schema_id:04x}-my_motor.json"
    found = registry.lookup(FOUR.schema_id, FOUR.payload_len)
    assert found.schema == FOUR and found.schema.meta["tick_period_s"] == 0.002
    assert found.source == str(written[0])                   # the build root before the user cache
    assert registry.lookup(FOUR.schema_id, FOUR.payload_len + 1) is None      # an id collision: not this one
    # a file whose fields do not hash to its id is never used
    bad = json.loads(written[0].read_text())
    bad["fields"][0]["name"] = "tock"
    for p in written:
        p.write_text(json.dumps(bad))
    assert registry.lookup(FOUR.schema_id) is None
    # LNOC_SCHEMA_PATH first: a generated-code directory with its <prefix>_telemetry.json
    gen = tmp_path / "gen"
    gen.mkdir()
    (gen / "my_motor_telemetry.json").write_text(FOUR.to_json())
    os.environ["LNOC_SCHEMA_PATH"] = str(gen)
    assert registry.lookup(FOUR.schema_id).source == str(gen / "my_motor_telemetry.json")


def test_live_port_finds_a_non_default_schema(isolated, tmp_path):
    """4 estimates and h = 2 ms: not the built-in frame.  Logged over a pty with no schema given."""
    registry.register(FOUR)
    dev = PacedDevice(FOUR, rate_hz=1000.0, frames=200, ticks_per_frame=5)

    def go():
        time.sleep(0.3)
        dev.start()
        dev._thread.join()
        wait_read(dev.slave)           # a pty loses what is unread when its master closes
        os.close(dev.master)
    threading.Thread(target=go, daemon=True).start()
    s = log_run(dev.port, tmp_path / "four.csv", seconds=30)
    os.close(dev.slave)
    assert s.frames == 200 and s.stats["unknown_schema"] == 0 and s.schema_id == FOUR.schema_id
    assert s.schema_source.endswith(registry.file_name(FOUR))
    rows = rows_of(tmp_path / "four.csv")
    assert "W1_0_2 [1]" in rows[0] and rows[0][0] == "t [s]"
    assert float(rows[2][0]) == pytest.approx(5 * 0.002)      # t from the registered h, not the built-in 1 ms


def test_replay_without_schema_and_the_override(isolated, tmp_path, capsys):
    registry.register(FOUR)
    cap = tmp_path / "cap.bin"
    cap.write_bytes(b"".join(encode_frame(FOUR, k, raw_for(FOUR, k)) for k in range(50)))
    assert main(["log", "--replay", str(cap), "--out", str(tmp_path / "r.csv"), "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["frames"] == 50 and out["schema_id"] == FOUR.schema_id
    # --schema still overrides: the built-in schema's file refuses these frames, exit 1, nothing written
    other = tmp_path / "dc_motor_telemetry.json"
    other.write_text(dc_motor_schema().to_json())
    assert main(["log", "--replay", str(cap), "--out", str(tmp_path / "o.csv"), "--schema", str(other)]) == 1
    err = capsys.readouterr().err
    assert f"0x{FOUR.schema_id:04X} refused" in err and "--schema" in err and not (tmp_path / "o.csv").exists()
    # not registered anywhere: refused with a message that says where it looked and what to do
    for p in list((tmp_path / "build" / "telemetry").iterdir()) + list((tmp_path / "cache").iterdir()):
        p.unlink()
    assert main(["log", "--replay", str(cap), "--out", str(tmp_path / "n.csv")]) == 1
    err = capsys.readouterr().err
    assert "not in the registry" in err and "lnoc build" in err


def test_captures_from_before_the_registry_still_decode(isolated, tmp_path):
    """The firmware's 7-bit layout (0x9F86) and the old generator default (0xA297) are built in."""
    for bits, sid in zip(registry.LEGACY_FLAG_BITS, (0x9F86, 0xA297)):
        s = dc_motor_schema(flag_bits=bits)
        assert s.schema_id == sid
        cap = tmp_path / f"{sid:04x}.bin"
        cap.write_bytes(b"".join(encode_frame(s, k, {f.name: 0 for f in s.fields}) for k in range(10)))
        r = replay(cap, tmp_path / f"{sid:04x}.csv")
        assert r.frames == 10 and r.schema_source == "built-in"
        assert rows_of(tmp_path / f"{sid:04x}.csv")[0][-1] == f"flags [bits:{'|'.join(bits)}]"


def test_lnoc_build_emits_the_schema_into_the_registry(isolated, tmp_path):
    """host_tools.pil.telemetry_files (what `lnoc build` and the firmware Makefile run) registers
    the schema it emits; on the out-of-tree motor's generated C, no avr-gcc needed."""
    from host_tools.pil import frames, telemetry_files
    from lnoc_codegen.api import generate
    from lnoc_codegen.loader import load

    path = user_models.write(tmp_path, "motor")
    gen = tmp_path / "gen"
    generate(load(str(path)), gen)
    schema, io, note = telemetry_files.emit(gen, "my_motor")
    assert note and "thesis's DC-motor rig" in note      # the file's model has no I/O map: the default rig
    assert [f.name for f in schema.fields][5:9] == ["W1_0_0", "W1_0_1", "W1_0_2", "W2_0_0"]
    assert schema.field("flags").bits == frames.FLAG_BITS
    reg = tmp_path / "build" / "telemetry" / registry.file_name(schema)
    assert Schema.load(reg) == schema == Schema.load(gen / "my_motor_telemetry.json")
    assert (tmp_path / "cache" / registry.file_name(schema)).exists()


@pytest.mark.slow
def test_a_firmware_built_by_lnoc_build_is_logged_without_schema(isolated, tmp_path):
    """`lnoc build my_motor.py` (4 estimates), its firmware in simavr for 0.5 s, the UART capture
    replayed by `lnoc log` with no --schema in a fresh process (registry of the build root only)."""
    from host_tools.pil import build

    path = user_models.write(tmp_path, "motor")
    # its step and I/O do not fit 1 ms (tests/test_user_models.py): built anyway, the logging is the point
    p = subprocess.run([sys.executable, "-m", "host_tools.cli", "build", str(path), "--json", "--allow-overrun"], cwd=tmp_path,
                       env=isolated, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    elf = Path(json.loads(p.stdout)["elf"])
    assert elf == (tmp_path / "build" / "firmware" / "my_motor" / "lnoc_fw.elf").resolve()
    pil = build.build_harness(tmp_path / "build" / "pil")
    uart = tmp_path / "uart.bin"
    h = subprocess.run([str(pil), "--elf", str(elf), "--seconds", "0.5", "--uart", str(uart),
                        "--period-cycles", str(round(build.F_CPU * 1e-3))], capture_output=True, text=True, timeout=120)
    assert h.returncode == 0, h.stderr[-2000:]
    env = dict(isolated, LNOC_SCHEMA_CACHE="0")
    r = subprocess.run([sys.executable, "-m", "host_tools.cli", "log", "--replay", str(uart), "--out",
                        str(tmp_path / "fw.csv"), "--json", "--quiet"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    from lnoc_codegen.telemetry import StreamDecoder
    gen_schema = Schema.load(tmp_path / "build" / "firmware" / "my_motor" / "gen" / "my_motor_telemetry.json")
    expected = StreamDecoder(gen_schema).feed(uart.read_bytes())
    assert s["frames"] == len(expected) >= 25 and s["stats"]["unknown_schema"] == 0
    assert s["schema_id"] == gen_schema.schema_id != dc_motor_schema().schema_id
    assert Path(s["schema_source"]).parent == tmp_path / "build" / "telemetry"
    header = rows_of(tmp_path / "fw.csv")[0]
    assert {"W1_0_0 [1]", "W1_0_1 [1]", "W1_0_2 [1]", "W2_0_0 [1]"} <= set(header)


@pytest.mark.slow
def test_the_demos_own_capture_decodes_without_schema(isolated, tmp_path):
    """What `lnoc demo` leaves in build/demo/pil_dc_motor.bin, replayed as docs/telemetry.md says:
    `lnoc log --replay build/demo/pil_dc_motor.bin --out x.csv`, no --schema."""
    from host_tools.pil import demo

    lp = demo.logged_pil(demo.PIL_EXAMPLE, 1.0, tmp_path / "demo", plot=False)
    assert lp.log.frames >= 1.0 / (lp.run.fw.telemetry_period_ms * 1e-3) - 5 and lp.log.stats["dropped_frames"] == 0
    env = dict(isolated, LNOC_SCHEMA_CACHE="0")
    r = subprocess.run([sys.executable, "-m", "host_tools.cli", "log", "--replay", str(lp.raw), "--out",
                        str(tmp_path / "x.csv"), "--json", "--quiet"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["frames"] == lp.log.frames and s["schema_id"] == lp.run.fw.schema.schema_id
    assert (tmp_path / "x.csv").read_text() == lp.csv.read_text()      # exactly the CSV the live run wrote
