"""Chapter 5: the consensus family (lnoc_codegen/families/consensus.py) and its SIL
(host_tools/sil/consensus.py).  Fixed seeds; tolerances stated at each assert."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

from host_tools.sil import consensus as sil
from lnoc_codegen.api import generate
from lnoc_codegen.blocks import consensus_law
from lnoc_codegen.compose import programs
from lnoc_codegen.errors import ModelError
from lnoc_codegen.families import consensus as family
from lnoc_codegen.loader import load
from lnoc_codegen.multiagent import Graph
from lnoc_codegen.pyref import ReferenceStep


@pytest.fixture(scope="module")
def model():
    return load("consensus10")


def test_gains_are_the_printed_alpha_beta():
    """sigma = 3, T = 2 by hand from the definitions after (5.4):
    c0 = T^2/12, alpha_1 = T^3/15 - 5 T^3/189, alpha_2 = T^4/36 - 5 T^4/(63*4), beta_1 = 10/(3 T^2), beta_2 = 5/(2 T)."""
    c, beta = consensus_law.gains(3, 2.0)
    assert c == pytest.approx([4 / 12, 8 / 15 - 40 / 189, 16 / 36 - 80 / 252], rel=1e-15)
    assert beta == pytest.approx([0.0, 10 / 12, 1.25], rel=1e-15)


def _jhat_minimiser(model, X, T):
    """argmin_u of J^ (5.3) by Gauss-Legendre quadrature of the quadratic in u, with L0 of
    Remark 2 and the true f, g: an independent route to (5.5)."""
    sig, n = model.sigma, len(model.agents)
    L0 = family.L0_matrix(model)
    Q = model.zeta * np.eye(n)
    f = np.array([float(a.drift().subs(dict(zip(a.states, X[i])))) for i, a in enumerate(model.agents)])
    g = np.diag([float(a.gain().subs(dict(zip(a.states, X[i])))) for i, a in enumerate(model.agents)])
    XM = np.column_stack([X[:, j] for j in range(sig)] + [f])       # [x, x', .., x^(sig-1), f]
    nodes, weights = np.polynomial.legendre.leggauss(20)
    H, b = np.zeros((n, n)), np.zeros(n)
    for z, w in zip(nodes, weights):
        tau, w = T / 2 * (z + 1), w * T / 2
        w1 = np.array([tau**j / math.factorial(j) for j in range(sig + 1)])
        w2 = np.array([0.0] + [tau ** (j - 1) / math.factorial(j - 1) for j in range(1, sig + 1)])
        a1, B1 = XM @ w1, tau**sig / math.factorial(sig) * g
        a2, B2 = XM @ w2, tau ** (sig - 1) / math.factorial(sig - 1) * g
        H += w * (B1.T @ L0 @ B1 + B2.T @ Q @ B2)
        b += w * (B1.T @ L0 @ a1 + B2.T @ Q @ a2)
    return -np.linalg.solve(H, b)


def test_nominal_law_is_the_minimiser_of_the_approximated_index():
    """(5.5) as generated = argmin J^ computed numerically, at T below Remark 2's bound (L0 PSD):
    relative 1e-9 (the quadrature is exact for these polynomials; what is left is rounding)."""
    m = load("consensus10", protocol="nominal", T=1.5)
    rng = np.random.default_rng(3)
    X = rng.uniform(-1.0, 1.0, size=(len(m.agents), m.sigma))
    u_star = _jhat_minimiser(m, X, 1.5)
    u_law = []
    for i, prog in enumerate(programs(m)):
        meas = {"x" if j == 0 else f"dx{j}": X[i, j] for j in range(m.sigma)}
        for k, _ in m.graph.neighbours(i):
            meas.update({n: X[k, j] for j, n in enumerate(family.input_names(m.sigma, family.neighbour_prefix(k)))})
        u_law.append(ReferenceStep(prog).step(meas)["u"])
    assert np.max(np.abs(np.array(u_law) - u_star)) / np.max(np.abs(u_star)) < 1e-9


def test_L0_of_remark_2(model):
    """Below the bound L0 is symmetric PSD with L0 1 = 0; at T = 2 (above 1.873 s for this graph)
    it has a negative eigenvalue, and `check` says so."""
    L = model.graph.laplacian()
    bound = family.t_bound(3, float(np.linalg.eigvalsh(L)[-1]))
    assert bound == pytest.approx((126 / 5.4729)**0.2, rel=1e-4) and 1.87 < bound < 1.88
    ok = family.L0_matrix(load("consensus10", T=1.5), L)
    ev = np.linalg.eigvalsh((ok + ok.T) / 2)
    assert np.allclose(ok, ok.T, atol=1e-12) and abs(ev[0]) < 1e-12 and ev[1] > 0
    assert np.max(np.abs(ok @ np.ones(10))) < 1e-12
    assert np.linalg.eigvalsh(family.L0_matrix(model, L))[0] < -1
    from lnoc_codegen.api import check

    warn = [f for f in check(model).findings if f.what == "T" and f.level == "warning"]
    assert warn and "indefinite" in warn[0].message


def test_each_agent_sees_only_its_neighbours(model):
    """Agent 1's controller takes its own state and its three neighbours' (2, 6, 10 on the ring
    with chords), nothing else; every agent's inputs are its degree + 1 states."""
    progs = programs(model)
    names = [i.name for i in progs[0].inputs]
    assert names == ["x", "dx1", "dx2", "n2_x", "n2_dx1", "n2_dx2", "n6_x", "n6_dx1", "n6_dx2",
                     "n10_x", "n10_dx1", "n10_dx2"]
    for i, p in enumerate(progs):
        assert len(p.inputs) == 3 * (1 + len(model.graph.neighbours(i)))
        assert p.meta["neighbours"] == [k + 1 for k, _ in model.graph.neighbours(i)]


