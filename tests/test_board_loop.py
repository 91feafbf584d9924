"""Issue 24's whole loop, as a user with a UNO on a cable runs it, on the virtual UNO: lnoc board in
the background; lnoc flash (avrdude's verify); lnoc log for 10 s and, while it runs, lnoc tune
setpoint=... from another process, which goes through the running logger (its socket) and never
opens the device a second time; the CSV holds revisions 0 and 1 with no frame missing; lnoc report
measures each revision.  For the tank (ADC, PWM) and a pendulum with an encoder and an H-bridge whose
user gave it a setpoint (a model file written here, beside a copy of the shipped plant)."""
import csv
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import pytest

from host_tools.logger import share
from host_tools.sil.report import performance_params
from lnoc_codegen.loader import load

ROOT = pathlib.Path(__file__).resolve().parents[1]
PLANTS = ROOT / "tests" / "plants"
LOG_SECONDS = 10
PENDULUM_SETPOINT = '''"""The pendulum of tests/plants with its angle setpoint from outside (lnoc tune setpoint=...), at
h = 2 ms: with the tunable's receiver its step and I/O take 17,572 cycles (lnoc check), above 95 % of 1 ms."""
import pendulum
from lnoc_codegen.model import Setpoint

SCENARIO = dict(pendulum.SCENARIO)


def build(seed: int = 0, **overrides):
    args = dict(name="pendulum_sp", h=2e-3, reference=Setpoint(value=0.5, bandwidth=4.0, lo=-1.0, hi=1.0))
    args.update(overrides)
    return pendulum.build(seed, **args)
'''


def lnoc_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "host_tools.cli", *args]


def run(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run(lnoc_cmd(*args), capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env=dict(os.environ, PYTHONUNBUFFERED="1"))


def model_file(name: str, tmp_path: pathlib.Path) -> str:
    if name == "tank":
        return str(PLANTS / "tank_setpoint.py")
    shutil.copy(PLANTS / "pendulum.py", tmp_path / "pendulum.py")
    (tmp_path / "pendulum_setpoint.py").write_text(PENDULUM_SETPOINT)
    return str(tmp_path / "pendulum_setpoint.py")


@pytest.mark.slow
@pytest.mark.parametrize("plant, value", [("tank", "0.3"), ("pendulum", "0.3")])
def test_board_flash_log_tune_report(plant, value, tmp_path):
    model = model_file(plant, tmp_path)
    link, out = tmp_path / "uno0", tmp_path / "run.csv"
    board = subprocess.Popen(lnoc_cmd("board", model, "--port", str(link), "--json"), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert json.loads(board.stdout.readline())["port"] == str(link)
        f = run("flash", model, "--port", str(link), "--json")
        assert f.returncode == 0, f.stderr
        flashed = json.loads(f.stdout)
        assert flashed["written"] == flashed["verified"] == flashed["build"]["flash_bytes"]

        live = ("--live", "terminal") if plant == "tank" else ()
        log = subprocess.Popen(lnoc_cmd("log", "--port", str(link), "--out", str(out), "--seconds", str(LOG_SECONDS),
                                        "--json", *live), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               cwd=ROOT)
        sock = share.socket_path(str(link))
        deadline = time.monotonic() + 30
        while not sock.exists() and time.monotonic() < deadline and log.poll() is None:
            time.sleep(0.05)
        assert sock.exists(), log.communicate()
        time.sleep(2)                                    # revision 0 for a while
        t = run("tune", "--port", str(link), f"setpoint={value}", "--json", "--timeout", "5")
        assert t.returncode == 0, t.stderr
        ack = json.loads(t.stdout)
        assert ack["via"] == "logger" and ack["revision"] == 1 and ack["values"] == {"setpoint": float(value)}
        stdout, stderr = log.communicate(timeout=120)
        assert log.returncode == 0, stderr
    finally:
        board.send_signal(signal.SIGTERM)
        board.communicate(timeout=60)
    summary = stdout[stdout.index("{"):] if live else stdout
    summary = json.loads(summary)
    st = summary["stats"]
    assert summary["shared"]["clients"] == 1 and summary["shared"]["clients_dropped"] == 0, summary["shared"]
    assert st["seq_gaps"] == st["dropped_frames"] == st["crc_errors"] == st["cobs_errors"] == 0, st
    assert not sock.exists()                                 # the logger's socket goes with it
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    # how many frames 10 s of wall time hold depends on the machine's load (the board paces to real
    # time as far as the simulation keeps up): counted, not compared with the wall clock
    assert len(rows) == summary["frames"]
    seq = [int(r["seq [1]"]) for r in rows]
    assert seq == list(range(seq[0], seq[0] + len(rows)))      # nothing missing
    revs = [int(r["param_rev [1]"]) for r in rows]
    assert revs[0] == 0 and revs[-1] == 1 and sorted(revs) == revs
    assert revs.count(0) >= 10 and revs.count(1) >= 10, (revs.count(0), revs.count(1))
    acked = next(r for r in rows if int(r["param_rev [1]"]) == 1)
    assert int(acked["tick [ticks]"]) == ack["tick"]              # the acknowledgement tune saw is in the log

    # the report follows the model: from the log's own schema (written beside the CSV), and the same
    # from --model; never the DC motor's T = 1 ms, Q = 1000, u_max = 7
    m_ = load(model)
    T, Q = performance_params(m_)
    sidecar = out.with_name("run.schema.json")
    assert sidecar.exists()
    for extra in ((), ("--model", model)):
        rep = run("report", str(out), "--json", *extra)
        assert rep.returncode == 0 and "warning" not in rep.stderr, rep.stderr
        result = json.loads(rep.stdout)
        st = result["settings"]
        assert st["source"] == (f"--model {model}" if extra else f"schema {sidecar}"), st["source"]
        assert (st["T"], st["Q"], st["u_max"], st["tick_period_s"]) == (T, Q, float(m_.saturation), float(m_.h)), st
        assert st["placeholders"] == [] and st["model"] == m_.name
        assert st["units"]["u"] == "V" and st["roles"]["actuators"] == ["u"], st
        m = result["runs"][0]["measures"]
        assert [v["revision"] for v in m["revisions"]] == [0, 1], m["revisions"]
        assert m["T"] == T and m["Q"] == Q and m["u_max"] == float(m_.saturation)
