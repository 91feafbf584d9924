"""SIL of a multi-agent consensus model (chapter 5): every agent's generated controller
(C float, C double or the Python reference) against the agents' true dynamics.

The network: at every sample each controller receives its own state and its neighbours'
states.  `delay` (periods) and `loss` (the probability that one neighbour's state of one
period does not arrive; the controller then keeps the last one it had) model a real link;
the defaults (0, 0) are the thesis's ideal exchange.  The plant: each agent's
x^(sigma) = omega . phi(x) + (b . varphi(x)) u by RK4 with `substeps` per period, u held.

J(t) of (5.2) is evaluated on the recorded trajectory, J(t) = int_0^T x^T L0 x + x'^T Q x' dtau
over [t, t + T] (trapezoid), with L0 of Remark 2; above Remark 2's bound on T, L0 is
indefinite and J is reported with `defined: false`.
"""
from __future__ import annotations

import math

import numpy as np
import sympy as sp

from host_tools.sil.build import CController, generate
from host_tools.sil.run import max_rel_error
from lnoc_codegen.api import check
from lnoc_codegen.api import generate as codegen_generate
from lnoc_codegen.errors import ModelError
from lnoc_codegen.families import consensus as family
from lnoc_codegen.files import naming
from lnoc_codegen.pyref import ReferenceStep

REALS = ("float", "double")
EQUIVALENCE_STEPS = 1000  # 10 s at 10 ms
DOUBLE_TOLERANCE = 1e-9
FLOAT_TOLERANCE = 1e-3
SPREAD_LEVELS = (0.05, 1e-3)


def plant_rhs(model):
    """f(X, U) -> X' for the stacked agents' states X (n x sigma) and inputs U (n)."""
    sig = model.sigma
    syms, rates = [], []
    us = sp.symbols(f"u0:{len(model.agents)}", real=True)
    for a, u in zip(model.agents, us):
        syms += list(a.states)
        rates += list(a.states[1:]) + [a.drift() + a.gain() * u]
    fn = sp.lambdify([syms, us], rates, modules="numpy")
    n = len(model.agents)
    return lambda X, U: np.asarray(fn(X.reshape(-1), U), dtype=float).reshape(n, sig)


def controllers(model, kind: str, gen=None):
    """One controller per agent: 'py' (pyref), 'double' or 'float' (the generated C)."""
    if kind == "py":
        from lnoc_codegen.compose import programs

        return [ReferenceStep(p) for p in programs(model)]
    gen = gen or generate(model)
    return [CController(g, kind) for g in gen.codes]


