"""Learning that stays bounded (issue 11): the robustness modifications of aux.robust
(docs/robust-learning.md), each against its equation for one step in the Python
reference and in the C float build; the long run of dc_motor_thesis in float; the validation
and the design check; what the SIL reports about identification and excitation."""
import dataclasses
import json
import math

import numpy as np
import pytest

from host_tools.cli import main
from host_tools.sil.build import CController, generate
from host_tools.sil.report import bounds_report, excitation, identification, sil_report
from host_tools.sil.run import run_closed_loop
from host_tools.scenario import scenario_of
from lnoc_codegen.compose import compose
from lnoc_codegen.design import check, estimate_bounds
from lnoc_codegen.errors import ModelError
from lnoc_codegen.examples import example1, load
from lnoc_codegen.flops import count_program
from lnoc_codegen.model import Robust
from lnoc_codegen.pyref import ReferenceStep

H = 1e-3


def with_robust(name, robust, **kw):
    base = load(name, **kw)
    return load(name, **kw, aux=dataclasses.replace(base.aux, robust=robust))


def one_step(model, tmp_path, init, inputs, kinds=("py", "float")):
    """{kind: (outputs, state after)} of one step from `init` on `inputs`."""
    gen = generate(model, tmp_path / model.name)
    out = {}
    for kind in kinds:
        ctrl = ReferenceStep(gen.program) if kind == "py" else CController(gen, kind)
        ctrl.reset(init)
        o = ctrl.step(inputs)
        out[kind] = ({k: float(v) for k, v in o.items()}, {k: float(v) for k, v in ctrl.state_by_name().items()})
    return out


def close(kind, got, want, scale=1.0):
    """py: the same double arithmetic; float: within a few float roundings of |W|."""
    tol = 1e-12 * max(1.0, abs(want)) if kind == "py" else 4e-7 * max(scale, abs(want))
    return abs(got - want) <= tol


def dz(x, delta):
    return x - delta if x > delta else (x + delta if x < -delta else 0.0)


# dc_motor_thesis (euler, order 1): s = y^1 - omega_e, regressors omega_e, 1 (W1) and u (W2),
# K = 0.2, 0.4, 0.1, nominal W0 = the initial estimates (0, 0, 50)
DC_INIT = {"diff_z1": 0.0, "diff_z2": 3.0, "aux_yhat1": 5.0, "W1_0_0": 1.0, "W1_0_1": 2.0, "W2_0_0": 60.0}
DC_K = {"W1_0_0": 0.2, "W1_0_1": 0.4, "W2_0_0": 0.1}
DC_W0 = {"W1_0_0": 0.0, "W1_0_1": 0.0, "W2_0_0": 50.0}


def dc_regressors(o):
    return {"W1_0_0": o["dy1"], "W1_0_1": 1.0, "W2_0_0": o["u"]}


def dc_expected(o, robust: Robust):
    """The update of docs/robust-learning.md, by hand, from the step's own outputs."""
    s = o["s"]
    s_l = dz(s, float(robust.dead_zone))
    t = H * float(robust.sigma) + H * float(robust.e_mod) * abs(s_l)
    if robust.e_mod:
        t = min(t, 1.0 / max(DC_K.values()))
    p = dc_regressors(o)
    nxt = {w: DC_INIT[w] - H * k * s_l * p[w] - k * t * (DC_INIT[w] - DC_W0[w]) for w, k in DC_K.items()}
    if robust.ball is not None:
        d = {w: nxt[w] - DC_W0[w] for w in nxt}
        norm = math.sqrt(sum(v * v for v in d.values()))
        if norm > robust.ball:
            nxt = {w: DC_W0[w] + robust.ball / norm * d[w] for w in nxt}
    for w, (lo, hi) in (robust.box or {}).items():
        nxt[w] = min(max(nxt[w], lo), hi)
    return nxt


