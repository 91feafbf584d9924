"""Chapter 5: distributed near-optimal consensus of n heterogeneous agents of order sigma.

One controller per agent (`programs`): its inputs are its own state x_i, x_i', .., and the
states of its neighbours on the graph, nothing else; its blocks are

    law (5.13) (blocks/consensus_law.py) -> saturation -> auxiliary system (5.11)

(the auxiliary system is the chapter-3 block (3.8) with rho = order = sigma, alpha = nu,
lambda = gamma, W1 = omega^_i, W2 = b^_i).  The nominal protocol (5.5) is the same law
with the true omega_i, b_i as constants and no auxiliary system.

Design-time conditions (`check`, and `validate` refuses what cannot work):
- Theorem 1: the roots of (5.7), s^sigma + sum_j (chi alpha_j + beta_j) s^j + c_0 chi, for
  chi = n epsilon and every positive eigenvalue of L, in the left half-plane; under sampling
  at h (the chain of integrators held over a period, the law applied at the samples) inside
  the unit circle;
- Theorem 2: the roots of s^(sigma-1) + sum_j beta_j s^(j-1);
- Remark 2: L0 = zeta kappa_4 L (I - kappa_3 L)^-1 exists (is positive semidefinite, with
  the single zero eigenvalue on 1) only for T < ((2 sigma + 1) sigma sigma! / lambda_n)^(1/(sigma+2)).
  Above it the protocol is still (5.5), and still stable when Theorem 1 holds, but J(t) of
  (5.2) is no longer a performance index (L0 is indefinite): reported, not refused.
"""
from __future__ import annotations

import math

import numpy as np
import sympy as sp

from lnoc_codegen import __version__, design, ir
from lnoc_codegen.blocks import consensus_law, saturation, sliding_aux
from lnoc_codegen.blocks.common import num, real
from lnoc_codegen.errors import ModelError
from lnoc_codegen.families.common import finish
from lnoc_codegen.multiagent import PROTOCOLS, ConsensusModel
from lnoc_codegen.names import check_c_identifier
from lnoc_codegen.validate import Facts, hurwitz, is_number

NAME = "consensus"
AUX_TYPES = ()


# -- names ---------------------------------------------------------------------------------------

def input_names(sigma: int, prefix: str = "") -> list[str]:
    """x, dx1, dx2, ... (own), n5_x, n5_dx1, ... (neighbour 5)."""
    return [f"{prefix}x" if j == 0 else f"{prefix}dx{j}" for j in range(sigma)]


def neighbour_prefix(k: int) -> str:
    return f"n{k + 1}_"


# -- validation ----------------------------------------------------------------------------------

def _finite(v) -> bool:
    return is_number(v) and math.isfinite(float(v))


def _positive(field: str, v, fix: str) -> float:
    if not (_finite(v) and float(v) > 0):
        raise ModelError(field, f"must be a finite number > 0, got {v!r}", fix)
    return float(v)


def validate_graph(model: ConsensusModel) -> np.ndarray:
    """The graph: n agents, undirected edges each once, no self-loops, positive weights,
    connected.  Returns L."""
    g, n = model.graph, len(model.agents)
    if not isinstance(g.n, int) or g.n != n:
        raise ModelError("graph.n", f"the graph has {g.n!r} nodes for {n} agents",
                         f"give a graph on n = {n} nodes (one per agent)")
    seen = {}
    for e, edge in enumerate(g.edges):
        if not (isinstance(edge, (tuple, list)) and len(edge) == 2 and all(isinstance(v, int) for v in edge)):
            raise ModelError(f"graph.edges[{e}]", f"{edge!r} is not a pair of agent indices", "give (i, j), 0-based")
        i, j = edge
        if not (0 <= i < n and 0 <= j < n):
            raise ModelError(f"graph.edges[{e}]", f"{edge!r} names an agent outside 0..{n - 1}",
                             f"agents are 0..{n - 1} (0-based)")
        if i == j:
            raise ModelError(f"graph.edges[{e}]", f"({i}, {j}) is a self-loop", "remove it: L has no self-loops")
        key = (min(i, j), max(i, j))
        if key in seen:
            e0 = seen[key]
            what = ("is the reverse of graph.edges[%d]: the graph must be undirected, each edge once" % e0
                    if tuple(g.edges[e0]) != tuple(edge) else f"repeats graph.edges[{e0}]")
            raise ModelError(f"graph.edges[{e}]", f"{edge!r} {what}",
                             "list each undirected edge once (a directed graph is not supported by (5.5))")
        seen[key] = e
    if g.weights is not None:
        if len(g.weights) != len(g.edges):
            raise ModelError("graph.weights", f"{len(g.weights)} weights for {len(g.edges)} edges",
                             "give one weight per edge, or none (all 1)")
        for e, w in enumerate(g.weights):
            _positive(f"graph.weights[{e}]", w, "give a weight a_ij > 0")
    # connected: a breadth-first search from agent 0
    reach, frontier = {0}, [0]
    while frontier:
        i = frontier.pop()
        for k, _ in g.neighbours(i):
            if k not in reach:
                reach.add(k)
                frontier.append(k)
    if len(reach) != n:
        missing = sorted(set(range(n)) - reach)
        raise ModelError("graph.edges", f"the graph is not connected: agents {missing} cannot be reached from agent 0 (0-based, as "
                         "graph.edges)",
                         "add edges that connect every agent (consensus needs a connected graph)")
    return g.laplacian()


