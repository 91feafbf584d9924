"""The design procedure for the sampled loop (`lnoc check --design`, host_tools/sil/sampled_design.py)."""
from __future__ import annotations

import json
import pathlib

import pytest

from host_tools.cli import main
from host_tools.sil import sampled_design as sd
from lnoc_codegen.errors import ModelError

PLANTS = pathlib.Path(__file__).parent / "plants"   # not relative: xdist workers run elsewhere
PENDULUM = str(PLANTS / "pendulum.py")


def test_series_rounding():
    assert sd.round_up(0.00913) == 0.01 and sd.round_up(0.0011) == 0.0015 and sd.round_up(0.003) == 0.003
    assert sd.round_up(861.3, sd.C_SERIES) == 1000.0 and sd.round_up(150.0, sd.C_SERIES) == 200.0
    assert sd.round_down(0.0786) == 0.05 and sd.round_down(0.5) == 0.5 and sd.round_down(0.19) == 0.1


def test_horizon_rule_for_rho_2_at_1_khz():
    # (3.14) for rho = 2: s = (-1.25 +- 1.33j) / T; T_min = 4h/3 (docs/discretisation.md section 2)
    r = sd.horizon_rule(2, 1e-3)
    assert r["T_min"] == pytest.approx(4e-3 / 3, rel=1e-9)
    assert r["T_design"] == 0.01
    mu = max(abs(m) for m in r["mu"])
    assert mu * 1e-3 / r["T_design"] <= sd.POLE_STEP          # the rule holds at the design
    assert mu * 1e-3 / 0.0075 > sd.POLE_STEP                  # and the series' next value down breaks it
    assert max(sd.sampled_poles(2, 0.001, 1e-3)) == pytest.approx(1.354, abs=1e-3)   # the thesis's T = h
    assert max(sd.sampled_poles(2, 0.01, 1e-3)) < 0.9


def test_dc_motor_thesis_design_and_its_closed_loop():
    # mutation caught: REACH_MARGIN 3 -> 1 (C stays 100... rounds to 500) or LEARNING_RATIO 0.5 -> 2;
    # the thesis's setting (T = h, C = 100): C for the reference, then T between the sampling rule's
    # 10 ms and rule 1b's (the encoder's noise through C = 1000), the best-tracking of the series
    d = sd.design("dc_motor_thesis")
    assert d["sets"] == ["derivatives.1.C=1000", "law.T=0.015", "aux.K1=[0.01, 0.02]", "aux.K2=[0.005]"]
    a, b = d["closed_loop"]["model"], d["closed_loop"]["designed"]
    # the thesis setting 0.2128 rad (a relay), the designed loop about 0.042 rad on the reference motor
    assert a["mean_abs_error"] == pytest.approx(0.2128, rel=0.05)
    assert b["mean_abs_error"] == pytest.approx(0.04235, rel=0.15)
    assert b["final_window_max_abs_error"] < a["final_window_max_abs_error"] / 2
    assert all(m["max_ratio"] <= sd.LEARNING_RATIO for m in d["learning_margin_designed"])


def test_a_sampling_safe_model_is_left_alone(capsys):
    assert main(["check", "example1", "--design", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)["design"]
    assert d["sets"] == []
    assert d["closed_loop"]["model"] == d["closed_loop"]["designed"]


def test_design_refuses_a_model_without_an_lnoc_law(capsys):
    with pytest.raises(ModelError, match="--design"):
        sd.design("dc_motor_pid")
    assert main(["check", "dc_motor_pid", "--design"]) == 2
    assert "--design" in capsys.readouterr().err


def test_a_users_model_file_goes_through_the_design(tmp_path):
    # tests/plants/pendulum.py (the user's own plant and I/O map) is sampling-safe as written;
    # the same model with T = h gets a T between the horizon rule's 10 ms and rule 1b's (its
    # 1040-count encoder through C = 100), 50 ms the best-tracking (mutation caught: the rule
    # applied only to shipped names)
    d = sd.design(PENDULUM)
    assert d["sets"] == [] and d["closed_loop"]["model"] == d["closed_loop"]["designed"]
    d = sd.design(PENDULUM, sets=["law.T=0.001"])
    assert d["sets"][0] == "law.T=0.05"
    assert d["closed_loop"]["designed"]["mean_abs_error"] < d["closed_loop"]["model"]["mean_abs_error"]


@pytest.mark.parametrize("ref", ["linear", "dc_motor_nn", *(str(PLANTS / f"{n}.py") for n in (
    "pendulum", "positioner", "servo_pot", "tank", "tank_setpoint"))])
def test_every_family_goes_through_the_design(ref, capsys):
    """Issue 25: state feedback with a vector reference (linear: was a TypeError, `Cannot
    represent derivative of <class 'list'>`), the model-free family (dc_motor_nn), a Setpoint
    (tank_setpoint) and every user file under tests/plants: `lnoc check --design` exits 0 with
    the T rule's row and a closed loop for each."""
    assert main(["check", ref, "--design", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)["design"]
    assert any(r["field"] == "law.T" for r in d["rules"])
    assert set(d["closed_loop"]) == {"model", "designed"}
