"""Design for the sampled loop: T, C and the learning gains for a given h, u_max and
reference (`lnoc check MODEL --design`), docs/discretisation.md made into a procedure.

The thesis designs in continuous time.  At a sample period h three things break, and each
has a rule here, stated with its margin:

1. The law's horizon T.  The closed-loop error polynomial (3.14) has roots s = mu / T (mu the
   roots for T = 1; rho = 2: -1.25 +- 1.33j).  Under the sampled law they must stay inside the
   unit circle (T > T_min, `lnoc check`) and, to behave like the continuous design, be slow
   against the sampling: |s| h <= POLE_STEP (0.2 rad a sample: z = 1 + s h within 2 % of
   exp(s h), ~30 samples per closed-loop time constant).  T = max(T, max|mu| h / POLE_STEP),
   rounded up on the 1-1.5-2-3-5-7.5 series.
2. The differentiator's gain C.  z2 changes by at most 1.1 C a second, so C must exceed
   |y_d''|max / 1.1 (the `lnoc check` bound) with room for the plant's own acceleration:
   C = REACH_MARGIN (3) x |y_d''|max / 1.1, rounded up on the 1-2-5 series; never lowered.
3. The learning gains.  Explicit Euler of a learning loop is stable only while
   h K ||phi||^2 < d (lnoc_codegen/design.py `learning_margin`); evaluated along the designed
   loop's own closed-loop run on the scenario's plant, K1 and K2 are scaled by the largest
   1-2-5 factor that keeps the ratio <= LEARNING_RATIO (0.5).

The result is a list of `--set` options (the same ones `lnoc sil`, `build` and `sweep` take)
and the closed loop of the model and of the designed model side by side."""
from __future__ import annotations

import functools
import math

import numpy as np

from lnoc_codegen.errors import ModelError

POLE_STEP = 0.2
REACH_MARGIN = 3.0
LEARNING_RATIO = 0.5
NOISE_SHARE = 0.25      # rule 1b: of u_max, what the differentiator's quantisation noise may take
LEARNING_RATE = 16.0    # rule 3, filtered learning: 1/s on each regressor
GAIN_TOLERANCE = 0.05   # rule 3: a gain within this of the rule's is kept
T_SERIES = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 7.5)
C_SERIES = (1.0, 2.0, 5.0)


def round_up(x: float, series=T_SERIES) -> float:
    """The smallest value of series x 10^k that is >= x."""
    if not (x > 0 and math.isfinite(x)):
        raise ValueError(f"round_up needs a positive finite number, got {x!r}")
    k = math.floor(math.log10(x))
    for decade in (k, k + 1):
        for m in series:
            v = float(f"{m * 10.0 ** decade:.12g}")
            if v >= x * (1 - 1e-12):
                return v
    return float(f"{series[0] * 10.0 ** (k + 2):.12g}")  # pragma: no cover


def round_down(x: float, series=C_SERIES) -> float:
    """The largest value of series x 10^k that is <= x."""
    k = math.floor(math.log10(x))
    for decade in (k, k - 1):
        for m in reversed(series):
            v = float(f"{m * 10.0 ** decade:.12g}")
            if v <= x * (1 + 1e-12):
                return v
    return float(f"{series[-1] * 10.0 ** (k - 2):.12g}")  # pragma: no cover


def horizon_rule(rho: int, h: float) -> dict:
    """Rule 1: T_min (sampling stability) and T_design (|s| h <= POLE_STEP)."""
    from lnoc_codegen.symbolic import error_polynomial

    mu = np.roots(error_polynomial(rho, 1.0))
    ratio = float(np.min(-2 * mu.real / np.abs(mu) ** 2))
    return {"mu": [complex(m) for m in mu], "T_min": h / ratio,
            "T_design": round_up(float(np.max(np.abs(mu))) * h / POLE_STEP)}


def sampled_poles(rho: int, T: float, h: float) -> list[float]:
    """|z| = |1 + h s| of the error dynamics at T (the Euler map `lnoc check` uses)."""
    from lnoc_codegen.symbolic import error_polynomial

    return [float(abs(1 + h * r)) for r in np.roots(error_polynomial(rho, T))]


