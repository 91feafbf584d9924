"""`lnoc build` refuses, before avr-gcc runs, a controller step that does not fit the control
period (lnoc_codegen.budget.STEP_SHARE_MAX of 16 MHz x h), unless --allow-overrun; the cost is
`lnoc bench`'s worst step when it measured this exact generated code, else the estimate."""
from __future__ import annotations

import json
import shutil

import pytest

from host_tools.api import BENCH_STORE, _code_sha256
from host_tools.cli import main
from host_tools.pil import build
from lnoc_codegen.budget import STEP_SHARE_MAX, estimate_cycles, step_budget
from lnoc_codegen.compose import compose
from lnoc_codegen.examples import load

FIX = "raise h, simplify the model (the costliest block first), or pass --allow-overrun"
needs_avr = pytest.mark.skipif(shutil.which("avr-gcc") is None, reason="needs avr-gcc")


@pytest.fixture(autouse=True)
def _own_default_build(tmp_path, monkeypatch):
    """No measurement from the repository's build/ (where `lnoc bench` writes by default)."""
    monkeypatch.setattr(build, "DEFAULT_BUILD", tmp_path / "default-build")


@pytest.fixture(scope="module")
def dirs(tmp_path_factory):
    """One build directory per model for the module: the second build of a model is make's no-op."""
    root = tmp_path_factory.mktemp("fw")
    return lambda name: root / name


def _build(capsys, name, bdir, *extra):
    rc = main(["build", name, "--build-dir", str(bdir), *extra])
    out = capsys.readouterr()
    return rc, out.out, out.err


# --- the decision on constructed numbers ------------------------------------------------------

def test_decision_boundary():
    assert STEP_SHARE_MAX == 0.95
    at = step_budget(15_200, 16_000)  # exactly 95 % of h = 1 ms: fits
    assert at == {"share": 0.95, "share_max": 0.95, "limit_cycles": 15_200, "fits": True}
    assert not step_budget(15_201, 16_000)["fits"]
    assert step_budget(0, 16_000)["fits"] and step_budget(1, 16_000)["share"] == pytest.approx(1 / 16_000)
    assert step_budget(45_000, 80_000)["fits"]  # the same step at h = 5 ms
    assert not step_budget(10, 0)["fits"]  # no period at all
    assert step_budget(9_000, 10_000, share_max=0.9)["fits"] and not step_budget(9_001, 10_000, 0.9)["fits"]


@pytest.mark.parametrize("name, fits", [("dc_motor", True), ("dc_motor_thesis", True), ("example1", True),
                                        ("example2", True),
                                        ("vanderpol", True), ("dc_motor_pid", True),
                                        ("vessel", False), ("dc_motor_nn", False), ("linear", True)])
def test_shipped_examples_against_the_period(name, fits):
    est = estimate_cycles(compose(load(name)))
    assert est["period_cycles"] == 16_000
    assert step_budget(est["step"], est["period_cycles"])["fits"] is fits


# --- lnoc build ---------------------------------------------------------------------------------

def test_vessel_is_refused_before_building(capsys, dirs):
    bdir = dirs("vessel")
    rc, out, err = _build(capsys, "vessel", bdir)
    assert rc == 2 and out == ""
    line = err.strip()
    assert "\n" not in line and line.startswith("lnoc build: error: vessel: ")
    # ~39,000 cycles estimated (lnoc bench: ~37,900 mean, ~38,500 worst), 16,000 cycles, ~245 %
    est = int(line.split("the step needs ")[1].split(" cycles")[0].replace(",", ""))
    assert est == pytest.approx(39_000, rel=0.1)
    assert "(estimated" in line and "16,000 cycles" in line and "h = 1 ms" in line
    assert f"{est / 16_000:.0%}" in line and "above the 95%" in line
    law = int(line.split("the costliest block is law with ")[1].split(" cycles")[0].replace(",", ""))
    assert law == pytest.approx(19_300, rel=0.1)   # lnoc bench: the law ~17,600 (its sin/cos shared)
    assert line.endswith(FIX)
    assert not (bdir / "lnoc_fw.elf").exists() and not (bdir / "fw").exists()  # avr-gcc never ran