@pytest.mark.parametrize("label,robust", [
    ("none", Robust()),
    ("sigma", Robust(sigma=10.0)),
    ("e_mod", Robust(e_mod=2.0)),
    ("dead_zone", Robust(dead_zone=0.5)),
    ("dead_zone_wide", Robust(dead_zone=3.0)),  # |s| = 2 inside: nothing learns
    ("box", Robust(box={"W1_0_1": (2.0 - 4e-4, 3.0), "W2_0_0": (60.0 - 1e-3, 61.0)})),
    ("ball", Robust(ball=10.0)),  # W - W0 = (1, 2, 10): outside, projected radially
])
def test_each_option_updates_as_its_equation_says(label, robust, tmp_path):
    model = with_robust("dc_motor_thesis", robust)
    for kind, (o, after) in one_step(model, tmp_path, DC_INIT, {"theta": 0.0}).items():
        assert o["s"] == pytest.approx(2.0, abs=1e-5)  # y^1 - omega_e = 5 - 3
        want = dc_expected(o, robust)
        plain = dc_expected(o, Robust())
        for w in DC_K:
            assert close(kind, after[w], want[w], 60.0), (kind, label, w, after[w], want[w])
        changed = {w for w in DC_K if abs(want[w] - plain[w]) > 1e-5}
        if label == "none":
            assert not changed
        elif label == "dead_zone_wide":
            assert all(after[w] == pytest.approx(DC_INIT[w], abs=1e-5) for w in DC_K)
        else:
            assert changed, label  # the option moved the update, as its equation says
        if label == "box":
            assert after["W1_0_1"] == pytest.approx(2.0 - 4e-4, abs=1e-6)  # clamped at lo
            assert after["W2_0_0"] == pytest.approx(60.0 - 1e-3, abs=1e-5)  # clamped at lo too


def test_the_dead_zone_keeps_the_implicit_scheme_exact(tmp_path):
    """Implicit learning (example1, order 2): s_l = dz(s_pred) / (1 + h^2 G) and
    y^1+ = y^1 + h top - h^2 G s_l, the solution of s+ + h^2 G dz(s+) = s_pred."""
    delta = 0.05
    aux = dataclasses.replace(example1.aux(0, scheme="implicit"), robust=Robust(dead_zone=delta))
    model = load("example1", aux=aux)
    init = {"aux_yhat0": 3.6, "aux_yhat1": 0.4, "W1_0_0": 7.0, "W2_0_0": 12.0}
    inputs = {"y": 3.5, "dy1": 0.1, "x2": 0.05}
    for kind, (o, after) in one_step(model, tmp_path, init, inputs).items():
        y, dy1, x2, u = inputs["y"], inputs["dy1"], inputs["x2"], o["u"]
        phi1, phi2 = y * x2, math.sin(x2) + 1.1
        s = 2 * (init["aux_yhat0"] - y) + (init["aux_yhat1"] - dy1)
        top = init["W1_0_0"] * phi1 + init["W2_0_0"] * phi2 * u - 2 * (init["aux_yhat1"] - dy1) - 3 * s
        n0, n1 = init["aux_yhat0"] + H * init["aux_yhat1"], init["aux_yhat1"] + H * top
        s_pred = 2 * (n0 - y) + (n1 - dy1)
        G = 4 * phi1**2 + 9 * (phi2 * u) ** 2
        s_l = dz(s_pred, delta) / (1 + H * H * G)
        assert abs(s_pred) > delta and s_l != 0
        assert close(kind, after["W1_0_0"], init["W1_0_0"] - H * 4 * s_l * phi1, 7.0)
        assert close(kind, after["W2_0_0"], init["W2_0_0"] - H * 9 * s_l * phi2 * u, 12.0)
        assert close(kind, after["aux_yhat1"], n1 - H * H * G * s_l, 1.0)
        # the defining equation of the implicit step with the dead zone
        s_plus = 2 * (after["aux_yhat0"] - y) + (after["aux_yhat1"] - dy1)
        assert s_plus + H * H * G * dz(s_plus, delta) == pytest.approx(s_pred, abs=1e-9 if kind == "py" else 1e-4)


