"""Closed-loop SIL acceptance of issue 2 (thesis ch. 3), generated C double against RK4 plants."""
import math

import pytest

from host_tools.sil.report import closed_loop_summary


@pytest.mark.parametrize("seed", range(5))
def test_example1_tracks_for_every_seed(seed, gen_cache):
    model, gen = gen_cache("example1", seed)
    _, _, s = closed_loop_summary(model, 20.0, gen=gen)
    assert s["tracking"]["final_window_seconds"] == 5.0
    assert s["tracking"]["final_window_max_abs_error"] <= 0.01
    assert s["J_final"] <= 1e-4


@pytest.mark.parametrize("seed", range(5))
def test_example2_implicit_differentiator_tracks_for_every_seed(seed, gen_cache):
    model, gen = gen_cache("example2", seed)
    _, _, s = closed_loop_summary(model, 20.0, gen=gen)
    assert s["tracking"]["final_window_max_abs_error"] <= 0.01


def test_example2_explicit_differentiator_fails_for_some_seeds(gen_cache):
    """The thesis's explicit Euler of (3.16) at h = 1 ms: the loop diverges for seeds 2 and 3."""
    errs = []
    for seed in range(5):
        model, gen = gen_cache("example2", seed, scheme="euler")
        _, _, s = closed_loop_summary(model, 20.0, gen=gen)
        errs.append(s["tracking"]["final_window_max_abs_error"])
    assert max(errs) > 1.0, errs
    assert min(errs) > 0.01, errs  # even where it holds on, it chatters above the implicit's 0.01


def test_vanderpol_tracks_and_learns_eps(gen_cache):
    model, gen = gen_cache("vanderpol")
    _, _, s = closed_loop_summary(model, 20.0, gen=gen)
    assert s["tracking"]["final_window_max_abs_error"] <= 0.005
    assert abs(s["estimates"]["W1_0_0"] - 0.3) <= 0.015
    assert "W1_0_1" not in s["estimates"]  # the known 1 is not adapted


def test_dc_motor_lnoc_and_pid_run_bounded_within_saturation(gen_cache):
    for name in ("dc_motor", "dc_motor_thesis", "dc_motor_pid"):
        model, gen = gen_cache(name)
        _, traj, s = closed_loop_summary(model, 8.0, gen=gen)
        assert math.isfinite(s["tracking"]["max_abs_error"])
        assert max(abs(traj.outputs["u"])) <= 7.0
    # the thesis's Table 3.1 reports a signed average of 0.0108 rad: ours is of the same order
    model, gen = gen_cache("dc_motor_thesis")
    _, _, s = closed_loop_summary(model, 8.0, gen=gen)
    assert abs(s["tracking"]["mean_error"]) < 0.05
    assert s["saturation_fraction"] > 0.9  # T = h: the law is a relay (see the design check)
    # pinned, not only the signed mean a sine-like error averages away: mean |e| 0.2128 rad and
    # final-window max |e| 0.295 rad (lnoc sil dc_motor_thesis, 8 s), within 15 %
    assert s["tracking"]["mean_abs_error"] == pytest.approx(0.2128, rel=0.15)
    assert s["tracking"]["final_window_max_abs_error"] == pytest.approx(0.295, rel=0.15)
    # the designed dc_motor (T = 40 ms, the dead-zone inverted, filtered learning): mean |e|
    # 0.02189 rad, final-window max |e| 0.0131 rad, saturated 1.2 % of the run (lnoc sil dc_motor)
    model, gen = gen_cache("dc_motor")
    _, _, s = closed_loop_summary(model, 8.0, gen=gen)
    assert s["tracking"]["mean_abs_error"] == pytest.approx(0.02189, rel=0.15)
    assert s["tracking"]["final_window_max_abs_error"] == pytest.approx(0.0131, rel=0.15)
    assert s["saturation_fraction"] < 0.05


def test_example1_with_the_implicit_learning_scheme(gen_cache):
    """The backward-Euler-in-s learning (blocks/sliding_aux.py), offered for chapter 3 too."""
    from lnoc_codegen.examples import example1

    model, gen = gen_cache("example1", 0, aux=example1.aux(0, scheme="implicit"))
    assert any(s == "s_next" for s in map(str, (sym for b in gen.program.blocks for sym, _ in b.assigns)))
    _, _, s = closed_loop_summary(model, 20.0, gen=gen)
    assert s["tracking"]["final_window_max_abs_error"] <= 0.01
