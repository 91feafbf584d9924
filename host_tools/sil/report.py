"""The SIL report: equivalence, closed-loop measures, variants side by side, and
what the learning did: whether the estimates approach the scenario's true values,
how much the regressor excited them, and whether they stayed within the bounds
that aux.robust declares (docs/robust-learning.md).

The closed loop runs the float build by default (the chip's arithmetic);
`real="double"` runs the double build.

Excitation of a learning loop (`excitation`): the regressor phi(t) is the vector of
what each learnt estimate's update multiplies the learning error by (W' = -K s phi:
phi1_i and phi2_i u in chapter 3, phi_f and phi_g u per row in chapter 2, sigma_j
and sigma_j u per neuron in chapter 4; StepProgram.meta["regressors"]), evaluated
at every sample of the last final_window seconds.  Its windowed Gram matrix

    G = (1/N) sum_k phi(t_k) phi(t_k)^T

has a smallest eigenvalue lambda_min(G) > 0 exactly when the window excites every
direction of the parameter space (persistent excitation over the window).  With the
learning error quasi-steady (s ~ phi^T W~ / d, d the loop's damping lambda or Kx),
the estimate errors obey W~' ~ -(1/d) K G W~, so the slowest direction converges at
the rate r = lambda_min(K^1/2 G K^1/2) / d: the report gives tau = 1/r and the
verdict "exciting" (tau within the window), "weakly exciting" (tau within the run)
or "not exciting" (convergence to the true values cannot be expected)."""
from __future__ import annotations

import math

import numpy as np

from host_tools.sil.build import generate
from host_tools.sil.equivalence import equivalence
from host_tools.sil.run import run_closed_loop, tracking_measures
from host_tools.scenario import for_run, scenario_of
from lnoc_codegen.api import check
from lnoc_codegen.errors import ModelError
from lnoc_codegen.files import naming
from lnoc_codegen.loader import load
from lnoc_codegen.model import LnocLaw, SystemModel


EQUIVALENCE_STEPS = 20000  # the open-loop replay covers the first 20 s at 1 kHz


def performance_params(model, scenario=None) -> tuple[float, float]:
    """T and Q of J(t) (3.3): the law's, or the scenario's `performance` for a baseline."""
    if isinstance(model.law, LnocLaw):
        return float(model.law.T), float(np.mean(model.law.Q)) if isinstance(model.law.Q, (list, tuple)) \
            else float(model.law.Q)
    return tuple((scenario or scenario_of(model)).performance)


REALS = ("float", "double")


def closed_loop(model, seconds, controller: str, gen, scenario) -> tuple:
    """(Trajectory, "c" or "python"): the C closed loop (host_tools/sil/cloop.py: the generated
    step and the plant's C, ~1e6 samples/s) for the float and double builds when the scenario's
    plant has C, else the Python loop (run.py), which also runs the Python reference ("py").
    Both give the same samples; a noisy scenario draws its noise from another generator in C
    (cloop.py), so its run is statistically equal, not identical."""
    if controller in ("float", "double"):
        from host_tools.sil.cloop import run_c_closed_loop

        try:
            return run_c_closed_loop(model, seconds, controller, gen=gen, scenario=scenario), "c"
        except ModelError as exc:
            if exc.field != "scenario.plant":
                raise
    return run_closed_loop(model, seconds, controller=controller, gen=gen, scenario=scenario), "python"


def closed_loop_summary(model, seconds, gen=None, controller="float", scenario=None):
    """The closed loop and its measures; controller: "float" (the chip's arithmetic,
    the default), "double" or "py"."""
    sc = scenario or scenario_of(model)
    gen = gen or generate(model)
    traj, loop = closed_loop(model, seconds, controller, gen, sc)
    T, Q = performance_params(model, sc)
    tm = tracking_measures(traj, sc.final_window, T, Q)
    J = tm.pop("J_final")
    sat = 0.0
    if model.saturation:
        u = np.stack([traj.outputs[n] for n in gen.program.u_names], axis=1)
        sat = float(np.mean(np.any(np.abs(u) >= model.saturation * (1 - 1e-6), axis=1)))
    est = {s.name: float(traj.states[s.name][-1]) for s in gen.program.estimates()}
    return gen, traj, {"controller_real": controller, "loop": loop, "tracking": tm, "J_final": J, "saturation_fraction": sat,
                       "estimates": est}