@needs_avr
def test_vessel_with_the_flag_passes_the_cycle_check_and_stops_at_its_io(capsys, dirs):
    """--allow-overrun lifts the cycle check only: vessel (8 controller inputs, 2 outputs) has no
    I/O map, and the default rig serves one input and one output, so the build stops there, before
    avr-gcc, naming the field (dc_motor_nn below is the model that builds with the flag)."""
    bdir = dirs("vessel")
    rc, out, err = _build(capsys, "vessel", bdir, "--allow-overrun")
    assert FIX not in err  # the cycles do not stop it
    assert rc == 2 and "lnoc build: error: io: vessel has controller inputs" in err and "io=IoMap(" in err
    assert not (bdir / "lnoc_fw.elf").exists()


@needs_avr
def test_dc_motor_nn_refused_then_built_with_the_flag(capsys, dirs):
    bdir = dirs("dc_motor_nn")
    rc, out, err = _build(capsys, "dc_motor_nn", bdir)
    assert rc == 2 and "dc_motor_nn: " in err and "the costliest block is network" in err and FIX in err
    rc, out, err = _build(capsys, "dc_motor_nn", bdir, "--allow-overrun", "--json")
    assert rc == 0, err
    warnings = [ln for ln in err.splitlines() if ln.startswith("lnoc build: warning: dc_motor_nn: ")]
    assert len(warnings) == 1 and "built anyway (--allow-overrun)" in warnings[0]
    b = json.loads(out)["budget"]
    assert b["source"] == "estimate" and b["allowed_overrun"] is True and b["fits"] is False
    # ~79,000 estimated (the expf branch of the sigmoid, the costlier); lnoc bench measures ~36,000 mean,
    # ~36,900 worst (every neuron takes the linear piece on this reference)
    assert b["cycles_estimate"] == pytest.approx(79_300, rel=0.1) and b["period_cycles"] == 16_000
    assert b["step_share"] == pytest.approx(b["cycles_estimate"] / 16_000, abs=1e-4)
    # the period's share is the step's and its I/O's (board_budget adds the I/O once the step is allowed)
    assert b["share"] == pytest.approx((b["cycles_estimate"] + b["io_cycles"]) / 16_000, abs=1e-4)
    assert b["costliest_block"]["name"] == "network"
    assert b["costliest_block"]["cycles"] == pytest.approx(67_600, rel=0.1)
    assert (bdir / "lnoc_fw.hex").exists()


@needs_avr
def test_dc_motor_builds_within_the_period(capsys, dirs):
    rc, out, err = _build(capsys, "dc_motor_thesis", dirs("dc_motor_thesis"), "--json")
    assert rc == 0, err
    assert "warning" not in err
    b = json.loads(out)["budget"]
    assert b["source"] == "estimate" and b["fits"] is True and b["allowed_overrun"] is False
    assert b["cycles_estimate"] == pytest.approx(5_900, rel=0.1)  # lnoc bench: ~5,720 mean, ~5,860 worst
    assert b["step_share"] == pytest.approx(0.37, abs=0.05) and b["period_cycles"] == 16_000
    # the I/O around it: the encoder read, the H-bridge write, a 50-byte frame (~3,700), the loop, the
    # interrupts (lnoc pil dc_motor: busy 11,399 at most, from the loop's first timestamp)
    assert b["io_cycles"] == pytest.approx(5_900, rel=0.1)
    assert b["total_cycles"] == b["step_cycles"] + b["io_cycles"] and b["share"] == pytest.approx(0.74, abs=0.05)
    assert b["step_bound_cycles"] > b["step_cycles"]
    assert b["worst_case_cycles"] == b["step_bound_cycles"] + b["worst_case_io_cycles"] >= b["total_cycles"]
    assert b["costliest_block"]["name"] == "aux"
    rc, out, err = _build(capsys, "dc_motor_thesis", dirs("dc_motor_thesis"))
    assert rc == 0 and "step " in out and "/ 16,000 cycles" in out and "estimated" in out


