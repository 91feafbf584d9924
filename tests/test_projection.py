"""Chapter 6, the projection family: the kinematics (Property 1), the discrete projection
iteration against an independent QP solve, the generated C against the Python reference, the
learning's convergence, and every bad input named."""
from __future__ import annotations

import dataclasses

import casadi
import numpy as np
import pytest
import sympy as sp

from lnoc_codegen import kinematics
from lnoc_codegen.errors import ModelError
from lnoc_codegen.examples import puma_minnorm
from lnoc_codegen.examples._manipulators import PUMA_DH, PUMA_THETA0, PUMA_TRUE, PUMA_UNKNOWN
from lnoc_codegen.families import projection
from lnoc_codegen.pyref import ReferenceStep

S = lambda name: sp.Symbol(name, real=True)  # noqa: E731


def puma_rows():
    return [tuple(S(e) if isinstance(e, str) else e for e in row) for row in PUMA_DH]


def test_jacobian_is_W_phi_symbolically():
    """Property 1: W phi(theta) equals d f / d theta of the forward kinematics, as expressions in
    theta (not in s_i, c_i), for the PUMA's four unknown parameters."""
    rows = puma_rows()
    kin = kinematics.linear_kinematics(rows, [S(p) for p in PUMA_UNKNOWN], {S("d1"): PUMA_TRUE["d1"]})
    th = sp.symbols("q0:6", real=True)
    trig = {**{s: sp.sin(q) for s, q in zip(kinematics.trig_symbols(6)[0], th)},
            **{c: sp.cos(q) for c, q in zip(kinematics.trig_symbols(6)[1], th)}}
    f = kinematics.position(rows).xreplace({S("d1"): PUMA_TRUE["d1"]}).xreplace(trig)
    J = f.jacobian(sp.Matrix(th))
    Wphi = (kin.W() * kin.phi() + kin.Jc).xreplace(trig)
    assert Wphi.shape == (3, 6) and kin.W().shape == (3, 12)
    assert all(sp.simplify(sp.expand_trig(e)) == 0 for e in (Wphi - J))
    # and numerically at theta(0) with the true values, to 1e-12
    vals = {S(k): v for k, v in PUMA_TRUE.items()}
    num = sp.lambdify([th], (Wphi - J).xreplace(vals))(PUMA_THETA0)
    assert np.max(np.abs(np.array(num, dtype=float))) < 1e-12


def test_table_6_1_start_is_off_the_path():
    """With Table 6.1 as printed, f(theta(0)) is 4.7 cm from r_d(0) = (0.55, 0, 1.3)."""
    pos = kinematics.position(puma_rows()).xreplace({S(k): v for k, v in PUMA_TRUE.items()})
    r0 = kinematics.numeric(pos, 6)(PUMA_THETA0).ravel()
    assert abs(np.linalg.norm(r0 - [0.55, 0.0, 1.3]) - 0.0471) < 5e-4


def qp_casadi(J, c, b, lo, hi):
    """min u^T u / 2 + b^T u  s.t. J u = c, lo <= u <= hi, solved by CasADi's Ipopt (an
    interior-point method: independent of the projection iteration), to 1e-12."""
    n = J.shape[1]
    u = casadi.SX.sym("u", n)
    nlp = {"x": u, "f": 0.5 * casadi.dot(u, u) + casadi.dot(casadi.DM(b), u), "g": casadi.mtimes(casadi.DM(J), u)}
    solver = casadi.nlpsol("s", "ipopt", nlp, {"ipopt": {"tol": 1e-12, "print_level": 0}, "print_time": False})
    return np.array(solver(x0=np.zeros(n), lbx=lo, ubx=hi, lbg=c, ubg=c)["x"]).ravel()


def network_only(model, sweeps):
    """The network block of the generated program evaluated on a fixed J^, c, b (pyref of a
    program whose learning is off and whose inputs are frozen)."""
    return ReferenceStep(projection.program(dataclasses.replace(model, iterations=sweeps, adaptive=False),
                                            projection.validate(model)))