class SilReport(dict):
    """The report dict (what --json prints) and, as the attribute `runs`, the closed loop of
    every column of its table: label -> (Trajectory, StepProgram), for the plot.  An attribute,
    not a key, so print_json and the API's dict never carry the trajectories."""

    runs: dict


def sil_report(ref, seconds: float | None = None, seed: int = 0, variants: bool = True,
               sets=(), out_dir=None, real: str = "float") -> tuple[SilReport, object]:
    """ref: a model reference (lnoc_codegen.loader) or an LnocModel; real: the build the
    closed loop runs ("float", the chip's arithmetic, or "double")."""
    if real not in REALS:
        raise ModelError("--real", f"unknown {real!r}", f"use one of {', '.join(REALS)}")
    model = load(ref, seed=seed, sets=sets)
    if isinstance(model, SystemModel):   # several controllers, or a manipulator: its family's SIL
        return system_sil(model).sil_report(model, seconds, seed, variants=variants, out_dir=out_dir, real=real)
    name = model.source.ref if model.source is not None else model.name
    sc, seconds, window_note = for_run(scenario_of(model), model, seconds)
    design = check(model)
    if window_note:
        design.warn("scenario.final_window", window_note)
    gen = generate(model, out_dir)
    gen, traj, summary = closed_loop_summary(model, seconds, gen=gen, scenario=sc, controller=real)
    eq = equivalence(model, gen, traj.inputs[:EQUIVALENCE_STEPS])
    from lnoc_codegen.design import learning_advice, learning_margin

    margins = learning_margin(gen.program, traj.inputs, {**traj.outputs, **states_at_start(traj, gen.program)})
    design.findings += learning_advice(margins, getattr(model.aux, "scheme", "euler"))
    report = SilReport({
        "example": name,
        "seed": seed,
        "controller_real": real,
        "steps": len(traj.t),
        "h": model.h,
        "seconds": seconds,
        "equivalence": eq,
        **summary,
        "flops_per_step": gen.flops["total"],
        "flops": gen.flops,
        "true_values": dict(sc.true_values),
        "design": design.to_dict(),
        "learning_margin": margins,
        "excitation": (exc := excitation(traj, gen.program, sc.final_window, seconds)),
        "identification": identification(traj, gen.program, sc.true_values, sc.final_window, exc),
        "bounds": bounds_report(model, traj, gen.program),
        "law": law_activity(model, traj, gen.program),
        "variants": {},
    })
    runs = {}
    if variants and model.source is not None:
        src = model.source
        for label, spec in getattr(src.module, "VARIANTS", {}).items():
            vref = src.resolve(spec["example"]) if "example" in spec else src.ref
            vsets = list(sets)
            if spec.get("designed"):   # the design procedure's T, C and learning gains (sampled_design.py)
                from host_tools.sil.sampled_design import designed_sets

                vsets += designed_sets(vref, seed)
            vmodel = load(vref, seed=seed, sets=vsets, **spec.get("overrides", {}))
            vgen = generate(vmodel, out_dir=gen.out_dir.parent / f"variant_{_slug(label)}")
            _, vtraj, vsum = closed_loop_summary(vmodel, seconds, gen=vgen, controller=real)
            vsum["design"] = check(vmodel).to_dict()
            vsum["flops_per_step"] = vgen.flops["total"]
            report["variants"][label] = vsum
            runs[label] = (vtraj, vgen.program)
    # the columns of format_report's table, in its order and with its labels
    report.runs = {("LNOC" if runs else name): (traj, gen.program), **runs}
    return report, traj


MOVE_SHARE = 0.01   # of u_max: a law whose |u| never reaches it did not move


