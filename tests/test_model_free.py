"""Chapter 4 (issue 5): model-free LNOC with a sigmoid network, ch4_sim (4.27) and dc_motor_nn."""
import dataclasses
import math

import numpy as np
import pytest

from host_tools.sil.equivalence import equivalence
from host_tools.sil.report import closed_loop_summary
from host_tools.sil.run import run_closed_loop
from lnoc_codegen.compose import compose
from lnoc_codegen.errors import ModelError
from lnoc_codegen.examples import load


@pytest.mark.parametrize("seed", [0, 1])
def test_ch4_sim_tracks_and_the_input_gain_stays_above_d0(seed, gen_cache):
    model, gen = gen_cache("ch4_sim", seed)
    _, traj, s = closed_loop_summary(model, 30.0, gen=gen)
    assert s["tracking"]["final_window_max_abs_error"] <= 0.01
    assert s["J_final"] <= 1e-5  # Theorem 4
    # checked, not assumed: the gain the law divides by, at every one of the 30,000 steps
    assert np.all(traj.outputs["Fp_used"] >= model.aux.d0)
    assert np.all(np.isfinite(traj.outputs["u"]))


def test_ch4_sim_with_the_thesis_initial_weights_diverges(gen_cache):
    """w_o(0), w'_o(0) from (0, 1): F_nn(0) ~ 64 against a drift of ~2; see docs/model-free.md."""
    model, gen = gen_cache("ch4_sim", 0, wo_max=1.0)
    _, _, s = closed_loop_summary(model, 2.0, gen=gen)
    assert s["tracking"]["diverged_at"] < 0.5


def test_ch4_sim_network_is_a_loop_over_flash_tables(gen_cache):
    _, gen = gen_cache("ch4_sim")
    c = gen.c_file.read_text()
    assert "for (uint16_t j = 0; j < 256u; ++j)" in c
    assert "ch4_sim_net_w0[256] LNOC_FLASH" in c
    assert c.count("LNOC_EXP(") == 1  # one sigmoid in the loop body, not 256 unrolled
    assert len(c.splitlines()) < 1200


def test_dc_motor_nn_runs_bounded_within_saturation(gen_cache):
    model, gen = gen_cache("dc_motor_nn")
    _, traj, s = closed_loop_summary(model, 20.0, gen=gen)
    assert math.isfinite(s["tracking"]["max_abs_error"])
    assert np.max(np.abs(traj.outputs["u"])) <= 7.0
    assert s["tracking"]["mean_abs_error"] < 0.1
    assert np.all(traj.outputs["Fp_used"] >= model.aux.d0)


@pytest.mark.parametrize("name,seconds", [("ch4_sim", 5.0), ("dc_motor_nn", 5.0)])
def test_open_loop_equivalence(name, seconds, gen_cache):
    model, gen = gen_cache(name)
    traj = run_closed_loop(model, seconds, gen=gen)
    eq = equivalence(model, gen, traj.inputs)
    assert eq["c_double_vs_ref_double_max_rel"] <= 1e-9, eq["c_double_worst_signal"]
    # 1e-3 of each signal's peak: measured 1.3e-4 (ch4_sim) and 1.1e-4 (dc_motor_nn).  The bound
    # derived from the law's conditioning is vacuous for dc_motor_nn (F' touches d0 once).
    assert eq["c_float_vs_ref_double_max_rel"] <= 1e-3, eq["c_float_worst_signal"]
    assert any(k.startswith("net_wpo_") for k in eq["c_float_per_signal"])  # the learnt arrays are compared too


@pytest.mark.parametrize("field,change,fix", [
    ("aux.d0", {"d0": 0.0}, "lower bound"),
    ("aux.d0", {"d0": -1e-4}, "lower bound"),
    ("aux.wpo_0", {"wpo_0": [-1.0] * 256}, "Theorem 1"),
    ("aux.bias", {"bias": [], "w_in": [], "sharpness": [], "wo_0": [], "wpo_0": []}, "l >= 1"),
    ("aux.w_in", {"w_in": [[0.5]] * 256}, "rows"),
])
def test_bad_network_input(field, change, fix):
    base = load("ch4_sim")
    with pytest.raises(ModelError) as err:
        compose(load("ch4_sim", aux=dataclasses.replace(base.aux, **change)))
    assert err.value.field == field
    assert fix in str(err.value)