@pytest.mark.parametrize("active", [False, True])
def test_iteration_reaches_the_qp_solution(active):
    """Swept to its fixed point at one posture, the projection iteration is the QP (6.4)'s
    solution as CasADi/Ipopt solves it: bounds inactive (and then the KKT solve too), and with
    the box tightened to 0.95 of the minimum-norm solution's largest joint speed (so that some
    u_i sit on it)."""
    facts = projection.validate(puma_minnorm.build(seed=0))
    J = projection.jacobian_numeric(facts.data["kin"], {S(p): PUMA_TRUE[p] for p in PUMA_UNKNOWN})(PUMA_THETA0)
    pos = kinematics.position(puma_rows()).xreplace({S(k): v for k, v in PUMA_TRUE.items()})
    r = kinematics.numeric(pos, 6)(PUMA_THETA0).ravel()
    rd, rd1 = np.array([0.55, 0.0, 1.3]), np.array([0.0, -np.sqrt(3) * np.pi / 50, np.pi / 50])
    c = rd1 + 0.1 * (rd - r)
    kkt = J.T @ np.linalg.solve(J @ J.T, c)   # the minimum-norm solution with no bound active
    bound = 0.95 * float(np.max(np.abs(kkt))) if active else 1.0
    model = puma_minnorm.build(seed=0, adaptive=False, nominal={p: PUMA_TRUE[p] for p in PUMA_UNKNOWN},
                               qdot_min=[-bound] * 6, qdot_max=[bound] * 6)
    step = network_only(model, 20)
    meas = {f"theta_{i}": PUMA_THETA0[i] for i in range(6)} | {f"r_{i}": r[i] for i in range(3)}
    for _ in range(40):   # the same step (same tick-0 reference) until lambda is at rest
        step.tick = 0
        step.phase = {k: 0 for k in step.phase}
        out = step.step(meas)
    u = np.array([out[f"u_{i}"] for i in range(6)])
    ref = qp_casadi(J, c, np.zeros(6), [-bound] * 6, [bound] * 6)
    assert np.max(np.abs(J @ ref - c)) < 1e-8          # Ipopt solved it (the box is feasible)
    assert np.max(np.abs(u - ref)) < 1e-6
    if active:
        assert np.sum(np.abs(np.abs(ref) - bound) < 1e-8) >= 1
    else:
        assert np.max(np.abs(u - kkt)) < 1e-5 and np.max(np.abs(kkt)) < bound


def test_one_sweep_is_exact_with_no_bound_active():
    """With no bound active a single sweep gives the minimum-norm solution up to delta."""
    model = puma_minnorm.build(seed=0, adaptive=False, lambda0=[0.3, -0.2, 0.5])
    step = network_only(model, 1)
    facts = projection.validate(model)
    J = projection.jacobian_numeric(facts.data["kin"], {S(p): 0.1 for p in PUMA_UNKNOWN})(PUMA_THETA0)
    r = np.array([0.5, 0.05, 1.25])
    out = step.step({f"theta_{i}": PUMA_THETA0[i] for i in range(6)} | {f"r_{i}": r[i] for i in range(3)})
    c = np.array([0.0, -np.sqrt(3) * np.pi / 50, np.pi / 50]) + 0.1 * (np.array([0.55, 0.0, 1.3]) - r)
    kkt = J.T @ np.linalg.solve(J @ J.T, c)
    assert np.max(np.abs(np.array([out[f"u_{i}"] for i in range(6)]) - kkt)) < 1e-4


def test_c_double_matches_reference_and_estimates_converge(tmp_path):
    """The generated C (double) against pyref on 300 recorded steps: <= 1e-9 of each signal's
    peak; float <= 1e-3.  The same SIL run (8 s, C float; the path through f(theta(0)),
    zeta = 2, and for the short horizon a faster learning, nu = 1000, sigma = 0.05) learns the
    four parameters within 1 % and its final position error is 10x below the nominal network's."""
    from host_tools.sil import projection as sil

    model = puma_minnorm.build(seed=0, start_on_path=True, zeta=2.0, nu=1000.0, sigma=0.05)
    r, traj = sil.sil_report(model, seconds=8.0, out_dir=tmp_path / "gen", real="float")
    eq = sil.equivalence(sil.generate(model, tmp_path / "gen"), traj.inputs[:300])
    assert eq["c_double_vs_ref_double_max_rel"] <= 1e-9
    assert eq["c_float_vs_ref_double_max_rel"] <= 1e-3
    assert max(r["estimate_rel_error"].values()) < 0.01, r["estimate_rel_error"]
    assert r["system_family"] == "projection" and isinstance(r["equivalence"]["ok"], bool)
    assert r["nominal_over_adaptive_final_error"] > 10