def law_activity(model, traj, program) -> dict:
    """Whether the law moved: max |u| over the run against u_max (below MOVE_SHARE of it: it did
    not), and for the state-feedback law (2.26) its authority along the run
    (state_feedback.authority with the estimated M at each sample: the share of its gain the
    regularisation leaves; median below AUTHORITY_MIN: the regularisation held it still)."""
    u = np.stack([np.asarray(traj.outputs[n], dtype=float) for n in program.u_names], axis=1)
    peak = float(np.nanmax(np.abs(u))) if u.size else 0.0
    out = {"max_abs_u": peak, "u_max": float(model.saturation or 0.0)}
    moved = peak >= MOVE_SHARE * float(model.saturation) if model.saturation else peak > 0.0
    why = (f"max |u| {peak:.4g}" + (f" = {peak / float(model.saturation):.3g} of u_max" if model.saturation else ""))
    from lnoc_codegen.model import StateAux

    if isinstance(getattr(model, "aux", None), StateAux):
        from lnoc_codegen.families import state_feedback as sf

        auth = _authority_along(model, traj, program)
        if auth is not None:
            out["authority_median"], out["authority_min"] = float(np.median(auth)), float(np.min(auth))
            why += f", authority median {out['authority_median']:.3g} (min {out['authority_min']:.3g})"
            moved = moved and out["authority_median"] >= sf.AUTHORITY_MIN
    out["moved"] = bool(moved)
    out["verdict"] = ("the law moved: " if moved else "FAILED: the law did not move: ") + why
    return out


def _authority_along(model, traj, program):
    """state_feedback.authority at each sample, M = L_g^ L_f^^(rho-1) h from the law's M_i_j signals."""
    import sympy as sp

    from lnoc_codegen.families import state_feedback as sf
    from lnoc_codegen.symbolic import law_weights

    law = next((b for b in program.blocks if b.name == "law"), None)
    if law is None:
        return None
    defs = dict(law.assigns)
    m = len(program.u_names)
    names = [sp.Symbol(f"M_{i}_{j}", real=True) for i in range(m) for j in range(m)]
    if not all(n in defs for n in names):
        return None
    env = _signal_values(traj, program)
    n = len(traj.t)
    try:
        vals = [_evaluate(sp.sympify(defs[s]), env, n) for s in names]
    except (KeyError, TypeError, ValueError):
        return None
    M = np.stack(vals, axis=1).reshape(n, m, m)
    rho = int(model.relative_degree)
    Q = np.diag([float(v) for v in sf._per(model.law.Q, m)])
    _, kappa = law_weights(rho, model.law.T)
    nu = sf.effective_nu(model.law, rho, sf.model_initial_gain(model))
    reg = (float(model.law.T) * max(float(v) for v in sf._per(model.law.R, m)) + nu) / float(kappa)
    lam = np.array([np.min(np.linalg.eigvalsh(Mk.T @ Q @ Mk)) for Mk in M])
    return lam / (lam + reg)


def system_sil(model):
    """host_tools/sil/<family>.py of a SystemModel: sil_report, format_report, plot."""
    import importlib

    return importlib.import_module(f"host_tools.sil.{model.family}")


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_")[:40]


def format_report(r: dict) -> str:
    eq = r["equivalence"]
    lines = [
        f"SIL {r['example']} (seed {r['seed']}): {r['steps']} steps of h = {r['h']:g} s ({r['seconds']:g} s)",
        "  open-loop replay, max error / signal peak:",
        f"    C double vs Python double  {eq['c_double_vs_ref_double_max_rel']:.3e}  (worst: {eq['c_double_worst_signal']})",
        f"    C float  vs Python double  {eq['c_float_vs_ref_double_max_rel']:.3e}  (worst: {eq['c_float_worst_signal']}; "
        f"tolerance {eq['float_tolerance']:.3e}, derived from the law's conditioning {eq['float_tolerance_derived']:.3e})",
        f"    C float  every step, from the reference's state  {eq['c_float_every_step_max_rel']:.3e}  "
        f"(worst: {eq['c_float_every_step_worst_signal']})",
        f"    replay conditioning: double on inputs perturbed by 1e-7  {eq['replay_sensitivity_1e-7']:.3e}",
        *([f"    replay conditioning: double with its state rounded once a step (x (1 + d), |d| <= 2^-24)  "
           f"{eq['replay_float_rounding_conditioning']:.3e}  (worst: {eq['replay_float_rounding_worst_signal']})"]
          if eq.get("replay_float_rounding_conditioning") is not None else []),
        f"    verdict: {eq['verdict']}",
        f"  FLOPs per step: {r['flops_per_step']}",
        f"  closed loop: the C {r.get('controller_real', 'float')} build"
        + (" (the chip's arithmetic)" if r.get("controller_real", "float") == "float" else "")
        + " against the scenario's plant",
    ]
    columns = {"LNOC" if r["variants"] else r["example"]: r}
    columns.update(r["variants"])
    lines.append(_table(columns, r))
    for f in r["design"]["findings"]:
        if f["what"].startswith("learning loop") or f["what"] == "scenario.final_window":
            lines.append(f"  {f['level'].upper()}: {f['what']}: {f['message']}")
    if r.get("law"):
        lines.append(f"  law: {r['law']['verdict']}")
    if r["true_values"]:
        lines.append("  estimates (final / true): " + ", ".join(
            f"{k} {r['estimates'].get(k, float('nan')):.4g} / {v:.4g}" for k, v in r["true_values"].items()))
    lines += format_learning(r)
    return "\n".join(lines)


