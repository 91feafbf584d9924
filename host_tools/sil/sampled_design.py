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
T_SERIES = (1.0, 1.5, 2.0, 3.0, 5.0, 7.5)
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
    """The designed configuration of the model `ref` and its closed loop beside the model's."""
    from lnoc_codegen.design import _peak_second_derivative, learning_margin
    from lnoc_codegen.loader import load
    from lnoc_codegen.model import Differentiator, LnocLaw, Setpoint

    model = load(ref, seed=seed, sets=sets)
    if not isinstance(model.law, LnocLaw):
        raise ModelError("--design", f"{model.name} has no LNOC law (it is a {type(model.law).__name__})",
                         "design a model whose law is LnocLaw (chapters 2-4)")
    h, rho = float(model.h), int(model.relative_degree)
    rule = horizon_rule(rho, h)
    T0 = float(model.law.T)
    T1 = max(T0, rule["T_design"])
    rows = [{"field": "law.T", "was": T0, "now": T1,
             "why": f"error poles s = mu/T sampled at h = {h:g} s: |s| h <= {POLE_STEP} needs T >= "
                    f"{rule['T_design']:.4g} s (sampling-stable above T_min = {rule['T_min']:.4g} s); "
                    f"|z| {max(sampled_poles(rho, T0, h)):.4f} -> {max(sampled_poles(rho, T1, h)):.4f}"}]
    new_sets = [] if T1 == T0 else [f"law.T={T1:g}"]
    if isinstance(model.reference, Setpoint):
        from lnoc_codegen.blocks import prefilter

        sp_ = model.reference
        peak = prefilter.peak_derivative(rho, sp_.bandwidth, sp_.hi - sp_.lo, min(2, rho))
    else:
        peak = _peak_second_derivative(model.reference)
    for j, src in sorted(model.derivatives.items()):
        if not isinstance(src, Differentiator):
            continue
        need = REACH_MARGIN * peak / 1.1
        C1 = max(float(src.C), round_up(need, C_SERIES)) if need > 0 else float(src.C)
        rows.append({"field": f"derivatives.{j}.C", "was": float(src.C), "now": C1,
                     "why": f"|y_d''| reaches {peak:.4g}: z2 follows at most 1.1 C; {REACH_MARGIN:g} x "
                            f"{peak:.4g} / 1.1 = {need:.4g}"})
        if C1 != float(src.C):
            new_sets.append(f"derivatives.{j}.C={C1:g}")
    designed = load(ref, seed=seed, sets=[*sets, *new_sets])
    before = _closed_loop(model, seconds)
    after = _closed_loop(designed, seconds)
    # rule 3 on the designed loop's own run
    gains = [f for f in ("K1", "K2") if hasattr(designed.aux, f)]
    margins = _margins(after)
    worst = max((m["max_ratio"] for m in margins), default=0.0)
    if gains and worst > LEARNING_RATIO:
        f = round_down(LEARNING_RATIO / worst)
        for name in gains:
            old = [float(v) for v in getattr(designed.aux, name)]
            new = [float(f"{v * f:.6g}") for v in old]
            rows.append({"field": f"aux.{name}", "was": old, "now": new,
                         "why": f"h K ||phi||^2 reached {worst:.3g} x the damping on the designed run; x {f:g} "
                                f"keeps it <= {LEARNING_RATIO}"})
            new_sets.append(f"aux.{name}=[{', '.join(f'{v:g}' for v in new)}]")
        designed = load(ref, seed=seed, sets=[*sets, *new_sets])
        after = _closed_loop(designed, seconds)
        margins = _margins(after)
    else:
        rows.append({"field": "aux.K1, aux.K2" if gains else "aux", "was": None, "now": None,
                     "why": (f"h K ||phi||^2 reaches {worst:.3g} x the damping on the designed run "
                             f"(<= {LEARNING_RATIO}): unchanged") if gains else
                            "no K1/K2 learning gains in this family: unchanged"})
    return {"model": model.name, "h": h, "u_max": model.saturation, "rho": rho, "sets": new_sets, "rules": rows,
            "closed_loop": {"model": before["summary"], "designed": after["summary"]},
            "learning_margin_designed": margins}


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
    keep = {"mean_abs_error": summary["tracking"]["mean_abs_error"],
            "final_window_max_abs_error": summary["tracking"]["final_window_max_abs_error"],
            "J_final": summary["J_final"], "saturation_fraction": summary["saturation_fraction"]}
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
                       ("J_final", "J at the end"), ("saturation_fraction", "saturated fraction")):
        lines.append(f"    {label:<38} {a[key]:>9.4g}  {b[key]:>9.4g}")
    lines.append("  use: " + (" ".join(f"--set {s}" for s in d["sets"]) if d["sets"] else "(no change)"))
    return "\n".join(lines)