@needs_avr
def test_the_shipped_dc_motor_builds_and_its_frame_fits_every_20_ms(capsys, dirs):
    """Issue 25's dc_motor: ~12,600 cycles estimated for the worst step (lnoc bench: 12,021),
    the learning every 2nd step (a mean ~10,200 estimated, 9,381 measured), its 58-byte frame
    every 20 ms beside the mean step; every 10 ms it does not fit the line (the PIL dropped 109 of
    300 frames in 3 s), and lnoc build says so (mutation caught: the line's share from the worst
    step).  The period's budget: the firmware sends a frame in a period it fits into, so with the
    learning every 2nd step each goes beside a light step, and the busiest period is the full step
    with its I/O but no frame: 14,585 cycles, 91 % (lnoc pil dc_motor --seconds 3: busiest 14,217;
    counted with the frame, 19,033, it was refused: mutation caught).  With a frame every period
    (--telemetry-period-ms 1) no light step is there to take it, and lnoc build refuses it."""
    rc, out, err = _build(capsys, "dc_motor", dirs("dc_motor"), "--json")
    assert rc == 0, err
    warnings = [ln for ln in err.splitlines() if ln.startswith("lnoc build: warning")]
    assert len(warnings) == 2 and "the step and its I/O take 91%" in warnings[0] and "little room" in warnings[0]
    assert "the worst case, " in warnings[1] and "above the 16,000-cycle period" in warnings[1]
    assert "the firmware sends each beside a light step; the busiest period is the full step's" in err
    r = json.loads(out)
    b, t = r["budget"], r["telemetry"]
    assert b["source"] == "estimate" and b["fits"] is True
    assert b["cycles_estimate"] == pytest.approx(12_600, rel=0.1) and b["costliest_block"]["name"] == "learn"
    assert b["mean_share"] == pytest.approx(0.64, abs=0.05) and b["step_share"] == pytest.approx(0.79, abs=0.05)
    assert b["total_cycles"] == pytest.approx(14_217, rel=0.05) and b["io"]["parts"]["frame"] == 0
    assert t["period_ms"] == 20 and t["frame_bytes"] == 58 and t["bytes_beside_step"] >= 58
    rc, out, err = _build(capsys, "dc_motor", dirs("dc_motor"), "--telemetry-period-ms", "10")
    assert rc == 0 and "58-byte frame every 10 ms does not fit" in err, err
    rc, out, err = _build(capsys, "dc_motor", dirs("dc_motor"), "--telemetry-period-ms", "1")
    assert rc == 2 and "telemetry frame 4,2" in err, err


@needs_avr
@pytest.mark.parametrize("name", ["vanderpol", "dc_motor_pid"])
def test_other_fitting_examples_build(capsys, dirs, name):
    rc, out, err = _build(capsys, name, dirs(name))
    assert rc == 0, err
    warnings = [ln for ln in err.splitlines() if ln.startswith("lnoc build: warning")]
    if name == "dc_motor_pid":
        assert warnings == [], err
    if name == "vanderpol":
        # the estimated step (9,512) and its I/O (~5,300) take 92 % of the period (lnoc pil vanderpol: busy
        # 13,710 at most, 86 %), and its bound (16,110: 26 additions at 298 cycles) with the I/O is above it
        assert len(warnings) == 2 and "the step and its I/O take 9" in warnings[0] and "little room" in warnings[0]
        assert "the worst case, " in warnings[1] and "above the 16,000-cycle period" in warnings[1]
        # its 42-byte frame every 10 ms fits the line beside a step of 55 % of the period
        # (lnoc pil vanderpol --seconds 4: 0 of 399 frames dropped); one every 5 ms does not
        # (the UART is held during the step): the same PIL dropped 341 of 453, and lnoc build says so
        rc, out, err = _build(capsys, name, dirs(name), "--telemetry-period-ms", "5")
        assert rc == 0, err
        warnings = [ln for ln in err.splitlines() if ln.startswith("lnoc build: warning") and "frame every" in ln]
        assert len(warnings) == 1 and "42-byte frame every 5 ms does not fit" in warnings[0], err
        # the step's share of the period sets how much of the line is left beside it (9 ms at 55 %)
        assert int(warnings[0].split("--telemetry-period-ms ")[1].split(" ")[0]) in range(8, 12)