def format_learning(r: dict) -> list[str]:
    """The identification verdict, the excitation and the bounds, as report lines."""
    lines = []
    ident = r.get("identification") or {}
    if ident.get("estimates"):
        lines.append(f"  identification: {ident['verdict']}")
        for name, e in ident["estimates"].items():
            lines.append(f"    {name}: relative error {_pct(e['relative_error_initial'])} -> "
                         f"{_pct(e['relative_error_final'])} ({e['verdict']})")
    for loop in r.get("excitation") or []:
        if "error" in loop:
            lines.append(f"  excitation, {loop['loop']}: not measured ({loop['error']})")
            continue
        lines.append(f"  excitation, {loop['loop']} (last {loop['window_seconds']:g} s, {loop['size']} regressors): "
                     f"lambda_min(Gram) {loop['lambda_min']:.3g}, lambda_max {loop['lambda_max']:.3g}; slowest "
                     f"direction tau = {_tau(loop['tau_slowest'])}: {loop['verdict']}")
    b = r.get("bounds") or {}
    if b.get("declared"):
        worst = b.get("outside") or {}
        lines.append("  declared bounds (aux.robust): " + ("every estimate stayed within them" if not worst else
                     "OUTSIDE: " + ", ".join(f"{k} reached {v:.4g}" for k, v in worst.items())))
    return lines


def _pct(v) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{100 * v:.3g} %"


def _tau(v) -> str:
    return "inf" if not math.isfinite(v) else f"{v:.3g} s"


IDENTIFIED = 0.05  # final relative error of an identified estimate


def identification(traj, program, true_values: dict, final_window: float, excitation: list | None = None) -> dict:
    """Whether each estimate with a true value approaches it: its relative error
    |W - W*| / |W*| (absolute when W* = 0) at the start and at the end of the run and
    over the final window.  Verdict per estimate: "identified" (final error <= 5 %),
    "approaching" (final error below half the initial and not growing over the final
    window), "not identified".  The overall verdict says, with `excitation` (the
    loops' measures), whether a miss is a lack of excitation or a biased learning."""
    if not true_values:
        return {}
    nw = max(1, int(round(final_window / traj.h)))
    init = {s.name: float(s.init) for s in program.states}
    out = {}
    for name, true in true_values.items():
        if name not in traj.states:
            out[name] = {"true": float(true), "final": None, "relative_error_initial": None,
                         "relative_error_final": None, "verdict": "not an estimate of this controller"}
            continue
        v = np.asarray(traj.states[name], dtype=float)
        scale = abs(float(true)) if float(true) != 0.0 else 1.0
        err = np.abs(v - float(true)) / scale
        e0 = abs(init.get(name, v[0]) - float(true)) / scale
        e_end = float(err[-1]) if np.isfinite(err[-1]) else math.inf
        e_win = float(err[max(0, len(err) - nw)]) if np.isfinite(err[max(0, len(err) - nw)]) else math.inf
        if e_end <= IDENTIFIED:
            verdict = "identified"
        elif e_end < 0.5 * e0 and e_end <= e_win:
            verdict = "approaching"
        else:
            verdict = "not identified"
        out[name] = {"true": float(true), "initial": init.get(name), "final": float(v[-1]),
                     "relative_error_initial": e0, "relative_error_final": e_end, "verdict": verdict}
    verdicts = [e["verdict"] for e in out.values()]
    if all(v == "identified" for v in verdicts):
        summary = "every estimate is within 5 % of its true value"
    else:
        bad = [k for k, e in out.items() if e["verdict"] != "identified"]
        summary = f"{len(bad)} of {len(out)} estimates not within 5 % of the true value ({', '.join(bad)})"
        measured = [x for x in (excitation or []) if "verdict" in x]
        if measured and all(x["verdict"].startswith("exciting") for x in measured):
            summary += (": the regressor is exciting, so the learning error is biased by what the basis does not "
                        "model (unmodelled dynamics, delay, noise, a differentiator's lag) or by a leakage")
        elif measured:
            summary += ": the regressor does not excite every direction; convergence to the true values cannot be " \
                       "expected from this run"
    return {"estimates": out, "verdict": summary}


