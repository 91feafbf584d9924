"""The DC-motor robustness study (issues 14, 25): six controllers on the perturbed reference
motor, the nominal draw and N random draws (motor.py's ranges), 8 s each, on one of two
references.

    LNOC dc_motor         the shipped design (docs/learning.md): T = 40 ms, C = 1000, the
                          dead-zone inverse and Coulomb-friction basis, filtered learning
    LNOC thesis           dc_motor_thesis, the thesis's setting of section 3.6
    LNOC thesis designed  dc_motor_thesis with the sampled-loop design procedure's T, C and
                          learning gains (`lnoc check dc_motor_thesis --design`)
    PID thesis            dc_motor_pid, Kp = 45, Ki = 0.01, Kd = 7
    PID tuned C=100       dc_motor_pid:tuned, tuned on the thesis's sensor path (C = 100)
    PID tuned C=1000      dc_motor_pid:tuned_designed, tuned on the designed sensor path (C = 1000)

References (REFERENCES): "thesis", the section's 2 sin(4 pi t) + 1 rad (|y_d''| up to 316
rad/s^2: the tuned PIDs and the thesis's LNOC saturate much of the run); "gentle", 1 - cos(2 pi t)
rad, from rest (|y_d''| up to 39.5 rad/s^2, about 1.2 V of the 7 V: inside the actuator's
capacity, the PID tuned at C = 100 never saturates on it).  Every controller keeps its gains;
only the reference changes (the PIDs were tuned on the thesis's).

J_final is computed with one (T, Q) for all, the thesis's (1 ms, 1000), so that it compares
across controllers (`lnoc sil` computes each LNOC's J with its own T).  estimate_error: the
worst estimate's relative error at the end against the draw's own true values (the scenario's
true_values_of: dc_motor's five estimates, the thesis's three).
"""
from __future__ import annotations

import sympy as sp

from host_tools.sweep import STUDY, STUDY_DRAWS
from host_tools.sweep.engine import Cell, Controller
from host_tools.sweep.motor import Ranges, draw_motor
from lnoc_codegen.errors import ModelError
from lnoc_codegen.model import t

NAME = STUDY
DRAWS = STUDY_DRAWS
RANGES = Ranges()
PERFORMANCE = (0.001, 1000.0)  # (T, Q) of J_final for every controller: the thesis's

REFERENCES = {"thesis": None, "gentle": 1 - sp.cos(2 * sp.pi * t)}
"""The study's references: None is each model's own (section 3.6's 2 sin(4 pi t) + 1)."""


def _overrides(reference: str) -> tuple:
    if reference not in REFERENCES:
        raise ModelError("--reference", f"unknown reference {reference!r}", f"use one of {', '.join(REFERENCES)}")
    r = REFERENCES[reference]
    return () if r is None else (("reference", r),)


def designed(reference: str = "thesis") -> Controller:
    """The design procedure on the thesis's model: dc_motor_thesis with the sampled-loop design's
    T, C and learning gains (`lnoc check dc_motor_thesis --design`, host_tools/sil/sampled_design.py)."""
    from host_tools.sil.sampled_design import designed_sets

    return Controller("LNOC thesis designed", "dc_motor_thesis", sets=designed_sets("dc_motor_thesis"),
                      overrides=_overrides(reference), performance=PERFORMANCE)


PID = "lnoc_codegen.examples.dc_motor_pid"
SHIPPED = "LNOC dc_motor"
PID_BASELINES = ("PID tuned C=100", "PID tuned C=1000")   # what `lnoc sweep dc_motor-study` pairs SHIPPED with