def validate(model: ConsensusModel) -> Facts:
    if not isinstance(model, ConsensusModel):
        raise ModelError("model", f"{type(model).__name__} is not a ConsensusModel", "build a ConsensusModel")
    if not model.agents:
        raise ModelError("agents", "no agents", "give at least two agents")
    check_c_identifier("name", model.name, "consensus10", lower=True)
    h = _positive("h", model.h, "give the sampling step in seconds, e.g. 0.01")
    _positive("T", model.T, "give the predictive period T > 0 of (5.2)")
    _positive("zeta", model.zeta, "give Q = zeta I with zeta > 0")
    _positive("epsilon", model.epsilon, "give epsilon > 0 (chi_1 = n epsilon of Theorem 1)")
    if model.protocol not in PROTOCOLS:
        raise ModelError("protocol", f"unknown {model.protocol!r}", f"use one of {PROTOCOLS}")
    if model.saturation is not None:
        _positive("saturation", model.saturation, "give the bound |u_i| <= saturation, or None")
    if not (_finite(model.nu_reg) and model.nu_reg >= 0):
        raise ModelError("nu_reg", f"must be >= 0, got {model.nu_reg!r}", "give 0 (divide by b^ . varphi) or nu > 0")
    sigma = model.agents[0].sigma
    if sigma < 2:
        raise ModelError("agents[0].states", f"order sigma = {sigma}", "give agents of order sigma >= 2")
    for i, a in enumerate(model.agents):
        where = f"agents[{i}]"
        if a.sigma != sigma:
            raise ModelError(f"{where}.states", f"order {a.sigma}, agent 1 has {sigma}",
                             "give every agent the same order sigma (5.1)")
        own = set(a.states)
        for fld, basis, values in (("phi", a.phi, a.omega), ("varphi", a.varphi, a.b)):
            if len(basis) != len(values) or not basis:
                raise ModelError(f"{where}.{fld}", f"{len(basis)} basis functions for {len(values)} parameters",
                                 f"give one {'omega' if fld == 'phi' else 'b'} per basis function (at least one)")
            for e in basis:
                extra = sp.sympify(e).free_symbols - own
                if extra:
                    raise ModelError(f"{where}.{fld}", f"{e} uses {sorted(map(str, extra))}, not the agent's own states",
                                     f"write the basis in {[str(s) for s in a.states]} (5.11 is local to the agent)")
            for v in values:
                if not _finite(v):
                    raise ModelError(f"{where}.{'omega' if fld == 'phi' else 'b'}", f"{v!r} is not a finite number",
                                     "give the true parameter values (the plant the host simulates)")
        if len(a.x0) != sigma or not all(_finite(v) for v in a.x0):
            raise ModelError(f"{where}.x0", f"needs {sigma} finite values, got {list(a.x0)!r}",
                             "give [x(0), x'(0), ...]")
        g0 = float(sp.sympify(a.gain()).subs(dict(zip(a.states, a.x0))))
        if not g0 > 0:
            raise ModelError(f"{where}.b", f"g_i(x_i(0)) = b . varphi = {g0:g} is not > 0 (section 5.1 asks g_i > 0)",
                             "give b and varphi with b . varphi(x) > 0")
    L = validate_graph(model)
    if model.protocol == "adaptive":
        _validate_aux(model, sigma)
    facts = Facts(family=NAME, rho=sigma, n=sigma)
    facts.data["laplacian"] = L
    _check_sampled(model, L, h)
    return facts


