"""Chapter 2 (issue 5): state-feedback LNOC, vessel (2.40)/(2.41) and the linear case (2.12)/(2.13)."""
import dataclasses
import json
from pathlib import Path

import pytest

from host_tools.sil.equivalence import equivalence
from host_tools.sil.report import closed_loop_summary
from host_tools.sil.run import run_closed_loop
from host_tools.cli import main
from host_tools.scenario import scenario_of
from lnoc_codegen.compose import compose
from lnoc_codegen.errors import ModelError
from lnoc_codegen.examples import load, vessel
from lnoc_codegen.model import LnocLaw


def test_vessel_tracks_the_circle_and_learns_every_weight(gen_cache):
    model, gen = gen_cache("vessel")
    _, _, s = closed_loop_summary(model, 100.0, gen=gen)
    assert s["tracking"]["final_window_seconds"] == 20.0
    assert s["tracking"]["final_window_max_abs_error"] <= 0.01
    for name, true in scenario_of(model).true_values.items():
        assert abs(s["estimates"][name] - true) <= 0.05 * abs(true), (name, s["estimates"][name], true)


def test_vessel_noisy_true_output_error(gen_cache):
    model, gen = gen_cache("vessel_noisy")
    _, traj, s = closed_loop_summary(model, 100.0, gen=gen)
    assert s["tracking"]["final_window_max_abs_error"] <= 0.05
    # the error is of the true (noise-free) output: the noise (std 0.01) is in the inputs only
    assert traj.inputs[-1]["y_0"] != pytest.approx(traj.y[-1, 0], abs=1e-9)


@pytest.mark.parametrize("h,seconds", [(1e-3, 20.0), (1e-4, 8.0)])
def test_vessel_explicit_euler_fails_with_the_thesis_gains(h, seconds, gen_cache):
    """At 1 ms the loop blows up; at 0.1 ms it blows up or stays saturated, off the circle by metres."""
    model, gen = gen_cache("vessel", scheme="euler", h=h)
    _, _, s = closed_loop_summary(model, seconds, gen=gen)
    err = s["tracking"]["final_window_max_abs_error"]
    assert not err <= 1.0, err  # inf, nan or > 1 m
    if h == 1e-3:
        assert s["tracking"]["diverged_at"] < seconds


def test_linear_case_tracks(gen_cache):
    model, gen = gen_cache("linear")
    _, _, s = closed_loop_summary(model, 40.0, gen=gen)
    assert s["tracking"]["final_window_max_abs_error"] <= 0.05
    assert abs(s["estimates"]["Wg_1_0"] - 1.0) <= 0.1  # the input gain B[1] is learnt


@pytest.mark.parametrize("name", ["vessel", "vessel_noisy", "linear"])
def test_open_loop_equivalence(name, gen_cache):
    model, gen = gen_cache(name)
    traj = run_closed_loop(model, 10.0, gen=gen)
    eq = equivalence(model, gen, traj.inputs)
    assert eq["c_double_vs_ref_double_max_rel"] <= 1e-9, eq
    assert eq["c_float_vs_ref_double_max_rel"] <= 1e-3, eq


def test_replay_sensitivity_explains_an_ill_conditioned_seed(gen_cache):
    """linear, seed 3: the recorded sequence amplifies a 1e-7 input perturbation
    beyond 1e-3 even in double, so no float build could match it step by step;
    the harness reports that instead of blaming the float code."""
    model, gen = gen_cache("linear", 3)
    traj = run_closed_loop(model, 10.0, gen=gen)
    eq = equivalence(model, gen, traj.inputs)
    # even C double vs Python double (1e-16 apart per operation) drift to ~1e-9 here
    assert eq["c_double_vs_ref_double_max_rel"] <= 1e-6
    assert eq["replay_sensitivity_1e-7"] > 1e-2
    assert eq["c_float_vs_ref_double_max_rel"] > 1e-3


def test_every_step_within_float_accuracy_when_the_trajectory_drifts(gen_cache):
    """linear, 20 s: the free-running float state drifts through the adaptive loop to ~1.2e-3
    of Wg_1_0's peak, but stepped from the reference's state each step the float build is
    within 1e-5 (measured 1.5e-6), and the drift is inside the float-rounding conditioning
    (the double build with its state rounded once a step): the verdict passes."""
    model, gen = gen_cache("linear")
    traj = run_closed_loop(model, 20.0, gen=gen)
    eq = equivalence(model, gen, traj.inputs)
    assert eq["ok"], eq["verdict"]
    assert 0 < eq["c_float_every_step_max_rel"] <= 1e-5, eq
    assert eq["c_double_vs_ref_double_max_rel"] <= 1e-9
    if eq["c_float_vs_ref_double_max_rel"] > 1e-3:
        assert eq["c_float_vs_ref_double_max_rel"] <= eq["replay_float_rounding_conditioning"], eq