def _signal_values(traj, program) -> dict:
    """symbol name -> values per sample, for the inputs and outputs of the program and its
    states as each step starts (a regressor may be a state: the filtered learning's)."""
    env = {}
    for sig in program.inputs:
        env[str(sig.symbol)] = np.array([float(m[sig.name]) for m in traj.inputs])
    for sig in program.outputs:
        if sig.name in traj.outputs:
            env.setdefault(str(sig.symbol), np.asarray(traj.outputs[sig.name], dtype=float))
    env.update({k: v for k, v in states_at_start(traj, program).items() if k not in env})
    return env


def states_at_start(traj, program) -> dict:
    """state name -> its value as each step starts (the recorded states are after each step)."""
    init = {st.name: float(st.init) for st in program.states}
    return {name: np.concatenate([[init.get(name, 0.0)], np.asarray(vals, dtype=float)[:-1]])
            for name, vals in traj.states.items() if name in init}


def regressor_matrix(traj, program, loop: dict, first: int = 0):
    """phi(t_k) of one learning loop (program.meta["regressors"] entry) for samples
    k >= first: (N x p) and the gain of each column."""
    import sympy as sp

    env = {k: v[first:] for k, v in _signal_values(traj, program).items()}
    layer = next(iter(program.layers()), None)
    cols, gains = [], []
    for name, gain, text in loop["estimates"]:
        expr = sp.sympify(text, locals={k: sp.Symbol(k, real=True) for k in env} | (
            {str(layer.sigma): layer.sigma} if layer is not None else {}))
        if layer is not None and layer.sigma in expr.free_symbols:
            sig = _layer_sigma(layer, env)  # N x l
            rest = expr / layer.sigma
            vals = _evaluate(rest, env, sig.shape[0])
            cols.append(sig * vals[:, None])
            gains += [gain] * sig.shape[1]
            continue
        cols.append(_evaluate(expr, env, len(next(iter(env.values()))))[:, None])
        gains.append(gain)
    return np.concatenate(cols, axis=1), np.asarray(gains, dtype=float)


def _evaluate(expr, env, n):
    import sympy as sp

    syms = sorted(expr.free_symbols, key=str)
    missing = [str(x) for x in syms if str(x) not in env]
    if missing:
        raise KeyError(f"the regressor uses {missing}, which are neither inputs nor outputs")
    fn = sp.lambdify(syms, expr, "numpy")
    return np.broadcast_to(np.asarray(fn(*[env[str(x)] for x in syms]), dtype=float), (n,)).copy()


def _layer_sigma(layer, env):
    import sympy as sp

    tables = {sym: np.asarray(vals, dtype=float)[None, :] for sym, vals in layer.tables.values()}
    body = layer.sigma_expr()
    syms = sorted(body.free_symbols, key=str)
    fn = sp.lambdify(syms, body, "numpy")
    args = [tables[x] if x in tables else np.asarray(env[str(x)], dtype=float)[:, None] for x in syms]
    n = len(next(iter(env.values())))
    return np.broadcast_to(np.asarray(fn(*args), dtype=float), (n, layer.count)).copy()


