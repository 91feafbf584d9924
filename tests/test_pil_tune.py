"""Tuning on the running chip (Monitor & Tune): parameter-write frames over UART0's receive side
of the unmodified firmware in simavr (firmware/params.c, host_tools/tune.py, docs/tuning.md).

- law.T of dc_motor_thesis (the thesis's setting: its step takes ~40 % of the period) changed mid-run: applied between two steps within 2 control periods of the
  frame's arrival, telemetry carries the new revision and request id, and the tracking before
  and after is what the SIL predicts for the two values (within 20 %);
- 1,000 malformed frames (each reason) during the run: every one refused and counted by reason,
  0 overruns, the controller unchanged;
- `lnoc tune --port` against the PIL on a pty (real time): the printed revision; an unknown
  field, a bad value, a device without tunables, no acknowledgement: one line, exit non-zero;
- four `lnoc tune` at once on the same pty: run one after the other (the port's lock), every
  exit code matches what the board applied (its own counter, read from its RAM at the end);
  a held port is refused with "another program has the port"; --baud 0 is refused."""
from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from lnoc_codegen.errors import ModelError, ToolError

TUNABLE = {"law.T": (0.001, 0.05), "saturation": (1.0, 12.0)}
T_CHANGE, T_NEW, SECONDS = 4.0, 0.01, 8.0
WINDOWS = ((2.0, 4.0), (6.0, 8.0))


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    from host_tools.pil import build, run
    from host_tools.sil.run import run_closed_loop
    from host_tools.tune import encode_param_frame
    from lnoc_codegen.loader import load

    wd = tmp_path_factory.mktemp("tune")
    model = load("dc_motor_thesis", tunable=TUNABLE)
    # frames every 20 ms: the 65-byte frame of a controller with tunables does not fit every 10 ms
    # beside a step that holds the UART for half the period (lnoc build warns)
    fw = build.build_firmware(model, build_dir=wd / "fw", telemetry_period_ms=20)
    sid = fw.schema.schema_id
    good = encode_param_frame(sid, 7, {0: T_NEW})
    bad = {
        "schema": encode_param_frame(sid ^ 1, 1, {0: T_NEW}),
        "field": encode_param_frame(sid, 1, {5: T_NEW}),
        "value": encode_param_frame(sid, 1, {0: 0.5}),                      # outside [0.001, 0.05]
        "value_nan": encode_param_frame(sid, 1, {1: float("nan")}),
        "crc": good[:-4] + bytes([good[-4] ^ 0x55]) + good[-3:],
        "frame": b"\x03\x01\x02\x00",                                       # too short
        "overflow": bytes([0x7F]) + b"\x11" * 60 + b"\x00",                 # longer than any frame
    }
    kinds = list(bad)
    rx = [(1.0 + 0.0025 * k, bad[kinds[k % len(kinds)]]) for k in range(1000)] + [(T_CHANGE, good)]
    r = run.run_pil(fw.example, SECONDS, fw=fw, rx=rx, workdir=wd)
    sil = run_closed_loop(model, SECONDS, controller="float", tune=[(T_CHANGE, {"law.T": T_NEW})])
    expected = {k: sum(1 for j in range(1000) if kinds[j % len(kinds)] == k) for k in kinds}
    expected["value"] += expected.pop("value_nan")
    return r, sil, expected, fw


@pytest.mark.slow
def test_law_T_changes_mid_run_as_the_sil_predicts(tuned):
    r, sil, _, _ = tuned
    f = r.frames
    rev = f.cols["param_rev"]
    (k,) = np.nonzero(np.diff(rev))[0] + 1                 # exactly one change of revision
    assert rev[0] == 0 and rev[-1] == 1 and f.cols["param_req"][-1] == 7
    applied = r.stats["params"]["applied_tick"]
    frame_done = T_CHANGE / 1e-3 + 20 * 11 / 115200 / 1e-3    # 20 bytes, simavr's 11-bit frames
    assert frame_done <= applied + 1 <= frame_done + 2       # within 2 control periods of arrival
    assert 0 < f.tick[k] - applied <= 2                       # a frame in the next period acknowledges it
    assert f.dropped[-1] == 0 and f.lost == 0
    t = f.tick * 1e-3
    e = np.abs(f.y_d - r.y_true_at_ticks(f.tick))
    es, ts = np.abs(sil.error), sil.t
    for lo, hi in WINDOWS:
        pil_w, sil_w = e[(t >= lo) & (t < hi)].mean(), es[(ts >= lo) & (ts < hi)].mean()
        assert abs(pil_w / sil_w - 1) <= 0.20, (lo, hi, pil_w, sil_w)
    assert r.stats["overruns"] == 0