def simulate(model, seconds: float, controller: str = "float", delay: int = 0, loss: float = 0.0, seed: int = 0,
             substeps: int = 10, gen=None, record_inputs: int = 0) -> dict:
    """Close the loop of every agent for `seconds`.  Returns t, x (steps x n x sigma, the state the
    controllers sampled), u (steps x n), spread (max_i x_i - min_i x_i), estimates (agent name ->
    estimate -> final value), losses (per agent, neighbour values held), inputs (the first
    `record_inputs` steps' input dicts per agent, for equivalence)."""
    if not (isinstance(delay, int) and delay >= 0):
        raise ModelError("delay", f"{delay!r} is not a whole number of periods >= 0", "give 0, 1, 2, ...")
    if not (0.0 <= float(loss) < 1.0):
        raise ModelError("loss", f"{loss!r} is not a probability in [0, 1)", "give e.g. 0.05")
    h, n, sig = float(model.h), len(model.agents), model.sigma
    steps = int(round(seconds / h))
    ctrls = controllers(model, controller, gen)
    for c in ctrls:
        c.reset()
    rhs = plant_rhs(model)
    rng = np.random.default_rng(seed)
    X = np.array([a.x0 for a in model.agents], dtype=float)
    nbrs = [model.graph.neighbours(i) for i in range(n)]
    own = family.input_names(sig)
    names = [[family.input_names(sig, family.neighbour_prefix(k)) for k, _ in nb] for nb in nbrs]
    history = [X.copy()] * (delay + 1)        # what the link delivers: the state of `delay` periods ago
    held = [[X[k].copy() for k, _ in nb] for nb in nbrs]
    losses = np.zeros(n, dtype=int)
    xs, us = np.zeros((steps, n, sig)), np.zeros((steps, n))
    inputs = [[] for _ in range(n)]
    for step in range(steps):
        history = history[1:] + [X.copy()]
        sent = history[0]
        U = np.zeros(n)
        for i, c in enumerate(ctrls):
            meas = {nm: float(X[i, j]) for j, nm in enumerate(own)}
            for m, (k, _) in enumerate(nbrs[i]):
                if loss > 0 and rng.random() < loss:
                    losses[i] += 1          # this period's value did not arrive: keep the last one
                else:
                    held[i][m] = sent[k].copy()
                meas.update({nm: float(held[i][m][j]) for j, nm in enumerate(names[i][m])})
            if step < record_inputs:
                inputs[i].append(meas)
            U[i] = c.step(meas)["u"]
        xs[step], us[step] = X, U
        dt = h / substeps
        for _ in range(substeps):
            k1 = rhs(X, U)
            k2 = rhs(X + dt / 2 * k1, U)
            k3 = rhs(X + dt / 2 * k2, U)
            k4 = rhs(X + dt * k3, U)
            X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(X)):
            xs, us = xs[: step + 1], us[: step + 1]
            break
    spread = xs[:, :, 0].max(axis=1) - xs[:, :, 0].min(axis=1)
    estimates = {model.agent_name(i): {s.name: float(c.state_by_name()[s.name]) for s in c.program.states
                                       if s.estimate} for i, c in enumerate(ctrls)}
    return {"t": np.arange(len(xs)) * h, "x": xs, "u": us, "spread": spread, "estimates": estimates,
            "losses": losses, "inputs": inputs, "diverged": bool(len(xs) < steps)}


def bench_inputs(model, steps: int, gen) -> dict:
    """name -> the first `steps` inputs of each agent's controller in the closed loop (C double):
    what `lnoc bench` replays on the simulated chip."""
    run = simulate(model, steps * float(model.h), "double", gen=gen, record_inputs=steps)
    return {model.agent_name(i): ins for i, ins in enumerate(run["inputs"])}


def performance_index(model, traj: dict) -> dict:
    """J(t) of (5.2) on the recorded trajectory at the samples t with t + T inside the run."""
    L = model.graph.laplacian()
    L0 = family.L0_matrix(model, L)
    lam_max = float(np.linalg.eigvalsh(L)[-1])
    bound = family.t_bound(model.sigma, lam_max)
    h, T = float(model.h), float(model.T)
    x, dx = traj["x"][:, :, 0], traj["x"][:, :, 1]
    density = np.einsum("ki,ij,kj->k", x, L0, x) + float(model.zeta) * np.einsum("ki,ki->k", dx, dx)
    w = int(round(T / h))
    csum = np.concatenate([[0.0], np.cumsum((density[1:] + density[:-1]) * h / 2)])
    J = csum[w:] - csum[:-w] if len(density) > w else np.array([])
    samples = {f"{t:g}": float(J[int(round(t / h))]) for t in (0, 1, 2, 5, 10, 20) if int(round(t / h)) < len(J)}
    return {"T": T, "T_bound": bound, "defined": T < bound, "J": J, "at": samples,
            "L0_min_eigenvalue": float(np.linalg.eigvalsh((L0 + L0.T) / 2)[0])}