def excitation(traj, program, final_window: float, seconds: float | None = None) -> list[dict]:
    """The windowed Gram matrix of each learning loop's regressor over the last
    final_window seconds (see the module docstring): its extreme eigenvalues, the
    slowest direction's time constant and a verdict."""
    nw = max(1, int(round(final_window / traj.h)))
    first = max(0, len(traj.t) - nw)
    seconds = float(seconds if seconds is not None else len(traj.t) * traj.h)
    out = []
    for loop in program.meta.get("regressors", []):
        try:
            phi, gains = regressor_matrix(traj, program, loop, first)
        except (KeyError, TypeError, ValueError) as exc:
            out.append({"loop": loop["loop"], "error": str(exc)})
            continue
        ok = np.all(np.isfinite(phi), axis=1)
        if not ok.any():
            out.append({"loop": loop["loop"], "error": "the run diverged before the window"})
            continue
        phi = phi[ok]
        G = phi.T @ phi / phi.shape[0]
        eig = np.linalg.eigvalsh(G)
        root = np.sqrt(gains)
        rate = float(max(np.linalg.eigvalsh(root[:, None] * G * root[None, :])[0], 0.0)) / float(loop["damping"])
        tau = 1.0 / rate if rate > 0 else math.inf
        window = phi.shape[0] * traj.h
        if tau <= window:
            verdict = "exciting: the weakest direction converges within the window"
        elif tau <= seconds:
            verdict = "weakly exciting: the weakest direction needs longer than the window, less than the run"
        else:
            verdict = "not exciting: the window does not correct the weakest direction (tau beyond the run)"
        out.append({"loop": loop["loop"], "window_seconds": window, "size": int(phi.shape[1]),
                    "lambda_min": float(max(eig[0], 0.0)), "lambda_max": float(eig[-1]),
                    "rate_slowest": rate, "tau_slowest": tau, "verdict": verdict})
    return out


def bounds_report(model, traj, program) -> dict:
    """The bounds aux.robust declares (lnoc_codegen.design.estimate_bounds) and the
    estimates' extremes over the run; `outside`: the estimates that left them (by
    more than float rounding)."""
    from lnoc_codegen.design import estimate_bounds

    try:
        declared = estimate_bounds(model)
    except ModelError:
        declared = {}
    out = {"declared": {k: list(v) for k, v in declared.items()}, "extremes": {}, "outside": {}}
    for name, (lo, hi) in declared.items():
        cols = [k for k in traj.states if k == name or (k.startswith(name + "_") and k[len(name) + 1:].isdigit())]
        if not cols:
            continue
        vals = np.concatenate([np.asarray(traj.states[k], dtype=float) for k in cols])
        if not np.all(np.isfinite(vals)):  # the run diverged
            out["extremes"][name] = [math.nan, math.nan]
            out["outside"][name] = math.nan
            continue
        vmin, vmax = float(np.min(vals)), float(np.max(vals))
        out["extremes"][name] = [vmin, vmax]
        tol = 1e-6 * max(1.0, abs(lo), abs(hi))
        if vmin < lo - tol:
            out["outside"][name] = vmin
        elif vmax > hi + tol:
            out["outside"][name] = vmax
    return out


def _table(columns: dict, r: dict) -> str:
    rows = [("max |e|", "max_abs_error"), ("min |e|", "min_abs_error"), ("mean |e|", "mean_abs_error"),
            ("mean e (signed)", "mean_error"), ("std e", "std_error"),
            (f"final-window max |e| ({r['tracking']['final_window_seconds']:g} s)", "final_window_max_abs_error")]
    width = max(14, *(len(k) for k in columns))
    head = "  " + f"{'measure':<34}" + "".join(f"{k:>{width + 2}}" for k in columns)
    out = [head]
    for label, key in rows:
        out.append("  " + f"{label:<34}" + "".join(f"{_fmt(c['tracking'][key]):>{width + 2}}" for c in columns.values()))
    out.append("  " + f"{'J_final (3.3)':<34}" + "".join(f"{_fmt(c['J_final']):>{width + 2}}" for c in columns.values()))
    out.append("  " + f"{'saturated fraction':<34}" + "".join(f"{_fmt(c['saturation_fraction']):>{width + 2}}" for c in columns.values()))
    return "\n".join(out)


def _fmt(v) -> str:
    return "diverged" if not math.isfinite(v) else f"{v:.4g}"


def _with_unit(name: str, unit: str) -> str:
    """'theta [rad]'; the bare name when the model declares no unit (never a guessed one)."""
    return f"{name} [{unit}]" if unit else name


U_OVERLAID_MAX = 2      # columns whose u share one axis; more get one axis each
U_ROW_INCHES = 1.2      # the figure's extra height for each further u axis