def _validate_aux(model: ConsensusModel, sigma: int) -> None:
    a = model.aux
    if a is None:
        raise ModelError("aux", "the adaptive protocol (5.13) needs its auxiliary system (5.11)",
                         "give aux=ConsensusAux(...), or protocol='nominal' (5.5)")
    _positive("aux.gamma", a.gamma, "give gamma > 0 (the thesis: 6)")
    if len(a.nu) != sigma or not all(_finite(v) for v in a.nu) or float(a.nu[-1]) != 1.0:
        raise ModelError("aux.nu", f"needs sigma = {sigma} finite values ending in 1, got {list(a.nu)!r}",
                         "give [nu_0, .., nu_(sigma-2), 1] (the thesis: [6, 5, 1])")
    stable, roots = hurwitz([float(v) for v in reversed(a.nu)])
    if not stable:
        raise ModelError("aux.nu", f"sum nu_c s^c is not Hurwitz (roots {np.round(roots, 4).tolist()})",
                         "choose nu that satisfies the Routh-Hurwitz criterion, e.g. [6, 5, 1]")
    if a.b_box is not None:
        box = a.b_box
        ok = isinstance(box, (tuple, list)) and len(box) == 2 and all(_finite(v) for v in box)
        if not ok or not 0 < float(box[0]) < float(box[1]):
            raise ModelError("aux.b_box", f"{box!r} is not (lo, hi) with 0 < lo < hi",
                             "give e.g. (0.5, 100), or None for no box")
        for i, row in enumerate(a.b_0):
            if any(not float(box[0]) <= float(v) <= float(box[1]) for v in row):
                raise ModelError(f"aux.b_0[{i}]", f"{list(row)} is outside aux.b_box {tuple(box)}",
                                 "draw the initial estimates inside the box, or widen it")
    if a.scheme not in sliding_aux.SCHEMES:
        raise ModelError("aux.scheme", f"unknown {a.scheme!r}", f"use one of {sliding_aux.SCHEMES}")
    n = len(model.agents)
    for fld in ("K1", "K2"):
        gain = getattr(a, fld)
        vals = list(gain) if isinstance(gain, (list, tuple)) else [gain]
        if isinstance(gain, (list, tuple)) and len(vals) != n:
            raise ModelError(f"aux.{fld}", f"{len(vals)} gains for {n} agents", "give one number, or one per agent")
        for v in vals:
            _positive(f"aux.{fld}", v, "give a learning gain > 0 (the thesis: 8)")
    for fld, attr in (("omega_0", "omega"), ("b_0", "b")):
        rows = getattr(a, fld)
        if len(rows) != n:
            raise ModelError(f"aux.{fld}", f"{len(rows)} rows for {n} agents", "give one list per agent")
        for i, (row, agent) in enumerate(zip(rows, model.agents)):
            if len(row) != len(getattr(agent, attr)) or not all(_finite(v) for v in row):
                raise ModelError(f"aux.{fld}[{i}]", f"needs {len(getattr(agent, attr))} finite values, got {list(row)!r}",
                                 f"give one initial estimate per element of agents[{i}].{attr}")
    if model.nu_reg == 0:
        for i, (agent, b0) in enumerate(zip(model.agents, a.b_0)):
            M0 = float(sum(float(v) * sp.sympify(p) for v, p in zip(b0, agent.varphi)).subs(dict(zip(agent.states, agent.x0))))
            if M0 == 0:
                raise ModelError(f"aux.b_0[{i}]", "b^(0) . varphi(x(0)) = 0: the law (5.13) divides by it",
                                 "draw b^(0) so that it is not zero, or give nu_reg > 0")


