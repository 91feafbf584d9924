"""`lnoc soak` and host_tools.sil.cloop.soak: windows, degradation, bad options."""
from __future__ import annotations

import json
import math
import types

import numpy as np
import pytest

from host_tools.cli import main
from host_tools.sil import cloop
from host_tools.sil.cloop import Windows, declared_bounds, estimate_names, format_soak, judge, soak, trajectory_windows
from host_tools.sil.run import run_closed_loop

RUNAWAY = '''"""example1 with a 100 t^6 term in y_d: |x| passes 1e6 near t = 2.5 s (in float)."""
import sympy as sp

from lnoc_codegen.examples import example1
from lnoc_codegen.model import t

SCENARIO = example1.SCENARIO


def build(seed: int = 0, **overrides):
    ref = sp.Rational(1, 2) * sp.cos(t / 2) + sp.Rational(7, 2) + 100 * t**6
    return example1.build(seed, name="runaway", reference=ref, **overrides)
'''


def cli(capsys, *argv):
    rc = main(["soak", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def example1_soak(gen_cache):
    """0.02 h of example1 in float with 12 s windows, and the Python loop over the same 72 s."""
    model, gen = gen_cache("example1")
    r = soak(model, 0.02, 12.0, gen=gen)
    py = run_closed_loop(model, 72.0, controller="float", gen=gen)
    return model, gen, r, py


def test_soak_windows_match_the_python_loop(example1_soak):
    model, gen, r, py = example1_soak
    ref = trajectory_windows(py, 12_000, estimate_names(gen.program))
    assert r["steps"] == r["steps_run"] == 72_000 and r["controller_real"] == "float"
    assert [w["window"] for w in r["windows"]] == [1, 2, 3, 4, 5, 6]
    for k, w in enumerate(r["windows"]):
        assert w["t_start"] == pytest.approx(12.0 * k) and w["steps"] == 12_000
        assert w["mean_abs_error"] == pytest.approx(ref.mean_abs_error[k], rel=1e-12)
        assert w["max_abs_error"] == pytest.approx(ref.max_abs_error[k], rel=1e-12)
        assert w["saturated_fraction"] == ref.saturated_fraction[k]
        for j, name in enumerate(ref.estimate_names):
            est = w["estimates"][name]
            assert (est["end"], est["min"], est["max"]) == pytest.approx(
                (ref.estimate_end[k, j], ref.estimate_min[k, j], ref.estimate_max[k, j]), rel=1e-12)
    # the first minute: windows ending by min(60 s, half the run) = 36 s
    assert r["baseline_seconds"] == pytest.approx(36.0)
    assert r["baseline_mean_abs_error"] == pytest.approx(np.mean(np.abs(py.error[:36_000])), rel=1e-9)
    assert r["ok"] and r["first_degraded"] is None and r["diverged_at"] is None
    # example1 declares a box on both estimates (aux.robust.box): the soak judges them against it
    assert set(r["bounds"]) == {"W1_0_0", "W2_0_0"} and "aux.robust.box" in r["bounds_note"]
    text = format_soak(r)
    assert "OK: no window degrades" in text and "W2_0_0 [min, max]" in text


def test_soak_cli_json_is_the_api_result(example1_soak, capsys, tmp_path, monkeypatch):
    _, _, r, _ = example1_soak
    monkeypatch.chdir(tmp_path)
    rc, out, err = cli(capsys, "example1", "--hours", "0.02", "--window-s", "12", "--json")
    assert rc == 0, err
    got = json.loads(out)
    assert [w["mean_abs_error"] for w in got["windows"]] == [w["mean_abs_error"] for w in r["windows"]]
    assert got["windows"][-1]["estimates"] == r["windows"][-1]["estimates"]
    assert got["ok"] is True and got["controller_real"] == "float"


def test_a_diverging_model_is_degraded_at_its_window(capsys, tmp_path, monkeypatch):
    (tmp_path / "runaway.py").write_text(RUNAWAY)
    monkeypatch.chdir(tmp_path)
    rc, out, err = cli(capsys, "runaway.py", "--hours", "0.001", "--window-s", "0.5", "--json")
    assert rc == 1, err
    r = json.loads(out)
    assert not r["ok"] and r["windows_expected"] == 8
    stopped = r["diverged_at"]
    assert 1.5 < stopped < 3.0   # where it passes 1e6 moves with the float rounding (2.55 s measured)
    last = r["windows"][-1]
    k = int(stopped // 0.5) + 1            # the 0.5 s window in which it stopped is the last
    assert len(r["windows"]) == k and last["t_start"] <= stopped < last["t_end"]
    assert last["degraded"] and any(x.startswith("diverged at t = ") for x in last["reasons"])
    assert r["degraded"][-1]["window"] == k
    rc, out, _ = cli(capsys, "runaway.py", "--hours", "0.001", "--window-s", "0.5")
    assert rc == 1
    assert "DEGRADED: first at window" in out and f"stopped (non-finite or |x| > 1e6) at t = {stopped:.3f} s" in out


def test_a_window_above_1_5x_the_first_minute_degrades():
    names = ["W1_0_0", "W2_0_0"]
    n = 6
    est = np.tile([[1.0, 10.0]], (n, 1))
    win = Windows(1e-3, 30_000, np.full(n, 30_000), np.array([0.2, 0.1, 0.16, 0.2, 0.05, np.nan]),
                  np.ones(n), np.zeros(n), names, est, est - 1, est + 1, samples=180_000 - 10_000,
                  diverged_at=170.0)
    v = judge(win, {}, run_seconds=180.0)
    assert v["baseline_mean_abs_error"] == pytest.approx(0.15) and v["threshold"] == pytest.approx(0.225)
    assert [d["window"] for d in v["degraded"]] == [6]  # 0.2 < 0.225; the last one stopped
    v = judge(win, {}, run_seconds=180.0, ratio=1.0)
    assert [d["window"] for d in v["degraded"]] == [3, 4, 6]  # windows of the first minute are not judged
    v = judge(win, {"W2_0_0": (0.0, 10.5)}, run_seconds=180.0)
    assert [d["window"] for d in v["degraded"]] == [1, 2, 3, 4, 5, 6]
    assert "W2_0_0 in [9, 11] leaves its bound [0, 10.5]" in v["degraded"][0]["reasons"][0]


def test_declared_bounds_from_aux_robust_box():
    def model(box):
        return types.SimpleNamespace(aux=types.SimpleNamespace(robust=types.SimpleNamespace(box=box)))

    names = ["W1_0_0", "W1_0_1", "W2_0_0", "net_wo_0", "net_wo_1"]
    got, note = declared_bounds(model({"W2_0_0": (10, 200), "net_wo": (-1, 1)}), names)
    assert note == "aux.robust.box"
    assert got == {"W2_0_0": (10.0, 200.0), "net_wo_0": (-1.0, 1.0), "net_wo_1": (-1.0, 1.0)}
    assert declared_bounds(model(5.0), names)[0]["W1_0_1"] == (-5.0, 5.0)
    assert declared_bounds(types.SimpleNamespace(aux=types.SimpleNamespace()), names) == (
        {}, "no bound declared (aux.robust.box): estimate ranges reported, not judged")
    got, note = declared_bounds(model("nonsense"), names)
    assert got == {} and "not understood" in note


def test_an_estimate_out_of_its_declared_bound_degrades(gen_cache, monkeypatch):
    model, gen = gen_cache("example1")
    monkeypatch.setattr(cloop, "declared_bounds", lambda m, names: ({"W2_0_0": (0.0, 9.0)}, "aux.robust.box"))
    r = soak(model, 0.005, 6.0, gen=gen)
    assert not r["ok"] and r["bounds"] == {"W2_0_0": [0.0, 9.0]}
    assert all("W2_0_0" in " ".join(d["reasons"]) for d in r["degraded"])
    assert r["windows"][0]["estimates"]["W2_0_0"]["max"] > 9.0


@pytest.mark.parametrize("argv, option", [
    (["--hours", "0"], "--hours"),
    (["--hours", "-1"], "--hours"),
    (["--hours", "nan"], "--hours"),
    (["--hours", "abc"], "--hours"),
    (["--hours", "2000"], "--hours"),
    ([], "--hours"),
    (["--hours", "0.01", "--window-s", "100"], "--window-s"),
    (["--hours", "0.01", "--window-s", "0"], "--window-s"),
    (["--hours", "0.01", "--window-s", "1e-6"], "--window-s"),
    (["--hours", "1", "--real", "half"], "--real"),
])
def test_bad_options_are_one_line_and_exit_2(argv, option, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = cli(capsys, "example1", *argv)
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"lnoc soak: error: {option}:"), err


def test_soak_api_rejects_bad_arguments(gen_cache):
    model, gen = gen_cache("example1")
    for hours in (0, -1.0, math.inf, math.nan, True):
        with pytest.raises(cloop.ModelError) as e:
            soak(model, hours, gen=gen)
        assert e.value.field == "--hours"
    with pytest.raises(cloop.ModelError) as e:
        soak(model, 0.001, 10.0, gen=gen)
    assert e.value.field == "--window-s"