def consensus_summary(traj: dict, h: float) -> dict:
    spread = traj["spread"]
    out = {"spread_final": float(spread[-1]) if len(spread) else math.inf,
           "spread_initial": float(spread[0]) if len(spread) else math.inf,
           "value_final": float(np.mean(traj["x"][-1, :, 0])) if len(spread) else math.nan,
           "max_abs_u": float(np.max(np.abs(traj["u"]))) if len(spread) else math.inf,
           "diverged": traj["diverged"]}
    for level in SPREAD_LEVELS:   # the first time after which the spread stays below the level
        above = np.nonzero(spread >= level)[0]
        out[f"time_below_{level:g}"] = (None if len(above) and above[-1] == len(spread) - 1
                                        else float((above[-1] + 1) * h) if len(above) else 0.0)
    return out


def equivalence(model, gen, inputs: list[list[dict]]) -> dict:
    """Per agent: the recorded inputs through pyref, C double and C float (inputs rounded to
    float32 first), each signal's error by its peak."""
    from host_tools.sil.equivalence import as_float32

    agents = []
    for g, ins in zip(gen.codes, inputs):
        ins = as_float32(ins)
        runs = {kind: _replay(ctrl, ins) for kind, ctrl in
                (("py", ReferenceStep(g.program)), ("double", CController(g, "double")),
                 ("float", CController(g, "float")))}
        d, dw = max_rel_error(runs["double"], runs["py"])
        f, fw = max_rel_error(runs["float"], runs["py"])
        agents.append({"agent": g.program.name, "steps": len(ins), "double_vs_py": d, "double_worst": dw,
                       "float_vs_py": f, "float_worst": fw})
    dworst = max(agents, key=lambda a: a["double_vs_py"])
    fworst = max(agents, key=lambda a: a["float_vs_py"])
    dmax, fmax = dworst["double_vs_py"], fworst["float_vs_py"]
    ok = dmax <= DOUBLE_TOLERANCE and fmax <= FLOAT_TOLERANCE
    # the keys of the single-plant report (host_tools/sil/equivalence.py; docs/json/sil.schema.json);
    # double_vs_py_max and float_vs_py_max are the same numbers under their old names, kept one
    # release (deprecated in the schema)
    return {"ok": ok, "steps": max(a["steps"] for a in agents),
            "c_double_vs_ref_double_max_rel": dmax, "c_double_worst_signal": f"{dworst['agent']}.{dworst['double_worst']}",
            "c_float_vs_ref_double_max_rel": fmax, "c_float_worst_signal": f"{fworst['agent']}.{fworst['float_worst']}",
            "double_tolerance": DOUBLE_TOLERANCE, "float_tolerance": FLOAT_TOLERANCE, "agents": agents,
            "double_vs_py_max": dmax, "float_vs_py_max": fmax,
            "verdict": (f"every agent: C double vs Python {dmax:.2e} <= {DOUBLE_TOLERANCE:g}, C float {fmax:.2e} <= "
                        f"{FLOAT_TOLERANCE:g}" if ok else
                        f"FAILED: C double vs Python {dmax:.2e} (<= {DOUBLE_TOLERANCE:g}), C float {fmax:.2e} "
                        f"(<= {FLOAT_TOLERANCE:g})")}


def _replay(ctrl, inputs: list[dict]) -> dict:
    ctrl.reset()
    rows = [dict(ctrl.step(m), **{s.name: ctrl.state_by_name()[s.name] for s in ctrl.program.states})
            for m in inputs]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def _scenario(model) -> dict:
    src = getattr(model, "source", None)
    return dict(getattr(src.module, "SCENARIO", {})) if src is not None else {}


def estimate_errors(estimates: dict, true_values: dict) -> dict:
    """Per agent, the largest relative error of its estimates against the true values."""
    out = {}
    for agent, est in estimates.items():
        truth = true_values.get(agent, {})
        errs = [abs(v - truth[k]) / abs(truth[k]) for k, v in est.items() if k in truth and truth[k] != 0]
        out[agent] = max(errs) if errs else None
    return out