# -- bad input ---------------------------------------------------------------------------


def bad(**changes):
    return dataclasses.replace(puma_minnorm.build(seed=0), **changes)


@pytest.mark.parametrize("changes, field, says", [
    (dict(dh=[(0, 1.57, "d1", 0)] + list(PUMA_DH[1:])), "dh[0]", "4 columns"),
    (dict(dh=list(PUMA_DH[:5]) + [(0, 0)]), "dh[5]", "2 columns"),
    (dict(theta_limits=[(-7, 7)] * 5 + [(3.0, 2.0)]), "theta_limits[5]", "lower 3 > upper 2"),
    (dict(scheme="euler"), "epsilon", "needs h / epsilon <"),
    (dict(scheme="euler", epsilon=-1.0), "epsilon", "must be > 0"),
    (dict(relax=2.5), "relax", "outside (0, 2)"),
    (dict(relax=0.0), "relax", "outside (0, 2)"),
    (dict(iterations=0), "iterations", "1..20"),
    (dict(zeta=150.0), "zeta", "zeta h = 1.5"),
    (dict(unknown=["a2", "d9"]), "unknown", "'d9' is not an a or d"),
    (dict(nominal={"a2": 0.1}), "nominal.a3", "missing"),
    (dict(qdot_min=[0.5] * 6), "qdot_min[0]", "must hold 0"),
])
def test_bad_input_names_the_field(changes, field, says):
    """Each bad input is refused by validation in one line naming the field, the problem and the fix."""
    with pytest.raises(ModelError) as err:
        projection.validate(bad(**changes))
    assert err.value.field == field and says in err.value.problem, str(err.value)
    assert "Fix:" in str(err.value) and "\n" not in str(err.value)


def test_euler_scheme_accepted_above_its_bound():
    """The thesis's explicit Euler runs when epsilon is above the bound check prints."""
    model = bad(scheme="euler")
    h_need = projection.euler_alpha_max(model) * model.epsilon
    assert 1e-5 < h_need < 1e-3    # the thesis's epsilon needs ~0.1 ms steps
    ok = bad(scheme="euler", epsilon=1.2 * model.h / projection.euler_alpha_max(model))
    assert projection.validate(ok).n == 6
    text = " ".join(f.message for f in projection.check(bad()).findings)
    assert "h <" in text and "explicit Euler" in text


@pytest.mark.parametrize("example", ["puma_minnorm", "jaco2_circle"])
def test_factored_chain_is_the_symbolic_jacobian(example):
    """What the step computes (rotations along the chain, J[:, q] = z_q x w_q) expands to the
    symbolic W phi(theta) of Property 1, with the parameters as symbols; and the g_j it learns
    from are the symbolic ones."""
    from lnoc_codegen.loader import load

    model = load(example)
    rows = projection.dh_table(model)
    kin = projection.validate(model).data["kin"]
    s, c = kinematics.trig_symbols(model.n)
    lazy = kinematics.Lazy()
    R = kinematics.rotation_chain(rows, s, c, lazy)
    terms = kinematics.chain_terms(rows, R)
    known = {S(k): v for k, v in model.params.items() if k not in model.unknown}
    J = kinematics.chain_jacobian(R, terms, known, lazy, model.n)
    Wphi = kin.Jc + sum((p * G for p, G in zip(kin.params, kin.G)), sp.zeros(3, model.n))
    unit = {si ** 2: 1 - ci ** 2 for si, ci in zip(s, c)}
    for r in range(3):
        for q in range(model.n):
            diff = sp.expand(lazy.expand(J[r, q]) - Wphi[r, q])
            assert sp.expand(diff.subs(unit)) == 0, (r, q)
    for p, g in zip(kin.params, kin.g):
        vec = [sum(tm.vector[r] for tm in terms if tm.value == p) for r in range(3)]
        assert all(sp.expand((lazy.expand(vec[r]) - g[r]).subs(unit)) == 0 for r in range(3))