@pytest.mark.parametrize("graph, field, words", [
    (Graph(10, [(i, i + 1) for i in range(4)] + [(5, 6), (6, 7), (7, 8), (8, 9)]), "graph.edges", "not connected"),
    (Graph(9, [(i, i + 1) for i in range(8)]), "graph.n", "for 10 agents"),
    (Graph(10, [(i, i + 1) for i in range(9)] + [(3, 3)]), "graph.edges[9]", "self-loop"),
    (Graph(10, [(i, i + 1) for i in range(9)] + [(4, 3)]), "graph.edges[9]", "undirected"),
    (Graph(10, [(i, i + 1) for i in range(9)], weights=[1.0] * 8), "graph.weights", "9 edges"),
    (Graph(10, [(i, i + 1) for i in range(9)], weights=[1.0] * 8 + [-2.0]), "graph.weights[8]", "> 0"),
])
def test_bad_graphs_are_refused_naming_the_field(graph, field, words):
    with pytest.raises(ModelError) as err:
        programs(load("consensus10", graph=graph))
    assert err.value.field == field and words in str(err.value)


@pytest.mark.parametrize("T", [0.005, 40.0])
def test_T_outside_the_sampled_stability_range_is_refused(T):
    """At h = 10 ms a tiny T makes beta_j ~ T^(j-3) huge and a large T makes c_0 chi huge: a mode
    of (5.7) leaves the unit circle under sampling, refused with the stable range as the fix."""
    with pytest.raises(ModelError) as err:
        programs(load("consensus10", T=T))
    assert err.value.field == "T" and "choose T in about [" in str(err.value)


def test_bad_aux_values_are_refused():
    with pytest.raises(ModelError) as err:
        programs(load("consensus10", gamma=-1.0))
    assert err.value.field == "aux.gamma"
    m = load("consensus10")
    m.aux.nu = [6.0, -5.0, 1.0]
    with pytest.raises(ModelError) as err:
        programs(m)
    assert err.value.field == "aux.nu" and "Hurwitz" in str(err.value)


@pytest.fixture(scope="module")
def gen(model, tmp_path_factory):
    return generate(model, tmp_path_factory.mktemp("consensus10"))


def test_every_agent_C_equals_the_reference(model, gen):
    """300 recorded closed-loop steps per agent: C double vs Python <= 1e-9, float <= 1e-3 (relative to
    each signal's peak, inputs rounded to float32 first)."""
    run = sil.simulate(model, 3.0, "double", gen=gen, record_inputs=300)
    eq = sil.equivalence(model, gen, run["inputs"])
    assert len(eq["agents"]) == 10 and eq["ok"]
    assert eq["c_double_vs_ref_double_max_rel"] <= 1e-9 and eq["c_float_vs_ref_double_max_rel"] <= 1e-3


def test_nominal_protocol_reaches_consensus_below_1e_3():
    """(5.5) on (5.15), T = 2, h = 10 ms: measured 9.9e-6 at 30 s; the bar is the issue's 1e-3."""
    m = load("consensus10", protocol="nominal")
    run = sil.simulate(m, 30.0, "float", gen=generate(m, None))
    assert not run["diverged"] and run["spread"][-1] < 1e-3 and run["spread"][0] == pytest.approx(3.0)


def test_adaptive_protocol_spread_at_30_s(model, gen):
    """(5.13) + (5.11) with the thesis's gains, seed 0: the spread falls 3 -> ~1.5 (10 s) -> ~0.2 (20 s)
    -> 0.062 (30 s, +-30 %); the issue's 0.05 is not met with gamma = 6 (docs/consensus.md)."""
    run = sil.simulate(model, 30.0, "float", gen=gen)
    s = run["spread"]
    assert not run["diverged"]
    assert s[999] > s[1999] > s[-1] and 0.043 < s[-1] < 0.081