def test_state_feedback_rows_with_dead_zone_and_leakage(tmp_path):
    """linear (2.23), implicit rows: r = e + h drift, e_l = dz_{delta (1 + h Kx)}(r) / D,
    d+ = (r - h^2 G e_l) / (1 + h Kx), W+ = W - h k e_l p - k h sigma (W - W0)."""
    deltas, sigma = [0.002, 0.5], 20.0
    model = with_robust("linear", Robust(dead_zone=deltas, sigma=sigma))
    W0 = {s.name: s.init for s in compose(model).states if s.estimate}
    init = {"aux_dx0": 0.01, "aux_dx1": -0.02, "aux_xprev0": 0.3, "aux_xprev1": 0.1,
            "Wf_0_0": 0.2, "Wf_0_1": 0.9, "Wf_1_0": -2.2, "Wf_1_1": -3.1, "Wg_0_0": 0.1, "Wg_1_0": 1.1}
    x = [0.305, 0.12]
    Kx, Kf, Kg = 3.0, 30.0, 30.0
    for kind, (o, after) in one_step(model, tmp_path, init, {"x1": x[0], "x2": x[1]}).items():
        u = o["u"]
        regs = [x[0], x[1], u]
        for i in range(2):
            e = init[f"aux_dx{i}"] + init[f"aux_xprev{i}"] - x[i]
            Wrow = [init[f"Wf_{i}_0"], init[f"Wf_{i}_1"], init[f"Wg_{i}_0"]]
            r = e + H * sum(w * p for w, p in zip(Wrow, regs))
            G = Kf * (x[0] ** 2 + x[1] ** 2) + Kg * u * u
            e_l = dz(r, deltas[i] * (1 + H * Kx)) / (1 + H * Kx + H * H * G)
            assert close(kind, after[f"aux_dx{i}"], (r - H * H * G * e_l) / (1 + H * Kx), 0.1)
            for name, k, p in ((f"Wf_{i}_0", Kf, x[0]), (f"Wf_{i}_1", Kf, x[1]), (f"Wg_{i}_0", Kg, u)):
                want = init[name] - H * k * e_l * p - k * H * sigma * (init[name] - W0[name])
                assert close(kind, after[name], want, 4.0), (kind, name)
        # row 0 learns (|r| beyond its dead zone), row 1 only leaks (|r| inside 0.5)
        assert after["Wf_1_0"] == pytest.approx(init["Wf_1_0"] - Kf * H * sigma * (init["Wf_1_0"] - W0["Wf_1_0"]),
                                                abs=1e-5)


def test_network_leakage_and_box_in_the_loop(tmp_path):
    """ch4_sim (euler learning): w_o+ = box(w_o - h gamma s sigma_j - gamma h sigma (w_o - 0)),
    w'_o+ = w'_o - h gamma s u sigma_j - gamma h sigma (w'_o - w'_o(0)) (the initial weights
    as a const table), element by element."""
    sigma, gamma = 10.0, 5.0
    robust = Robust(box={"net_wo": (0.0, 0.03)}, sigma=sigma, nominal={"net_wo": 0.0})
    model = with_robust("ch4_sim", robust, scheme="euler")
    a = model.aux
    init = {"aux_yhat0": 0.3}
    inputs = {"y": 0.0, "dy1": 0.0, "x2": 0.0}
    z = np.array([inputs["y"], inputs["x2"]])
    sig = 1.0 / (1.0 + np.exp(-np.asarray(a.sharpness) * (np.asarray(a.w_in) @ z - np.asarray(a.bias))))
    wo, wpo = np.asarray(a.wo_0), np.asarray(a.wpo_0)
    assert np.any(wo > 0.03)  # some start outside the box: the first update projects them in
    for kind, (o, after) in one_step(model, tmp_path, init, inputs).items():
        s, u = o["s"], o["u"]
        assert o["Fp_nn"] > a.d0 and abs(s) > 0.1  # no chapter-4 projection this step
        want_wo = np.clip(wo - H * gamma * s * sig - gamma * H * sigma * wo, 0.0, 0.03)
        want_wpo = wpo - H * gamma * s * u * sig - gamma * H * sigma * (wpo - wpo)
        got_wo = np.array([after[f"net_wo_{j}"] for j in range(a.neurons)])
        got_wpo = np.array([after[f"net_wpo_{j}"] for j in range(a.neurons)])
        tol = 1e-12 if kind == "py" else 1e-7
        assert np.max(np.abs(got_wo - want_wo)) <= tol, kind
        assert np.max(np.abs(got_wpo - want_wpo)) <= tol, kind
        assert np.all((got_wo >= 0.0) & (got_wo <= 0.03 * (1 + 1e-6)))


def test_the_modifications_cost_comparisons_not_divisions():
    """A clamp is two comparisons and no arithmetic; the e-modification adds one
    comparison (its saturation); neither divides."""
    def ops(robust) -> dict:
        aux = count_program(compose(with_robust("dc_motor_thesis", robust)))["ops"]["aux"]
        return {k: aux[k] for k in ("add", "mul", "div", "cmp")}

    base = ops(None)
    box = ops(Robust(box={"W2_0_0": (10.0, 1000.0), "W1_0_1": (-9.0, 9.0)}))
    emod = ops(Robust(e_mod=0.2))
    assert box == base | {"cmp": base["cmp"] + 4}
    assert emod["cmp"] == base["cmp"] + 1 and emod["div"] == base["div"] == 0


