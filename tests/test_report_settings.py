"""Reports that follow the model (issue 24, item 4): lnoc log writes the frames' schema beside the CSV
(RUN.schema.json, its meta from the generated firmware: h, T and Q of J, u_max, roles, true values),
lnoc report takes T, Q, u_max, the tick period, units, roles and true values from it or from --model,
says so under `settings` in --json, and with neither uses placeholders and warns; the plot has no
panel without data and names the estimates' units and true values."""
import json
import math
import os
import pathlib
import subprocess
import sys

import pytest

from host_tools.pil import build, telemetry_files
from host_tools.report import load_run
from host_tools.report.plot import panels_of
from host_tools.scenario import scenario_of
from host_tools.sil.report import performance_params
from lnoc_codegen.loader import load
from lnoc_codegen.telemetry import Schema
from lnoc_codegen.telemetry.schema import encode_frame

ROOT = pathlib.Path(__file__).resolve().parents[1]
TANK = str(ROOT / "tests" / "plants" / "tank_setpoint.py")
FRAMES = 300


def lnoc(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "host_tools.cli", *args], capture_output=True, text=True,
                          timeout=180, cwd=ROOT, env=dict(os.environ, PYTHONUNBUFFERED="1"))


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """The tank's generated schema, 300 frames of it replayed through lnoc log into run.csv."""
    tmp = tmp_path_factory.mktemp("settings")
    model = load(TANK)
    gen = build.generate(model, tmp / "gen")
    schema, _, _ = telemetry_files.emit(gen, model.name, model)
    data = b"\x00"
    for k in range(FRAMES):
        raw = {f.name: 0 for f in schema.fields}
        raw.update(tick=5 * k, level=0.25 + 0.01 * math.sin(k / 20), level_d=0.25, u=3.0 + (k % 7),
                   W1_0_0=-0.05, W2_0_0=0.004, param_rev=int(k >= 150), param_req=int(k >= 150))
        data += encode_frame(schema, k, raw)
    (tmp / "run.bin").write_bytes(data)
    p = lnoc("log", "--replay", str(tmp / "run.bin"), "--schema", str(gen / f"{model.name}_telemetry.json"),
             "--out", str(tmp / "run.csv"), "--quiet")
    assert p.returncode == 0, p.stderr
    return model, schema, tmp / "run.csv"


def test_the_logger_writes_the_schema_beside_the_csv(logged):
    model, schema, csv = logged
    doc = json.loads(csv.with_name("run.schema.json").read_text())
    assert Schema.from_dict(doc).schema_id == schema.schema_id
    T, Q = performance_params(model)
    assert doc["meta"]["performance"] == {"T": T, "Q": Q} and doc["meta"]["u_max"] == 12.0
    assert doc["meta"]["true_values"] == dict(scenario_of(model).true_values) != {}


def test_report_takes_its_settings_from_the_logs_schema_or_the_model(logged):
    model, _, csv = logged
    T, Q = performance_params(model)
    for extra, source in (((), f"schema {csv.with_name('run.schema.json')}"), (("--model", TANK), f"--model {TANK}")):
        p = lnoc("report", str(csv), "--json", *extra)
        assert p.returncode == 0 and "warning" not in p.stderr, p.stderr
        r = json.loads(p.stdout)
        s = r["settings"]
        assert s["source"] == source and s["placeholders"] == [] and s["warnings"] == []
        assert (s["T"], s["Q"], s["u_max"], s["tick_period_s"]) == (T, Q, 12.0, 0.002)   # the tank's 2 ms
        assert s["units"]["level"] == "m" and s["units"]["u"] == "V" and s["roles"]["estimates"] == ["W1_0_0", "W2_0_0"]
        assert s["true_values"] == dict(scenario_of(model).true_values)
        m = r["runs"][0]["measures"]
        assert (m["T"], m["Q"], m["u_max"]) == (T, Q, 12.0)
        assert m["saturation_fraction"] == 0.0                 # |u| <= 9 V of 12 (against 7 V: 3 of 7 samples)
        assert [v["revision"] for v in m["revisions"]] == [0, 1]
    p = lnoc("report", str(csv), "--json", "--Q", "5", "--u-max", "8")   # an option overrides its source
    s = json.loads(p.stdout)["settings"]
    assert (s["T"], s["Q"], s["u_max"]) == (T, 5.0, 8.0)
    assert json.loads(p.stdout)["runs"][0]["measures"]["saturation_fraction"] == pytest.approx(2 / 7, abs=0.01)   # 8, 9 V


def test_without_model_or_schema_the_placeholders_are_named(logged, tmp_path):
    _, _, csv = logged
    bare = tmp_path / "bare.csv"
    bare.write_bytes(csv.read_bytes())
    p = lnoc("report", str(bare), "--json")
    assert p.returncode == 0
    s = json.loads(p.stdout)["settings"]
    assert s["source"] == "none" and s["placeholders"] == ["T", "Q", "u_max", "tick_period_s"]
    # the placeholders' 7 V calls 7, 8 and 9 V of the 12 V pump saturated
    assert json.loads(p.stdout)["runs"][0]["measures"]["saturation_fraction"] == pytest.approx(3 / 7, abs=0.01)
    assert "lnoc report: warning: neither --model nor a schema beside the log" in p.stderr and "give --model" in p.stderr
    (tmp_path / "bare.schema.json").write_text("{not json")
    p = lnoc("report", str(bare))
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "bare.schema.json" in p.stderr, p.stderr


def test_the_plot_has_no_empty_panel_and_names_units_and_true_values(logged, tmp_path):
    model, _, csv = logged
    run = load_run(csv)
    tv = dict(scenario_of(model).true_values)
    keys = [k for k, _ in panels_of([run], 0.1, 1000.0, tv)]
    assert keys == ["a", "b", "c", "e", "f"]                      # no rate estimate logged: no panel (d)
    titles = dict(panels_of([run], 0.1, 1000.0, tv, {"W1_0_0": "1/s", "W2_0_0": "m/(V s)"}))
    assert titles["c"] == "parameter estimates [1/s, m/(V s)]; dashed: true values"
    assert dict(panels_of([run], 0.1, 1000.0))["c"] == "parameter estimates [1]"
    p = lnoc("report", str(csv), "--plot", str(tmp_path / "run.png"))
    assert p.returncode == 0 and (tmp_path / "run.png").stat().st_size > 10_000, p.stderr