def test_sampled_loop_matches_an_independent_continuous_time_implementation():
    """The thesis's own setting (Euler learning, no box) at h = 1 ms against a separate numpy
    implementation of (5.13) + (5.11) + (5.15) integrated in continuous time (RK4, 1 ms): the agents'
    x agree within 1e-2 over 3 s (the difference is the controller's zero-order hold, O(h))."""
    m = load("consensus10", h=1e-3, scheme="euler", b_box=None)
    run = sil.simulate(m, 3.0, "double", gen=generate(m, None), substeps=1)
    x_ref = _continuous(m, 3.0, 1e-3)
    assert np.max(np.abs(run["x"][-1, :, 0] - x_ref)) < 1e-2
    assert np.max(np.abs(run["x"][0, :, 0] - np.array([a.x0[0] for a in m.agents]))) == 0


def _continuous(m, seconds, dt):
    """x_i(seconds) of the whole closed loop, written from the equations (not from the IR)."""
    n, sig = len(m.agents), m.sigma
    L = m.graph.laplacian()
    c, beta = consensus_law.gains(sig, m.T)
    fns = []
    for a in m.agents:
        fns.append((sp.lambdify([a.states], list(a.phi), "numpy"), np.array(a.omega), float(a.b[0])))
    nu, gam, K1, K2 = m.aux.nu, m.aux.gamma, m.aux.K1, m.aux.K2
    sizes = [len(a.omega) for a in m.agents]

    def rhs(z):
        X, Xh = z[:3 * n].reshape(n, 3), z[3 * n:6 * n].reshape(n, 3)
        W, p = [], 6 * n
        for k in sizes:
            W.append(z[p:p + k])
            p += k
        B = z[p:p + n]
        LX = L @ X
        out_x, out_h, out_w, out_b = np.zeros((n, 3)), np.zeros((n, 3)), [], np.zeros(n)
        for i, (phi_f, om, b) in enumerate(fns):
            phi = np.array(phi_f(X[i]), dtype=float)
            u = (-(c[0] * LX[i, 0] + c[1] * LX[i, 1] + c[2] * LX[i, 2]) - W[i] @ phi
                 - beta[1] * X[i, 1] - beta[2] * X[i, 2]) / B[i]
            out_x[i] = [X[i, 1], X[i, 2], om @ phi + b * u]
            xt = Xh[i] - X[i]
            s = nu[0] * xt[0] + nu[1] * xt[1] + xt[2]
            out_h[i] = [Xh[i, 1], Xh[i, 2], W[i] @ phi + B[i] * u - nu[0] * xt[1] - nu[1] * xt[2] - gam * s]
            out_w.append(-K1 * s * phi)
            out_b[i] = -K2 * s * u
        return np.concatenate([out_x.ravel(), out_h.ravel()] + out_w + [out_b])

    X0 = np.array([a.x0 for a in m.agents], dtype=float)
    z = np.concatenate([X0.ravel(), X0.ravel()] + [np.array(r) for r in m.aux.omega_0]
                       + [np.array([r[0] for r in m.aux.b_0])])
    for _ in range(int(round(seconds / dt))):
        k1 = rhs(z)
        k2 = rhs(z + dt / 2 * k1)
        k3 = rhs(z + dt / 2 * k2)
        k4 = rhs(z + dt * k3)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z[:3 * n].reshape(n, 3)[:, 0]


def test_link_loss_holds_the_last_value_and_counts():
    """5 % of the neighbour values lost (seed 1): about 0.05 x 26 links x 300 steps = 390 losses
    (+-25 %), and the loop still gathers (spread falls below half its start in 3 s)."""
    m = load("consensus10", protocol="nominal")
    run = sil.simulate(m, 3.0, "float", gen=generate(m, None), loss=0.05, seed=1)
    links = sum(len(m.graph.neighbours(i)) for i in range(10))
    assert links == 26
    assert abs(run["losses"].sum() - 0.05 * links * 300) < 0.25 * 0.05 * links * 300
    assert run["spread"][-1] < 0.5 * run["spread"][0]
    with pytest.raises(ModelError) as err:
        sil.simulate(m, 1.0, loss=1.5)
    assert err.value.field == "loss"