def modes(model: ConsensusModel, L: np.ndarray) -> list[float]:
    """chi_1 = n epsilon and the positive eigenvalues of L (Theorem 1)."""
    ev = np.linalg.eigvalsh(L)
    return [len(model.agents) * float(model.epsilon)] + [float(v) for v in ev[1:]]


def mode_polynomial(sigma: int, T: float, chi: float) -> list[float]:
    """(5.7): s^sigma + sum_{j>=1} (chi alpha_j + beta_j) s^j + c_0 chi, highest power first."""
    c, beta = consensus_law.gains(sigma, T)
    coeffs = [1.0] + [chi * c[j] + beta[j] for j in range(sigma - 1, 0, -1)] + [c[0] * chi]
    return coeffs


def sampled_radius(sigma: int, T: float, chi: float, h: float) -> float:
    """Spectral radius of one mode of (5.7) under sampling at h: the chain of sigma integrators
    with its input held over the period (zero-order hold), the law's feedback applied at the
    samples."""
    return float(max(abs(np.linalg.eigvals(_closed_loop(sigma, T, chi, h)))))


def t_bound(sigma: int, lam_max: float) -> float:
    """Remark 2: L0 exists for 0 < T < ((2 sigma + 1) sigma sigma! / lambda_n)^(1/(sigma+2))."""
    return ((2 * sigma + 1) * sigma * math.factorial(sigma) / lam_max) ** (1.0 / (sigma + 2))


def stable_T_range(model: ConsensusModel, L: np.ndarray, h: float) -> tuple[float, float] | None:
    """The interval of T (on a log grid) around which every mode is stable under sampling."""
    chis = modes(model, L)
    ok = [T for T in np.geomspace(1e-3, 1e3, 241) if all(_mode_stable(model.sigma, T, c, h) for c in chis)]
    return (float(min(ok)), float(max(ok))) if ok else None


def _mode_stable(sigma: int, T: float, chi: float, h: float) -> bool:
    return hurwitz(mode_polynomial(sigma, T, chi))[0] and sampled_radius(sigma, T, chi, h) < 1


def theorem2_polynomial(sigma: int, T: float) -> list[float]:
    """s^(sigma-1) + sum_j beta_j s^(j-1), highest power first (Theorem 2)."""
    _, beta = consensus_law.gains(sigma, T)
    return [1.0] + [beta[j] for j in range(sigma - 1, 0, -1)]


def _check_sampled(model: ConsensusModel, L: np.ndarray, h: float) -> None:
    """Theorem 1 in continuous time and under sampling at h, and Theorem 2: ModelError on T."""
    sigma, T = model.sigma, float(model.T)
    for chi in modes(model, L):
        continuous = hurwitz(mode_polynomial(sigma, T, chi))[0]
        sampled = sampled_radius(sigma, T, chi, h)
        if not continuous or sampled >= 1:
            rng = stable_T_range(model, L, h)
            where = "in continuous time" if not continuous else f"under sampling at h = {h:g} s (radius {sampled:.4g})"
            fix = (f"choose T in about [{rng[0]:.3g}, {rng[1]:.3g}] s for this graph at this h" if rng
                   else "no T is stable for this graph at this h: reduce h")
            raise ModelError("T", f"the consensus mode chi = {chi:.4g} of (5.7) is unstable {where}", fix)
    if not hurwitz(theorem2_polynomial(sigma, T))[0]:
        raise ModelError("T", "s^(sigma-1) + sum beta_j s^(j-1) is not Hurwitz (Theorem 2)", "choose another T")