def test_dc_motor_in_float_stays_bounded_for_400_s():
    """Issue 11: the shipped dc_motor (now dc_motor_thesis) diverged in float after ~5 minutes
    (mean |e| per 50 s window 0.144, 0.130, ... then 95.7 and 273 rad; W2 50 -> 221 -> 3.7e6).  With its
    defaults every window stays within 1.5x of the first and W2 within its declared bound."""
    model = load("dc_motor_thesis")
    traj = run_closed_loop(model, seconds=400.0, controller="float")
    e = np.abs(traj.error)
    n = int(round(50.0 / model.h))
    windows = [float(np.mean(e[i:i + n])) for i in range(0, len(e), n)]
    assert len(windows) == 8 and all(np.isfinite(windows))
    assert max(windows) <= 1.5 * windows[0], windows
    lo, hi = estimate_bounds(model)["W2_0_0"]
    W2 = traj.states["W2_0_0"]
    assert (lo, hi) == (10.0, 1000.0)
    assert np.all((W2 >= lo) & (W2 <= hi))
    assert not bounds_report(model, traj, generate(model).program)["outside"]


@pytest.mark.parametrize("name,robust,field,fix", [
    ("dc_motor_thesis", Robust(box={"W2_0_0": (100.0, 10.0)}), "aux.robust.box[W2_0_0]", "lo < hi"),
    ("dc_motor_thesis", Robust(box={"W3_0_0": (0.0, 1.0)}), "aux.robust.box[W3_0_0]", "W2_0_0"),
    ("dc_motor_thesis", Robust(box={"W2_0_0": (1.0, "x")}), "aux.robust.box[W2_0_0][1]", "number"),
    ("dc_motor_thesis", Robust(box={"W2_0_0": 5.0}), "aux.robust.box[W2_0_0]", "(lo, hi)"),
    ("dc_motor_thesis", Robust(box=[(0.0, 1.0)]), "aux.robust.box", "estimate name"),
    ("vanderpol", Robust(box={"W1_0_1": (0.0, 2.0)}), "aux.robust.box[W1_0_1]", "learnt"),
    ("dc_motor_thesis", Robust(sigma=-1.0), "aux.robust.sigma", ">= 0"),
    ("dc_motor_thesis", Robust(sigma=1e4), "aux.robust.sigma", "sigma < 1/(h K)"),
    ("dc_motor_thesis", Robust(e_mod=math.nan), "aux.robust.e_mod", "finite"),
    ("dc_motor_thesis", Robust(dead_zone=-0.1), "aux.robust.dead_zone", ">= 0"),
    ("dc_motor_thesis", Robust(dead_zone=[0.1]), "aux.robust.dead_zone", "one threshold"),
    ("linear", Robust(dead_zone=[0.1]), "aux.robust.dead_zone", "2 values"),
    ("dc_motor_thesis", Robust(ball=0.0), "aux.robust.ball", "> 0"),
    ("ch4_sim", Robust(ball=1.0), "aux.robust.ball", "box="),
    ("dc_motor_thesis", Robust(box={"W2_0_0": (10.0, 100.0)}, nominal={"W2_0_0": 500.0}), "aux.robust.nominal[W2_0_0]",
     "inside the box"),
    ("ch4_sim", Robust(nominal={"net_wo": [0.0] * 3}), "aux.robust.nominal[net_wo]", "256 values"),
    ("dc_motor_thesis", {"sigma": 0.1}, "aux.robust", "Robust("),
])
def test_validation_names_the_field(name, robust, field, fix):
    with pytest.raises(ModelError) as err:
        compose(with_robust(name, robust))
    assert err.value.field == field, str(err.value)
    assert fix in str(err.value)


def test_unknown_option_names_itself():
    with pytest.raises(ModelError) as err:
        Robust(sigmaa=0.1)
    assert err.value.field == "Robust.sigmaa"