# --- a measurement by lnoc bench ----------------------------------------------------------------

def _store(bdir, name, max_cycles, blocks):
    """A bench_cycles.json as `lnoc bench` writes it, for the code generated in bdir/gen."""
    hdr = build.header.parse(bdir / "gen" / f"{name}.h")
    entry = {"example": name, "code_sha256": _code_sha256(bdir / "gen", name), "h_seconds": hdr.h_seconds,
             "period_cycles": 16_000, "steps": 50, "step": {"min": 1, "mean": max_cycles - 10, "max": max_cycles},
             "blocks": {b: {"mean": c, "max": c} for b, c in blocks.items()}}
    (bdir / BENCH_STORE).write_text(json.dumps({hdr.model_hash: entry}))


@needs_avr
def test_a_measurement_of_the_same_code_decides_at_the_boundary(capsys, dirs):
    # dc_motor_thesis: its step runs every block every period, so its busiest period holds the
    # telemetry frame (the shipped dc_motor's frame goes beside a light step: the costliest I/O
    # part of its busiest period is the actuators)
    bdir = dirs("dc_motor_thesis")
    rc, out, err = _build(capsys, "dc_motor_thesis", bdir, "--json")  # generates bdir/gen
    assert rc == 0, err
    io = json.loads(out)["budget"]["io_cycles"]   # here the same for any step: its interrupts fall outside the step
    _store(bdir, "dc_motor_thesis", 15_201, {"law": 9_000, "aux": 5_000})  # the step alone 1 cycle over 95 % of 16,000
    rc, out, err = _build(capsys, "dc_motor_thesis", bdir)
    assert rc == 2 and "15,201 cycles (the worst of 50 steps lnoc bench measured)" in err
    assert "the costliest block is law with 9,000 cycles" in err and "95%" in err and "its I/O" not in err
    _store(bdir, "dc_motor_thesis", 15_200 - io + 1, {"law": 5_000, "aux": 3_000})  # with its I/O 1 cycle over
    rc, out, err = _build(capsys, "dc_motor_thesis", bdir)
    assert rc == 2 and f"{15_200 - io + 1:,} cycles (the worst of 50 steps lnoc bench measured) and its I/O {io:,}" in err
    assert "15,201 cycles, but the period is 16,000 cycles" in err and "telemetry frame" in err
    _store(bdir, "dc_motor_thesis", 15_200 - io, {"law": 5_000, "aux": 3_000})  # exactly at it: builds, near the limit
    rc, out, err = _build(capsys, "dc_motor_thesis", bdir, "--json")
    assert rc == 0, err
    b = json.loads(out)["budget"]
    assert b["source"] == "measured" and b["cycles_max"] == 15_200 - io and b["share"] == 0.95
    assert b["total_cycles"] == 15_200 and b["io_cycles"] == io
    assert b["costliest_block"] == {"name": "law", "cycles": 5_000} and not b["allowed_overrun"]
    assert "the step and its I/O take 95% of the period" in err and "little room left" in err
    # other code (a stale digest): the measurement is not this code's, the estimate decides
    (bdir / BENCH_STORE).write_text((bdir / BENCH_STORE).read_text().replace('"code_sha256": "', '"code_sha256": "0'))
    rc, out, err = _build(capsys, "dc_motor_thesis", bdir, "--json")
    assert rc == 0 and json.loads(out)["budget"]["source"] == "estimate"
    (bdir / BENCH_STORE).unlink()