def controllers(reference: str = "thesis") -> tuple[list[Controller], list[str]]:
    """The study's six controllers on `reference` (REFERENCES) and the notes on how they were found."""
    over = _overrides(reference)
    notes = ["LNOC dc_motor: the shipped design (lnoc check dc_motor --design: no change)",
             "LNOC thesis designed: " + " ".join(f"--set {x}" for x in designed().sets)
             + " (lnoc check dc_motor_thesis --design)",
             "PID tuned: dc_motor_pid.TUNED (C = 100, the thesis's sensor path) and TUNED_C1000 (C = 1000, the "
             "designed LNOC's), each minimising mean |e| on the nominal motor (host_tools/sil/pid_tuning.py)",
             f"reference: {reference} ({'each model' + chr(39) + 's own' if over == () else over[0][1]})"]
    return [Controller(SHIPPED, "dc_motor", overrides=over, performance=PERFORMANCE),
            Controller("LNOC thesis", "dc_motor_thesis", overrides=over, performance=PERFORMANCE),
            designed(reference),
            Controller("PID thesis", "dc_motor_pid", overrides=over, performance=PERFORMANCE),
            Controller("PID tuned C=100", f"{PID}:tuned", overrides=over, performance=PERFORMANCE),
            Controller("PID tuned C=1000", f"{PID}:tuned_designed", overrides=over, performance=PERFORMANCE)], notes


def cells(draws: int = DRAWS, seconds: float = 8.0, seeds=(0,), draw_seed: int = 0, real: str = "float",
          ranges: Ranges = RANGES, reference: str = "thesis") -> tuple[list[Cell], list[str]]:
    """Every controller x (the nominal draw and `draws` random ones) x seeds."""
    ctrls, notes = controllers(reference)
    plants = [draw_motor(i, ranges, draw_seed) for i in range(draws + 1)]
    return [Cell(c, d, seed, seconds, real, "sil", NAME, draw_seed) for c in ctrls for d in plants
            for seed in seeds], notes


def verdict(summary: dict) -> dict:
    """Which controller wins on the nominal motor (smallest mean |e|) and which over the draws
    (fewest lost runs, then the smallest 95th percentile of mean |e|), from `summarise` rows."""
    nominal = {k: v["nominal"]["mean_abs_error"] for k, v in summary.items() if v.get("nominal")}
    sweep = {k: (v["lost_rate"], v["measures"]["mean_abs_error"]["p95"]) for k, v in summary.items()}
    best_nominal = min(nominal, key=nominal.get)
    best_sweep = min(sweep, key=sweep.get)
    return {"nominal": best_nominal, "nominal_mean_abs_error": nominal, "sweep": best_sweep,
            "sweep_lost_rate_p95": {k: list(v) for k, v in sweep.items()}}


def verdict_lines(summary: dict, draws: int) -> list[str]:
    v = verdict(summary)
    lnoc = [k for k in summary if k.startswith("LNOC")]
    best_lnoc_nom = min(lnoc, key=lambda k: v["nominal_mean_abs_error"].get(k, float("inf")))
    best_lnoc_sweep = min(lnoc, key=lambda k: tuple(v["sweep_lost_rate_p95"][k]))
    n, s = v["nominal"], v["sweep"]
    lost, p95 = v["sweep_lost_rate_p95"][s]
    lost_l, p95_l = v["sweep_lost_rate_p95"][best_lnoc_sweep]
    return [f"nominal motor: {n} wins (mean |e| {v['nominal_mean_abs_error'][n]:.4g} rad; the best LNOC, "
            f"{best_lnoc_nom}, {v['nominal_mean_abs_error'][best_lnoc_nom]:.4g} rad)",
            f"over {draws} drawn motors: {s} wins (lost {100 * lost:.1f} %, 95th percentile of mean |e| {p95:.4g} rad; "
            f"the best LNOC, {best_lnoc_sweep}: lost {100 * lost_l:.1f} %, {p95_l:.4g} rad)"]


def goal_lines(summary: dict) -> list[str]:
    """Issue 25's goal, per tuned PID: the shipped LNOC's mean |e| at most the PID's on the nominal
    motor and at the sweep's 95th percentile."""
    a = summary.get(SHIPPED)
    out = []
    for b in PID_BASELINES:
        s = summary.get(b)
        if not (a and s and a.get("nominal") and s.get("nominal")):
            continue
        na, nb = a["nominal"]["mean_abs_error"], s["nominal"]["mean_abs_error"]
        pa, pb = a["measures"]["mean_abs_error"]["p95"], s["measures"]["mean_abs_error"]["p95"]
        met = na <= nb and pa <= pb
        out.append(f"{SHIPPED} against {b}: mean |e| nominal {na:.4g} vs {nb:.4g} rad ({na / nb:.3g} x), 95th "
                   f"percentile {pa:.4g} vs {pb:.4g} rad ({pa / pb:.3g} x): goal {'met' if met else 'not met'}")
    return out