def design(ref, seed: int = 0, sets=(), seconds: float | None = None) -> dict:
    """The designed configuration of the model `ref` and its closed loop beside the model's.

    Every family with an LnocLaw: the sliding-mode (chapter 3), the state-feedback (chapter 2,
    vector references) and the model-free (chapter 4).  The rules (module docstring) give
    `--set` options; their closed loops run on the scenario's plant."""
    from lnoc_codegen.loader import load
    from lnoc_codegen.model import LnocLaw

    model = load(ref, seed=seed, sets=sets)
    if not isinstance(model.law, LnocLaw):
        raise ModelError("--design", f"{model.name} has no LNOC law (it is a {type(model.law).__name__})",
                         "design a model whose law is LnocLaw (chapters 2-4)")
    h, rho = float(model.h), int(model.relative_degree)
    before = _closed_loop(model, seconds)
    rows, new_sets = [], []
    C_new = _differentiator_rule(model, rows, new_sets)
    T_lo, T_hi, why = _horizon_bounds(model, before, C_new)
    candidates = [T for T in _series_between(T_lo, T_hi)] or [T_lo]
    # the learning gains on the loop at the first candidate, then the candidate that tracks best
    # with them (one run each)
    trial = load(ref, seed=seed, sets=[*sets, *new_sets, *_T_set(model, candidates[0])])
    first = _closed_loop(trial, seconds)
    gain_rows = []
    gain_sets = _learning_rule(trial, first, gain_rows)
    runs = {candidates[0]: first} if not gain_sets else {}
    for T in candidates:
        if T not in runs:
            runs[T] = _closed_loop(load(ref, seed=seed, sets=[*sets, *new_sets, *_T_set(model, T), *gain_sets]),
                                   seconds)
    scores = {T: r["summary"]["mean_abs_error"] for T, r in runs.items()}
    T1 = min(candidates, key=lambda T: (scores[T] if math.isfinite(scores[T]) else math.inf, T))
    h_, rho_ = float(model.h), int(model.relative_degree)
    T0 = float(model.law.T)
    if len(candidates) > 1:
        why += ("; of " + ", ".join(f"{T:g}" for T in candidates) + " s (the series between), the closed loop on "
                "the scenario's plant tracks best at " + f"{T1:g} s (mean |e| "
                + ", ".join(f"{scores[T]:.4g}" for T in candidates) + ")")
    rows.append({"field": "law.T", "was": T0, "now": T1,
                 "why": f"{why}; |z| {max(sampled_poles(rho_, T0, h_)):.4f} -> {max(sampled_poles(rho_, T1, h_)):.4f}"})
    new_sets += _T_set(model, T1)
    _regularisation_rule(model, T1, rows, new_sets)
    rows += gain_rows
    new_sets += gain_sets
    designed = load(ref, seed=seed, sets=[*sets, *new_sets])
    after = runs.get(T1) if not any(r.startswith("law.nu") for r in new_sets) and T1 in runs else None
    after = after or (_closed_loop(designed, seconds) if new_sets else before)
    return {"model": model.name, "h": h, "u_max": model.saturation, "rho": rho, "sets": new_sets, "rules": rows,
            "closed_loop": {"model": before["summary"], "designed": after["summary"]},
            "learning_margin_designed": _margins(after)}


def _peak(model) -> float:
    """|y_d''|max of the reference: a Setpoint's prefilter, else the largest over the outputs."""
    from lnoc_codegen.design import _peak_second_derivative
    from lnoc_codegen.model import Setpoint

    rho = int(model.relative_degree)
    if isinstance(model.reference, Setpoint):
        from lnoc_codegen.blocks import prefilter

        sp_ = model.reference
        return prefilter.peak_derivative(rho, sp_.bandwidth, sp_.hi - sp_.lo, min(2, rho))
    refs = model.reference if isinstance(model.reference, (list, tuple)) else [model.reference]
    return max(_peak_second_derivative(r) for r in refs)


def _differentiator_rule(model, rows, new_sets):
    """Rule 2: C = REACH_MARGIN |y_d''|max / 1.1 rounded up on C_SERIES, never lowered; returns
    the designed C of derivatives[1] (None without a differentiator)."""
    from lnoc_codegen.model import Differentiator

    C_new = None
    derivatives = getattr(model, "derivatives", {}) or {}
    if not any(isinstance(src, Differentiator) for src in derivatives.values()):
        return None
    peak = _peak(model)
    for j, src in sorted(derivatives.items()):
        if not isinstance(src, Differentiator):
            continue
        need = REACH_MARGIN * peak / 1.1
        C1 = max(float(src.C), round_up(need, C_SERIES)) if need > 0 else float(src.C)
        rows.append({"field": f"derivatives.{j}.C", "was": float(src.C), "now": C1,
                     "why": f"|y_d''| reaches {peak:.4g}: z2 follows at most 1.1 C; {REACH_MARGIN:g} x "
                            f"{peak:.4g} / 1.1 = {need:.4g}"})
        if C1 != float(src.C):
            new_sets.append(f"derivatives.{j}.C={C1:g}")
        if j == 1:
            C_new = C1
    return C_new


