"""Any plant on the chip: three model files outside the package (tests/plants/, copied into a
temporary directory) -- a pendulum on a motor (encoder, H-bridge), a tank with a pump (ADC level
sensor, unipolar PWM) and a potentiometer servo (ADC, H-bridge on D5) -- build and run in PIL
against their own sympy plants through their I/O maps, log over a pty with pyserial and report,
with no plant-specific code anywhere on the way.  Bars: PIL-vs-SIL mean |e| within 20 %, 0
overruns, every frame, no fault."""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

from lnoc_codegen.errors import ModelError

PLANTS = pathlib.Path(__file__).resolve().parent / "plants"
# model file -> (output name, its unit, the peripherals the harness must couple)
CASES = {
    "pendulum": ("theta", "rad", "encoder"),
    "tank": ("level", "m", "ADC"),
    "servo_pot": ("theta", "rad", "ADC"),
}
SECONDS = 8.0
RATIO_BAR = 0.20


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    wd = tmp_path_factory.mktemp("plants")
    for name in CASES:
        shutil.copy(PLANTS / f"{name}.py", wd / f"{name}.py")
    return wd


@pytest.fixture(scope="module")
def pil_results(workdir):
    from host_tools import api

    out = {}
    for name in CASES:
        out[name] = api.pil(str(workdir / f"{name}.py"), seconds=SECONDS)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_pil_against_its_own_plant_matches_the_sil(name, pil_results):
    r = pil_results[name]
    y, unit, periph = CASES[name]
    assert r["plant"] == "symbolic"                       # the model's own plant, not the reference motor
    assert periph in r["io"]
    assert r["overruns"] == 0 and r["frames_dropped"] == 0
    assert r["frames"] >= SECONDS * 100 - 2
    assert not any(f.startswith("fault") or f == "encoder_error" for f in r["flags_final"]), r["flags_final"]
    ratio = r["pil_vs_sil"]["mean_abs_error_ratio"]
    assert abs(ratio - 1.0) <= RATIO_BAR, (name, ratio, r["pil_vs_sil"])
    c = r["cycles_per_step"]
    assert 1000 < c["min"] <= c["mean"] <= c["max"] < 16_000 * 0.9
    assert r["flash_bytes"] < 32_256 and r["static_ram_bytes"] + r["stack_bytes"] < 2048


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_logged_over_a_pty_and_reported_by_the_models_own_names(name, workdir):
    from host_tools.pil.demo import logged_pil

    y, unit, _ = CASES[name]
    lp = logged_pil(str(workdir / f"{name}.py"), 2.0, workdir / "logs", name=f"log_{name}", plot=True)
    assert lp.csv_matches_harness and lp.log.frames == lp.harness_frames >= 190
    header = lp.csv.read_text().splitlines()[0]
    assert f"{y} [{unit}]" in header and f"{y}_d [{unit}]" in header
    m = lp.report["runs"][0]["measures"]
    assert m["signals"]["y"] == y and m["signals"]["y_d"] == f"{y}_d" and m["signals"]["y_unit"] == unit
    assert m["signals"]["u"] == "u" and m["samples"] == lp.log.frames
    # the report's e is y_d minus the sensor's y: within one sensor step or so of the PIL's true error
    pil_e = lp.run.frames.y_d - lp.run.y_true_at_ticks(lp.run.frames.tick)
    assert abs(m["mean_abs_error"] - float(np.mean(np.abs(pil_e)))) <= 0.25 * float(np.mean(np.abs(pil_e))) + 0.01
    assert lp.png.stat().st_size > 10_000


def test_make_takes_gen_dir_relative_to_the_caller(tmp_path):
    from host_tools.pil.build import FIRMWARE_DIR
    from lnoc_codegen.api import generate
    from lnoc_codegen.loader import load
    import sys

    generate(load("dc_motor"), tmp_path / "gen")
    # as from a shell in tmp_path: `make -C .../firmware GEN_DIR=gen` (the shell sets $PWD, which
    # make -C keeps while it changes directory)
    env = dict(os.environ, PWD=str(tmp_path))
    p = subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "GEN_DIR=gen", "MODEL=dc_motor", "BUILD=out",
                        f"PYTHON={sys.executable}"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    assert (tmp_path / "out" / "lnoc_fw.hex").read_text().startswith(":")
    io = json.loads((tmp_path / "gen" / "lnoc_io.json").read_text())     # made by make: the model's own map
    assert io["io"]["inputs"]["theta"]["cpr"] == 1040 and io["io"]["outputs"]["u"]["pwm"] == "D6"


def test_a_plant_the_pil_cannot_simulate_is_refused_before_the_run(tmp_path):
    from host_tools.pil.build import harness_plant
    from lnoc_codegen.loader import load

    (tmp_path / "py_plant.py").write_text((PLANTS / "tank.py").read_text() + "\n\nSCENARIO = dict(SCENARIO, plant=lambda: None)\n")
    with pytest.raises(ModelError, match=r"scenario\.plant: .* Python plant factory, which the PIL cannot run"):
        harness_plant(load(str(tmp_path / "py_plant.py")))


def test_a_model_with_several_inputs_and_no_map_is_refused_by_build(tmp_path, capsys, monkeypatch):
    from host_tools.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["build", "example1"]) == 2
    err = capsys.readouterr().err
    assert "io: example1 has controller inputs ['y', 'dy1', 'x2']" in err and "io=IoMap(" in err
    assert not (tmp_path / "build" / "firmware" / "example1" / "lnoc_fw.elf").exists()


@pytest.mark.slow
def test_demo_follows_the_model_and_its_seconds(workdir, capsys):
    import argparse

    from host_tools.pil.demo import demo_stage
    from lnoc_codegen.loader import load

    args = argparse.Namespace(model=load(str(workdir / "tank.py")), seconds=1.5, out=workdir / "demo",
                              telemetry_period_ms=10)
    files = demo_stage(args)
    out = capsys.readouterr().out
    assert "firmware: tank" in out and "against its own sympy plant" in out and "PIL: 1.5 s" in out
    assert "reference" not in out.split("=== PIL")[1].split("\n")[0]
    s = json.loads(files["PIL summary (JSON)"].read_text())
    assert s["example"] == "tank" and s["plant"] == "symbolic" and abs(s["seconds"] - 1.5) < 1e-9
