"""A user's own model files, outside the package, through every command (issue 8).

The files are written into a temporary directory by the test (tests/user_models.py
holds their text), as a user's project would hold them; nothing is registered with
the package.  Each family: generate, flops, check, sil --json, replay on host float
and in simavr, build and bench.
"""
import csv
import json
import sys

import numpy as np
import pytest

import user_models
from host_tools.cli import main


@pytest.fixture(scope="module", params=["motor", "servo", "network"])
def user_model(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(f"user_{request.param}")
    return request.param, user_models.write(d, request.param)


def run_json(capsys, *argv):
    code = main([*map(str, argv), "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


def test_generate_names_the_file_and_how_to_regenerate(user_model, tmp_path, capsys, monkeypatch):
    which, path = user_model
    monkeypatch.chdir(tmp_path)
    code, r = run_json(capsys, "generate", path, "--out", "gen")
    assert code == 0
    header = (tmp_path / r["files"][0]).read_text()
    head = "\n".join(header.splitlines()[:5])
    assert str(path) in head and path.name in head
    assert f"lnoc generate {path} --out gen" in head
    assert (tmp_path / "gen" / f"{r['model']}.interface.json").exists()
    # the model file's directory is not left on sys.path
    assert str(path.parent) not in sys.path


def test_flops_and_check(user_model, capsys):
    _, path = user_model
    code, counts = run_json(capsys, "flops", path)
    assert code == 0 and counts["total"] > 10
    code, rep = run_json(capsys, "check", path)
    assert code == 0 and rep["ok"]
    assert "error dynamics (3.14)" in rep["poles"]


# closed-loop bars of the three models, 4-6 s: errors of the float build, in the model's own units
BARS = {"motor": 0.02, "servo": 0.002, "network": 0.25}


def test_sil_json(user_model, capsys):
    which, path = user_model
    code, r = run_json(capsys, "sil", path, "--no-variants")
    assert code == 0, r["equivalence"]["verdict"]
    assert r["equivalence"]["c_double_vs_ref_double_max_rel"] <= 1e-9
    assert r["tracking"]["final_window_max_abs_error"] <= BARS[which], r["tracking"]
    assert r["seconds"] == {"motor": 4.0, "servo": 6.0, "network": 4.0}[which]  # from the file's SCENARIO


def test_servo_learns_its_two_parameters_within_10_percent_in_20_s(capsys, tmp_path):
    path = user_models.write(tmp_path, "servo")
    code, r = run_json(capsys, "sil", path, "--no-variants", "--seconds", "20")
    assert code == 0
    for name, true in r["true_values"].items():
        assert abs(r["estimates"][name] - true) <= 0.1 * abs(true), (name, r["estimates"][name], true)


def test_replay_host_and_avr_sim_agree(user_model, tmp_path, capsys):
    _, path = user_model
    from host_tools.sil.run import run_closed_loop
    from lnoc_codegen.loader import load

    model = load(path)
    traj = run_closed_loop(model, seconds=0.05, controller="float")
    names = list(traj.inputs[0])
    inp = tmp_path / "in.csv"
    with inp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", *names])
        for k, row in enumerate(traj.inputs):
            w.writerow([k * model.h, *(float(np.float32(row[n])) for n in names)])
    tables = {}
    for target in ("host-float", "avr-sim"):
        out = tmp_path / f"{target}.csv"
        assert main(["replay", str(path), "--inputs", str(inp), "--out", str(out), "--target", target]) == 0
        with out.open() as f:
            tables[target] = list(csv.DictReader(f))
    host, avr = tables["host-float"], tables["avr-sim"]
    assert len(host) == len(avr) == len(traj.inputs) == 50
    for col in host[0]:
        a = np.array([float(r[col]) for r in host])
        b = np.array([float(r[col]) for r in avr])
        peak = max(np.max(np.abs(a)), 1e-12)
        assert np.max(np.abs(a - b)) / peak <= 1e-5, col


def test_build_and_bench(user_model, tmp_path, capsys, monkeypatch):
    which, path = user_model
    monkeypatch.chdir(tmp_path)
    # the network's step (~37,000 cycles) does not fit 1 ms; nor does the motor's (~12,400 at worst) with
    # its I/O (~6,100: the frame, the encoder, the H-bridge; lnoc pil my_motor.py: 3 overruns in 2 s):
    # lnoc build refuses both without the flag
    extra = ["--allow-overrun"] if which in ("network", "motor") else []
    code, r = run_json(capsys, "build", path, *extra)
    assert code == 0 and r["fits"]
    assert r["budget"]["fits"] == (which == "servo") and r["budget"]["allowed_overrun"] == (which != "servo")
    assert 1000 < r["flash_bytes"] <= r["flash_budget"]
    assert (tmp_path / "build" / "firmware").is_dir()
    code, b = run_json(capsys, "bench", path, "--steps", "50", "--out", tmp_path / "bench.json")
    (res,) = b["results"]
    assert code == (3 if res["step"]["max"] > res["period_cycles"] else 0)   # the network's step overran
    assert (code == 3) == (which == "network")
    assert res["steps"] == 50 and 500 < res["step"]["mean"] < 200_000