def _horizon_bounds(model, before, C) -> tuple:
    """Rule 1 (the error poles under sampling: T >= T_design, and never below the model's T)
    and rule 1b (the sensor's resolution: an upper candidate T_noise); (T_lo, T_hi, why)."""
    h, rho = float(model.h), int(model.relative_degree)
    rule = horizon_rule(rho, h)
    T_lo = max(float(model.law.T), rule["T_design"])
    why = (f"error poles s = mu/T sampled at h = {h:g} s: |s| h <= {POLE_STEP} needs T >= "
           f"{rule['T_design']:.4g} s (sampling-stable above T_min = {rule['T_min']:.4g} s)")
    noise = resolution_rule(model, before, C)
    T_hi = T_lo
    if noise is not None:
        why += f"; {noise['why']}"
        T_hi = max(T_lo, noise["T"])
    return T_lo, T_hi, why


def _series_between(lo: float, hi: float) -> list:
    """The T_SERIES values in [lo, hi] (lo itself first, whether on the series or not)."""
    out, x = [lo], lo
    while True:
        x = round_up(x * (1 + 1e-9))
        if x > hi * (1 + 1e-12):
            return out
        out.append(x)


def _T_set(model, T) -> list:
    return [] if T == float(model.law.T) else [f"law.T={T:g}"]


def resolution_rule(model, run, C) -> dict | None:
    """Rule 1b: the velocity the law damps on comes from the differentiator (3.16) on an output
    quantised by q (the I/O map's sensor step, e.g. 2 pi / CPR); Levant's accuracy on such a
    signal is about sqrt(1.1 C q), and the law multiplies it by g_(rho-1) / |M| = c / (T |M|) (M
    the input gain the auxiliary system learnt on the model's own run).  T is chosen so that
    this noise spends at most NOISE_SHARE of the actuator's range u_max:
    T >= c sqrt(1.1 C q) / (NOISE_SHARE u_max |M|), rounded up on T_SERIES.  None where it does
    not apply (no quantised sensor on the output, no differentiator, no saturation, rho != 2)."""
    from lnoc_codegen.model import SlidingModeAux

    q = output_quantum(model)
    if not q or C is None or not model.saturation or int(model.relative_degree) != 2:
        return None
    if not isinstance(model.aux, SlidingModeAux):   # chapter 4's F' is held at d0 by its projection
        return None
    M = learnt_input_gain(model, run)
    if not M:
        return None
    from lnoc_codegen.symbolic import law_weights

    v, kappa = law_weights(2, 1.0)
    c = float(v[1] / kappa)                      # g_1 = c / T
    sigma = math.sqrt(1.1 * float(C) * q)
    need = c * sigma / (NOISE_SHARE * float(model.saturation) * M)
    return {"T": round_up(need), "sigma": sigma, "M": M,
            "why": (f"the output's sensor step q = {q:.4g} through the differentiator (C = {C:g}) is ~sqrt(1.1 C q) = "
                    f"{sigma:.3g} of y' noise, times g1 / |M| = {c:g} / (T x {M:.4g}); <= {NOISE_SHARE:g} of "
                    f"u_max = {float(model.saturation):g} needs T >= {need:.4g} s")}


def output_quantum(model) -> float:
    """The step of the output's sensor in the I/O map (0 without one)."""
    io = getattr(model, "io", None)
    sensor = getattr(io, "inputs", {}).get(getattr(model, "output_name", "")) if io is not None else None
    scale = getattr(sensor, "scale", None)
    return float(scale) if isinstance(scale, (int, float)) and scale > 0 else 0.0


def learnt_input_gain(model, run) -> float:
    """|W2^ phi2| at the end of the run (constant phi2, chapter 3) or F'_used (chapter 4); 0 where
    the model has neither."""
    import sympy as sp

    traj = run["traj"]
    aux = model.aux
    if hasattr(aux, "phi2") and all(sp.sympify(p).is_number for p in aux.phi2):
        vals = [traj.states.get(f"W2_0_{i}") for i in range(len(aux.phi2))]
        if all(v is not None for v in vals):
            return abs(sum(float(np.asarray(v)[-1]) * float(p) for v, p in zip(vals, aux.phi2)))
    if "Fp_used" in traj.outputs:
        return abs(float(np.asarray(traj.outputs["Fp_used"])[-1]))
    return 0.0