def test_an_ill_conditioned_replay_does_not_excuse_a_wrong_float_step(tmp_path, gen_cache):
    """linear, seed 3: its replay amplifies a 1e-7 input perturbation to ~1 of a signal's peak,
    so the free-running trajectories say nothing about a float build's accuracy; the
    every-step comparison still does: the shipped build is within 1e-5 every step and passes,
    one whose ref0 output is 0.2 % off (ref0 feeds nothing back) is refused by it."""
    from host_tools.sil.build import generate
    from lnoc_codegen.examples import load

    model = load("linear", seed=3)
    gen = generate(model, tmp_path)
    text = gen.c_file.read_text()
    line = "\n    out->ref0 = ref0;\n"  # the normal step's (the refused path's is indented twice)
    assert text.count(line) == 1
    wrong = text.replace(line, "\n    out->ref0 = ref0 * (LNOC_REAL)(sizeof(LNOC_REAL) == 4 ? 1.002 : 1.0);\n")
    gen.c_file.write_text(wrong)
    gen.texts[gen.c_file.name] = wrong   # what the host builds compile (sil.build.source_dir)
    traj = run_closed_loop(model, 10.0, gen=gen)
    _, good = gen_cache("linear", 3)
    eq_good = equivalence(model, good, traj.inputs)
    assert eq_good["ok"] and eq_good["c_float_every_step_max_rel"] <= 1e-5, eq_good
    assert eq_good["replay_sensitivity_1e-7"] > 0.1
    eq = equivalence(model, gen, traj.inputs)
    assert eq["c_double_vs_ref_double_max_rel"] <= 1e-6
    assert 1.5e-3 < eq["c_float_every_step_max_rel"] < 2.5e-3, eq
    assert eq["c_float_every_step_worst_signal"] == "ref0"
    assert not eq["ok"] and "within one step" in eq["verdict"]


def test_flops_at_or_below_the_thesis_bound(capsys):
    assert main(["flops", "vessel", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    cmp = out["thesis_comparison"]
    assert cmp["thesis"]["total"] == 2194
    assert out["total"] <= 2194
    assert cmp["lnoc_total_with_thesis_sin_cos"] <= 2194
    assert cmp["lnoc"]["aux"] <= 1454 and cmp["lnoc"]["law"] <= 742


def test_singular_decoupling_matrix_without_nu_is_rejected():
    aux = dataclasses.replace(vessel.aux(0), Wg_0=[[0.0, 0.0] for _ in range(6)])
    with pytest.raises(ModelError) as err:
        compose(load("vessel", law=LnocLaw(T=0.2, Q=1, R=0, nu=0), aux=aux))
    assert err.value.field == "law.nu" and "Remark 7" in str(err.value)


def test_nu_zero_is_fine_where_invertible():
    assert compose(load("vessel", law=LnocLaw(T=0.2, Q=1, R=0, nu=0)))


@pytest.mark.parametrize("field,change", [
    ("aux.Kf", {"Kf": [5000.0] * 5}),
    ("aux.Kx[0]", {"Kx": [0.0] * 6}),
    ("aux.Wf_0", {"Wf_0": [[0.0] * 7] * 6}),
    ("aux.scheme", {"scheme": "rk4"}),
])
def test_bad_auxiliary_system_input(field, change):
    with pytest.raises(ModelError) as err:
        compose(load("vessel", aux=dataclasses.replace(vessel.aux(0), **change)))
    assert err.value.field == field


def test_learning_margin_says_which_scheme(capsys):
    assert main(["sil", "vessel", "--seconds", "5", "--no-variants", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    worst = max(m["max_ratio"] for m in r["learning_margin"])
    assert worst > 1.0  # h K ||phi||^2 beyond the damping: explicit Euler cannot hold it
    assert any("implicit" in f["message"] for f in r["design"]["findings"])


POSITIONER = str(Path(__file__).parent / "plants" / "positioner.py")


def _mean_abs_error(sets=()):
    from lnoc_codegen.loader import load as load_ref

    _, _, s = closed_loop_summary(load_ref(POSITIONER, sets=sets), 6.0)
    return s["tracking"]["mean_abs_error"]


def test_positioner_at_T_0_02_tracks_within_twice_its_best_design():
    """A user's two-state positioning stage (tests/plants/positioner.py) at T = 0.02 s with nu left
    to the family: mean |e| within 2 x the design procedure's (from T = h it picks the smallest
    sampling-stable T on the series: at h = 2 ms that is the user's 0.02 s, 1.289e-5 m against
    3.784e-5 m at T = h); the thesis's fixed nu = 1e-6 leaves the law 2e-4 of its gain and sits
    still (mean |e| the size of the move)."""
    from host_tools.sil.sampled_design import design

    best = design(POSITIONER, sets=["law.T=0.002"])
    assert best["sets"] == ["law.T=0.02"]
    best_e = best["closed_loop"]["designed"]["mean_abs_error"]
    assert best_e < 2e-5   # two counts of the 10 um encoder (measured 1.289e-5 m)
    at_T = _mean_abs_error()
    assert at_T <= 2.0 * best_e, (at_T, best_e)
    assert _mean_abs_error(["law.nu=1e-6"]) > 100.0 * best_e


def test_a_law_that_cannot_move_is_a_check_warning_and_a_failed_sil(capsys):
    from lnoc_codegen.design import check
    from lnoc_codegen.loader import load as load_ref

    still = [f for f in check(load_ref(POSITIONER, sets=["law.nu=1e-6"])).findings if f.what == "law.nu"]
    assert [f.level for f in still] == ["warning"] and "cannot move" in still[0].message
    moving = [f for f in check(load_ref(POSITIONER)).findings if f.what == "law.nu"]
    assert [f.level for f in moving] == ["info"]
    assert main(["sil", POSITIONER, "--set", "law.nu=1e-6", "--json"]) == 1
    r = json.loads(capsys.readouterr().out)
    assert r["law"]["moved"] is False and r["law"]["authority_median"] < 1e-3
    assert main(["sil", POSITIONER, "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["law"]["moved"] is True and r["law"]["authority_median"] > 0.99