@pytest.mark.slow
def test_malformed_frames_are_refused_and_counted_by_reason(tuned):
    r, _, expected, _ = tuned
    f = r.frames
    got = {k[len("param_rej_"):]: int(v[-1]) for k, v in f.cols.items() if k.startswith("param_rej_")}
    assert got == expected and sum(got.values()) == 1000
    assert r.stats["params"]["rejected"] == expected           # the firmware's own counters, from RAM
    assert r.stats["overruns"] == 0 and r.stats["overrun_run_max"] == 0
    assert r.harness["rx_bytes"] > 19_000                       # they all went in
    # the controller ran on: the bad frames never changed the revision
    assert int(f.cols["param_rev"][f.tick < T_CHANGE / 1e-3].max()) == 0


@pytest.mark.slow
def test_the_report_splits_the_run_at_each_revision(tuned):
    from host_tools.logger.csvlog import CsvSink
    from host_tools.report import format_table, report
    from lnoc_codegen.telemetry import StreamDecoder

    r, _, _, fw = tuned
    wd = fw.build_dir.parent
    csv = wd / "tuned.csv"
    sink = CsvSink(csv, fw.schema)
    for row in StreamDecoder(fw.schema).feed((wd / "uart.bin").read_bytes()):
        sink.write(row)
    sink.close()
    rep = report([csv], tick_period_s=1e-3)
    revs = rep["runs"][0]["measures"]["revisions"]
    assert [v["revision"] for v in revs] == [0, 1]
    assert abs(revs[1]["t_start"] - T_CHANGE) <= 0.003 and revs[0]["samples"] + revs[1]["samples"] == len(r.frames)
    assert "parameter revision 1 from 4.0" in format_table(rep)


def test_frames_and_assignments_are_checked_before_sending():
    from host_tools.tune import encode_param_frame, parse_assignments
    from lnoc_codegen.telemetry.cobs import decode
    from lnoc_codegen.telemetry.crc import crc16_ccitt_false

    frame = encode_param_frame(0x1234, 9, {0: 0.02})
    body = decode(frame[:-1])
    assert body[:6] == bytes([1, 0x34, 0x12, 0x50, 9, 1]) and body[6] == 0
    assert abs(np.frombuffer(body[7:11], "<f4")[0] - 0.02) < 1e-9
    assert int.from_bytes(body[-2:], "little") == crc16_ccitt_false(body[:-2])

    class S:
        name = "m"
        meta = {"tunables": [{"id": 0, "path": "law.T", "field": "tune_law_T", "lo": 0.001, "hi": 0.05,
                              "default": 0.001}]}
    assert parse_assignments(S, ["law.T=0.02"]) == {0: 0.02}
    for bad, words in ((["law.X=1"], "is not tunable"), (["law.T=abc"], "is not a number"),
                       (["law.T=1"], "outside [0.001, 0.05]"), (["law.T=nan"], "outside"), (["law.T"], "FIELD=VALUE")):
        with pytest.raises(ModelError, match=words.replace("[", r"\[")):
            parse_assignments(S, bad)
    S.meta = {}
    with pytest.raises(ModelError, match="no tunable parameters"):
        parse_assignments(S, ["law.T=0.02"])