def _regularisation_rule(model, T, rows, new_sets) -> None:
    """Rule 4 (state feedback): (2.26) adds (T R + nu I) / kappa to M^T Q M, kappa ~ T^(2 rho + 1):
    a fixed nu that is negligible at one T takes the law's authority at a smaller one.  The rule
    keeps the authority at x(0) (state_feedback.authority) >= state_feedback.AUTHORITY_MIN by taking the family's
    scaled default nu (LnocLaw.nu = None) when the model's own nu leaves less."""
    import dataclasses

    from lnoc_codegen.families import state_feedback as sf
    from lnoc_codegen.model import StateAux

    if not isinstance(model.aux, StateAux):
        return
    M0 = sf.model_initial_gain(model)
    rho = int(model.relative_degree)
    law_T = dataclasses.replace(model.law, T=T)
    nu = sf.effective_nu(law_T, rho, M0)
    auth = sf.authority(law_T, rho, M0, nu)
    if model.law.nu is not None and auth < sf.AUTHORITY_MIN:
        scaled = sf.effective_nu(dataclasses.replace(law_T, nu=None), rho, M0)
        rows.append({"field": "law.nu", "was": float(model.law.nu), "now": scaled,
                     "why": f"at T = {T:g} s nu / kappa takes the law's authority to {auth:.3g} (u scaled by that at "
                            f"x(0)); the scaled default keeps {sf.authority(law_T, rho, M0, scaled):.3g}"})
        new_sets.append(f"law.nu={scaled:.6g}")
    else:
        rows.append({"field": "law.nu", "was": None, "now": None,
                     "why": f"the law keeps {auth:.3g} of its authority at x(0) (>= {sf.AUTHORITY_MIN:g}): unchanged"})


def _learning_rule(designed, run, rows) -> list:
    """Rule 3 on the designed loop's own run; returns the `--set` options it adds."""
    aux = designed.aux
    if getattr(aux, "filter", None) is not None:
        return _normalised_gains(designed, run, rows)
    if getattr(aux, "scheme", "euler") != "euler":
        rows.append({"field": "aux", "was": None, "now": None,
                     "why": f"the {aux.scheme} learning is stable at any gain (h K ||phi||^2 < damping binds explicit "
                            "Euler only): unchanged"})
        return []
    names = [f for f in ("K1", "K2", "Kf", "Kg") if hasattr(aux, f)]
    scalar = [f for f in ("gamma",) if hasattr(aux, f) and not names]
    margins = _margins(run)
    worst = max((m["max_ratio"] for m in margins), default=None)
    if worst is None:
        rows.append({"field": "aux", "was": None, "now": None,
                     "why": "the learning margin could not be evaluated on the designed run: unchanged"})
        return []
    if not (names or scalar) or worst <= LEARNING_RATIO:
        rows.append({"field": ", ".join(f"aux.{n}" for n in names + scalar) or "aux", "was": None, "now": None,
                     "why": f"h K ||phi||^2 reaches {worst:.3g} x the damping on the designed run "
                            f"(<= {LEARNING_RATIO}): unchanged"})
        return []
    f = round_down(LEARNING_RATIO / worst)
    out = []
    for name in names + scalar:
        old = getattr(aux, name)
        why = f"h K ||phi||^2 reached {worst:.3g} x the damping on the designed run; x {f:g} keeps it <= {LEARNING_RATIO}"
        if name in scalar:
            new = float(f"{float(old) * f:.6g}")
            rows.append({"field": f"aux.{name}", "was": float(old), "now": new, "why": why})
            out.append(f"aux.{name}={new:g}")
            continue
        old = [float(v) for v in old]
        new = [float(f"{v * f:.6g}") for v in old]
        rows.append({"field": f"aux.{name}", "was": old, "now": new, "why": why})
        out.append(f"aux.{name}=[{', '.join(f'{v:g}' for v in new)}]")
    return out