FACTORS = ("inertia", "viscous", "tau_c", "u_dz", "v_supply", "load", "noise_counts")


def paired(rows, a: str, b: str) -> dict:
    """Controller a against b draw by draw (the same motors): the share of draws where a's mean |e|
    is smaller, the median of a's / b's, and the same on each half of every drawn factor (split at
    its median): where a wins, and by how much."""
    import numpy as np

    by = {}
    for r in rows:
        if r.get("error") or r.get("draw") in ("", None):
            continue
        try:
            by.setdefault(int(r["draw"]), {})[r["controller"]] = r
        except (TypeError, ValueError):
            continue
    both = [d for d in sorted(by) if a in by[d] and b in by[d] and d != 0]
    if not both:
        return {}
    ratio = np.array([float(by[d][a]["mean_abs_error"]) / float(by[d][b]["mean_abs_error"]) for d in both])

    def part(sel) -> dict:
        return {"draws": int(sel.sum()), "wins": float(np.mean(ratio[sel] < 1.0)) if sel.any() else float("nan"),
                "median_ratio": float(np.median(ratio[sel])) if sel.any() else float("nan")}

    out = {"a": a, "b": b, **part(np.ones(len(both), bool)), "factors": {}}
    for f in FACTORS:
        v = np.array([abs(float(by[d][a][f])) if f == "load" else float(by[d][a][f]) for d in both])
        cut = float(np.median(v))
        out["factors"][f] = {"split": cut, "low": part(v <= cut), "high": part(v > cut)}
    return out


def paired_lines(p: dict) -> list[str]:
    if not p:
        return []
    lines = [f"{p['a']} against {p['b']}, draw by draw ({p['draws']} drawn motors): smaller mean |e| on "
             f"{100 * p['wins']:.1f} % of them, median ratio {p['median_ratio']:.3g}",
             f"  {'factor (|load|)':<16}{'split':>9}   {'below: wins / median ratio':>28}   {'above: wins / median ratio':>28}"]
    for f, d in p["factors"].items():
        lo, hi = d["low"], d["high"]
        lines.append(f"  {f:<16}{d['split']:>9.3g}   {100 * lo['wins']:>16.1f} % / {lo['median_ratio']:<8.3g}"
                     f"   {100 * hi['wins']:>16.1f} % / {hi['median_ratio']:<8.3g}")
    return lines


def markdown(rows) -> str:
    """docs/dc-motor-study.md's tables of a study's results table (`python -m host_tools.sweep.study
    CSV`): per controller, runs, lost, nominal / median / p95 / worst of mean |e|, final-window
    max |e|, saturated fraction and the worst estimate's error; then the goal and the pairings."""
    from host_tools.sweep import summary as summ

    s = summ.summarise(rows)

    def four(d, nom) -> str:
        return " / ".join(summ._g(v) for v in (nom, d["median"], d["p95"], d["worst"]))

    cols = ("mean_abs_error", "final_window_max_abs_error", "saturation_fraction", "estimate_error")
    lines = ["| controller | runs | lost | mean \\|e\\| [rad] | final-window max \\|e\\| [rad] | saturated fraction "
             "| worst estimate's error |", "|---|---|---|---|---|---|---|"]
    for label, v in s.items():
        lines.append(f"| {label} | {v['runs']} | {100 * v['lost_rate']:.1f} % | "
                     + " | ".join(four(v["measures"][m], v["nominal"][m] if v["nominal"] else float("nan"))
                                  for m in cols) + " |")
    draws = max(v["runs"] for v in s.values()) - 1
    lines += ["", *[f"- {ln}" for ln in verdict_lines(s, draws) + goal_lines(s)], ""]
    for b in PID_BASELINES:
        lines += ["```", *paired_lines(paired(rows, SHIPPED, b)), "```"]
    return "\n".join(lines)


if __name__ == "__main__":
    import csv
    import sys

    with open(sys.argv[1], newline="") as f:
        print(markdown(list(csv.DictReader(f))))