def check(model: ConsensusModel, facts: Facts | None = None) -> design.DesignReport:
    facts = facts or validate(model)
    L, sigma, T, h = facts.data["laplacian"], model.sigma, float(model.T), float(model.h)
    rep = design.DesignReport()
    for i, chi in enumerate(modes(model, L)):
        roots = np.roots(mode_polynomial(sigma, T, chi))
        label = "n epsilon" if i == 0 else f"lambda_{i + 1}"
        rep.poles[f"consensus mode (5.7), chi = {label} = {chi:.4g}"] = {
            "continuous": [complex(r) for r in roots], "sampling": "sampled (zero-order hold)",
            "discrete_abs": [abs(complex(z)) for z in np.linalg.eigvals(_closed_loop(sigma, T, chi, h))]}
    roots = hurwitz(theorem2_polynomial(sigma, T))[1]
    rep.poles["Theorem 2: s^(sigma-1) + sum beta_j s^(j-1)"] = {"continuous": [complex(r) for r in roots],
                                                                  "discrete_abs": [abs(1 + h * r) for r in roots]}
    lam_max = float(np.linalg.eigvalsh(L)[-1])
    bound = t_bound(sigma, lam_max)
    msg = (f"T = {T:g} s; Remark 2 needs T < ((2 sigma + 1) sigma sigma! / lambda_n)^(1/(sigma+2)) = {bound:.4g} s "
           f"(lambda_n = {lam_max:.4g})")
    if T < bound:
        rep.info("T", msg + ": L0 exists, J(t) of (5.2) is a performance index")
    else:
        rep.warn("T", msg + ": L0 = zeta kappa_4 L (I - kappa_3 L)^-1 is indefinite, so J(t) of (5.2) is not a "
                 "performance index for this T; the protocol (5.5) is unchanged and stable by Theorem 1")
    if model.protocol == "adaptive":
        design.check_sliding(rep, model.aux.nu, model.aux.gamma, h)
    return rep


def _closed_loop(sigma: int, T: float, chi: float, h: float) -> np.ndarray:
    """One mode's sampled closed loop: [e, e', ..]_{k+1} = (Ad - Bd K) [e, e', ..]_k, with Ad, Bd
    the exact discretisation of sigma integrators under a zero-order hold and K of (5.7)."""
    poly = mode_polynomial(sigma, T, chi)  # e^(sigma) = -K . [e, e', ..]
    K = np.array(list(reversed(poly[1:])))
    Ad = np.array([[h ** (j - i) / math.factorial(j - i) if j >= i else 0.0 for j in range(sigma)] for i in range(sigma)])
    Bd = np.array([h ** (sigma - i) / math.factorial(sigma - i) for i in range(sigma)])
    return Ad - np.outer(Bd, K)


def L0_matrix(model: ConsensusModel, L: np.ndarray | None = None) -> np.ndarray:
    """Remark 2: L0 = zeta kappa_4 L (I - kappa_3 L)^-1 (for the J(t) of (5.2))."""
    L = model.graph.laplacian() if L is None else L
    k3, k4 = consensus_law.kappas(model.sigma, model.T)
    return float(model.zeta) * k4 * L @ np.linalg.inv(np.eye(len(L)) - k3 * L)


# -- composition -----------------------------------------------------------------------------------

def programs(model: ConsensusModel) -> list[ir.StepProgram]:
    facts = validate(model)
    return [agent_program(model, i, facts) for i in range(len(model.agents))]