def test_design_check_reports_the_bounds():
    rep = check(load("dc_motor_thesis"))
    info = {f.what: f.message for f in rep.findings if f.level == "info"}
    assert "W2_0_0 in [10, 1000]" in info["aux.robust.box"]
    assert not [f for f in rep.findings if f.what.startswith("aux.robust") and f.level != "info"]
    # the e-modification's bound, where the model bounds the regressor: 1 (W1_0_1) and u_max = 7 (W2)
    rep = check(with_robust("dc_motor_thesis", Robust(e_mod=0.2)))
    info = {f.what: f.message for f in rep.findings if f.level == "info"}
    assert "|W2_0_0 - W0| <= 35" in info["aux.robust.e_mod"] and "|W1_0_1 - W0| <= 5" in info["aux.robust.e_mod"]
    assert "no hard bound on W1_0_0, W1_0_1, W2_0_0" in info["aux.robust"]
    # a dead zone alone bounds nothing: said so
    rep = check(with_robust("dc_motor_thesis", Robust(dead_zone=0.1)))
    warn = {f.what: f.message for f in rep.findings if f.level == "warning"}
    assert "nothing bounds W1_0_0, W1_0_1, W2_0_0" in warn["aux.robust"]
    # an initial estimate outside its box is projected in by the first update: a warning, not an error
    rep = check(with_robust("dc_motor_thesis", Robust(box={"W2_0_0": (60.0, 100.0)})))
    assert any(f.what == "aux.robust.box[W2_0_0]" and f.level == "warning" for f in rep.findings)


def test_every_shipped_learning_example_declares_bounds():
    from lnoc_codegen.examples import NAMES

    for name in NAMES:
        model = load(name)
        if getattr(model.aux, "robust", None) is None:
            assert name == "dc_motor_pid"  # no learning
            continue
        bounds = estimate_bounds(model)
        learnt = {s.name for s in compose(model).states if s.estimate} | {a for a in bounds if a.startswith("net_")}
        assert bounds and set(bounds) == learnt, (name, set(bounds) ^ learnt)


def test_the_sil_runs_float_by_default_and_says_so(capsys):
    r, _ = sil_report("example1", seconds=3.0, variants=False)
    assert r["controller_real"] == "float"
    assert main(["sil", "example1", "--seconds", "3", "--no-variants", "--json", "--real", "double"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["controller_real"] == "double"
    assert set(d["identification"]["estimates"]) == {"W1_0_0", "W2_0_0"}
    assert main(["sil", "example1", "--seconds", "3", "--no-variants"]) == 0
    out = capsys.readouterr().out
    assert "the C float build" in out and "identification:" in out and "excitation, s (3.10)" in out


def test_identification_and_excitation_are_reported(gen_cache):
    """vessel: identified, its rows exciting while it learns; example1: a reference that
    does not excite W1 and W2 apart, said so instead of hidden."""
    model, gen = gen_cache("vessel")
    traj = run_closed_loop(model, 30.0, gen=gen, controller="float")
    sc = scenario_of(model)
    exc = excitation(traj, gen.program, 10.0)
    assert len(exc) == 6 and all(x["lambda_min"] >= 0 and x["lambda_max"] >= x["lambda_min"] for x in exc)
    assert exc[0]["verdict"].startswith("exciting")
    ident = identification(traj, gen.program, sc.true_values, 10.0, exc)
    assert ident["estimates"]["Wg_3_0"]["relative_error_final"] < ident["estimates"]["Wg_3_0"]["relative_error_initial"]

    model, gen = gen_cache("example1")
    traj = run_closed_loop(model, 20.0, gen=gen, controller="float")
    exc = excitation(traj, gen.program, 5.0, 20.0)
    assert exc[0]["verdict"].startswith("not exciting") and exc[0]["tau_slowest"] > 20.0
    ident = identification(traj, gen.program, scenario_of(model).true_values, 5.0, exc)
    assert ident["estimates"]["W1_0_0"]["verdict"] != "identified"
    assert "does not excite" in ident["verdict"]


def test_excitation_of_a_constant_regressor_is_its_square():
    """The Gram matrix of phi = 1 over any window is 1: lambda_min = 1 (dc_motor_thesis's W1_0_1)."""
    model = load("dc_motor_thesis")
    gen = generate(model)
    traj = run_closed_loop(model, 1.0, gen=gen, controller="float")
    from host_tools.sil.report import regressor_matrix

    loop = gen.program.meta["regressors"][0]
    phi, gains = regressor_matrix(traj, gen.program, loop, first=500)
    assert phi.shape == (500, 3) and list(gains) == [0.2, 0.4, 0.1]
    np.testing.assert_allclose(phi[:, 1], 1.0)
    np.testing.assert_allclose(phi[:, 0], traj.outputs["dy1"][500:])
    np.testing.assert_allclose(phi[:, 2], traj.outputs["u"][500:])