@pytest.mark.slow
def test_lnoc_tune_over_the_pil_pty(tuned, tmp_path):
    _, _, _, fw = tuned
    from host_tools.cli import main
    from host_tools.pil import build

    harness = build.build_harness(model=fw.model, io=fw.io)
    link = tmp_path / "uart0"
    proc = subprocess.Popen([str(harness), "--elf", str(fw.elf), "--seconds", "4", "--pty", str(link),
                             "--period-cycles", "16000"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        for _ in range(500):
            if link.exists():
                break
            time.sleep(0.01)
        code = subprocess.run([sys.executable, "-m", "host_tools.cli", "tune", "--port", str(link), "law.T=0.02"],
                              capture_output=True, text=True, timeout=30)
        assert code.returncode == 0, code.stderr
        assert code.stdout.startswith("revision 1 (request ") and "law.T=0.02" in code.stdout
        bad = subprocess.run([sys.executable, "-m", "host_tools.cli", "tune", "--port", str(link), "law.X=1"],
                             capture_output=True, text=True, timeout=30)
        assert bad.returncode == 2 and "law.X: is not tunable on this device" in bad.stderr
        assert len(bad.stderr.strip().splitlines()) == 1
    finally:
        proc.wait(timeout=30)
    assert main(["tune", "--port", str(tmp_path / "nothing"), "law.T=0.02"]) == 3


def test_no_acknowledgement_is_an_error(tmp_path):
    """A device that sends telemetry of a tunable schema but never applies anything."""
    from host_tools.logger.sim_device import PacedDevice
    from host_tools.tune import tune
    from lnoc_codegen.telemetry import Field, Schema
    from lnoc_codegen.telemetry.rig import PARAM_FIELDS

    schema = Schema("dev", (Field("tick", "u32"), Field("y", "f32"), Field("y_d", "f32")) + PARAM_FIELDS,
                    meta={"tunables": [{"id": 0, "path": "law.T", "field": "tune_law_T", "lo": 0.001,
                                        "hi": 0.05, "default": 0.001}]})
    dev = PacedDevice(schema=schema, rate_hz=100).start()
    try:
        with pytest.raises(ToolError, match="no acknowledgement within 0.5 s"):
            tune(dev.port, ["law.T=0.02"], schema=schema, timeout=0.5)
    finally:
        dev.stop()


def _pil_on_a_pty(fw, link, seconds):
    """The PIL harness serving UART0 on the pty `link` in real time, dumping the parameter
    receiver's counters (firmware/params.h) when it ends."""
    from host_tools.pil import build

    harness = build.build_harness(model=fw.model, io=fw.io)
    addr, size = build.symbol_address(fw.elf, "lnoc_params")
    proc = subprocess.Popen([str(harness), "--elf", str(fw.elf), "--seconds", str(seconds), "--pty", str(link),
                             "--period-cycles", "16000", "--dump", f"{addr},{size}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for _ in range(1000):
        if link.exists():
            break
        time.sleep(0.01)
    return proc


def _applied(proc) -> dict:
    from host_tools.pil.run import parse_params

    out, _ = proc.communicate(timeout=60)
    return parse_params(bytes.fromhex(json.loads(out.strip().splitlines()[-1])["dumps"][0]))


@pytest.mark.slow
def test_four_tunes_at_once_each_exit_code_is_what_the_board_applied(tuned, tmp_path):
    """Before the port's lock, four tunes read each other's bytes: the board applied 1 and three
    exited 3 with `error:: device reports readiness to read ...`.  Now they run one after the
    other: 4 applied, 4 exits 0, revisions 1..4 each printed once."""
    _, _, _, fw = tuned
    link = tmp_path / "uart0"
    proc = _pil_on_a_pty(fw, link, 5)
    try:
        tunes = [subprocess.Popen([sys.executable, "-m", "host_tools.cli", "tune", "--port", str(link),
                                   f"law.T=0.0{k + 1}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for k in range(4)]
        done = [(t.wait(60), *t.communicate()) for t in tunes]
    finally:
        board = _applied(proc)
    codes = [rc for rc, _, _ in done]
    revisions = sorted(int(out.split()[1]) for rc, out, _ in done if rc == 0)
    assert board["revision"] == codes.count(0) == 4, (board, done)
    assert revisions == [1, 2, 3, 4] and sum(board["rejected"].values()) == 0


@pytest.mark.slow
def test_a_held_port_is_refused_with_the_reason(tuned, tmp_path, capsys):
    from host_tools.cli import main
    from host_tools.logger.run import open_port

    _, _, _, fw = tuned
    link = tmp_path / "uart0"
    proc = _pil_on_a_pty(fw, link, 3)
    try:
        held = open_port(str(link))                         # as a running `lnoc log` holds it
        try:
            assert main(["tune", "--port", str(link), "law.T=0.02", "--timeout", "0.3"]) == 3
        finally:
            held.close()
    finally:
        board = _applied(proc)
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "another program has the port" in err and "::" not in err, err
    assert "permissions" not in err
    assert board["revision"] == 0                           # and nothing was sent


def test_bad_tune_options_are_refused(capsys):
    from host_tools.cli import main

    for argv in (["--baud", "0"], ["--baud", "-9600"], ["--baud", "x"], ["--timeout", "0"], ["--timeout", "nan"]):
        with pytest.raises(SystemExit) as exc:
            main(["tune", "--port", "loop://", *argv, "law.T=0.02"])
        assert exc.value.code == 2
        assert argv[0] in capsys.readouterr().err