def agent_program(model: ConsensusModel, i: int, facts: Facts | None = None) -> ir.StepProgram:
    """Agent i's controller (0-based): own state and neighbours' states in, u out."""
    facts = facts or validate(model)
    sigma, agent = model.sigma, model.agents[i]
    own_names = input_names(sigma)
    xs = [real(n) for n in own_names]
    inputs = [ir.Signal(n, s, f"own x^({j})" if j else "own x") for j, (n, s) in enumerate(zip(own_names, xs))]
    sensors = {n: sp.sympify(agent.states[j]) for j, n in enumerate(own_names)}
    neighbours = []
    for k, w in model.graph.neighbours(i):
        names = input_names(sigma, neighbour_prefix(k))
        syms = [real(n) for n in names]
        inputs += [ir.Signal(n, s, f"neighbour {k + 1}'s x^({j})" if j else f"neighbour {k + 1}'s x")
                   for j, (n, s) in enumerate(zip(names, syms))]
        sensors.update({n: sp.sympify(model.agents[k].states[j]) for j, n in enumerate(names)})
        neighbours.append((w, syms))
    to_own = dict(zip(agent.states, xs))
    phi1 = [sp.sympify(p).xreplace(to_own) for p in agent.phi]
    phi2 = [sp.sympify(p).xreplace(to_own) for p in agent.varphi]
    adaptive = model.protocol == "adaptive"
    states = []
    if adaptive:
        W1 = [real(f"W1_0_{j}") for j in range(len(phi1))]
        W2 = [real(f"W2_0_{j}") for j in range(len(phi2))]
        states += [ir.State(str(w), w, float(v), "estimate of omega_i (5.11)", estimate=True)
                   for w, v in zip(W1, model.aux.omega_0[i])]
        states += [ir.State(str(w), w, float(v), "estimate of b_i (5.11)", estimate=True)
                   for w, v in zip(W2, model.aux.b_0[i])]
    else:
        W1, W2 = [num(v) for v in agent.omega], [num(v) for v in agent.b]
    spec = consensus_law.ConsensusLawSpec(sigma=sigma, T=float(model.T), nu_reg=float(model.nu_reg))
    lblock, u_raw, f1, M, phi1, phi2 = consensus_law.build(spec, xs=xs, neighbours=neighbours, W1=W1, phi1=phi1,
                                                           W2=W2, phi2=phi2)
    blocks = [lblock]
    if model.saturation is not None:
        sblock, u = saturation.build(u_raw, float(model.saturation))
    else:
        sblock = ir.Block("saturation", "no saturation")
        u = sblock.assign(real("u"), u_raw)
    blocks.append(sblock)
    outputs = [ir.Signal("u", u, "applied input (saturated)"), ir.Signal("u_raw", u_raw, "protocol output"),
               ir.Signal("coupling", real("law_coupling"), "sum_k a_ik sum_j c_j (x_i^(j) - x_k^(j))")]
    if adaptive:
        a = model.aux
        yhat = [real(f"aux_yhat{j}") for j in range(sigma)]
        states += [ir.State(str(s), s, float(v), f"auxiliary x^_i^({j}) (5.11)")
                   for j, (s, v) in enumerate(zip(yhat, agent.x0))]
        k1, k2 = a.per_agent(a.K1, i), a.per_agent(a.K2, i)
        aspec = sliding_aux.SlidingAuxSpec(
            rho=sigma, order=sigma, alpha=tuple(a.nu), lam=float(a.gamma), h=float(model.h), scheme=a.scheme,
            W1=sliding_aux.Learning(basis=phi1, estimates=W1, gains=[k1] * len(W1), adapt=[True] * len(W1)),
            W2=sliding_aux.Learning(basis=phi2, estimates=W2, gains=[k2] * len(W2), adapt=[True] * len(W2),
                                    box=[tuple(a.b_box)] * len(W2) if a.b_box is not None else ()))
        ablock, s, _ = sliding_aux.build(aspec, ys=xs, yhat=yhat, u=u, f1=f1, M=M)
        blocks.append(ablock)
        outputs.append(ir.Signal("s", s, "sliding variable s_i (5.10)"))
    name = model.agent_name(i)
    prog = ir.StepProgram(
        name=name, h=float(model.h), inputs=inputs, outputs=outputs, states=states, phases=[], blocks=blocks,
        tick=real("k"), u_max=float(model.saturation or 0.0),
        meta={"model": name, "system": model.name, "agent": i + 1, "hash": fingerprint(model), "version": __version__,
              "rho": sigma, "law": f"consensus ({model.protocol})", "family": NAME,
              "neighbours": [k + 1 for k, _ in model.graph.neighbours(i)]},
        sensors=sensors)
    if adaptive:
        energy = sum(k1 * p**2 for p in phi1) + sum(k2 * (p * u) ** 2 for p in phi2)
        prog.learning.append(("s_i (5.11)", model.h * energy, float(model.aux.gamma)))
    return finish(prog)


def true_values(model: ConsensusModel) -> dict:
    """Per agent controller, what each estimate should learn: the agents' own omega and b."""
    return {model.agent_name(i): {**{f"W1_0_{j}": float(w) for j, w in enumerate(a.omega)},
                                  **{f"W2_0_{j}": float(w) for j, w in enumerate(a.b)}}
            for i, a in enumerate(model.agents)}


def fingerprint(model: ConsensusModel) -> str:
    import hashlib

    text = repr((model.h, model.T, model.zeta, model.protocol, model.saturation, model.nu_reg,
                 [(a.states, a.phi, a.varphi, a.omega, a.b, a.x0) for a in model.agents],
                 (model.graph.n, model.graph.edges, model.graph.weights), model.aux))
    return hashlib.sha256(text.encode()).hexdigest()[:12]
