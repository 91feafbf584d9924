"""The DC-motor robustness study (issue 14): five controllers on the perturbed reference
motor, the nominal draw and N random draws (motor.py's ranges), 8 s each.

    LNOC thesis       dc_motor, the thesis's setting of section 3.6
    LNOC designed     `designed()`: dc_motor with the sampled-loop design procedure's
                      T, C and learning gains (`lnoc check dc_motor --design`)
    PID thesis        dc_motor_pid, Kp = 45, Ki = 0.01, Kd = 7
    PID tuned C=100   dc_motor_pid:tuned, tuned on the thesis's sensor path (C = 100)
    PID tuned C=1000  dc_motor_pid:tuned_designed, tuned on the designed LNOC's (C = 1000)

J_final is computed with one (T, Q) for all five, the thesis's (1 ms, 1000), so that it
compares across controllers (`lnoc sil` computes each LNOC's J with its own T).
"""
from __future__ import annotations

from host_tools.sweep import STUDY, STUDY_DRAWS
from host_tools.sweep.engine import Cell, Controller
from host_tools.sweep.motor import Ranges, draw_motor

NAME = STUDY
DRAWS = STUDY_DRAWS
RANGES = Ranges()
PERFORMANCE = (0.001, 1000.0)  # (T, Q) of J_final for every controller: the thesis's


def designed() -> Controller:
    """The LNOC design the study evaluates: dc_motor with the sampled-loop design procedure's
    T, C and learning gains (`lnoc check dc_motor --design`, host_tools/sil/sampled_design.py)."""
    from host_tools.sil.sampled_design import designed_sets

    return Controller("LNOC designed", "dc_motor", sets=designed_sets("dc_motor"), performance=PERFORMANCE)


PID = "lnoc_codegen.examples.dc_motor_pid"


def controllers() -> tuple[list[Controller], list[str]]:
    """The study's five controllers and the notes on how they were found."""
    notes = ["LNOC designed: " + " ".join(f"--set {x}" for x in designed().sets) + " (lnoc check dc_motor --design)",
             "PID tuned: dc_motor_pid.TUNED (C = 100, the thesis's sensor path) and TUNED_C1000 (C = 1000, the "
             "designed LNOC's), each minimising mean |e| on the nominal motor (host_tools/sil/pid_tuning.py)"]
    return [Controller("LNOC thesis", "dc_motor", performance=PERFORMANCE), designed(),
            Controller("PID thesis", "dc_motor_pid", performance=PERFORMANCE),
            Controller("PID tuned C=100", f"{PID}:tuned", performance=PERFORMANCE),
            Controller("PID tuned C=1000", f"{PID}:tuned_designed", performance=PERFORMANCE)], notes


def cells(draws: int = DRAWS, seconds: float = 8.0, seeds=(0,), draw_seed: int = 0, real: str = "float",
          ranges: Ranges = RANGES) -> tuple[list[Cell], list[str]]:
    """Every controller x (the nominal draw and `draws` random ones) x seeds."""
    ctrls, notes = controllers()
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
