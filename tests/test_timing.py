"""Timing that holds on the chip: a sweep of sample periods, each built and run in the PIL (the
tick's software divider, the watchdog, the telemetry period in whole periods), and the commands
that fail when the board fails -- lnoc pil, lnoc bench and a PIL sweep exit 3 with one line naming
what happened -- with messages that tell the true cause."""
from __future__ import annotations

import json
import pathlib
import shutil

import numpy as np
import pytest

from host_tools.cli import main
from lnoc_codegen import tick

PLANTS = pathlib.Path(__file__).resolve().parent / "plants"
HEATER, FAN = str(PLANTS / "heater.py"), str(PLANTS / "fan.py")

needs_sim = pytest.mark.skipif(shutil.which("avr-gcc") is None or shutil.which("simavr") is None,
                               reason="needs avr-gcc and simavr")


# h -> simulated seconds: a few ticks and frames each (the harness runs ~1 simulated s a wall s)
SWEEP = {3e-3: 0.3, 10e-3: 0.3, 0.1: 0.8, 0.25: 1.6}


@pytest.mark.slow
@needs_sim
@pytest.mark.parametrize("h", list(SWEEP))
def test_a_sweep_of_periods_runs_on_the_chip(h, tmp_path):
    """Each period builds (its tick plan in lnoc_io.h) and runs: one step a period from the first
    tick, on time, frames every max(1, round(10 ms / h)) periods, no fault, no watchdog reset
    (before the divider 10 ms and up hung at start-up: 0 steps)."""
    from host_tools.pil import build, run
    from lnoc_codegen.loader import load

    seconds = SWEEP[h]
    plan = tick.plan(h)
    fw = build.build_firmware(load(HEATER, sets=[f"h={h!r}"]), build_dir=tmp_path / "fw")
    header = (fw.gen_dir / "lnoc_io.h").read_text()
    assert f"#define LNOC_TICK_DIVIDER {plan.divider}u" in header and f"LNOC_TICK_TOP {plan.top}u" in header
    r = run.run_pil(fw.example, seconds, fw=fw)
    s = run.summarise(r)
    assert s["ok"], s["board_failure"]
    ticks = round(seconds / h)
    assert ticks - 2 <= r.stats["steps"] <= ticks     # tick n comes (n + 1) h after the timer starts
    assert r.stats["overruns"] == 0 and r.stats["wdt_resets"] == 0 and r.harness["resets"] == []
    every = tick.frames_every(10, plan.period_cycles)
    assert len(r.frames) >= 2 and set(np.diff(r.frames.tick)) == {every}
    assert len(r.plant_t) >= r.stats["steps"]         # the harness's plant log follows the same period
    assert np.allclose(np.diff(r.plant_t[:5]), h, atol=2e-5)


