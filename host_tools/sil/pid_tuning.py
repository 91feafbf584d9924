"""Tuning the PID baseline of section 3.6 for the reference motor, by an optimiser over a stated cost.

The PID is the dc_motor_pid example: u = sat(Kp e + Ki int e + Kd (theta_d' - omega_e)),
omega_e from the differentiator on the encoder angle, +-7 V, the same sensor path and
saturation as the LNOC rows.  Its gains are chosen to minimise

    cost(Kp, Ki, Kd) = mean |e| over the run (8 s, the Table 3.1 measure),  inf if it diverges,

on the nominal reference motor (host_tools.sil.plants.ReferenceDCMotor, seed 0), each
evaluation one SIL closed loop (host_tools.sil.report.closed_loop_summary, the float build:
the chip's arithmetic).  The optimiser: a coarse logarithmic grid (GRID, 108 closed loops;
the cost is flat in Ki and sharp in Kd, so a local search from the thesis's gains stalls
in the wrong basin), then Nelder-Mead on log(Kp, Ki, Kd) from the grid's best (gains stay
positive; a simplex needs no gradient of a loop with a relay, a quantiser and a dead-zone)
with a simplex of factor-2 steps.

    .venv/bin/python -m host_tools.sil.pid_tuning              # the thesis's sensor path (C = 100)
    .venv/bin/python -m host_tools.sil.pid_tuning --C 1000     # the designed LNOC's (C = 1000)

prints the gains that lnoc_codegen/examples/dc_motor_pid.py records as constants.
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from host_tools.sil.report import closed_loop_summary
from lnoc_codegen.loader import load
from lnoc_codegen.model import Differentiator, Pid

THESIS_GAINS = (45.0, 0.01, 7.0)
GRID = {"Kp": np.geomspace(3.0, 1000.0, 6), "Ki": np.geomspace(0.01, 100.0, 3), "Kd": np.geomspace(0.01, 30.0, 6)}


def pid_model(gains, C: float | None = None):
    """The dc_motor_pid example with `gains` (Kp, Ki, Kd); C: the differentiator's
    parameter (None: the example's, C = 100 explicit Euler; else implicit, as the
    "PID C=1000" variant)."""
    overrides = {"law": Pid(Kp=float(gains[0]), Ki=float(gains[1]), Kd=float(gains[2]))}
    if C is not None:
        overrides["derivatives"] = {1: Differentiator(C=float(C))}
    return load("dc_motor_pid", **overrides)


def cost(gains, C: float | None = None, seconds: float = 8.0) -> float:
    """Mean |e| of one SIL run with these gains; inf if the loop diverges."""
    _, _, summary = closed_loop_summary(pid_model(gains, C), seconds)
    value = summary["tracking"]["mean_abs_error"]
    return value if math.isfinite(value) else math.inf


def nelder_mead(f, x0, step: float, iterations: int, xtol: float = 1e-3):
    """Minimise f from x0 (numpy only): the standard reflection / expansion /
    contraction / shrink (coefficients 1, 2, 1/2, 1/2).  Stops after `iterations`
    or when every vertex is within xtol of the best.  Returns (x, f(x), evaluations)."""
    n = len(x0)
    simplex = [np.asarray(x0, float)] + [np.asarray(x0, float) + step * np.eye(n)[i] for i in range(n)]
    values = [f(x) for x in simplex]
    evals = n + 1
    for _ in range(iterations):
        order = np.argsort(values)
        simplex, values = [simplex[i] for i in order], [values[i] for i in order]
        if max(np.max(np.abs(x - simplex[0])) for x in simplex[1:]) < xtol:
            break
        centre = np.mean(simplex[:-1], axis=0)
        reflected = centre + (centre - simplex[-1])
        fr = f(reflected)
        evals += 1
        if fr < values[0]:
            expanded = centre + 2.0 * (centre - simplex[-1])
            fe = f(expanded)
            evals += 1
            simplex[-1], values[-1] = (expanded, fe) if fe < fr else (reflected, fr)
        elif fr < values[-2]:
            simplex[-1], values[-1] = reflected, fr
        else:
            inside = fr >= values[-1]
            contracted = centre + (0.5 if not inside else -0.5) * (centre - simplex[-1])
            fc = f(contracted)
            evals += 1
            if fc < min(fr, values[-1]):
                simplex[-1], values[-1] = contracted, fc
            else:  # shrink towards the best
                simplex = [simplex[0]] + [simplex[0] + 0.5 * (x - simplex[0]) for x in simplex[1:]]
                values = [values[0]] + [f(x) for x in simplex[1:]]
                evals += n
    best = int(np.argmin(values))
    return simplex[best], values[best], evals


def grid_search(C: float | None = None, seconds: float = 8.0):
    """The best gains of GRID and their cost, and the number of closed loops."""
    points = [(kp, ki, kd) for kp in GRID["Kp"] for ki in GRID["Ki"] for kd in GRID["Kd"]]
    values = [cost(g, C, seconds) for g in points]
    best = int(np.argmin(values))
    return points[best], values[best], len(points)


def tune(C: float | None = None, seconds: float = 8.0, iterations: int = 60) -> dict:
    """The gains minimising `cost` (module docstring): GRID, then Nelder-Mead."""
    start, _, n_grid = grid_search(C, seconds)
    x, value, evals = nelder_mead(lambda z: cost(np.exp(z), C, seconds), np.log(start), math.log(2.0), iterations)
    Kp, Ki, Kd = (float(v) for v in np.exp(x))
    return {"Kp": Kp, "Ki": Ki, "Kd": Kd, "mean_abs_error": value, "evaluations": n_grid + evals, "C": C,
            "seconds": seconds, "start": [float(v) for v in start]}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--C", type=float, default=None, help="the differentiator's C (default: the example's, 100)")
    parser.add_argument("--seconds", type=float, default=8.0, help="run length of each evaluation (default 8)")
    parser.add_argument("--iterations", type=int, default=60, help="Nelder-Mead iterations (default 60)")
    args = parser.parse_args(argv)
    r = tune(args.C, args.seconds, iterations=args.iterations)
    print(f"Kp = {r['Kp']:.4g}, Ki = {r['Ki']:.4g}, Kd = {r['Kd']:.4g}: mean |e| {r['mean_abs_error']:.4g} rad "
          f"over {r['seconds']:g} s ({r['evaluations']} closed loops, from the grid's best Kp = {r['start'][0]:.4g}, "
          f"Ki = {r['start'][1]:.4g}, Kd = {r['start'][2]:.4g}; C = {r['C'] or 100:g})")


if __name__ == "__main__":
    main()