@pytest.mark.parametrize("changes", [
    dict(scheme="euler", epsilon=0.01),                        # the thesis's explicit Euler, above its bound
    dict(theta_limits=[(-7.0, 7.0)] * 3 + [(4.9, 5.0)] + [(-7.0, 7.0)] * 2, k_limit=2.0),   # Remark 3
    dict(excitation="null", gamma=0.1),
])
def test_variants_c_double_matches_reference(tmp_path, changes):
    """The other schemes and options emit C that matches the reference too (200 closed-loop
    steps, C double against pyref, 1e-9 of each signal's peak); the joint limit holds."""
    from host_tools.sil import projection as sil

    model = bad(**changes)
    gen = sil.generate(model, tmp_path)
    traj = sil.closed_loop(model, gen, 2.0, "double")
    ref = sil.replay(gen, traj.inputs, "py")
    err, which = sil.max_rel_error(sil.replay(gen, traj.inputs, "double"), ref)
    assert err <= 1e-9, which
    if model.theta_limits is not None:   # joint 4 starts at 4.933 in [4.9, 5.0] and stays in it
        assert 4.9 - 1e-9 <= traj.theta[:, 3].min() and traj.theta[:, 3].max() <= 5.0 + 1e-9


def test_generated_c_is_the_same_in_every_process(tmp_path):
    """jaco2_circle's reference and excitation have several sin/cos phases: their numbering (and so
    the C text) must not depend on Python's hash seed.  Mutation caught: iterating the set of sin/cos
    atoms in lnoc_codegen/symbolic.py unsorted (seeds 1 and 3 then give different C)."""
    import os
    import subprocess
    import sys

    texts = []
    for seed in ("1", "3"):
        out = tmp_path / seed
        subprocess.run([sys.executable, "-m", "host_tools.cli", "generate", "jaco2_circle", "--out", str(out)],
                       check=True, capture_output=True, env=dict(os.environ, PYTHONHASHSEED=seed), timeout=120)
        texts.append((out / "jaco2_circle.c").read_text().replace(str(out), "OUT"))
    assert texts[0] == texts[1]


USER_ARM = '''
"""A 4-joint arm (base yaw, three pitch joints) drawing a circle: redundant for a 3-D position."""
import math
from lnoc_codegen.examples._manipulators import circle_from
from lnoc_codegen.manipulator import ManipulatorModel

DH = [(0, math.pi / 2, "d1"), ("a2", 0, 0), ("a3", 0, 0), ("a4", 0, 0)]
TRUE = {"d1": 0.3, "a2": 0.35, "a3": 0.3, "a4": 0.15}


def build(seed: int = 0, **overrides):
    fields = dict(name="arm4", h=0.01, dh=DH, params=dict(TRUE), unknown=["a2", "a3", "a4"],
                  nominal={"a2": 0.3, "a3": 0.25, "a4": 0.2}, path=[0, 0, 0], theta0=[0.3, 0.6, -0.9, -0.5],
                  qdot_min=[-1.0] * 4, qdot_max=[1.0] * 4, zeta=1.0, lambda0=[0.5, 0.5, 0.5], excitation="null")
    fields.update(overrides)
    if "path" not in overrides:
        fields["path"] = circle_from(fields, 0.05, 8.0)
    return ManipulatorModel(**fields)
'''


def test_a_users_arm_file_goes_through_sil_and_pil(tmp_path):
    """A model file the user wrote (4 joints, 3 unknown link lengths, a 5 cm circle): `lnoc sil FILE`
    (10 s) proves the C and learns (measured: estimates within 0.75 %, 0.18 mm, 25x the nominal
    PNN); `lnoc pil FILE` (2 s) runs its firmware on the simulated chip at 100 Hz, 0 overruns."""
    import json
    import subprocess
    import sys

    path = tmp_path / "arm4.py"
    path.write_text(USER_ARM)
    cli = [sys.executable, "-m", "host_tools.cli"]
    proc = subprocess.run(cli + ["sil", str(path), "--seconds", "10", "--json"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(proc.stdout)
    assert r["system_family"] == "projection" and r["equivalence"]["ok"]
    assert max(r["estimate_rel_error"].values()) < 0.01 and r["tracking"]["final_window_max_abs_error"] < 5e-4
    assert r["nominal_over_adaptive_final_error"] > 10
    proc = subprocess.run(cli + ["pil", str(path), "--seconds", "2", "--json"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    p = json.loads(proc.stdout)
    assert p["overruns"] == 0 and p["steps"] == 199 and p["flash_bytes"] <= 32256
    assert p["tracking"]["final_window_max_abs_error"] < 5e-3
