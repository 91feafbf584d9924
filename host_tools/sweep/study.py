"""The DC-motor robustness study (issue 14): four controllers on the perturbed reference
motor, the nominal draw and N random draws (motor.py's ranges), 8 s each.

    LNOC thesis    dc_motor, the thesis's setting of section 3.6
    LNOC designed  `designed()`: for now dc_motor with the "LNOC T=10ms C=1000" variant's
                   overrides (T = 10 ms, differentiator C = 1000) -- the one place a
                   design procedure's choice goes
    PID thesis     dc_motor_pid, Kp = 45, Ki = 0.01, Kd = 7
    PID tuned      `tuned_pid()`: the tuned gains lnoc_codegen/examples/dc_motor_pid.py
                   gives (TUNED, ...), read when the study is built; the thesis's gains,
                   with a note, while it has none

J_final is computed with one (T, Q) for all four, the thesis's (1 ms, 1000), so that it
compares across controllers (`lnoc sil` computes each LNOC's J with its own T).
"""
from __future__ import annotations

import importlib

from host_tools.sweep import STUDY, STUDY_DRAWS
from host_tools.sweep.engine import Cell, Controller
from host_tools.sweep.motor import Ranges, draw_motor

NAME = STUDY
DRAWS = STUDY_DRAWS
RANGES = Ranges()
PERFORMANCE = (0.001, 1000.0)  # (T, Q) of J_final for every controller: the thesis's
TUNED_NAMES = ("TUNED", "PID_TUNED", "TUNED_GAINS", "TUNED_PID")


def designed() -> Controller:
    """The LNOC design the study evaluates: dc_motor with the sampled-loop design procedure's
    T, C and learning gains (`lnoc check dc_motor --design`, host_tools/sil/sampled_design.py)."""
    from host_tools.sil.sampled_design import designed_sets

    return Controller("LNOC designed", "dc_motor", sets=designed_sets("dc_motor"), performance=PERFORMANCE)


def _pid_overrides(spec) -> dict | None:
    """Builder overrides from what dc_motor_pid.py may call its tuned gains: a Pid, a
    dict of gains (Kp, Ki, Kd), a dict of overrides, or a VARIANTS-style {"overrides": ...}."""
    from lnoc_codegen.model import Pid

    if isinstance(spec, Pid):
        return {"law": spec}
    if isinstance(spec, dict):
        if "overrides" in spec:
            return dict(spec["overrides"])
        if {"Kp", "Ki", "Kd"} & set(spec):
            return {"law": Pid(**spec)}
        if spec:
            return dict(spec)
    return None


def tuned_pid() -> tuple[Controller, str]:
    """The tuned PID of dc_motor_pid.py, and a note saying where its gains came from."""
    module = importlib.import_module("lnoc_codegen.examples.dc_motor_pid")
    candidates = [(n, getattr(module, n)) for n in TUNED_NAMES if hasattr(module, n)]
    candidates += [(f"VARIANTS[{k!r}]", v) for k, v in getattr(module, "VARIANTS", {}).items() if "tuned" in k.lower()]
    for where, spec in candidates:
        if callable(spec) and not isinstance(spec, type):
            return (Controller("PID tuned", f"lnoc_codegen.examples.dc_motor_pid:{where}", performance=PERFORMANCE),
                    f"PID tuned: dc_motor_pid.{where}()")
        overrides = _pid_overrides(spec)
        if overrides is not None:
            return (Controller("PID tuned", "dc_motor_pid", overrides=tuple(sorted(overrides.items())),
                               performance=PERFORMANCE), f"PID tuned: dc_motor_pid.{where}")
    return (Controller("PID tuned", "dc_motor_pid", performance=PERFORMANCE),
            "PID tuned: dc_motor_pid.py has no tuned gains yet (none of " + ", ".join(TUNED_NAMES)
            + ", no 'tuned' variant): the thesis's gains stand in")


def controllers() -> tuple[list[Controller], list[str]]:
    """The study's four controllers and the notes on how they were found."""
    tuned, note = tuned_pid()
    return [Controller("LNOC thesis", "dc_motor", performance=PERFORMANCE), designed(),
            Controller("PID thesis", "dc_motor_pid", performance=PERFORMANCE), tuned], [note]


def cells(draws: int = DRAWS, seconds: float = 8.0, seeds=(0,), draw_seed: int = 0, real: str = "float",
          ranges: Ranges = RANGES) -> tuple[list[Cell], list[str]]:
    """Every controller x (the nominal draw and `draws` random ones) x seeds."""
    ctrls, notes = controllers()
    plants = [draw_motor(i, ranges, draw_seed) for i in range(draws + 1)]
    return [Cell(c, d, seed, seconds, real, "sil", NAME, draw_seed) for c in ctrls for d in plants
            for seed in seeds], notes