@needs_avr
@pytest.mark.skipif(shutil.which("simavr") is None and shutil.which("run_avr") is None, reason="needs simavr")
def test_bench_stores_what_build_uses(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(build, "DEFAULT_BUILD", tmp_path / "build")  # where bench builds and build looks
    assert main(["bench", "dc_motor_thesis", "--steps", "50", "--out", str(tmp_path / "bench.json"), "--json"]) == 0
    measured = json.loads(capsys.readouterr().out)["results"][0]
    assert (tmp_path / "build" / "firmware" / "dc_motor_thesis" / BENCH_STORE).exists()
    rc = main(["build", "dc_motor_thesis", "--json"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    b = json.loads(out.out)["budget"]
    assert b["source"] == "measured" and b["cycles_max"] == measured["step"]["max"]
    # the estimate of the same step is within a few per cent of the measured worst step
    assert b["cycles_max"] == pytest.approx(estimate_cycles(compose(load("dc_motor_thesis")))["step"], rel=0.05)
    assert b["costliest_block"]["name"] == "law"   # measured: law 1,769, aux 1,634 (lnoc bench dc_motor_thesis)


@needs_avr
def test_a_build_over_the_flash_budget_names_the_fix_that_works(capsys, tmp_path, monkeypatch):
    """The generated step is compiled -O2 (firmware/Makefile STEP_OPT).  With the flash budget
    set between vanderpol's -Os and -O2 images (-O2 is ~90 B larger there; for dc_motor it is
    8 B smaller), the -O2 build is refused naming `STEP_OPT=-Os lnoc build`, and that build
    fits (mutation caught: a hint that does not reach make, so both images are the same size)."""
    monkeypatch.delenv("STEP_OPT", raising=False)
    monkeypatch.setenv("STEP_OPT", "-Os")
    rc, out, err = _build(capsys, "vanderpol", tmp_path / "os", "--json")
    assert rc == 0, err
    small = json.loads(out)["flash_bytes"]
    monkeypatch.delenv("STEP_OPT")
    rc, out, err = _build(capsys, "vanderpol", tmp_path / "o2", "--json")
    assert rc == 0, err
    large = json.loads(out)["flash_bytes"]
    assert small < large, (small, large)
    monkeypatch.setattr(build, "FLASH_BUDGET", small)
    rc, out, err = _build(capsys, "vanderpol", tmp_path / "o2b")
    assert rc != 0 and f"flash {large} B > {small} B" in err and "STEP_OPT=-Os lnoc build" in err, err
    monkeypatch.setenv("STEP_OPT", "-Os")
    rc, out, err = _build(capsys, "vanderpol", tmp_path / "osb", "--json")
    assert rc == 0 and json.loads(out)["flash_bytes"] == small, err


@pytest.mark.parametrize("value", ["-Ozz", "", "-O2 -fno-inline", "-Os; rm -rf /"])
def test_a_hostile_step_opt_is_one_line_naming_the_fix(capsys, tmp_path, monkeypatch, value):
    """STEP_OPT reaches make from the environment; anything but an optimisation level is refused
    before make runs, in one line naming STEP_OPT and the levels (mutation caught: no check, and
    the compiler's error, or a shell's, is what the user sees)."""
    monkeypatch.setenv("STEP_OPT", value)
    rc, out, err = _build(capsys, "vanderpol", tmp_path / "b")
    assert rc == 2 and not (tmp_path / "b" / "fw").exists()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "STEP_OPT" in lines[0] and "-O2, -Os" in lines[0], err