def sil_report(model, seconds: float | None = None, seed: int = 0, variants: bool = True, out_dir=None,
               real: str = "float", T_sweep: bool = True) -> tuple[dict, dict]:
    """The consensus SIL: equivalence per agent, the closed loop in `real`, the nominal protocol
    beside it, J(t) of (5.2) for the T of the model's T_SWEEP."""
    if real not in REALS:
        raise ModelError("--real", f"unknown {real!r}", f"use one of {', '.join(REALS)}")
    sc = _scenario(model)
    seconds = float(seconds if seconds is not None else sc.get("seconds", 30.0))
    substeps = int(sc.get("substeps", 10))
    from lnoc_codegen.compose import programs

    progs = programs(model)   # composed once, for the design check and the C
    design = check(model, progs)
    gen = codegen_generate(model, out_dir, programs=progs)
    eq_steps = min(EQUIVALENCE_STEPS, int(round(seconds / model.h)))
    ref_run = simulate(model, eq_steps * model.h, "double", gen=gen, substeps=substeps, record_inputs=eq_steps)
    eq = equivalence(model, gen, ref_run["inputs"])
    traj = simulate(model, seconds, real, gen=gen, substeps=substeps, seed=seed)
    true_values = sc.get("true_values") or family.true_values(model)
    L = model.graph.laplacian()
    ev = np.linalg.eigvalsh(L)
    J = performance_index(model, traj)
    r = {
        "system_family": "consensus", "example": model.source.ref if model.source else model.name, "seed": seed,
        "controller_real": real, "h": float(model.h), "seconds": seconds, "steps": len(traj["t"]),
        "agents": len(model.agents), "protocol": model.protocol, "T": float(model.T),
        "graph": {"doc": model.graph.doc, "edges": [[i + 1, j + 1] for i, j in model.graph.edges],
                  "weights": model.graph.weight_list(), "lambda_2": float(ev[1]), "lambda_n": float(ev[-1])},
        "equivalence": eq,
        "consensus": consensus_summary(traj, float(model.h)),
        "J": {k: v for k, v in J.items() if k != "J"},
        "estimates": traj["estimates"], "true_values": true_values,
        "estimate_max_rel_error": estimate_errors(traj["estimates"], true_values),
        "flops_per_step": {g.program.name: g.flops["total"] for g in gen.codes},
        "design": design.to_dict(),
        "variants": {},
    }
    runs = {"": traj}
    if variants and model.source is not None:
        from lnoc_codegen.loader import load

        for label, spec in getattr(model.source.module, "VARIANTS", {}).items():
            vm = load(model.source.ref, seed=seed, sets=model.source.sets, **spec.get("overrides", {}))
            vtraj = simulate(vm, seconds, real, substeps=substeps, seed=seed, gen=generate(vm, _variant_dir(out_dir, label, vm.name)))
            runs[label] = vtraj
            r["variants"][label] = {"protocol": vm.protocol, "consensus": consensus_summary(vtraj, float(vm.h))}
    if variants and T_sweep and model.source is not None:
        r["T_sweep"] = []
        for T in getattr(model.source.module, "T_SWEEP", ()):
            r["T_sweep"].append(_sweep_point(model, T, seconds, real, substeps, seed, out_dir))
    traj["runs"] = runs
    return r, traj


def _variant_dir(out_dir, label: str, name: str = "consensus10"):
    """A variant's own generated-code directory (the variant has the model's name: its C must not
    overwrite the model's)."""
    import pathlib
    import re

    from lnoc_codegen.api import BUILD_ROOT

    base = pathlib.Path(out_dir) if out_dir is not None else BUILD_ROOT / name / "gen"
    return base / re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_")


def _sweep_point(model, T: float, seconds: float, real: str, substeps: int, seed: int, out_dir) -> dict:
    """One T of Figure 5.4: the adaptive protocol's J(t) of (5.2) and consensus at that T."""
    from lnoc_codegen.loader import load

    try:
        m = load(model.source.ref, seed=seed, sets=model.source.sets, T=float(T))
        traj = simulate(m, seconds, real, substeps=substeps, seed=seed,
                        gen=generate(m, _variant_dir(out_dir, f"T_{T:g}", m.name)))
    except ModelError as exc:
        return {"T": float(T), "refused": str(exc)}
    J = performance_index(m, traj)
    return {"T": float(T), "J_defined": J["defined"], "T_bound": J["T_bound"], "J_at": J["at"],
            "consensus": consensus_summary(traj, float(m.h))}