def _normalised_gains(designed, run, rows) -> list:
    """Rule 3 for the filtered learning (model.SlidingModeAux.filter = a): every estimate's gain
    K = LEARNING_RATE a / mean(chi^2) over the run after its first eighth (chi its filtered
    regressor), so that each learns at LEARNING_RATE on its own regressor whatever its units
    (a normalised gradient, Ioannou & Sun 1996, section 4.3); rounded to 3 digits, and kept where
    within GAIN_TOLERANCE of the model's (so that a designed model is its own design)."""
    from host_tools.sil.report import regressor_matrix

    prog, traj = run["program"], run["traj"]
    loop = prog.meta["regressors"][0]
    phi, _ = regressor_matrix(traj, prog, loop, first=len(traj.t) // 8)
    power = np.mean(phi * phi, axis=0)
    a = float(loop["damping"])
    want = {name: float(f"{LEARNING_RATE * a / p:.3g}") for (name, _, _), p in zip(loop["estimates"], power) if p > 0}
    aux = designed.aux
    out = []
    for field, names, now in (("K1", [f"W1_0_{i}" for i in range(len(aux.K1))], list(aux.K1)),
                              ("K2", [f"W2_0_{i}" for i in range(len(aux.K2))], list(aux.K2))):
        new = [want.get(n, float(k)) for n, k in zip(names, now)]
        if all(abs(x - float(k)) <= GAIN_TOLERANCE * abs(x) for x, k in zip(new, now)):
            new = [float(k) for k in now]
        rows.append({"field": f"aux.{field}", "was": [float(k) for k in now], "now": new,
                     "why": f"rate {LEARNING_RATE:g} /s on each regressor: K = {LEARNING_RATE:g} a / mean chi^2, "
                            f"a = {a:g}"})
        if new != [float(k) for k in now]:
            out.append(f"aux.{field}=[{', '.join(f'{v:g}' for v in new)}]")
    dz = getattr(aux, "dead_zone", None)
    if dz is not None and "Wd_0_0" in want:
        new = want["Wd_0_0"]
        if abs(new - float(dz.K)) <= GAIN_TOLERANCE * abs(new):
            new = float(dz.K)
        rows.append({"field": "aux.dead_zone.K", "was": float(dz.K), "now": new,
                     "why": f"rate {LEARNING_RATE:g} /s on its regressor, as K1, K2"})
        if new != float(dz.K):
            out.append(f"aux.dead_zone.K={new:g}")
    return out


@functools.lru_cache(maxsize=None)
def designed_sets(ref: str, seed: int = 0) -> tuple:
    """The `--set` options of the designed configuration of a model reference (the one place
    the SIL comparison, the sweep's study and the demo take it from)."""
    return tuple(design(ref, seed=seed)["sets"])


def _closed_loop(model, seconds):
    from host_tools.sil.report import closed_loop_summary
    from host_tools.scenario import scenario_of

    sc = scenario_of(model)
    gen, traj, summary = closed_loop_summary(model, float(seconds if seconds is not None else sc.seconds))
    u = np.stack([np.asarray(traj.outputs[n], dtype=float) for n in gen.program.u_names], axis=1)
    keep = {"mean_abs_error": summary["tracking"]["mean_abs_error"],
            "final_window_max_abs_error": summary["tracking"]["final_window_max_abs_error"],
            "J_final": summary["J_final"], "saturation_fraction": summary["saturation_fraction"],
            "max_abs_u": float(np.nanmax(np.abs(u))) if u.size else 0.0}
    return {"program": gen.program, "traj": traj, "summary": keep}


def _margins(run) -> list:
    from host_tools.sil.report import states_at_start
    from lnoc_codegen.design import learning_margin

    return learning_margin(run["program"], run["traj"].inputs,
                           {**run["traj"].outputs, **states_at_start(run["traj"], run["program"])})


def format_design(d: dict) -> str:
    lines = [f"design for the sampled loop of {d['model']} (h = {d['h']:g} s, rho = {d['rho']}, "
             f"u_max = {d['u_max']}):"]
    for r in d["rules"]:
        if r["was"] is None:
            lines.append(f"  {r['field']}: {r['why']}")
        else:
            lines.append(f"  {r['field']}: {r['was']} -> {r['now']}  ({r['why']})")
    a, b = d["closed_loop"]["model"], d["closed_loop"]["designed"]
    lines.append("  closed loop on the scenario's plant        model      designed")
    for key, label in (("mean_abs_error", "mean |e|"), ("final_window_max_abs_error", "final-window max |e|"),
                       ("J_final", "J at the end"), ("saturation_fraction", "saturated fraction"),
                       ("max_abs_u", "max |u|")):
        lines.append(f"    {label:<38} {a[key]:>9.4g}  {b[key]:>9.4g}")
    lines.append("  use: " + (" ".join(f"--set {s}" for s in d["sets"]) if d["sets"] else "(no change)"))
    return "\n".join(lines)