def test_cli_sil_json_has_the_consensus_fields():
    """`lnoc sil consensus10 --seconds 2 --json --no-variants`: the family, the spread, per-agent
    equivalence; a short run, so only that the fields are real numbers of the run."""
    proc = subprocess.run([sys.executable, "-m", "host_tools.cli", "sil", "consensus10", "--seconds", "2", "--json",
                           "--no-variants"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert r["system_family"] == "consensus" and r["steps"] == 200 and r["equivalence"]["ok"]
    assert 0 < r["consensus"]["spread_final"] < r["consensus"]["spread_initial"] == pytest.approx(3.0)
    assert set(r["estimates"]) == {f"consensus10_a{i}" for i in range(1, 11)}


def test_cli_generate_writes_every_agent_and_single_controller_commands_refuse(tmp_path):
    """`lnoc generate consensus10 --json`: ten controllers, each its own files; `lnoc soak
    consensus10` (one plant under one controller) refused in one line, exit 2, nothing run."""
    proc = subprocess.run([sys.executable, "-m", "host_tools.cli", "generate", "consensus10", "--out", str(tmp_path),
                           "--json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert [c["name"] for c in doc["controllers"]] == [f"consensus10_a{i}" for i in range(1, 11)]
    assert all((tmp_path / f"consensus10_a{i}.c").exists() for i in range(1, 11))
    proc = subprocess.run([sys.executable, "-m", "host_tools.cli", "soak", "consensus10", "--hours", "1"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "ConsensusModel" in proc.stderr and proc.stderr.count("\n") == 1


USER_MODEL = '''
"""Four second-order agents (carts with friction) on a path, learnt drift and input gains."""
import sympy as sp
from lnoc_codegen.multiagent import Agent, ConsensusAux, ConsensusModel, Graph


def build(seed: int = 0, **overrides):
    agents = []
    for i, (c, b, x0) in enumerate([(0.5, 2.0, 1.0), (1.0, 1.5, -1.0), (0.2, 3.0, 0.5), (0.8, 2.5, -0.2)]):
        x, v = sp.symbols(f"p{i} v{i}", real=True)
        agents.append(Agent(states=[x, v], phi=[v], varphi=[1], omega=[-c], b=[b], x0=[x0, 0.0]))
    args = dict(name="swarm", h=0.01, agents=agents, graph=Graph(4, [(0, 1), (1, 2), (2, 3)]), T=1.0,
                aux=ConsensusAux(gamma=3.0, nu=[2.0, 1.0], K1=2.0, K2=2.0, omega_0=[[0.0]] * 4,
                                 b_0=[[1.0]] * 4, b_box=(0.5, 10.0)))
    args.update(overrides)
    return ConsensusModel(**args)
'''


def test_a_users_consensus_model_file_goes_through_sil_and_pil(tmp_path):
    """A model file the user wrote (second order, four agents, a path; no SCENARIO): `lnoc sil FILE
    --json` proves every agent's C and closes the loop; J is defined (T = 1 < Remark 2's 1.556 s);
    measured spread 2 -> 0.142 at 20 s (bar: below 0.2 and decreasing).  `lnoc pil FILE` runs it as
    four boards (measured PIL / SIL spread 1.000 at 2 s)."""
    path = tmp_path / "swarm.py"
    path.write_text(USER_MODEL)
    proc = subprocess.run([sys.executable, "-m", "host_tools.cli", "sil", str(path), "--seconds", "20", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert r["agents"] == 4 and r["equivalence"]["ok"] and r["J"]["defined"]
    assert r["J"]["T_bound"] == pytest.approx((5 * 2 * 2 / (2 + math.sqrt(2))) ** 0.25, rel=1e-6)
    assert r["consensus"]["spread_initial"] == pytest.approx(2.0) and r["consensus"]["spread_final"] < 0.2
    assert r["true_values"]["swarm_a2"] == {"W1_0_0": -1.0, "W2_0_0": 1.5}
    # and the same file as four boards in simavr (2 s): 0 overruns, the spread as the SIL's
    proc = subprocess.run([sys.executable, "-m", "host_tools.cli", "pil", str(path), "--seconds", "2", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    p = json.loads(proc.stdout)
    assert len(p["boards"]) == 4 and p["overruns"] == 0
    assert abs(p["pil_vs_sil_spread_ratio"] - 1) < 0.05


def test_a_delayed_link_delivers_the_neighbours_state_of_the_period_before():
    """delay = 1: what agent 1 reads as neighbour 2's x at step k is agent 2's own x at step k - 1
    (exactly: the same numbers pass through); its own x is of step k.  Mutation caught: the link
    delivering the current state (delay ignored)."""
    m = load("consensus10", protocol="nominal")
    run = sil.simulate(m, 0.1, "double", gen=generate(m, None), delay=1, record_inputs=10)
    a1, a2 = run["inputs"][0], run["inputs"][1]
    assert [r["n2_x"] for r in a1[1:]] == [r["x"] for r in a2[:-1]]
    assert [r["x"] for r in a1] == [float(v) for v in run["x"][:10, 0, 0]]
    assert a1[1]["n2_x"] != a2[1]["x"]