def format_report(r: dict) -> str:
    c, eq, g = r["consensus"], r["equivalence"], r["graph"]
    lines = [f"{r['example']}: {r['agents']} agents, {r['protocol']} protocol, T = {r['T']:g} s, h = {r['h']:g} s, "
             f"{r['seconds']:g} s in C {r['controller_real']}",
             f"  graph: {g['doc'] or g['edges']} (lambda_2 = {g['lambda_2']:.4g}, lambda_n = {g['lambda_n']:.4g})",
             f"  equivalence: {eq['verdict']}",
             f"  consensus: spread {c['spread_initial']:.4g} -> {c['spread_final']:.3g} at the end; below 0.05 from "
             f"t = {_t(c['time_below_0.05'])}, below 1e-3 from t = {_t(c['time_below_0.001'])}; "
             f"max |u| {c['max_abs_u']:.4g}; agreed value {c['value_final']:.4g}"]
    J = r["J"]
    lines.append(f"  J(t) of (5.2): {'defined' if J['defined'] else 'NOT a performance index'} at T = {J['T']:g} "
                 f"(Remark 2 bound {J['T_bound']:.4g} s; min eig L0 {J['L0_min_eigenvalue']:.3g}); "
                 + ", ".join(f"J({k}) = {v:.4g}" for k, v in J["at"].items()))
    for label, v in r["variants"].items():
        vc = v["consensus"]
        lines.append(f"  {label}: spread -> {vc['spread_final']:.3g}, below 1e-3 from t = {_t(vc['time_below_0.001'])}")
    errs = [e for e in r["estimate_max_rel_error"].values() if e is not None]
    if errs:
        lines.append(f"  estimates: largest relative error per agent, max over agents {max(errs):.3g} "
                     f"(median {float(np.median(errs)):.3g}); consensus does not need them to converge")
    for p in r.get("T_sweep", []):
        if "refused" in p:
            lines.append(f"  T = {p['T']:g}: refused ({p['refused']})")
        else:
            lines.append(f"  T = {p['T']:g}: spread -> {p['consensus']['spread_final']:.3g}; J "
                         f"{'defined' if p['J_defined'] else 'not defined (T above Remark 2 bound)'}: "
                         + ", ".join(f"J({k}) = {v:.4g}" for k, v in p["J_at"].items()))
    for f in r["design"]["findings"]:
        if f["level"] != "info":
            lines.append(f"  {f['level'].upper()}: {f['what']}: {f['message']}")
    return "\n".join(lines)


def _t(v) -> str:
    return "never" if v is None else f"{v:g} s"


def plot(traj: dict, r: dict, path: str) -> None:
    """x_i(t), u_i(t) of the run and the spread of every protocol run, on a log scale."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 8))
    ax = fig.subplots(3, 1, sharex=True)
    t = traj["t"]
    for i in range(traj["x"].shape[1]):
        ax[0].plot(t, traj["x"][:, i, 0], lw=0.8, label=f"x{i + 1}")
        ax[1].plot(t, traj["u"][:, i], lw=0.8)
    ax[0].set_ylabel("x_i")
    ax[1].set_ylabel("u_i")
    for label, run in traj.get("runs", {"": traj}).items():
        ax[2].semilogy(run["t"], np.maximum(run["spread"], 1e-12), label=label or f"{r['protocol']} protocol")
    ax[2].set_ylabel("max x_i - min x_i")
    ax[2].set_xlabel("t [s]")
    ax[2].legend()
    ax[0].legend(ncol=5, fontsize=7)
    fig.suptitle(f"{r['example']}: T = {r['T']:g} s, {r['protocol']} protocol")
    with naming(path):
        fig.savefig(path, dpi=110)