@pytest.mark.slow
@needs_sim
def test_pil_of_a_model_that_overruns_fails_naming_the_overruns_and_the_fault(capsys):
    """The fan's network step (~30,000 cycles) at h = 1 ms: overruns, fault_overrun latches after
    LNOC_OVERRUN_FAULT_N of them; exit 3, ok false, the faults list, one line on stderr -- and the
    SIL beside it runs (its delayed run, which the step's latency above h would refuse, is skipped)."""
    rc = main(["pil", FAN, "--set", "h=0.001", "--seconds", "0.2", "--json"])
    out, err = capsys.readouterr()
    s = json.loads(out)
    assert rc == 3 and s["ok"] is False
    kinds = {f["fault"]: f for f in s["faults"]}
    assert kinds["overruns"]["count"] >= 5 and kinds["overruns"]["busy_cycles_max"] > 16_000
    latched = kinds["fault_overrun"]
    assert latched["tick_exact"] and 4 <= latched["tick"] <= 12 and latched["seconds"] == latched["tick"] * 1e-3
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("lnoc pil: board failed: fan: ")
    assert "overruns" in lines[0] and f"fault_overrun latched at tick {latched['tick']}" in lines[0]
    assert "scenario.latency" not in err and "pil_vs_sil" in s and "sil_with_pil_delay_ratio" not in s["pil_vs_sil"]
    # the same model at its own 10 ms: clean, exit 0
    rc = main(["pil", FAN, "--seconds", "0.3", "--no-sil", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0 and json.loads(out)["ok"] is True and json.loads(out)["faults"] == [] and err == ""


@pytest.mark.slow
@needs_sim
def test_a_final_window_longer_than_the_run_is_the_whole_run(capsys):
    rc = main(["pil", HEATER, "--seconds", "0.3", "--no-sil"])   # its scenario's final window: 2 s
    out = capsys.readouterr().out
    assert rc == 0 and "final 2 s" not in out and "max|e| of the whole 0.3 s run" in out
    rc = main(["pil", HEATER, "--seconds", "0.3", "--no-sil", "--json"])
    tr = json.loads(capsys.readouterr().out)["tracking"]
    assert tr["final_window_is_whole_run"] is True and tr["final_window_seconds"] == pytest.approx(0.3)


@pytest.mark.slow
@needs_sim
def test_bench_exits_3_when_a_step_overran(capsys, tmp_path):
    rc = main(["bench", "dc_motor_nn", "--steps", "20", "--out", str(tmp_path / "bench.json")])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("lnoc bench: a step overran")]
    assert rc == 3 and len(lines) == 1 and "dc_motor_nn " in lines[0] and "> 16,000 (h = 1 ms)" in lines[0]


@pytest.mark.slow
@needs_sim
def test_a_pil_sweep_row_of_a_failing_board_carries_the_failure():
    from host_tools.sweep.engine import BOARD_FAILED, run_cell
    from host_tools.cli.cmd_sweep import _model_cells
    import argparse

    args = argparse.Namespace(targets=[FAN], grid=[], sets=["h=0.001"], draws=0, seconds=0.2, target="pil",
                              real="float", draw_seed=0, cell_timeout=None)
    (cell,) = _model_cells(args, [0])
    row = run_cell(cell)
    assert row["error"].startswith(BOARD_FAILED) and "fault_overrun latched at tick" in row["error"]


def test_io_budget_counts_each_part(monkeypatch):
    """The parts of the period's I/O from the measured costs (lnoc_codegen/data/uno.json): the ADC
    conversions times the oversampling, the encoder's interrupts at its declared rate over the
    window they lengthen, the frame by its bytes."""
    from lnoc_codegen import budget
    from lnoc_codegen.iomap import Analog, Encoder, HBridge, IoMap, UnipolarPWM

    conv = budget.IO_COSTS["read"]["analog_conversion"]
    one = IoMap(inputs={"x": Analog(channel="A0")}, outputs={"u": UnipolarPWM()})
    four = IoMap(inputs={"x": Analog(channel="A0", oversample=4)}, outputs={"u": UnipolarPWM()})
    a = budget.io_budget(one, 4000, 40, 160_000, 32_000, 5)
    b = budget.io_budget(four, 4000, 40, 160_000, 32_000, 5)
    assert b["parts"]["read"] - a["parts"]["read"] == 3 * conv
    assert budget.io_budget(one, 4000, 50, 160_000, 32_000, 5)["parts"]["frame"] - a["parts"]["frame"] == \
        pytest.approx(10 * budget.IO_COSTS["frame"]["per_byte"], abs=1)
    enc = IoMap(inputs={"x": Encoder(cpr=2000, max_rate=100.0)}, outputs={"u": HBridge()})
    e = budget.io_budget(enc, 4000, 40, 16_000, 16_000, 1, edge_rate=100.0 / enc.inputs["x"].scale)
    each = e["interrupts"]["encoder"]["cycles_each"]
    window = e["busy_window"]
    assert e["interrupts"]["encoder"]["count"] == int(window * (100.0 / enc.inputs["x"].scale) / 16e6) + 1
    slow = budget.io_budget(enc, 4000, 40, 16_000, 16_000, 1, edge_rate=1.0)
    assert window - slow["busy_window"] >= (e["interrupts"]["encoder"]["count"] - 1) * each
    rate, why = budget.encoder_edge_rate(enc)
    assert rate == pytest.approx(100.0 * 2000 / (2 * np.pi)) and "max_rate" in why
    rate, why = budget.encoder_edge_rate(IoMap(inputs={"x": Encoder()}, outputs={"u": HBridge()}), {"dy1": (-3, 2)})
    assert rate == pytest.approx(3.0 * 1040 / (2 * np.pi)) and "dy1" in why
    assert budget.encoder_edge_rate(IoMap(inputs={"x": Encoder()}, outputs={"u": HBridge()}))[0] is None


def test_check_prints_the_budget_and_json_has_its_figures(capsys):
    assert main(["check", HEATER, "--json"]) == 0
    b = json.loads(capsys.readouterr().out)["budget"]
    assert b["period_cycles"] == 160_000 and b["step_cycles"] > 0 and b["io_cycles"] > 4 * 1_600
    assert b["worst_case_cycles"] >= b["step_cycles"] + b["io_cycles"] and b["fits"]
    assert main(["check", HEATER, "--set", "h=0.001"]) == 0   # the design checks pass; the budget says no
    out = capsys.readouterr().out
    assert "I/O cycles" in out and "sensors" in out and "DOES NOT FIT" in out


@needs_sim
def test_build_refuses_the_cart_at_1_ms_naming_the_encoder(capsys, tmp_path):
    rc = main(["build", str(PLANTS / "cart.py"), "--set", "h=0.001", "--build-dir", str(tmp_path / "fw")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "its I/O" in err
    # the I/O names its parts, the encoder's interrupts at the tachometer's declared 0.8 m/s among them
    assert "sensors " in err and "telemetry frame " in err and " x 127" in err.split("encoder ")[1][:12]
    fix = err.split("Fix: ")[1]
    assert fix.startswith("raise h to ") and tick.plan(float(fix.split()[3]) * 1e-3)   # a period the tick makes
    assert not (tmp_path / "fw" / "fw").exists()