def sil_figure(traj, r: SilReport):
    """The closed loop of every column of the report's table (r.runs, the table's labels in its
    order, one colour each): the output against the reference, |e| on a log axis and the applied
    input u (overlaid for up to U_OVERLAID_MAX columns, else one axis each, on the same range),
    then the estimates of the main column (traj).  The axes carry the units
    the plant declares (plant.units, through the program's signals); the estimates' axis has
    none, since a model declares no unit for its learnt parameters.  A controller that learns no
    named estimate (model-free: its network's weights) has no estimates panel: three axes."""
    from matplotlib.figure import Figure

    line_styles = ("-", ":", "-.")  # several outputs (or inputs): one line style each

    program = next(iter(r.runs.values()))[1]
    units = program.meta.get("units", {})
    y_names = program.meta["y"]
    estimates = list(r["estimates"])
    # u: one axis for one or two columns; with more, one axis each, stacked (a saturating law's
    # bang-bang traces drawn over each other are unreadable), same y range
    n_u = 1 if len(r.runs) <= U_OVERLAID_MAX else len(r.runs)
    fig = Figure(figsize=(9, (10 if estimates else 7.5) + U_ROW_INCHES * (n_u - 1)))
    ratios = [1, 1] + [1 / n_u ** 0.5] * n_u + ([1] if estimates else [])
    ax = fig.subplots(2 + n_u + (1 if estimates else 0), 1, sharex=True, gridspec_kw={"height_ratios": ratios})
    u_axes = list(ax[2:2 + n_u])
    ax = [ax[0], ax[1], u_axes[0]] + ([ax[-1]] if estimates else [])
    for i, name in enumerate(traj.ref0_names):
        ax[0].plot(traj.t, traj.outputs[name], "k--", lw=1,
                   label=f"reference {y_names[i]}" if len(y_names) > 1 else "reference")
    for k, (label, (run, prog)) in enumerate(r.runs.items()):
        style = dict(color=f"C{k}", lw=1.0, alpha=0.85)
        ys = run.y[:, None] if run.y.ndim == 1 else run.y
        for i, y_name in enumerate(y_names):
            ax[0].plot(run.t, ys[:, i], line_styles[i % 3],
                       label=label if len(y_names) == 1 else f"{label} {y_name}", **style)
        ax[1].semilogy(run.t, np.abs(run.error) + 1e-12, label=label, **style)
        u_ax = u_axes[k] if n_u > 1 else u_axes[0]
        for i, name in enumerate(prog.u_names):
            u_ax.plot(run.t, run.outputs[name], line_styles[i % 3],
                      label=label if len(prog.u_names) == 1 else f"{label} {name}", **style)
    y_units = {units.get(n, "") for n in y_names}
    ax[0].set_ylabel(", ".join(_with_unit(n, units.get(n, "")) for n in y_names))
    ax[1].set_ylabel(_with_unit("|e|", y_units.pop() if len(y_units) == 1 else ""))
    u_label = ", ".join(_with_unit(n, units.get(n, "")) for n in program.u_names)
    for u_ax, column in zip(u_axes, r.runs):
        u_ax.set_ylabel(u_label if n_u == 1 else f"{u_label}\n{column}", fontsize=None if n_u == 1 else 8)
    if n_u > 1:
        lo = min(a.get_ylim()[0] for a in u_axes)
        hi = max(a.get_ylim()[1] for a in u_axes)
        for u_ax in u_axes:
            u_ax.set_ylim(lo, hi)
    if estimates:
        true_values = r.get("true_values") or {}
        for j, name in enumerate(estimates):
            ax[3].plot(traj.t, traj.states[name], label=name, color=f"C{j % 10}")
            if name in true_values:   # the scenario knows it: dashed, in the estimate's colour
                ax[3].axhline(float(true_values[name]), color=f"C{j % 10}", ls="--", lw=1,
                              label=f"{name} true {float(true_values[name]):g}")
        ax[3].set_ylabel(f"estimates ({next(iter(r.runs))})")
        ax[3].legend(fontsize=8, loc="best")
    ax[0].legend(fontsize=8, loc="best")
    if len(program.u_names) > 1:
        ax[2].legend(fontsize=8, loc="best")
    (ax[3] if estimates else u_axes[-1]).set_xlabel("t [s]")
    fig.suptitle(f"SIL {r['example']}")
    fig.tight_layout()
    return fig


def plot(traj, r: SilReport, path: str) -> None:
    """sil_figure as a PNG at `path`."""
    with naming(path):
        sil_figure(traj, r).savefig(path, dpi=90)
